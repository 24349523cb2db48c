# mppi_planner for dense packing: the paper's 150 samples and 1 iteration (appendix C), in the
# steps the committed checkpoint was trained on (5 mm: 10 Hz frames of a 0.05 m/s push). The
# paper pushes 40-80 steps of 2.5 mm (10-20 cm) along rows and executes 45 of 80; the simulated
# tray is 16.5 cm deep front to back, so pushes here are 10-30 steps (5-15 cm) of a horizon of
# 30, of which 17 are executed (the paper's share, 45/80).
mppi_planner:
  ros__parameters:
    checkpoint: model/checkpoints/dynamics/dense_packing
    threads: 2
    samples: 150
    horizon: 30
    iterations: 1
    step_m: 0.005
    steps_to_execute: 17
    min_push_steps: 10
    max_push_steps: 30
    # The simulated world's: the held object's bottom 6 mm above the table.
    push_height_m: 0.091
    lift_m: 0.08
    # The simulated tray is open at its front (x = 0.40): the rows are pushed from there along
    # +x; the far ends' contacts lie behind the back wall, out of reach.
    row_axis: x
    continue_bonus: -0.1
    targets_per_axis: 20
    workspace_min_m: [0.25, -0.35]
    workspace_max_m: [0.58, 0.35]
    observe_after_s: 0.0
    status_period_s: 10.0
