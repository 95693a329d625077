# The paper's 30-s flight (Section III) as the main job flies it: a glide, the switch to
# flapping and a climb, a banked turn from 10 s and the way back from 20 s, as a handful
# of setpoints flown by the controller's setpoint tracking on the flight envelope
# (docs/commanded_flight.md). Until the handover (setpoint_capture_s of full-amplitude
# flapping, here at 6 s) the flight flies the per-tick laws of config/flight_controller.yaml
# (Eq. 19, with K = 2), exactly as config/scenarios/paper_flight_eq19.yaml; from there the
# per-beat tracker on the envelope's orbits. The turn is flown at 4.6 m/s so that both
# readings of the paper's "yaw rate", the heading rate and the body's r, fall in 80-110
# deg/s at about 40 deg of roll. The same flight as a choreographed timeline of orbits and
# gains: paper_flight_choreographed.yaml. Flown on the trajectory command path
# (docs/architecture.md), the path the envelope was computed on.
name: paper_flight
duration_s: 30
command_path: trajectory
# The glide the glide PD settles to (paper_flight_eq19): 4.5 m/s, body angle of attack
# 30 deg, flight path -50 deg (pitch -20 deg), 30 m up.
initial_state:
  position_ned_m: [0.0, 0.0, -30.0]
  velocity_body_m_s: [3.897, 0.0, 2.25]
  euler_deg: [0.0, -20.0, 0.0]
# The glide's settings (paper_flight_eq19), the CPG's synchronized ramp and Eq. 19's
# K = 2 for the per-tick part, and the capture time of the handover.
settings:
  mode: gliding
  convergence_rate: 30.0
  frequency_min_hz: 0.1
  frequency_hz: 0.5
  amp_lead_lag_deg: 45.0
  bias_lead_lag_deg: 16.0
  bias_pitch_deg: -10.0
  transition_s: 0.2
  synchronized_ramp_s: 0.01
  k_theta: -2.0
  setpoint_capture_s: 4.3
timeline:
  - {t: 1.5, label: flap and climb, setpoint: {mode: flapping, airspeed_m_s: 5.8, climb_rate_m_s: 1.6, turn_rate_deg_s: 0.0}, set: {frequency_hz: 9.090909090909092, amp_lead_lag_deg: 15.0}}
  - {t: 1.5, label: trim biases to flapping, ramp_s: 1.5, set: {bias_lead_lag_deg: -5.0, bias_pitch_deg: 0.0}}
  - {t: 3.0, label: lambda back, set: {convergence_rate: 10.0}}
  - {t: 8.0, label: slow for the turn, setpoint: {airspeed_m_s: 4.6, climb_rate_m_s: 0.5}}
  - {t: 10.0, label: banked turn, setpoint: {turn_rate_deg_s: -108.0}}
  - {t: 20.0, label: back to straight, setpoint: {turn_rate_deg_s: 0.0, airspeed_m_s: 5.8, climb_rate_m_s: 0.0}}
