# docs/experiments/shuffle_physics.md: the permutation and the burn-in together.
shuffle_physics: true
burn_in: true
model:
  hidden_dim: 64
  lstm_hidden: 64
