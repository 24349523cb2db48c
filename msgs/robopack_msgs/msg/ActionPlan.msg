# Published by mppi_planner: the best action sequence found from one state estimate.
std_msgs/Header header                        # frame_id = robot base frame (franka_bridge rejects any other)
uint32 estimate_step                          # step of the StateEstimate planned from
geometry_msgs/Pose[] approach                 # end-effector poses in the base frame (gripper pointing down,
                                              # yaw only) visited in order before the first step, e.g. lift,
                                              # above the push's start, descend; not reported as actions
ActionStep[] steps                            # the planned steps, in order, from the approach's end
uint32 steps_to_execute                       # K: execute this many, then replan
float32 predicted_cost
sensor_msgs/PointCloud2 predicted_particles   # particles predicted after all steps
