# A small CPU configuration of mppi_planner for the demo and the tests: 16 samples, one
# iteration (a few seconds a plan on 2 cores), the rest as config/mppi_planner.yaml.
mppi_planner:
  ros__parameters:
    checkpoint: model/checkpoints/dynamics/box_pushing
    threads: 2
    samples: 16
    horizon: 20
    iterations: 1
    steps_to_execute: 20
    push_height_m: 0.13
    status_period_s: 5.0
