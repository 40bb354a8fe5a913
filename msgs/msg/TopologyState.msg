# The communication graph in force, published by the acoustic-channel node on
# /formation/topology whenever it changes (latched: reliable, transient-local, depth 1).

# stamp = simulation time from which this graph is in force.
std_msgs/Header header
# First control step at which this graph is in force.
uint64 step
# Markov mode 1..M, or 0 for the union G (fixed once switching has ended).
uint32 mode
# Number of Markov modes M of the topology set.
uint32 modes
# Name of the topology set (the scenario name).
string topology_set
# The links of the graph in force.
Link[] links
