# Parameters of the CPG network (Dorothy and Chung, Eq. 1-3, 19-20), sent by the
# outer-loop controller to cpg_network_node. SI units: rad, rad/s, Hz.
#
# header.stamp is the time from which the set applies. In lockstep the receiver
# may rely on the sender's promise that the next set is stamped
# header.stamp + period_s (period_s = 0: no promise).
std_msgs/Header header
float64 period_s

float64 frequency_hz            # omega / (2 pi), > 0
float64 sigma                   # Hopf bifurcation parameter: +1 flapping, -1 gliding
float64 split_cycle_delta_rad_s # delta of Eq. (3); 0 = symmetric stroke
float64 coupling_gain           # k of Eq. (2), >= 0
float64 convergence_rate        # lambda of Eq. (1), > 0
float64 synchronized_ramp_s     # 0: new phase offsets and amplitudes in force at once
                                # (Eq. 2); T > 0 [s]: reached linearly over T, the
                                # oscillators turned and scaled along

# Per-oscillator values, named by joint. Empty arrays leave the values unchanged.
string[] joint_names
float64[] amplitudes_rad        # rho_i > 0
float64[] biases_rad            # a_i

# Phase offsets Delta_ij: oscillator `phase_leaders[n]` leads `phase_followers[n]`
# by `phase_offsets_rad[n]`. Each pair must be an edge of the node's graph.
string[] phase_leaders
string[] phase_followers
float64[] phase_offsets_rad
