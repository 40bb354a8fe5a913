# Applied actuator inputs of one vehicle at control step n, after saturation, and the
# linearized command they realise. Published on /auvN/actuators.

# Bits of `saturated`: which input was clamped to its limit.
uint8 SATURATED_SURGE_THRUST = 1
uint8 SATURATED_SWAY_THRUST = 2
uint8 SATURATED_HEAVE_THRUST = 4
uint8 SATURATED_STERN_PLANE = 8
uint8 SATURATED_RUDDER = 16
# Bits of `authority`: why the linearization was not exact.
# Surge below min_fin_speed: rudder angles computed at the floor speed.
uint8 AUTHORITY_LOW_FIN_SPEED = 1
# |theta| beyond 80 degrees: cos(theta) floored in J^-1.
uint8 AUTHORITY_PITCH_SINGULAR = 2

# stamp = t_n (simulation time); frame_id = "auvN/base_link_frd" (body, FRD).
std_msgs/Header header
# Control step n.
uint64 step
# Thrusts T_u (surge, forward), T_v (sway, starboard), T_w (heave, down), N.
float64 surge_thrust
float64 sway_thrust
float64 heave_thrust
# Stern-plane (elevator) angle delta_s and rudder angle delta_r, rad.
float64 stern_plane_angle
float64 rudder_angle
uint8 saturated
uint8 authority
# Linearized command U = eta_ddot wanted (m/s^2 x3, rad/s^2 x2), before inversion.
float64[5] command
# Number of delayed packets used at this step (links heard).
uint8 heard
