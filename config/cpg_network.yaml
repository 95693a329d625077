# Parameters of cpg_network_node (Dorothy and Chung, Eq. 1-3, Table 1).
# Start with: cpg_network_node --ros-args --params-file config/cpg_network.yaml
# Angles in degrees only in names ending _deg; SI units elsewhere.
cpg_network:
  ros__parameters:
    # Structure (read-only after start).
    network_file: ''            # '' = builtin `graph` with identity patterns
    graph: configuration_a      # or two_segment_wing (adds right/left_wing_fold)
    seed: -1                    # -1: start on the limit cycle (symmetric wings); n >= 0: random from default_rng(n)
    step_size_s: 0.001          # CPG RK4 step
    pacing: lockstep            # lockstep (with flight_sim.yaml's lockstep) | clock (docs/architecture.md)
    # Run time.
    publish_decimation: 1
    lockstep_trajectory: false  # lockstep: true sends a control period's points per joint_trajectory (Hermite-interpolated by the simulator); the main job sets it from the scenario's command_path
    state_decimation: 10
    wait_for_parameters: true   # lockstep: the CPG's time starts at the controller's first set
    input_timeout_s: 1.0
    diagnostics_period_s: 1.0
    clock_timer_period_s: 0.0   # 0: one timer firing per published step (clock pacing)
    # CPG parameters (Table 1). The controller's cpg_parameters topic overrides them.
    frequency_hz: 9.0
    sigma: 1.0                  # +1 flapping, -1 gliding
    split_cycle_delta_rad_s: 0.0
    coupling_gain: 50.0         # k
    convergence_rate: 10.0      # lambda
    synchronized_ramp_s: 0.0          # 0: Eq. 2 (offsets in force at once); T > 0: ramped over T, synchronized
    amplitude_deg:              # rho_i
      right_flap: 50.0
      right_pitch: 30.0
      right_lead_lag: 15.0
      left_flap: 50.0
      left_pitch: 30.0
      left_lead_lag: 15.0
    bias_deg:                   # a_i
      right_flap: 0.0
      right_pitch: 0.0
      right_lead_lag: -5.0
      left_flap: 0.0
      left_pitch: 0.0
      left_lead_lag: -5.0
    phase_offset_deg:           # <i>.<j>: Delta_ij, i leads j (configuration A, Fig. 2)
      right_pitch:
        right_flap: 90.0        # Delta_21
      right_lead_lag:
        right_flap: -90.0       # Delta_31
      left_pitch:
        left_flap: 90.0         # Delta_65
      left_lead_lag:
        left_flap: -90.0        # Delta_75
      left_flap:
        right_flap: 0.0         # Delta_51, between the wings
