# docs/experiments/touch_loss.md: an auxiliary objective, not in the paper. The predictor's touch
# head predicts the tactile codes after each predicted step; the loss adds this weight times its
# MSE (m^2 per code unit^2: 1e-5 weighs a code MSE of 1 as a position MSE of 10 mm^2).
touch_loss_weight: 5.0e-5
model:
  hidden_dim: 64
  lstm_hidden: 64
