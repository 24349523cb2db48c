# One small end-effector motion (box pushing: at most 6 mm; dense packing: 2.5 mm).
geometry_msgs/Vector3 displacement_m   # translation in the robot base frame, metres
float64 yaw_change_rad                 # rotation about the base z axis, radians
