# docs/experiments/burn_in.md: not in the paper. Each training window starts from the physics
# vector and LSTM memory the estimator builds (without gradients) along its episode up to the
# window, instead of xi_0 and a zero memory.
burn_in: true
model:
  hidden_dim: 64
  lstm_hidden: 64
