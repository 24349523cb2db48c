# Published by mppi_planner: the best action sequence found from one state estimate.
std_msgs/Header header
uint32 estimate_step                          # step of the StateEstimate planned from
ActionStep[] steps                            # the planned steps, in order
uint32 steps_to_execute                       # K: execute this many, then replan
float32 predicted_cost
sensor_msgs/PointCloud2 predicted_particles   # particles predicted after all steps
