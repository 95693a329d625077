# flight_controller_node parameters (cpg_controller.controller.ControllerSettings).
# Angles in degrees (names ending _deg), everything else SI. Every value is a ROS
# parameter, tunable while flying; a scenario file (scenario_file) moves them over
# time. How the gains were found: docs/gain_search.md.
flight_controller:
  ros__parameters:
    period_s: 0.01                 # control tick [s] (the lockstep promise to the CPG)
    mode: flapping
    transition_s: 0.5              # sigma ramp between gliding and flapping [s]
    # CPG constants (Table 1).
    coupling_gain: 50.0
    convergence_rate: 10.0
    amp_flap_deg: 50.0
    amp_pitch_deg: 30.0
    amp_lead_lag_deg: 15.0
    bias_lead_lag_deg: -5.0
    # Longitudinal (Eq. 18-19): Delta_32 = Delta_0 - K theta - K_q q.
    frequency_hz: 9.0909
    delta0_deg: -195.0
    k_theta: -3.0                  # K [rad/rad]
    k_q: -0.1                      # [rad/(rad/s)]
    delta32_limit_deg: 90.0
    # Lateral: yaw damping (Section III) and, beyond the paper, roll hold through the
    # lead-lag amplitude difference and the pitch-phase asymmetry (Floquet design).
    yaw_damping: true
    k_r: 0.0227                    # [rad/(rad/s)]
    roll_hold: true
    k_phi: -0.7494                 # [rad/rad]
    k_phi_i: 0.0
    k_p: 0.004                     # [rad/(rad/s)]
    k_asym_phi: 0.0287             # [rad/rad]
    k_asym_p: 0.0022               # [rad/(rad/s)]
    lead_lag_diff_limit_deg: 10.0
