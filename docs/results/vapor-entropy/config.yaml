# The time-cost recipe (../vapor-time-cost: eq. 10 at epsilon 0.05) with the SAC policy kept broad: its entropy
# target 0 instead of -3 (-action_dim), so that the TD target's a' ~ pi(s') averages over a region of actions
# rather than following the critic's sharpest peak. Every key left out takes its default.
learning:
  rewards:
    epsilon: 0.05
  cql:
    target_entropy: 0.0
