string label    # name of the dimension
uint32 size     # number of elements along it
uint32 stride   # elements spanned by one step of the dimension above
