# State of the CPG network (Fig. 6b of Dorothy and Chung), published by
# cpg_network_node. SI units.
std_msgs/Header header

float64 frequency_hz
float64 sigma

# Oscillator i: Hopf state x_i of Eq. (1) (u_i - a_i, v_i once the last bias change
# has settled: the command is a_i + b_i + x_i1 through the pattern layer, b_i the
# offset of a bias change decaying at the convergence rate), the joint command it
# drives, and that command's exact time derivative.
string[] joint_names
float64[] x
float64[] v
float64[] position_rad
float64[] velocity_rad_s

# Synchronization error per graph edge (Section III): first element of
# x_i - R(Delta_ij) rho_i / rho_j x_j, as an angle [rad].
string[] edge_leaders
string[] edge_followers
float64[] sync_errors_rad
# The phase offsets Delta_ij in force per edge (the commanded ones, except while an
# synchronized ramp runs: CpgParameters.synchronized_ramp_s) [rad]; the errors above are to these.
float64[] edge_offsets_rad
