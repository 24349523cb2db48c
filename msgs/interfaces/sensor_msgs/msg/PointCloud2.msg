# Points as rows of named binary columns (see PointField).
std_msgs/Header header
uint32 height
uint32 width
PointField[] fields
bool    is_bigendian
uint32  point_step   # bytes per point
uint32  row_step     # bytes per row
uint8[] data         # row_step * height bytes
bool is_dense        # true when no point is invalid
