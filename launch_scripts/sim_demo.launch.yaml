# The main job's process graph (`launch_scripts/demo.sh`): the simulated world with every sensor
# the real drivers publish, the perception nodes and the state estimator on them, a command moving
# the end effector (a stand-in until mppi_planner drives franka_bridge), and a recorder that
# captures everything for 8 s into a rosbag2 bag, then stops the launch. Without the bridge there
# are no executed actions, so the estimator steps on tracked frames, as in training.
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
  - name: state_estimator
    exec: state_estimator
    args: [--ros-args, --params-file, nodes/state_estimator/config/state_estimator.yaml, -p, step_source:=frames]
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
