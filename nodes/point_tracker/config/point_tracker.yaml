# Parameters of the point_tracker node (ROS 2 parameter file; `-p name:=value` overrides).
point_tracker:
  ros__parameters:
    # box_pushing or dense_packing: selects the column of the appendix-F hyperparameter table.
    task: box_pushing
    cameras: [0, 1, 2, 3]
    # Output frame, and the parent of the camera optical frames on /tf_static.
    base_frame: panda_link0
    # The colour image is the appearance feature of the alignment term.
    use_color: true
    sync_tolerance_s: 0.005
    max_wait_s: 0.1
    stale_after_s: 1.0
    status_period_s: 10.0
