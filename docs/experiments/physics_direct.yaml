# docs/experiments/physics_direct.md, run D: each step's physics vector is the LSTM decoder's
# output, xi_t = MLP(h_t), as the paper's equation has it, instead of the authors' code's
# increment xi_t = xi_{t-1} + MLP(h_t). Used with `--preset authors-code` (run C plus this).
model:
  hidden_dim: 64
  lstm_hidden: 64
  physics_direct: true
