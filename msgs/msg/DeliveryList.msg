# Everything receiver i hears at control step n, published by the acoustic-channel
# node on /auvN/acoustic/rx. It is also the lockstep "go" for step n: a vehicle steps
# n only once it holds this message, and it is sent even when `deliveries` is empty
# (link down, leader, or no packet old enough yet). See docs/distributed.md.

# GO: step n may be taken with these deliveries.
uint8 STATUS_GO = 0
# END: the run is over (step = number of steps); every packet was received. Exit 0.
uint8 STATUS_END = 1
# ABORT: the run cannot go on (reason says which node is missing). Exit non-zero.
uint8 STATUS_ABORT = 2

# stamp = t_n (simulation time); frame_id = "world_ned".
std_msgs/Header header
uint8 status
# Receiver vehicle id (0 = leader, 1..N followers).
uint32 receiver
# Control step n the deliveries are for.
uint64 step
# Active topology at t_n: Markov mode 1..M, or 0 for the union G (after switching).
uint32 topology
# Delay tau(t_n) of the channel at t_n (s).
float64 delay
# Deliveries in link order of the active topology (may be empty).
Delivery[] deliveries
# Human-readable reason for END / ABORT (empty for GO).
string reason
