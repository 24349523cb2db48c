# An uncompressed image, row-major.
std_msgs/Header header
uint32 height
uint32 width
string encoding      # rgb8, mono8, 16UC1, 32FC2, ...
uint8 is_bigendian
uint32 step          # bytes per row
uint8[] data         # step * height bytes
