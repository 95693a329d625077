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
    # 0: the paper's Eq. 2 (a new phase offset is in force at once, the coupling pulls);
    # T > 0: the CPG ramps offsets and amplitudes over T with its oscillators turned and
    # scaled along, synchronized throughout (beyond the paper; the main flight's
    # scenario sets 0.01, docs/cpg_network.md).
    synchronized_ramp_s: 0.0
    amp_flap_deg: 50.0
    amp_pitch_deg: 30.0
    amp_lead_lag_deg: 15.0
    bias_lead_lag_deg: -5.0
    # Longitudinal (Eq. 18-19): Delta_32 = Delta_0 - K theta - K_q q.
    frequency_hz: 9.090909090909092  # 1/0.11 s: 11 control ticks per beat (Poincare map)
    frequency_min_hz: 0.1          # the glide lowers the CPG frequency to 0.5 Hz
    delta0_deg: -195.0
    k_theta: -3.0                  # K [rad/rad]
    k_q: -0.1                      # [rad/(rad/s)]
    delta32_limit_deg: 90.0
    # Lateral: yaw damping (Section III) and, beyond the paper, roll hold through the
    # lead-lag amplitude difference and the pitch-phase asymmetry (Floquet design).
    yaw_damping: true
    # Gains: Nelder-Mead on the spectral radius of the straight orbit's Floquet
    # multipliers (python -m cpg_bringup.gains.floquet_design --maxfev 60): lateral
    # radius 0.958 -> every lateral multiplier inside 0.958 (1.134 without them).
    k_r: 0.0499                    # lead-lag amplitude difference per yaw rate [rad/(rad/s)]
    roll_hold: true
    k_phi: -1.1331                 # ... per roll error [rad/rad]
    k_phi_i: 0.0                   # ... per integrated roll error [rad/(rad s)] (off)
    k_p: 0.0006                    # ... per roll rate [rad/(rad/s)]
    k_asym_phi: 0.0592             # pitch-phase asymmetry per roll error [rad/rad]
    k_asym_p: 0.0004               # ... per roll rate [rad/(rad/s)]
    lead_lag_diff_limit_deg: 10.0
    # Gliding (sigma = -1, Section II.C): PD of the lead-lag bias on the body pitch
    # (the glide is statically unstable: the lift must act ahead of the c.g. against
    # c_m0). Flap-bias and wing-pitch loops off (gains 0). Beyond the paper: the
    # glide PD keeps acting after the switch to flapping, faded out over glide_fade_s,
    # while the flapping oscillation regrows (docs/gain_search.md).
    glide_theta_ref_deg: -20.0
    glide_kp_lead_lag: 1.0         # [rad/rad]
    glide_ki_lead_lag: 0.0
    glide_kd_lead_lag: 0.1         # [rad/(rad/s)]
    glide_kp_flap: 0.0
    glide_ki_flap: 0.0
    glide_kd_flap: 0.0
    glide_ki_pitch: 0.0
    glide_fade_s: 1.0              # [s]
