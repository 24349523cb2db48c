# Pose of child_frame_id expressed in header.frame_id.
std_msgs/Header header
string child_frame_id
Transform transform
