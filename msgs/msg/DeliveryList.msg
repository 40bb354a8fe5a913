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
# REJOIN (paced runs only): a vehicle the channel had marked absent is taken back at
# step n. A vehicle whose next step is n takes it as a GO; any other (a restarted
# process) first resumes from `resume` (its last packet the channel accepted), then
# steps n with these deliveries.
uint8 STATUS_REJOIN = 3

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
# Vehicles whose links are down at this step because the channel holds no packet of
# theirs for it: marked absent (silent past the dropout time of a paced run), or back
# too recently. `deliveries` holds nothing from them. Always empty in lockstep runs.
uint32[] absent
# With REJOIN: the receiver's last packet the channel accepted (at most one); else empty.
AcousticPacket[] resume
