# The real robot (ROS 2 Jazzy): the perception nodes on realsense2_camera and Soft-Bubble topics,
# the estimator, the planner and franka_bridge, beside drivers started separately (franka_ros2 or
# crisp_controllers, four realsense2_camera nodes, the two bubbles with their flow node). How to
# start those, and what to check first: docs/franka_bridge.md.
#
#   robopack launch launch_scripts/franka.launch.yaml                          # dry run: targets logged, none sent
#   FRANKA_PROFILE=franka_ros2 robopack launch launch_scripts/franka.launch.yaml
#   FRANKA_PROFILE=crisp ROBOT_POSE_TOPIC=/current_pose robopack launch launch_scripts/franka.launch.yaml
#
# Topic names: realsense2_camera (4.54 and later) puts a camera named cam_0 under its default
# namespace `camera`, so /camera/cam_0/color/image_raw; the nodes' defaults are /cam_0/..., remapped
# here. The bubbles' D405 cameras likewise (camera_name bubble_1, bubble_2); their flow and force
# topics (/bubble_j/flow, /bubble_j/force) come from the flow node under the nodes' own names.
# ROBOT_POSE_TOPIC points the tactile encoder at crisp's pose topic when the bridge runs crisp.
# state_estimator and mppi_planner are the nodes of issues 26 and 27; they start once built.
processes:
  - name: point_tracker
    exec: point_tracker
    args: [--ros-args, --params-file, nodes/point_tracker/config/point_tracker.yaml,
           -r, /cam_0/color/image_raw:=/camera/cam_0/color/image_raw,
           -r, /cam_0/aligned_depth_to_color/image_raw:=/camera/cam_0/aligned_depth_to_color/image_raw,
           -r, /cam_0/color/camera_info:=/camera/cam_0/color/camera_info,
           -r, /cam_1/color/image_raw:=/camera/cam_1/color/image_raw,
           -r, /cam_1/aligned_depth_to_color/image_raw:=/camera/cam_1/aligned_depth_to_color/image_raw,
           -r, /cam_1/color/camera_info:=/camera/cam_1/color/camera_info,
           -r, /cam_2/color/image_raw:=/camera/cam_2/color/image_raw,
           -r, /cam_2/aligned_depth_to_color/image_raw:=/camera/cam_2/aligned_depth_to_color/image_raw,
           -r, /cam_2/color/camera_info:=/camera/cam_2/color/camera_info,
           -r, /cam_3/color/image_raw:=/camera/cam_3/color/image_raw,
           -r, /cam_3/aligned_depth_to_color/image_raw:=/camera/cam_3/aligned_depth_to_color/image_raw,
           -r, /cam_3/color/camera_info:=/camera/cam_3/color/camera_info]
  - name: tactile_encoder
    exec: tactile_encoder
    args: [--ros-args, --params-file, nodes/tactile_encoder/config/tactile_encoder.yaml,
           -r, /bubble_1/depth/image_rect_raw:=/camera/bubble_1/depth/image_rect_raw,
           -r, /bubble_1/depth/camera_info:=/camera/bubble_1/depth/camera_info,
           -r, /bubble_2/depth/image_rect_raw:=/camera/bubble_2/depth/image_rect_raw,
           -r, /bubble_2/depth/camera_info:=/camera/bubble_2/depth/camera_info,
           -r, "/franka_robot_state_broadcaster/current_pose:=${ROBOT_POSE_TOPIC:-/franka_robot_state_broadcaster/current_pose}"]
  - name: state_estimator
    exec: state_estimator
    args: [--ros-args, --params-file, nodes/state_estimator/config/state_estimator.yaml]
  - name: mppi_planner
    exec: mppi_planner
    args: [--ros-args, --params-file, nodes/mppi_planner/config/mppi_planner.yaml]
  - name: franka_bridge
    exec: franka_bridge
    args: [--ros-args, --params-file, nodes/franka_bridge/config/franka_bridge.yaml,
           -p, "profile:=${FRANKA_PROFILE:-dry_run}"]
    required: true
