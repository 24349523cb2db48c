# Parameters of the tactile_encoder node (ROS 2 parameter file; `-p name:=value` overrides).
tactile_encoder:
  ros__parameters:
    # Autoencoder checkpoint stem (<stem>.safetensors + <stem>.json), relative to the working
    # directory; model/checkpoints/tactile/dense_packing for the packing task.
    checkpoint: model/checkpoints/tactile/box_pushing
    device: cpu
    torch_threads: 1
    bubbles: [1, 2]
    # Output frame (the robot base) and the frame current_pose reports.
    frame_id: panda_link0
    ee_frame: panda_hand_tcp
    points_per_bubble: 20
    depth_flow_tolerance_s: 0.001
    bubble_sync_tolerance_s: 0.017
    max_wait_s: 0.1
    stale_after_s: 0.5
    pose_tolerance_s: 0.05
    fallback_depth_m: 0.045
    status_period_s: 10.0
