# The flapping-wing vehicle of Dorothy & Chung, Table 1, plus the choices the paper
# leaves open (documented in docs/aerodynamics.md and docs/frames.md).
# Read by cpg_flight_sim.params.load_vehicle_config (plain YAML, not ros__parameters).
# Axes: body FRD, world NED (the paper's aerospace axes). Degrees only in *_deg keys.
vehicle:
  mass_kg: 0.3                      # Table 1
  inertia_kg_m2: [0.0012, 0.0012, 0.0012]   # Table 1: 0.0012 * eye(3) (principal moments)
  gravity_m_s2: 9.81
wing:                               # the right wing; the left is its mirror image
  span_m: 0.32                      # R, Table 1
  chord_m: 0.15                     # c, Table 1 (mean chord for any chord law)
  chord_law: uniform                # uniform | linear_taper | elliptic
  taper_ratio: 1.0                  # tip/root chord, linear_taper only
  n_elements: 20                    # blade elements per wing (midpoint rule)
  stroke_plane_angle_deg: 20.0      # Theta_s, Table 1; + = stroke frame pitched nose-up
  root_offset_m: [0.0, 0.03, -0.02] # d: right wing root from the c.g., FRD (paper: not given)
  two_segment: false                # Eq. 21-22 jointed wing (adds *_wing_fold joints)
  fold_joint_radius_m: 0.16         # r_1, two-segment wing only
aero:
  enabled: true
  air_density_kg_m3: 1.225
  x0_hat: 0.25                      # pitch axis at the quarter chord (Eq. 8)
  rotational_lift: true             # Ellington, Eq. 8, alpha_dot ~ theta_w_dot
  c_l0: 0.0                         # Eq. 13; not given in the paper
  c_m0: -0.5                        # Table 1
  c_m_alpha: 0.0                    # not given in the paper
  c_n0: 0.0                         # not given in the paper
  dickinson:                        # Eq. 6
    source: "Dickinson, Lehmann & Sane, Science 284:1954-1960 (1999); fit as printed in Dorothy & Chung Eq. (6)"
    cl_offset: 0.225
    cl_amplitude: 1.58
    cl_alpha_factor: 2.13
    cl_phase_deg: -7.2
    cd_offset: 1.92
    cd_amplitude: 1.55
    cd_alpha_factor: 2.04
    cd_phase_deg: -9.82
joints:                             # commands beyond these are clamped (saturating servo)
  flap_limits_deg: [-90.0, 90.0]
  pitch_limits_deg: [-90.0, 90.0]
  lead_lag_limits_deg: [-60.0, 60.0]
  wing_fold_limits_deg: [-150.0, 150.0]
actuator:                           # optional servo model (off: joints follow the command)
  enabled: false
  bandwidth_rad_s: 200.0
  rate_limit_rad_s: 60.0
initial_state:
  position_ned_m: [0.0, 0.0, -50.0] # 50 m up
  velocity_body_m_s: [5.0, 0.0, 0.0]
  euler_deg: [0.0, 0.0, 0.0]        # roll, pitch, yaw (ZYX)
  omega_body_rad_s: [0.0, 0.0, 0.0]
sim:
  step_s: 0.001                     # RK4 step h; must divide the command period
  ground_altitude_m: 0.0            # altitude floor: crossing it ends the run
  max_speed_m_s: 200.0              # divergence limits: beyond them the run ends
  max_rate_rad_s: 500.0
