# Time since the epoch (or since the start of simulation), split in whole seconds and nanoseconds.
int32 sec
uint32 nanosec
