# The main job's process graph (`launch_scripts/demo.sh`).
#
# Until the simulated world and the model nodes exist, the graph is the part of the system that
# does exist: a goal source publishing a box-pushing goal (latched, as a user or GUI would) and a
# monitor that subscribes through the same typed topic, decodes three goals and stops the launch.
# New nodes are added here as they land (sim_world, point_tracker, tactile_encoder, ...).
processes:
  - name: goal_source
    exec: robopack
    args: [pub, /robopack/goal, robopack_msgs/msg/Goal,
           "{header: {stamp: now, frame_id: panda_link0}, task: 0, region_min: {x: 0.4, y: -0.1}, region_max: {x: 0.6, y: 0.1, z: 0.1}}",
           --rate, "2", --qos, latched, --quiet]
  - name: goal_monitor
    exec: robopack
    args: [echo, /robopack/goal, --type, robopack_msgs/msg/Goal, --qos, latched, --count, "3", --no-arr]
    required: true
    delay_s: 0.5
