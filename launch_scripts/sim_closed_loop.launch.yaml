# The closed loop in the simulated world: sim_world (box 3), the perception nodes, the state
# estimator stepping on executed actions, the planner (its small CPU configuration), franka_bridge
# commanding the simulated impedance controller, and a goal 4 cm beyond the box's start. Every
# node that stamps or pairs by time runs on the simulator's /clock (use_sim_time), which the
# sensors' stamps follow. `robopack launch launch_scripts/sim_closed_loop.launch.yaml`; the goal
# process ends the launch after 120 s.
processes:
  - name: sim_world
    exec: sim_world
    args: [--ros-args, --params-file, nodes/sim_world/config/sim_world.yaml, -p, scenario:=box_3, -p, seed:=2]
  - name: tactile_encoder
    exec: tactile_encoder
    args: [--ros-args, --params-file, nodes/tactile_encoder/config/tactile_encoder.yaml]
  - name: point_tracker
    exec: point_tracker
    args: [--ros-args, --params-file, nodes/point_tracker/config/point_tracker.yaml]
  - name: state_estimator
    exec: state_estimator
    args: [--ros-args, --params-file, nodes/state_estimator/config/state_estimator.yaml, -p, use_sim_time:=true]
  - name: mppi_planner
    exec: mppi_planner
    args: [--ros-args, --params-file, nodes/mppi_planner/config/mppi_planner_small.yaml, -p, use_sim_time:=true]
  - name: franka_bridge
    exec: franka_bridge
    args: [--ros-args, --params-file, nodes/franka_bridge/config/franka_bridge.yaml, -p, use_sim_time:=true, -p, step_timeout_s:=3.0]
  - name: goal
    exec: robopack
    args: [goal, --task, box_pushing, --box-pose, "0.56,0.0,15", --wait-s, "60", --duration-s, "120"]
    delay_s: 5.0
    required: true
