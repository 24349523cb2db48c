# A signed span of time: seconds plus a non-negative nanosecond part.
int32 sec
uint32 nanosec
