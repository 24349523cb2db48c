# docs/experiments/held_object_particles.md, run A: the rod as a third tool of the graph (from the
# authors' code) and the physics permutation; xi_0 ~ N(0, 0.1^2) as the paper has it.
# (`--preset authors-code` is the same plus model.physics_init_std: 0, run C.)
shuffle_physics: true
held_object_particles: true
model:
  hidden_dim: 64
  lstm_hidden: 64
