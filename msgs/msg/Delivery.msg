# One delayed packet handed to a receiver over one acoustic link
# (formation::channel::Delivery).

# Link weight: a_ij between followers, c_i0 from the leader (dimensionless, > 0).
float64 weight
# The sender's packet of step m(n) = n - k(n), k(n) = max(1, ceil(tau(t_n) / T)).
AcousticPacket packet
# The sender's world-frame acceleration (m/s^2 x3, rad/s^2 x2) that eq. (27) uses:
# packet.eta_ddot, or, with an acceleration playout of K steps (scenario key
# channel.acceleration_playout_steps), the sender's eta_ddot of step n - K (zeros
# before that step exists). See docs/certification.md section 5.1.
float64[5] acceleration
