"""The bottom layer every other package may use: plain data types crossing module boundaries (types.py), atomic
file writes, geometry, validation helpers and the parallel engines. It imports nothing else of spot_vapor but the
configuration (spot_vapor/config)."""
