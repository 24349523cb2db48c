# The configuration of the committed dense-packing pair (model/checkpoints/dynamics/dense_packing*):
# width 64, the physics LSTM pooling the objects' own nodes only (the network before the tools'
# summary was added to its input), and every recorded step (no push-phase selection).
#   robopack train --task dense_packing ... --config docs/experiments/dense_packing_committed.yaml
push_band_m: null
model:
  hidden_dim: 64
  lstm_hidden: 64
  lstm_tool_input: false
