# What one vehicle sends over the acoustic channel at control step n: its output
# state at t_n = n T in the world frame (formation::channel::Packet). Published on
# /auvN/acoustic/tx; the acoustic-channel node alone reads it and decides who hears it
# when (delay, Markov link drops).
#
# Frames: world NED ("world_ned", x north, y east, z down, REP-156 draft maritime
# convention). Angles: pitch theta and yaw psi in rad, yaw 0 = north, positive
# clockwise seen from above (towards east). Roll is not modelled (5-DOF).

# stamp = t_n (simulation time, s since the start of the run); frame_id = "world_ned".
std_msgs/Header header
# Vehicle id: 0 = leader, 1..N = followers.
uint32 sender
# Control step n (t_n = n * control_period).
uint64 step
# Pose eta = (x, y, z, theta, psi): m, m, m (depth, positive down), rad, rad.
float64[5] eta
# World-frame rates eta_dot = J(eta) nu: m/s (x3), rad/s (x2). Not body velocities.
float64[5] eta_dot
# World-frame accelerations eta_ddot under the input applied from step n on:
# m/s^2 (x3), rad/s^2 (x2).
float64[5] eta_ddot
