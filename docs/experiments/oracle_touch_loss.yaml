# docs/experiments/touch_loss.md: the touch head with the box given (oracle physics): does knowing
# the box help predict the tactile codes?
oracle_physics: true
touch_loss_weight: 5.0e-5
model:
  hidden_dim: 64
  lstm_hidden: 64
