# docs/experiments/shuffle_physics.md: from the authors' public code (the paper is silent). In each
# batch the estimated physics vectors are permuted among the windows of the same box type before
# the predictor takes over.
shuffle_physics: true
model:
  hidden_dim: 64
  lstm_hidden: 64
