# The controller gains of eq. (27) with the LMI certificate of one follower law's closed
# loop, published once at start-up by the lmi-tool node on /formation/certified_gains,
# one message per law of the scenario's run.controllers (latched: reliable,
# transient-local, depth = that number of laws), so vehicles that start later still get
# them. Followers do
# not move before they hold a message with certified = true whose proof (below) they
# have re-checked for their own scenario file (unless overridden); see
# docs/certification.md section 13 and docs/distributed.md.

# stamp = wall-clock time of the certification; frame_id empty.
std_msgs/Header header
# The follower law whose closed loop is certified (pd, baseline: formation::control::
# ControlLaw). One message per law the scenario runs; a follower uses only its own law's.
string law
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
# Lyapunov-Krasovskii variant (markov, common, fixed_union, fixed_mode:K).
string variant
# True only when the solver solved, the margin is > 0 and the independent check passed.
bool certified
# Why not certified, in one line (empty when certified).
string reason
# The same as data: the verdict's reason kind, snake_case (crates/certify verdict.rs
# Reason::kind: infeasible, solver_status, check_failed, neutral_unstable,
# neutral_unbounded_rate, channel_not_covered, certification_failed, ...; empty when
# certified). Scripts and tests match this, not the prose.
string reason_kind

# The proof: what a follower needs to re-check the certificate itself.
# Witness format version (1 = crates/certify proof.rs PROOF_VERSION 1); 0 = no proof
# (not certified).
uint32 proof_version
# Bound of the integral term the LMIs use: jensen or reciprocally_convex.
string lmi_form
# True when the acceleration term is taken on a constant delay (acceleration playout).
bool acceleration_constant_delay
# The decision blocks the witness fills, in order, e.g.
# "P1:sym8 P2:sym8 P3:sym8 P4:sym8 Q1:sym8 S:sym4 R:sym8" (symN: symmetric N x N,
# fullN: full N x N).
string witness_layout
# 0: the witness is in the formation's own coordinates (the full LMI). s in (0, 1]: it is
# the cascade certificate's, in coordinates where follower i's state is scaled by
# s^level(i), levels of the receiver's own union graph (docs/certification.md section 14).
float64 cascade_scaling
# Every scalar of those blocks, block after block: a symmetric block as its upper
# triangle column by column (X00, X01, X11, X02, ...), a full block column-major.
float64[] witness
