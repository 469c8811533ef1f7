"""Data collection in simulation: the random wanderer, the skilled operator and the collect driver."""
