# Parameters of the franka_bridge node (ROS 2 parameter file; `-p name:=value` overrides).
# The limits every published target obeys; see docs/franka_bridge.md.
franka_bridge:
  ros__parameters:
    # franka_ros2 (cartesian_impedance_example_controller) | crisp (crisp_controllers) |
    # dry_run (reads the pose, logs the targets, sends none)
    profile: franka_ros2
    # The robot base frame (fr3_link0 on an FR3); plans and poses in another frame are rejected.
    base_frame: panda_link0
    # The workspace box in the base frame; the floor keeps the held rod above the table.
    workspace_min_m: [0.2, -0.4, 0.08]
    workspace_max_m: [0.8, 0.4, 0.5]
    # Bounds of one planned step (the paper's steps: 6-7.5 mm pushing, 2.5 mm packing).
    max_step_m: 0.01
    max_step_yaw_rad: 0.1
    max_plan_steps: 100
    max_approach_poses: 8
    # Speed of the target (libfranka's own limits: 3.0 m/s, 2.5 rad/s).
    max_speed_m_s: 0.05
    max_yaw_rate_rad_s: 0.5
    # A target is never further than this from the measured pose.
    max_target_offset_m: 0.02
    max_target_yaw_offset_rad: 0.2
    # Largest tilt from "gripper pointing down" of a measured or approach pose.
    max_tilt_rad: 0.15
    # A step is done when the robot is this close to its end, or after the timeout.
    reach_tolerance_m: 0.002
    reach_tolerance_yaw_rad: 0.02
    step_timeout_s: 1.0
    # No pose for this long: no target is published and the plan is dropped.
    pose_timeout_s: 0.2
    rate_hz: 50.0
    status_period_s: 10.0
