# The network width of the committed box-pushing checkpoints and of every box-pushing study:
# 64 instead of the paper's 150 (about 4.3x faster per batch on a 2-core CPU). Everything else
# is the `paper` preset.
#   robopack train ... --config docs/experiments/width_64.yaml
model:
  hidden_dim: 64
  lstm_hidden: 64
