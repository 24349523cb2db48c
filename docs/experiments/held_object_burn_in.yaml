# docs/experiments/held_object_particles.md, run B: run A with the burn-in as well.
shuffle_physics: true
held_object_particles: true
burn_in: true
model:
  hidden_dim: 64
  lstm_hidden: 64
