MultiArrayDimension[] dim   # outermost first
uint32 data_offset          # padding elements at the front of data
