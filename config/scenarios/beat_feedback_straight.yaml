# Straight flapping flight handed over from Eq. 19 to per-beat state feedback
# (beyond the paper; docs/beat_feedback.md). Once per wingbeat, at a fixed CPG phase,
# the body state sets corrections of Delta_0, of the Eq. 20 asymmetry, of the lead-lag
# amplitude difference and of the wings' Delta_32 difference, each moved linearly over
# the beat, so the offsets the CPG follows change slowly; Eq. 19's per-tick feedback
# swings Delta_32 by ~54 deg within every beat, which no coupled oscillators follow
# within 0.2 deg.
name: beat_feedback_straight
duration_s: 20.0
# Near the straight orbit of the Eq. 19 gains of config/flight_controller.yaml,
# rolled 5 deg, so that the lateral loop has something to do.
initial_state:
  position_ned_m: [0.0, 0.0, -100.0]
  velocity_body_m_s: [5.74, 0.0, 0.54]
  euler_deg: [5.0, 17.5, 0.0]
  omega_body_rad_s: [0.0, -4.11, 0.0]
settings:
  mode: flapping
  frequency_hz: 9.090909090909092
  hold_frequency: true
  # From `python -m cpg_bringup.gains.beat_lqr --calibrate
  # config/scenarios/beat_feedback_straight.yaml 2.0` (a discrete LQR on the linearized
  # wingbeat map at the constant-offset orbit whose section falls on this flight's control
  # ticks, R = 10 I, 4 inputs; its delta0_deg and the per-tick laws off are set at the
  # handover below).
  beat_section_phase_deg: -11.108536
  beat_rate_limit_deg: 0.0
  beat_input_limit_deg: 10.0
  beat_state_ref: [5.80990842, 0, 0.458244561, 0, 0.354031919, 0, -2.45468762, 0]
  beat_input_ref: [0, 0, 0, 0]
  # K: rows delta0, asym, lead_lag_diff, lead_lag_phase_diff (the last beyond Eq. 18:
  # the two wings' Delta_32 apart); columns u v w roll pitch p q r, then the last beat's
  # 4 corrections.
  beat_gain: [0.295279367, 0, -0.114222355, 0, -0.400716749, 0, -0.115467236, 0, 0.904028413, 0, 0, 0,
              0, 0.0456409523, 0, 0.183293775, 0, 0.000466082768, 0, -0.00472800188, 0, 0.125385615, -0.123046262, -0.0129898625,
              0, 0.0141835123, 0, -0.289109061, 0, 0.000433890783, 0, 0.0108469088, 0, 0.283209653, 0.299092263, 0.0245075067,
              0, -0.11346601, 0, -0.961289333, 0, -0.0122945607, 0, -0.00750568412, 0, -0.453503311, -0.0653114478, 0.203315916]
timeline:
  # The handover: per-beat feedback on, the per-tick laws ramped out over 5 beats
  # (a switch would jump the offsets by up to 30 deg) and Delta_0 to the orbit's.
  - {t: 2.0, label: per-beat feedback, set: {beat_feedback: true}}
  - {t: 2.0, ramp_s: 0.55, set: {k_theta: 0.0, k_q: 0.0, delta0_deg: -147.334556, k_r: 0.0,
                                 k_phi: 0.0, k_p: 0.0, k_asym_phi: 0.0, k_asym_p: 0.0}}
  - {t: 2.55, set: {yaw_damping: false, roll_hold: false}}
  # Offsets that vary: a longitudinal push (Delta_0 + 0.25 deg for 2 s) and a lateral
  # push (the Eq. 20 asymmetry 1 deg for 2 s), each taken out again by the per-beat
  # loop. (The regulator has no integral action: a lasting Delta_0 offset d settles
  # with a correction of about -7.7 d, docs/beat_feedback.md; + 0.4 deg for 2 s already
  # drives u 0.7 m/s up and departs: the longitudinal margin is thin.)
  - {t: 8.0, label: longitudinal push, ramp_s: 1.0, set: {delta0_deg: -147.084556}}
  - {t: 10.0, ramp_s: 1.0, set: {delta0_deg: -147.334556}}
  - {t: 14.0, label: lateral push, ramp_s: 1.0, set: {asym_delta_deg: 1.0}}
  - {t: 16.0, ramp_s: 1.0, set: {asym_delta_deg: 0.0}}
