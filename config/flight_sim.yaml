# flight_sim_node parameters (cpg_flight_sim). The vehicle itself (mass, wings,
# aerodynamics, joint limits, default initial state) is in config/vehicle.yaml.
flight_sim:
  ros__parameters:
    vehicle_config: ''              # '' = config/vehicle.yaml (repository, else installed share)
    step_s: 0.001                   # RK4 step h [s]; must divide the CPG command period
    pacing: lockstep                # lockstep (deterministic) | realtime (wall clock)
    real_time_factor: 1.0           # realtime pacing only
    odom_rate_hz: 100.0             # simulated-time publish rates; 1000/n Hz at h = 1 ms; 0 = off
    imu_rate_hz: 100.0
    wrench_rate_hz: 100.0
    wingtips_rate_hz: 100.0
    clock_rate_hz: 100.0             # enough for 10 ms use_sim_time timers; 1000 costs ~10% RTF
    diagnostics_period_s: 1.0       # wall clock
    input_timeout_s: 2.0            # lockstep: report a missing joint_commands producer after this
    lockstep_on_timeout: wait       # wait | continue (with the held command)
    command_timeout_s: 0.1          # realtime watchdog (wall clock)
    max_command_lead_s: 1.0         # commands stamped further ahead are refused
    safe_joint_positions_deg: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]   # wings spread, level: glide
    actuator_enabled: false         # servo model: first-order lag + rate limit
    actuator_bandwidth_rad_s: 200.0
    actuator_rate_limit_rad_s: 60.0
    imu_gyro_noise_std_rad_s: 0.0
    imu_accel_noise_std_m_s2: 0.0
    noise_seed: 0
    # The initial state: scenario_file's initial_state (-p scenario_file:=...), else
    # vehicle.yaml's; initial_position_ned_m, initial_velocity_body_m_s, initial_euler_deg,
    # initial_omega_body_rad_s given here or with -p override both.
    scenario_file: ''
    hold_attitude: false
    world_frame_id: odom
    body_frame_id: base_link
    realtime_deadline_s: 0.001      # realtime: a step ready later than this after it fell due is a miss
    max_steps_per_callback: 2000
    # Wind (docs/robustness.md), off: steady wind ENU [m/s], Dryden turbulence
    # (none | light | moderate | severe, or W20 [m/s]), 1-cosine gusts (start, duration,
    # east, north, up per gust; [0.0] = none). Published on `wind` while on.
    wind_steady_enu_m_s: [0.0, 0.0, 0.0]
    wind_turbulence: none
    wind_turbulence_w20_m_s: 0.0
    wind_turbulence_airspeed_m_s: 5.0
    wind_turbulence_altitude_m: 50.0
    wind_seed: 0
    wind_gusts: [0.0]
    # Sensor models of odom and imu (docs/robustness.md), off: sensor_<channel>_white_*,
    # _bias_*, _walk_*_per_sqrt_s for position, velocity, attitude, gyro, accel; the delay.
    # With any on, odom carries the measurement and ground_truth/odom the true state.
    sensor_delay_s: 0.0
    sensor_seed: 0
