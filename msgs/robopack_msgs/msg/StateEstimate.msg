# Published by state_estimator after each step: where the object particles are and what the
# touch history says about each object's physics.
std_msgs/Header header
uint32 step                          # the ExecutedAction step this estimate follows
sensor_msgs/PointCloud2 particles    # fields x y z (float32) object (uint32), object-major
uint32 num_objects
uint32 physics_dim                   # 16 in the paper
float32[] physics                    # num_objects x physics_dim, row-major
