# The shipped configuration (every key left out takes its default) with five times the cost of time: eq. 10 at
# epsilon 0.05, so that standing still for 0.5 s costs about 1.1 instead of 0.2.
learning:
  rewards:
    epsilon: 0.05
