# docs/experiments/oracle_physics.md: a diagnostic, not the paper's method. The predictor is given
# the one-hot code of each episode's box instead of the estimated physics vector.
oracle_physics: true
model:
  hidden_dim: 64
  lstm_hidden: 64
