# The paper's 30-s flight (Section III): a glide, the switch to flapping and a
# climb, a banked turn from 10 s, and the recovery from 20 s. How the numbers were
# found: docs/gain_search.md (python -m cpg_bringup.gains.glide_search / turn_search).
name: paper_flight_eq19
# Designed on, and flown on, the per-step JointState command path (held and extrapolated,
# first order in the CPG step): its choreographed turn departs on the second-order
# trajectory path (docs/architecture.md). Its first 6 s calibrate paper_flight on that one.
command_path: joint_state
duration_s: 30.0
# The glide the glide PD settles to (gain search): 4.5 m/s, body angle of attack
# 30 deg, flight path -50 deg (pitch -20 deg), 30 m up.
initial_state:
  position_ned_m: [0.0, 0.0, -30.0]
  velocity_body_m_s: [3.897, 0.0, 2.25]
  euler_deg: [0.0, -20.0, 0.0]
# Gliding (sigma = -1). The CPG is the glide's actuator: its biases reach a new
# value at the convergence rate lambda, spiralling at the CPG frequency, so in the
# glide lambda is raised to 30 1/s and the frequency lowered to 0.5 Hz (a lag of
# ~35 ms, no spiral); the lead-lag amplitude (which does nothing while gliding)
# is raised to 45 deg so that bias steps stay small against it (the cubic term
# of Eq. 1 stays non-stiff). Trim biases: lead-lag +16 deg (the lift ahead of the
# c.g. against c_m0), wing pitch -10 deg.
settings:
  mode: gliding
  convergence_rate: 30.0
  frequency_min_hz: 0.1
  frequency_hz: 0.5
  amp_lead_lag_deg: 45.0
  bias_lead_lag_deg: 16.0
  bias_pitch_deg: -10.0
  # sigma from -1 to +1 in 0.2 s: the oscillators regrow from their rest radius
  # (1e-3 rho) in about ln(1e3) / lambda = 0.23 s at lambda = 30, before the glide PD
  # has faded out.
  transition_s: 0.2
timeline:
  # Glide to flapping at 1.5 s: sigma ramps over transition_s; the glide PD keeps
  # holding the pitch while the oscillation regrows and fades out over
  # glide_fade_s; the trim biases move to the flapping values over 1.5 s; lambda
  # stays 30 1/s (fast regrowth) and returns to Table 1's 10 1/s at 3 s.
  - {t: 1.5, label: flap, set: {mode: flapping, frequency_hz: 9.090909090909092, amp_lead_lag_deg: 15.0}}
  - {t: 1.5, label: trim biases to flapping, ramp_s: 1.5, set: {bias_lead_lag_deg: -5.0, bias_pitch_deg: 0.0}}
  - {t: 3.0, label: lambda back, set: {convergence_rate: 10.0}}
  # The turn (from 10 s, omega_dot = 0): roll_ref and the pitch-phase asymmetry
  # delta (Eq. 20, asym_delta) follow the continuation path of banked orbits from
  # straight flight to the 40-deg orbit (floquet_design --turn; a straight ramp of
  # both leaves the orbits' region of attraction and spins in), 0.4 s a step.
  - {t: 10.0, label: hold frequency, set: {hold_frequency: true}}
  - {t: 10.0, label: turn entry, ramp_s: 0.4, set: {roll_ref_deg: 3.15, asym_delta_deg: -1.08}}
  - {t: 10.4, ramp_s: 0.4, set: {roll_ref_deg: 4.2, asym_delta_deg: -1.13}}
  - {t: 10.8, ramp_s: 0.4, set: {roll_ref_deg: 12.2, asym_delta_deg: -4.03}}
  - {t: 11.2, ramp_s: 0.4, set: {roll_ref_deg: 15.45, asym_delta_deg: -4.76}}
  - {t: 11.6, ramp_s: 0.4, set: {roll_ref_deg: 20.0, asym_delta_deg: -5.4}}
  - {t: 12.0, ramp_s: 0.4, set: {roll_ref_deg: 23.46, asym_delta_deg: -5.68}}
  - {t: 12.4, ramp_s: 0.4, set: {roll_ref_deg: 27.09, asym_delta_deg: -5.92}}
  - {t: 12.8, ramp_s: 0.4, set: {roll_ref_deg: 30.78, asym_delta_deg: -6.08}}
  - {t: 13.2, ramp_s: 0.4, set: {roll_ref_deg: 34.53, asym_delta_deg: -6.17}}
  - {t: 13.6, ramp_s: 0.4, set: {roll_ref_deg: 38.31, asym_delta_deg: -6.2}}
  # In the bank, 0.25 deg less flap amplitude (less thrust: the turn flies slower)
  # and 1.2 deg more roll_ref: 41.5 deg and 58 deg/s in 15-20 s instead of 40.2 and
  # 55 (turn_search bank: amp_flap 49.65-49.85 x roll_ref 39.25-39.75 all recover;
  # 49.5 with 40, or 49.4 with 39.5, spin after 20 s). The amplitude returns only
  # from 25 s, after the recovery path (returned at 20 s the recovery spins in).
  - {t: 14.0, label: slower bank, ramp_s: 1.0, set: {amp_flap_deg: 49.75, roll_ref_deg: 39.5}}
  # The recovery (from 20 s): the same path back, 0.5 s a step.
  - {t: 20.0, label: yaw damping back, set: {hold_frequency: false, yaw_damping: true}}
  - {t: 20.0, label: recovery, ramp_s: 0.5, set: {roll_ref_deg: 34.53, asym_delta_deg: -6.17}}
  - {t: 20.5, ramp_s: 0.5, set: {roll_ref_deg: 30.78, asym_delta_deg: -6.08}}
  - {t: 21.0, ramp_s: 0.5, set: {roll_ref_deg: 27.09, asym_delta_deg: -5.92}}
  - {t: 21.5, ramp_s: 0.5, set: {roll_ref_deg: 23.46, asym_delta_deg: -5.68}}
  - {t: 22.0, ramp_s: 0.5, set: {roll_ref_deg: 20.0, asym_delta_deg: -5.4}}
  - {t: 22.5, ramp_s: 0.5, set: {roll_ref_deg: 15.45, asym_delta_deg: -4.76}}
  - {t: 23.0, ramp_s: 0.5, set: {roll_ref_deg: 12.2, asym_delta_deg: -4.03}}
  - {t: 23.5, ramp_s: 0.5, set: {roll_ref_deg: 4.2, asym_delta_deg: -1.13}}
  - {t: 24.0, ramp_s: 0.5, set: {roll_ref_deg: 3.15, asym_delta_deg: -1.08}}
  - {t: 24.5, ramp_s: 0.5, set: {roll_ref_deg: 0.0, asym_delta_deg: 0.0}}
  - {t: 25.0, label: flap amplitude back, ramp_s: 3.0, set: {amp_flap_deg: 50.0}}
