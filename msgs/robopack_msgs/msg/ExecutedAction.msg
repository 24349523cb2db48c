# Published by franka_bridge once per executed step: what the robot actually did.
std_msgs/Header header    # stamp = end of the step; frame_id = robot base frame
uint32 step               # index of the step within the episode, from 0
ActionStep executed       # measured end-effector displacement and yaw change over the step
ActionStep commanded      # what the plan asked for over the same step
