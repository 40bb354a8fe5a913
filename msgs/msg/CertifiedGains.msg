# The controller gains of eq. (27) with their LMI certificate, published once at start-up
# by the lmi-tool node on /formation/certified_gains (latched: reliable,
# transient-local, depth 1), so vehicles that start later still get it. Followers do
# not move before they hold a message with certified = true (unless overridden).

# stamp = wall-clock time of the certification; frame_id empty.
std_msgs/Header header
# Position, velocity and acceleration gains alpha, beta, gamma of eq. (27).
float64 alpha
float64 beta
float64 gamma
# Delay bound covered: h_d = tau_max + control_period (s).
float64 h_d
# Delay-rate bound r (tau_dot <= r < 1), when rate_bounded; unused otherwise.
float64 r
bool rate_bounded
# Certificate margin t* of the SDP (> 0 needed); NaN when the solver did not run.
float64 margin
# Name of the topology set certified (the scenario name) and its number of modes.
string topology_set
uint32 modes
# Lyapunov-Krasovskii variant (markov, common, fixed_union, fixed_mode).
string variant
# True only when the solver solved, the margin is > 0 and the independent check passed.
bool certified
# Why not certified (empty when certified).
string reason
