# A directed acoustic link of a topology: `receiver` hears `sender` (formation::topology::Link).

# Sending vehicle id (0 = leader).
uint32 sender
# Receiving vehicle id (a follower, 1..N).
uint32 receiver
# Weight a_ij (follower to follower) or c_i0 (leader to follower), dimensionless, > 0.
float64 weight
