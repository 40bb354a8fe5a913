# One delayed packet handed to a receiver over one acoustic link
# (formation::channel::Delivery).

# Link weight: a_ij between followers, c_i0 from the leader (dimensionless, > 0).
float64 weight
# The sender's packet of step m(n) = n - k(n), k(n) = max(1, ceil(tau(t_n) / T)).
AcousticPacket packet
