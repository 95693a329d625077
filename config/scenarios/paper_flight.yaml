# The paper's 30-s flight (Section III): a glide, the switch to flapping and a
# climb, a banked turn from 10 s, and the recovery from 20 s.
name: paper_flight
duration_s: 30.0
initial_state:
  position_ned_m: [0.0, 0.0, -30.0]
  velocity_body_m_s: [5.3, 0.0, 1.6]
  euler_deg: [0.0, 17.0, 0.0]
settings:
  mode: gliding
timeline:
  - {t: 0.5, label: flap, set: {mode: flapping}}
  - {t: 10.0, label: turn entry, ramp_s: 2.0, set: {roll_ref_deg: 20.0}}
  - {t: 10.0, label: hold frequency, set: {hold_frequency: true}}
  - {t: 20.0, label: recovery, ramp_s: 3.0, set: {roll_ref_deg: 0.0}}
  - {t: 20.0, label: yaw damping back, set: {hold_frequency: false}}
