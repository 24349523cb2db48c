# What mppi_planner should achieve.
uint8 TASK_BOX_PUSHING=0
uint8 TASK_DENSE_PACKING=1

std_msgs/Header header
uint8 task
sensor_msgs/PointCloud2 target_particles   # box pushing: goal particles (x y z object)
geometry_msgs/Point region_min             # dense packing: the free space to make, as an
geometry_msgs/Point region_max             # axis-aligned box in the base frame (metres)
