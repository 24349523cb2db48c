# Simulated time, published on /clock when use_sim_time is set.
builtin_interfaces/Time clock
