# Parameters of the state_estimator node (ROS 2 parameter file; `-p name:=value` overrides).
# See docs/state_estimator.md.
state_estimator:
  ros__parameters:
    # Dynamics checkpoint stem (<stem>.safetensors + <stem>.json), relative to the working
    # directory; model/checkpoints/dynamics/dense_packing for the packing task. Its tactile
    # autoencoder must be the one tactile_encoder runs.
    checkpoint: model/checkpoints/dynamics/box_pushing
    device: cpu
    torch_threads: 1
    # actions: one step per /robopack/action (franka_bridge); frames: one step per tracked
    # frame, as in training (bags recorded without the bridge).
    step_source: actions
    # task_default (box pushing: between_pushes; dense packing: start_only) | every_frame |
    # between_pushes | start_only
    vision: task_default
    # Pairing of a step with the nearest tactile frame, and how long a step waits for it.
    tactile_tolerance_s: 0.02
    max_wait_s: 0.2
    # between_pushes: a tracked frame this long after the last step of motion is taken.
    push_gap_s: 0.5
    still_motion_m: 0.0005
    # The first step of a push starts from the tactile frame this long before its end.
    first_step_duration_s: 0.15
    # Seed of the initial physics vectors (the same at every start and ~/reset).
    seed: 9000000
    status_period_s: 10.0
