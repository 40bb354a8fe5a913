# Per-link delivery counts and rejected packets of the acoustic-channel node, published
# periodically on /formation/link_statistics (reliable, volatile, depth 10).

# stamp = simulation time of the last completed step.
std_msgs/Header header
# Steps completed so far (every vehicle's packet received).
uint64 steps
# Deliveries per directed link of the union of all modes, in link order.
LinkCount[] links
# Rejected packets by kind; a rejected packet is never used.
# Any of eta, eta_dot, eta_ddot not finite (NaN or infinity).
uint64 rejected_not_finite
# Sender id not in the formation, or not the vehicle of the topic it came on.
uint64 rejected_unknown_sender
# Step older than the sender's last accepted step.
uint64 rejected_step_backwards
# Same step as an already accepted packet (expected after a resend).
uint64 rejected_duplicate
# Step later than the one the lockstep asked for.
uint64 rejected_step_ahead
# A state beyond the physical bounds (formation::validation::PhysicalBounds).
uint64 rejected_out_of_bounds
# A state that jumps from the sender's previous packet (beyond the Taylor bound).
uint64 rejected_discontinuous
# A packet of step 0 that is not the sender's initial state.
uint64 rejected_not_initial_state
# "Go" messages sent again because a vehicle's packet was late.
uint64 resends
# Vehicles taken back into a paced run after a dropout or a restart.
uint64 rejoins
