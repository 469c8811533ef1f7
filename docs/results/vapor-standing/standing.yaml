# The shipped configuration (every key left out takes its default) with standing-still transitions.
learning:
  dataset:
    standing_fraction: 0.05
