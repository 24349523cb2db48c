# The main job's process graph (`launch_scripts/demo.sh`): the simulated world with every sensor
# the real drivers publish, a command moving the end effector (a stand-in until mppi_planner and
# franka_bridge exist), and a recorder that captures everything for 8 s into a rosbag2 bag, then
# stops the launch. Nodes are added here as they land (tactile_encoder and point_tracker so far; state_estimator, ... next).
# ROBOPACK_DEMO_OUT sets where the bag goes (default out/sim_demo_bag; it must not exist).
processes:
  - name: sim_world
    exec: sim_world
    args: [--ros-args, --params-file, nodes/sim_world/config/sim_world.yaml, -p, scenario:=box_1]
  - name: tactile_encoder
    exec: tactile_encoder
    args: [--ros-args, --params-file, nodes/tactile_encoder/config/tactile_encoder.yaml]
  - name: point_tracker
    exec: point_tracker
    args: [--ros-args, --params-file, nodes/point_tracker/config/point_tracker.yaml]
  - name: commander
    exec: robopack
    args: [pub, /cartesian_impedance_example_controller/equilibrium_pose, geometry_msgs/msg/PoseStamped,
           "{header: {stamp: now, frame_id: panda_link0}, pose: {position: {x: 0.45, y: 0.0, z: 0.16}, orientation: {x: 1.0, y: 0.0, z: 0.0, w: 0.0}}}",
           --rate, "1", --quiet]
    delay_s: 1.0
  - name: recorder
    exec: robopack
    args: [bag, record, -o, "${ROBOPACK_DEMO_OUT:-out/sim_demo_bag}", --all, --duration-s, "8"]
    required: true
