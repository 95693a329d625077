"""Outer-loop flight control through CPG parameters (Dorothy and Chung, Sections II.C, III).

The controller sees the vehicle's state in the paper's aerospace axes (world NED,
body FRD) and answers with a `CpgCommand`: frequency, bifurcation parameter,
amplitudes, biases and phase offsets of the CPG network. It never touches a joint
or a force: all control acts through the CPG, as in the paper.

Laws (each gain is a field of `ControllerSettings`; angles in rad):

* Flapping, longitudinal (Eq. 18-19): the lead-lag/pitch phase difference of both
  wings, Delta_32 = Delta_76 = Delta_0 - K theta_b - K_q q. The paper's law is the
  proportional term; it mentions "derivative feedback for lead-lag coupling" in
  the turn, which is the K_q q term here. Delta_0 selects climb or descent.
* Flapping, frequency: f = f_0 (+ k_f_climb * climb-rate error), held constant
  while `hold_frequency` is set (the paper's omega_dot = 0 during the turn).
* Lateral, symmetry breaking of the pitch phase (Eq. 20):
  Delta_65 = Delta + delta, Delta_21 = Delta - delta.
* Lateral, lead-lag amplitude breaking for yaw damping (Section III):
  rho_3 = rho_ll + dr, rho_7 = rho_ll - dr with dr = k_r r, switched by
  `yaw_damping`. Beyond the paper, `roll_hold` adds roll feedback to the same
  amplitude difference: dr += k_phi (phi - phi_ref) + k_phi_i int (phi - phi_ref) + k_p p.
  A banked turn is flown by moving phi_ref (the paper's turn has no roll loop;
  MODEL-NOTES and our Floquet analysis find straight flight laterally unstable
  without one).
* Gliding (sigma = -1): PID on the lead-lag bias from the body pitch error and on
  the flapping-angle bias from the flight-path-angle error; integral-only on the
  wing pitch bias from the wing angle-of-attack error, for a constant wing angle
  of attack (Section II.C, end).
* Beyond the paper, glide hold through the transition: after the switch to
  flapping the glide PIDs keep acting on the biases, their outputs faded linearly to
  zero over `glide_fade_s` seconds (0: off at the switch, the paper's law). The
  flapping oscillation regrows from rest only a few tenths of a second after the
  switch; without the fade the biases snap back and nothing holds the body's pitch
  meanwhile (docs/gain_search.md).

* Beyond the paper, per-beat state feedback (`beat_feedback`, docs/beat_feedback.md):
  once per wingbeat, at a fixed phase of the CPG (the Poincare section), the body
  state y = (u, v, w, roll, pitch, p, q, r) sets four corrections
  c = (dDelta_0, d_asym, d_rho_ll, dDelta_32), added to Delta_0 of Eq. 19, delta of
  Eq. 20, the lead-lag amplitude difference and (beyond Eq. 18) half the difference of
  the two wings' Delta_32:

      c_n = c* - K [y_n - y*, c_{n-1} - c*]     (K: 4 x 12, `beat_gain`, row-major)

  each moved linearly over the beat from c_{n-1} to c_n (rate- and size-limited),
  so the offsets the CPG is given change slowly instead of within every beat. K
  comes from a discrete LQR on the linearized wingbeat map (cpg_bringup.gains.
  beat_lqr). The section is found from the controller's own commands: with
  balanced, bidirectional couplings the oscillators' mean phase advances at omega,
  so the flap oscillator's phase is int omega dt - mean(phi), phi the phase
  potentials of the commanded offsets (phi = 0 at the right flap), assuming the CPG
  starts on its cycle at phase 0 with Table 1's offsets (the node with seed -1).

The transition between gliding and flapping ramps sigma linearly over
`transition_s` (sigma = -1 .. +1); the Hopf radius follows sqrt(max(sigma, 0)) rho,
so the flapping amplitude grows smoothly instead of jumping.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

RIGHT_JOINTS = ('right_flap', 'right_pitch', 'right_lead_lag')
LEFT_JOINTS = ('left_flap', 'left_pitch', 'left_lead_lag')
JOINTS = RIGHT_JOINTS + LEFT_JOINTS
MODES = ('gliding', 'flapping')


@dataclass(frozen=True)
class VehicleState:
    """What the controller measures, in the paper's axes (NED world, FRD body), SI units.

    position_ned_m (3,), velocity_frd_m_s (3,) body-axis velocity, euler_rad (3,)
    roll, pitch, yaw (Z-Y-X), rates_frd_rad_s (3,) body rates p, q, r.
    """

    t: float
    position_ned_m: np.ndarray
    velocity_frd_m_s: np.ndarray
    euler_rad: np.ndarray
    rates_frd_rad_s: np.ndarray

    @property
    def climb_rate_m_s(self) -> float:
        """Vertical speed upward [m/s], from the body velocity and attitude."""
        phi, theta, _ = self.euler_rad
        u, v, w = self.velocity_frd_m_s
        # -d(z_ned)/dt for a Z-Y-X attitude.
        return float(u * math.sin(theta) - v * math.sin(phi) * math.cos(theta)
                     - w * math.cos(phi) * math.cos(theta))

    @property
    def angle_of_attack_rad(self) -> float:
        u, _, w = self.velocity_frd_m_s
        return math.atan2(w, u)

    def is_finite(self) -> bool:
        return all(np.all(np.isfinite(a)) for a in (
            self.position_ned_m, self.velocity_frd_m_s, self.euler_rad, self.rates_frd_rad_s)
        ) and math.isfinite(self.t)


@dataclass(frozen=True)
class CpgCommand:
    """CPG parameters as the controller sets them (mirrors cpg_interfaces/CpgParameters).

    phase_offsets maps (leader, follower) -> Delta_ij [rad]: the leader leads by it.
    """

    frequency_hz: float
    sigma: float
    split_cycle_delta_rad_s: float
    coupling_gain: float
    convergence_rate: float
    synchronized_ramp_s: float
    amplitudes_rad: Mapping[str, float]
    biases_rad: Mapping[str, float]
    phase_offsets_rad: Mapping[tuple, float]


def _deg(x: float) -> float:
    return math.radians(x)


BEAT_STATES = 8      # u, v, w, roll, pitch, p, q, r at the section
# Corrections: Delta_0, the Eq. 20 asymmetry, the lead-lag amplitude difference, and the
# lead-lag phase difference between the wings (Delta_32 of the right wing minus the left's, / 2).
BEAT_INPUTS = 4
BEAT_STATE_NAMES = ('u', 'v', 'w', 'roll', 'pitch', 'p', 'q', 'r')
BEAT_INPUT_NAMES = ('delta0', 'asym', 'lead_lag_diff', 'lead_lag_phase_diff')
# The setpoint tracker's channels: the four above and the flap amplitude (both wings).
BEAT_CHANNELS = 5
BEAT_CHANNEL_NAMES = BEAT_INPUT_NAMES + ('flap_amplitude',)
# Design settings the envelope's orbits were computed with: under setpoint control the
# controller flies these (faded in over the handover), whatever the flight's own.
DESIGN_FIELDS = ('frequency_hz', 'amp_flap', 'amp_pitch', 'amp_lead_lag', 'bias_flap',
                 'bias_pitch', 'bias_lead_lag', 'delta_nominal', 'delta0', 'coupling_gain',
                 'convergence_rate', 'synchronized_ramp_s', 'split_cycle_delta_rad_s',
                 'beat_input_limit', 'beat_rate_limit', 'lead_lag_diff_limit')
# Per-tick laws the tracker replaces (their gains fade to 0 over the handover).
PER_TICK_GAINS = ('k_theta', 'k_q', 'k_r', 'k_phi', 'k_phi_i', 'k_p', 'k_asym_phi',
                  'k_asym_p', 'asym_delta')


def wrap_angle(x: float) -> float:
    """x wrapped to [-pi, pi) [rad]."""
    return (x + math.pi) % (2.0 * math.pi) - math.pi


# The accepted range of a number setting unless its field says otherwise (internal units).
GENERIC_RANGE = (-1.0e3, 1.0e3)
GENERIC_ANGLE_RANGE = (_deg(-360.0), _deg(360.0))


def setting(default, doc: str, unit: str, lo: float | None = None, hi: float | None = None,
            *, angle: bool = False):
    """A `ControllerSettings` field that documents itself: `metadata` holds `doc` (what it
    is), `unit` (internal SI, angles in rad; '-': none: a switch, text, a ratio), `range`
    ((lo, hi) accepted through the node's parameters, in the unit; None for a switch, text
    or a vector; the generic range unless given) and `angle` (exposed to people in degrees
    as `<name>_deg`). The node declares its parameters from these (`people_docs`)."""
    is_number = isinstance(default, float)
    generic = GENERIC_ANGLE_RANGE if angle else GENERIC_RANGE
    accepted = (generic[0] if lo is None else lo, generic[1] if hi is None else hi) \
        if is_number else None
    return field(default=default, metadata={'doc': doc, 'unit': unit, 'range': accepted,
                                            'angle': angle})


def angle(default: float, doc: str, unit: str = 'rad', lo: float | None = None,
          hi: float | None = None):
    """A `setting` in rad (or rad per unit) that people set in degrees as `<name>_deg`."""
    return setting(default, doc, unit, lo, hi, angle=True)


@dataclass(frozen=True)
class ControllerSettings:
    """Every gain, setpoint and rate of the controller. SI units, angles in rad.

    Build from a mapping whose angle keys end in `_deg` with `from_mapping`; the
    ROS node declares each field (angles as `<name>_deg`) as a parameter. Each field's
    description, unit and accepted range are its metadata (`setting`, `people_docs`).
    """

    mode: str = setting(
        'flapping', f'flight mode: {" | ".join(MODES)}; gliding: sigma = -1 (Eq. 1: the '
        'oscillators rest at their biases) and the glide laws; flapping: sigma = +1', '-')
    transition_s: float = setting(
        0.5, 'sigma ramp time between the modes (sigma linear from -1 to +1; the Hopf radius '
        'follows sqrt(max(sigma, 0)) rho)', 's', 0.01, 10.0)
    # CPG network constants (Table 1).
    coupling_gain: float = setting(
        50.0, 'coupling gain k of the CPG network (Eq. 2; Table 1: 50)', '1/s', 0.0, 1000.0)
    convergence_rate: float = setting(
        10.0, 'convergence rate lambda of the oscillators to their limit cycle (Eq. 1; '
        'Table 1: 10)', '1/s', 0.1, 1000.0)
    # Phase offsets and amplitudes: 0, Eq. (2) (in force at once, the coupling pulls);
    # T > 0, the CPG ramps them over T with the oscillators turned and scaled along,
    # synchronized throughout (beyond the paper, docs/cpg_network.md).
    synchronized_ramp_s: float = setting(
        0.0, 'changes of the phase offsets and amplitudes: 0 = Eq. 2, in force at once, the '
        'coupling pulls; T > 0 = the CPG ramps them over T with the oscillators turned and '
        'scaled along, synchronized throughout (beyond the paper, docs/cpg_network.md)', 's',
        0.0, 10.0)
    split_cycle_delta_rad_s: float = setting(
        0.0, 'split-cycle delta of Eq. 3, 0 <= delta < omega/2; 0 = symmetric stroke',
        'rad/s', 0.0, 100.0)
    amp_flap: float = angle(
        _deg(50.0), 'flap amplitude rho_1 = rho_5 (Eq. 1; Table 1: phi_w,max = 50 deg)',
        lo=_deg(0.1), hi=_deg(90.0))
    amp_pitch: float = angle(
        _deg(30.0), 'wing pitch amplitude rho_2 = rho_6 (Table 1: theta_w,max = 30 deg)',
        lo=_deg(0.1), hi=_deg(90.0))
    amp_lead_lag: float = angle(
        _deg(15.0), 'lead-lag amplitude rho_3 = rho_7 (Table 1: psi_w,max = 15 deg), the '
        'rho_ll the lateral laws break', lo=_deg(0.1), hi=_deg(90.0))
    bias_flap: float = angle(0.0, 'flap bias a_1 = a_5 (Eq. 1; Table 1: 0)')
    bias_pitch: float = angle(0.0, 'wing pitch bias a_2 = a_6 (Table 1: 0)')
    bias_lead_lag: float = angle(_deg(-5.0), 'lead-lag bias a_3 = a_7 (Table 1: -5 deg)')
    # Flapping, longitudinal (Eq. 19) and frequency.
    frequency_hz: float = setting(
        9.0, 'flapping frequency f_0 (omega = 2 pi f), plus k_f_climb times the climb-rate '
        'error, within frequency_min_hz .. frequency_max_hz', 'Hz', 0.1, 50.0)
    hold_frequency: bool = setting(
        False, "hold the frequency at its value (the paper's omega_dot = 0 in the turn); "
        'off: f_0 with the climb-rate feedback', '-')
    k_f_climb: float = setting(
        0.0, 'frequency feedback on the climb-rate error climb_rate_ref - climb rate',
        'Hz/(m/s)')
    climb_rate_ref: float = setting(
        0.0, 'climb-rate reference of the frequency feedback, up positive', 'm/s')
    frequency_min_hz: float = setting(
        2.0, 'lowest frequency the controller commands', 'Hz', 0.1, 50.0)
    frequency_max_hz: float = setting(
        20.0, 'highest frequency the controller commands', 'Hz', 0.1, 50.0)
    delta_nominal: float = angle(
        _deg(90.0), 'Delta of Eq. 20: the nominal flap/pitch phase offset Delta_21 = '
        'Delta_65 (the paper: 90 deg)')
    delta0: float = angle(
        _deg(-180.0), 'Delta_0 of Eq. 19: the nominal lead-lag/pitch phase difference '
        'Delta_32 = Delta_76 = Delta_0 - K (theta - theta_ref) - K_q q; selects climb or '
        'descent')
    k_theta: float = setting(
        0.0, 'K of Eq. 19: proportional feedback of the body pitch theta on Delta_32',
        'rad/rad')
    k_q: float = setting(
        0.0, 'K_q: derivative feedback of the pitch rate q on Delta_32 (the paper\'s '
        '"derivative feedback for lead-lag coupling" in the turn)', 'rad/(rad/s)')
    theta_ref: float = angle(
        0.0, 'zero point of the pitch feedback of Eq. 19 (the paper shifts it in the turn)')
    delta32_limit: float = angle(
        _deg(120.0), 'saturation of the feedback part of Eq. 19: |K (theta - theta_ref) + '
        'K_q q| at most this')
    # Lateral.
    asym_delta: float = angle(
        0.0, 'delta of Eq. 20: pitch-phase symmetry breaking, Delta_65 = Delta + delta, '
        "Delta_21 = Delta - delta (roll and proverse yaw; the paper's turn: 3 deg)")
    yaw_damping: bool = setting(
        True, 'yaw damping by lead-lag amplitude breaking (Section III): rho_3 = rho_ll + dr, '
        'rho_7 = rho_ll - dr with dr = k_r r', '-')
    k_r: float = setting(
        0.0, 'lead-lag amplitude difference dr per yaw rate r (yaw damping)', 'rad/(rad/s)')
    roll_hold: bool = setting(
        True, 'roll feedback into the lead-lag amplitude difference: dr += k_phi (phi - '
        'roll_ref) + k_phi_i int (phi - roll_ref) dt + k_p p (beyond the paper)', '-')
    k_phi: float = setting(
        0.0, 'lead-lag amplitude difference per roll error phi - roll_ref (roll hold, beyond '
        'the paper)', 'rad/rad')
    k_phi_i: float = setting(
        0.0, 'lead-lag amplitude difference per integrated roll error (roll hold, beyond the '
        'paper; the integral bounded to keep its term within lead_lag_diff_limit)',
        'rad/(rad s)')
    k_p: float = setting(
        0.0, 'lead-lag amplitude difference per roll rate p (roll hold, beyond the paper)',
        'rad/(rad/s)')
    k_asym_phi: float = setting(
        0.0, 'pitch-phase asymmetry (delta of Eq. 20) per roll error: delta -= k_asym_phi '
        '(phi - roll_ref) (beyond the paper)', 'rad/rad')
    k_asym_p: float = setting(
        0.0, 'pitch-phase asymmetry (delta of Eq. 20) per roll rate: delta -= k_asym_p p '
        '(beyond the paper)', 'rad/(rad/s)')
    roll_ref: float = angle(
        0.0, 'roll reference phi_ref of roll hold and the asymmetry feedback; a banked turn '
        'is flown by moving it (beyond the paper)')
    lead_lag_diff_limit: float = angle(
        _deg(10.0), 'largest |dr|, the lead-lag amplitude difference of yaw damping, roll '
        'hold and the per-beat feedback; must be below amp_lead_lag')
    # Gliding (sigma = -1).
    glide_theta_ref: float = angle(
        0.0, 'gliding: body pitch reference of the PID on the lead-lag bias (Section II.C)')
    glide_gamma_ref: float = angle(
        _deg(-10.0), 'gliding: flight-path angle reference (gamma = theta - alpha) of the PID '
        'on the flap bias (Section II.C)')
    glide_alpha_w_ref: float = angle(
        _deg(8.0), 'gliding: wing angle-of-attack reference (alpha + wing pitch bias) of the '
        'integral control of the wing pitch bias, for a constant wing angle of attack '
        '(Section II.C)')
    glide_kp_lead_lag: float = setting(
        0.0, 'gliding: proportional gain of the lead-lag bias on the body pitch error',
        'rad/rad')
    glide_ki_lead_lag: float = setting(
        0.0, 'gliding: integral gain of the lead-lag bias on the body pitch error (on when '
        '> 0)', 'rad/(rad s)')
    glide_kd_lead_lag: float = setting(
        0.0, 'gliding: derivative gain of the lead-lag bias, on the measured pitch rate q',
        'rad/(rad/s)')
    glide_kp_flap: float = setting(
        0.0, 'gliding: proportional gain of the flap bias on the flight-path angle error',
        'rad/rad')
    glide_ki_flap: float = setting(
        0.0, 'gliding: integral gain of the flap bias on the flight-path angle error (on when '
        '> 0)', 'rad/(rad s)')
    glide_kd_flap: float = setting(
        0.0, 'gliding: derivative gain of the flap bias; the flight-path rate is not measured '
        '(taken as 0), so it has no effect', 'rad/(rad/s)')
    glide_ki_pitch: float = setting(
        0.0, 'gliding: integral gain (the only term, as in the paper) of the wing pitch bias '
        'on the wing angle-of-attack error (on when > 0)', 'rad/(rad s)')
    glide_bias_limit: float = angle(
        _deg(30.0), 'gliding: largest |bias| each glide loop adds (and its integral)')
    glide_fade_s: float = setting(
        0.0, 'after the switch to flapping the glide loops keep acting, faded linearly to zero '
        "over this (0: off at the switch, the paper's law; beyond the paper)", 's')
    # Per-beat state feedback on the Poincare section (beyond the paper).
    beat_feedback: bool = setting(
        False, 'per-beat state feedback on the Poincare section, c_n = c* - K [y_n - y*, '
        'c_{n-1} - c*] once per wingbeat (beyond the paper, docs/beat_feedback.md)', '-')
    beat_gain: tuple = setting(
        (0.0,) * (BEAT_INPUTS * (BEAT_STATES + BEAT_INPUTS)),
        'K of the per-beat law, 48 numbers: 4 rows (delta0, asym, lead_lag_diff, '
        'lead_lag_phase_diff) x 12 columns (u v w roll pitch p q r and the 4 corrections of '
        'the last beat), row-major', 'rad/(m/s), rad/rad, rad/(rad/s), rad/rad by column')
    beat_state_ref: tuple = setting(
        (0.0,) * BEAT_STATES, "y* of the per-beat law, the orbit's body state at the "
        'section, 8 numbers: u v w, roll pitch, p q r', 'm/s, rad, rad/s')
    beat_input_ref: tuple = setting(
        (0.0,) * BEAT_INPUTS, "c* of the per-beat law, the orbit's 4 corrections (delta0, "
        'asym, lead_lag_diff, lead_lag_phase_diff)', 'rad')
    beat_section_phase: float = angle(
        0.0, "the flap oscillator's phase at the Poincare section (on the controller's "
        'estimate from its own commands, docs/beat_feedback.md)')
    beat_rate_limit: float = angle(
        0.0, 'largest change of a per-beat correction from one beat to the next; 0: none',
        'rad/beat')
    beat_input_limit: float = angle(
        _deg(10.0), 'largest |c - c*| of each per-beat correction')
    # Setpoint control (beyond the paper, docs/commanded_flight.md): the per-beat law with
    # references and gains scheduled on the envelope (cpg_controller.envelope).
    setpoint_control: bool = setting(
        False, 'setpoint control: the per-beat law with references and gains scheduled on the '
        'flight envelope (beyond the paper, docs/commanded_flight.md); a setpoint given turns '
        'it on', '-')
    setpoint_airspeed: float = setting(
        5.8, 'airspeed setpoint (flapping; inside the envelope)', 'm/s', 0.0, 50.0)
    setpoint_climb_rate: float = setting(
        0.0, 'climb-rate setpoint, up positive', 'm/s', -20.0, 20.0)
    setpoint_turn_rate: float = angle(
        0.0, 'heading-rate setpoint, world ENU: positive is a left turn (REP-103)', 'rad/s')
    setpoint_airspeed_accel: float = setting(
        0.5, 'reference filter: largest d(airspeed)/dt of the reference tracked', 'm/s^2')
    setpoint_climb_accel: float = setting(
        0.5, 'reference filter: largest d(climb rate)/dt of the reference tracked', 'm/s^2')
    setpoint_turn_accel: float = angle(
        _deg(80.0), 'reference filter: largest d(turn rate)/dt of the reference tracked',
        'rad/s^2')
    setpoint_integral_gain: float = setting(
        0.5, 'integral action on the tracked quantities (it shifts the envelope point looked '
        'up)', '1/s')
    setpoint_integral_delay_s: float = setting(
        1.0, 'the integral acts once every reference has been still this long', 's')
    setpoint_integral_limit: float = setting(
        0.5, "largest |integral| as a fraction of the axis's range in the envelope", '-')
    setpoint_capture_s: float = setting(
        3.0, 'flapping at full amplitude this long before the handover', 's')
    setpoint_phase_lock_gain: float = setting(
        0.5, "phase lock: fraction of the section's phase error removed per beat (by the "
        'frequency)', '-')
    setpoint_phase_lock_limit: float = setting(
        0.02, 'phase lock: largest relative frequency change', '-')
    setpoint_handover_s: float = setting(
        0.55, "handover: the per-tick laws out, the envelope's design settings in, over this",
        's')
    setpoint_airspeed_jerk: float = setting(
        1.0, 'reference filter: largest change of d(airspeed)/dt (jerk limit; 0: none, the '
        'plain ramp)', 'm/s^3')
    setpoint_climb_jerk: float = setting(
        1.0, 'reference filter: largest change of d(climb rate)/dt (0: none)', 'm/s^3')
    setpoint_turn_jerk: float = angle(
        _deg(300.0), 'reference filter: largest change of d(turn rate)/dt (0: none)',
        'rad/s^3')
    setpoint_feedforward: float = setting(
        1.0, "gain on the envelope's sweep feedforward, the corrections that keep the vehicle "
        'on a moving reference (0: off)', '-')
    setpoint_turn_governor: float = setting(
        0.3, 'the turn sweep slows when the measured airspeed is off the reference by more '
        'than this, to a quarter of its rate at twice it (0: off)', 'm/s')

    def __post_init__(self):
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, float) and not math.isfinite(value):
                raise ValueError(f'{f.name} = {value}: must be a finite number')
        if self.mode not in MODES:
            raise ValueError(f'mode = {self.mode!r}: must be one of {", ".join(MODES)}')
        positive = ('transition_s', 'convergence_rate', 'amp_flap', 'amp_pitch', 'amp_lead_lag',
                    'frequency_hz', 'frequency_min_hz', 'frequency_max_hz')
        for name in positive:
            if getattr(self, name) <= 0.0:
                raise ValueError(f'{name} = {getattr(self, name)}: must be > 0')
        if self.coupling_gain < 0.0:
            raise ValueError(f'coupling_gain = {self.coupling_gain}: must be >= 0')
        if self.frequency_min_hz > self.frequency_max_hz:
            raise ValueError(
                f'frequency_min_hz = {self.frequency_min_hz} > frequency_max_hz = '
                f'{self.frequency_max_hz}: the range is empty')
        if not self.frequency_min_hz <= self.frequency_hz <= self.frequency_max_hz:
            raise ValueError(
                f'frequency_hz = {self.frequency_hz}: must lie in [frequency_min_hz, '
                f'frequency_max_hz] = [{self.frequency_min_hz}, {self.frequency_max_hz}]')
        omega = 2.0 * math.pi * self.frequency_hz
        if not 0.0 <= self.split_cycle_delta_rad_s < omega / 2.0:
            raise ValueError(
                f'split_cycle_delta_rad_s = {self.split_cycle_delta_rad_s}: must be in '
                f'[0, omega/2) = [0, {omega / 2.0:.3f}) rad/s (Eq. 3 needs omega - 2 delta > 0)')
        sizes = {'beat_gain': BEAT_INPUTS * (BEAT_STATES + BEAT_INPUTS),
                 'beat_state_ref': BEAT_STATES, 'beat_input_ref': BEAT_INPUTS}
        for name, size in sizes.items():
            value = getattr(self, name)
            if len(value) != size or not all(math.isfinite(x) for x in value):
                raise ValueError(
                    f'{name}: {len(value)} values; must be {size} finite numbers ('
                    + {'beat_gain': '4 rows (delta0, asym, lead_lag_diff, lead_lag_phase_diff) '
                                    'x 12 columns (u v w roll pitch p q r and the 4 corrections '
                                    'of the last beat), row-major',
                       'beat_state_ref': 'u v w [m/s], roll pitch [rad], p q r [rad/s]',
                       'beat_input_ref': 'the 4 corrections of the orbit [rad]'}[name]
                    + ')')
        if not 0.0 <= self.synchronized_ramp_s <= 10.0:
            raise ValueError(f'synchronized_ramp_s = {self.synchronized_ramp_s}: accepted 0 '
                             '(Eq. 2) to 10 s')
        for name in ('lead_lag_diff_limit', 'delta32_limit', 'glide_bias_limit', 'glide_fade_s',
                     'beat_rate_limit', 'beat_input_limit', 'setpoint_integral_gain',
                     'setpoint_integral_limit', 'setpoint_capture_s',
                     'setpoint_integral_delay_s', 'setpoint_phase_lock_gain',
                     'setpoint_phase_lock_limit', 'setpoint_airspeed_jerk',
                     'setpoint_climb_jerk', 'setpoint_turn_jerk', 'setpoint_feedforward',
                     'setpoint_turn_governor'):
            if getattr(self, name) < 0.0:
                raise ValueError(f'{name} = {getattr(self, name)}: must be >= 0')
        for name in ('setpoint_airspeed_accel', 'setpoint_climb_accel', 'setpoint_turn_accel',
                     'setpoint_handover_s'):
            if getattr(self, name) <= 0.0:
                raise ValueError(f'{name} = {getattr(self, name)}: must be > 0')
        if self.lead_lag_diff_limit >= self.amp_lead_lag:
            # rho_3 - dr must stay > 0 (the Hopf radius of Eq. 1 is positive).
            raise ValueError(
                f'lead_lag_diff_limit = {math.degrees(self.lead_lag_diff_limit):.2f} deg must be '
                f'below amp_lead_lag = {math.degrees(self.amp_lead_lag):.2f} deg')

    @classmethod
    def field_names(cls) -> tuple:
        return tuple(f.name for f in dataclasses.fields(cls))

    @classmethod
    def angle_fields(cls) -> frozenset:
        """Fields in rad (or rad per unit), exposed to people in degrees as `<name>_deg`."""
        return ANGLE_FIELDS

    @classmethod
    def from_mapping(cls, values: Mapping, base: 'ControllerSettings | None' = None):
        """Settings from `values` (angle fields may be given as `<name>_deg`), over `base`."""
        changes = to_internal(values)
        return dataclasses.replace(base or cls(), **changes)

    def replace(self, **changes) -> 'ControllerSettings':
        return dataclasses.replace(self, **changes)


# Fields in rad (or rad per unit), exposed to people in degrees as `<name>_deg`.
ANGLE_FIELDS = frozenset(f.name for f in dataclasses.fields(ControllerSettings)
                         if f.metadata.get('angle'))


@dataclass(frozen=True)
class SettingDoc:
    """A setting as people see it (a ROS parameter): `name` (`<field>_deg` for an angle),
    the field's name, what it is, its unit and accepted range in people's units (deg for an
    angle; range None for a switch, text or a vector)."""

    name: str
    field_name: str
    doc: str
    unit: str
    range: tuple | None

    @property
    def description(self) -> str:
        """The parameter's description: what it is [unit]."""
        return f'{self.doc} [{self.unit}]'


def _to_degrees(x: float) -> float:
    # Rounded to 1e-9 deg so that a range given in degrees reads back exactly.
    return round(math.degrees(x), 9)


def people_docs() -> dict:
    """`SettingDoc` of every setting by people's name, in field order, from the fields'
    metadata (`setting`)."""
    out = {}
    for f in dataclasses.fields(ControllerSettings):
        if 'doc' not in f.metadata:
            raise TypeError(f'ControllerSettings.{f.name} has no description: define it '
                            'with setting(default, doc, unit, lo, hi) or angle(...)')
        doc, unit, accepted = f.metadata['doc'], f.metadata['unit'], f.metadata['range']
        name = f.name
        if f.name in ANGLE_FIELDS:
            name = f.name + '_deg'
            unit = unit.replace('rad', 'deg')
            if accepted is not None:
                accepted = tuple(_to_degrees(x) for x in accepted)
        out[name] = SettingDoc(name, f.name, doc, unit, accepted)
    return out


def to_internal(values: Mapping) -> dict:
    """Map people's names (`x_deg` in degrees) to settings fields (`x` in rad).

    Unknown names raise ValueError naming them and the accepted names.
    """
    names = set(ControllerSettings.field_names())
    out = {}
    for key, value in values.items():
        if key.endswith('_deg') and key[:-4] in ANGLE_FIELDS:
            out[key[:-4]] = math.radians(float(value))
        elif key in names:
            default = getattr(ControllerSettings, key, None)
            if isinstance(default, bool):
                out[key] = bool(value)
            elif isinstance(default, str):
                out[key] = str(value)
            elif isinstance(default, tuple):
                if isinstance(value, (str, bytes)) or not hasattr(value, '__iter__'):
                    raise ValueError(f'{key} = {value!r}: must be a list of numbers')
                out[key] = tuple(float(x) for x in value)
            else:
                out[key] = float(value)
        else:
            raise ValueError(
                f'unknown controller setting {key!r}; angles are given as <name>_deg, '
                f'see cpg_controller.controller.ControllerSettings for the list')
    return out


def to_people(settings: ControllerSettings) -> dict:
    """The settings as people see them: angle fields as `<name>_deg` in degrees."""
    out = {}
    for name in ControllerSettings.field_names():
        value = getattr(settings, name)
        if name in ANGLE_FIELDS:
            out[name + '_deg'] = math.degrees(value)
        else:
            out[name] = value
    return out


@dataclass
class _Pid:
    """PID with the derivative on the measurement and a clamped integral (anti-windup)."""

    integral: float = 0.0
    last_error: float | None = None

    def update(self, error: float, rate: float, dt: float, kp: float, ki: float, kd: float,
               limit: float) -> float:
        if ki > 0.0:
            self.integral = float(np.clip(self.integral + error * dt, -limit / ki, limit / ki))
        return float(np.clip(kp * error + ki * self.integral - kd * rate, -limit, limit))


@dataclass
class ControllerState:
    """The controller's internal state (integrators, ramps, held values)."""

    sigma: float = 1.0
    frequency_hz: float | None = None
    held_frequency_hz: float | None = None
    lead_lag_pid: _Pid = field(default_factory=_Pid)
    flap_pid: _Pid = field(default_factory=_Pid)
    pitch_integral: float = 0.0
    roll_integral: float = 0.0
    glide_weight: float = 0.0          # 1 while gliding, fading to 0 after the switch
    last_t: float | None = None
    # Per-beat feedback: the flap phase estimate int omega dt [rad] (the mean-phase part),
    # the corrections at the start and the end of this beat's ramp, the beats seen.
    cpg_phase: float = 0.0
    mean_potential: float = 0.0        # mean phase potential of the last command's offsets
    beat_elapsed: float | None = None  # CPG phase since the last section [rad]
    beat_start: np.ndarray = field(default_factory=lambda: np.zeros(BEAT_CHANNELS))
    beat_target: np.ndarray = field(default_factory=lambda: np.zeros(BEAT_CHANNELS))
    beats: int = 0                     # sections passed
    # Setpoint control: time flapping at full amplitude, the handover weight (0: the
    # settings' own laws, 1: the envelope's design and the tracker alone), the tracker.
    full_amplitude_s: float = 0.0
    handover: float = 0.0
    tracker: object = None
    phase_lock: float = 0.0            # relative frequency change holding the section phase


class FlightController:
    """The outer loop: `update(state) -> CpgCommand` at a fixed control period.

    Args:
        settings: gains and setpoints; `set_settings` replaces them while flying.
        period_s: the control period T_c [s].
    """

    def __init__(self, settings: ControllerSettings | None = None, period_s: float = 0.01,
                 envelope=None):
        if not (math.isfinite(period_s) and period_s > 0.0):
            raise ValueError(f'period_s = {period_s}: must be a positive number of seconds')
        self.settings = settings or ControllerSettings()
        self.period_s = float(period_s)
        # The flight envelope (cpg_controller.envelope.Envelope) setpoint control flies on;
        # None: the committed one, loaded when setpoint control first engages.
        self.envelope = envelope
        self._blend_cache = (None, None, None)
        gliding = self.settings.mode != 'flapping'
        self.state = ControllerState(sigma=-1.0 if gliding else 1.0,
                                     glide_weight=1.0 if gliding else 0.0)
        self.last_command: CpgCommand | None = None

    @property
    def mode(self) -> str:
        """'gliding', 'flapping', 'turning' or a transition, for the flight_mode topic."""
        s = self.settings
        if s.mode == 'gliding':
            return 'gliding' if self.state.sigma <= -1.0 else 'transition_to_gliding'
        if self.state.sigma < 1.0:
            return 'transition_to_flapping'
        return 'turning' if s.asym_delta != 0.0 or not s.yaw_damping else 'flapping'

    def set_settings(self, settings: ControllerSettings) -> None:
        """Replace the settings; integrators and ramps keep their state (no jump)."""
        self.settings = settings

    def update(self, vs: VehicleState, flap_phase: tuple | None = None) -> CpgCommand:
        """One control step at time vs.t. A non-finite state keeps the last command.

        flap_phase: (t_s, phase_rad), the right flap oscillator's phase as the CPG reported
        it at t_s <= vs.t (cpg_state); setpoint control places its wingbeat section by it
        (extrapolated at the last commanded frequency). None: the estimate from the
        controller's own commands (module doc)."""
        if not vs.is_finite():
            if self.last_command is None:
                raise ValueError('the first vehicle state is not finite: cannot start')
            return self.last_command
        s, st = self.settings, self.state
        dt = self.period_s if st.last_t is None else max(vs.t - st.last_t, 0.0)
        st.last_t = vs.t
        target_sigma = 1.0 if s.mode == 'flapping' else -1.0
        step = 2.0 * dt / s.transition_s
        st.sigma = float(np.clip(target_sigma, st.sigma - step, st.sigma + step))
        last_frequency = st.frequency_hz
        s = self._handover(s, dt)

        phi, theta, _ = vs.euler_rad
        p, q, r = vs.rates_frd_rad_s

        # Frequency: feedback on climb rate unless held (omega_dot = 0 in the turn).
        if s.hold_frequency:
            if st.held_frequency_hz is None:
                st.held_frequency_hz = st.frequency_hz or s.frequency_hz
            frequency = st.held_frequency_hz
        else:
            st.held_frequency_hz = None
            frequency = s.frequency_hz + s.k_f_climb * (s.climb_rate_ref - vs.climb_rate_m_s)
            frequency = float(np.clip(frequency, s.frequency_min_hz, s.frequency_max_hz))
        if st.handover > 0.0:
            # Phase lock (setpoint control): the flap's phase held on the control ticks'
            # section (module doc of cpg_controller.tracking).
            frequency *= 1.0 + st.phase_lock
        st.frequency_hz = frequency

        corr = self._beat_corrections(vs, 2.0 * math.pi * frequency * dt, s,
                                      self._measured_phase(vs.t, flap_phase, last_frequency))

        # Eq. 19 (+ pitch-rate term): lead-lag/pitch phase difference.
        delta32 = s.delta0 + corr[0] + float(np.clip(
            -s.k_theta * (theta - s.theta_ref) - s.k_q * q, -s.delta32_limit, s.delta32_limit))
        # Eq. 20: pitch-phase symmetry breaking, plus optional roll feedback.
        asym = s.asym_delta + corr[1] - s.k_asym_phi * (phi - s.roll_ref) - s.k_asym_p * p
        delta21 = s.delta_nominal - asym
        delta65 = s.delta_nominal + asym
        # Beyond Eq. 18 (per-beat feedback only): Delta_32 and Delta_76 apart by 2 corr[3].
        d32_right, d32_left = delta32 + corr[3], delta32 - corr[3]
        # Lead-lag amplitude breaking: yaw damping (+ roll terms beyond the paper).
        d_ll = corr[2]
        if s.yaw_damping:
            d_ll += s.k_r * r
        if s.roll_hold:
            roll_error = phi - s.roll_ref
            if s.k_phi_i != 0.0:
                lim = s.lead_lag_diff_limit / abs(s.k_phi_i)
                st.roll_integral = float(np.clip(st.roll_integral + roll_error * dt, -lim, lim))
            d_ll += s.k_phi * roll_error + s.k_phi_i * st.roll_integral + s.k_p * p
        d_ll = float(np.clip(d_ll, -s.lead_lag_diff_limit, s.lead_lag_diff_limit))

        biases = {'flap': s.bias_flap, 'pitch': s.bias_pitch, 'lead_lag': s.bias_lead_lag}
        if s.mode == 'gliding':
            st.glide_weight = 1.0
        elif s.glide_fade_s > 0.0:
            st.glide_weight = max(0.0, st.glide_weight - dt / s.glide_fade_s)
        else:
            st.glide_weight = 0.0
        if st.glide_weight > 0.0:
            wg = st.glide_weight
            gamma = theta - vs.angle_of_attack_rad
            lim = s.glide_bias_limit
            biases['lead_lag'] += wg * st.lead_lag_pid.update(
                s.glide_theta_ref - theta, q, dt, s.glide_kp_lead_lag, s.glide_ki_lead_lag,
                s.glide_kd_lead_lag, lim)
            biases['flap'] += wg * st.flap_pid.update(
                s.glide_gamma_ref - gamma, 0.0, dt, s.glide_kp_flap, s.glide_ki_flap,
                s.glide_kd_flap, lim)
            if s.glide_ki_pitch > 0.0:
                alpha_w = vs.angle_of_attack_rad + biases['pitch'] + st.pitch_integral
                st.pitch_integral = float(np.clip(
                    st.pitch_integral + s.glide_ki_pitch * (s.glide_alpha_w_ref - alpha_w) * dt,
                    -lim, lim))
            biases['pitch'] += wg * st.pitch_integral
        amp_flap = s.amp_flap + corr[4]
        amplitudes = {
            'right_flap': amp_flap, 'left_flap': amp_flap,
            'right_pitch': s.amp_pitch, 'left_pitch': s.amp_pitch,
            'right_lead_lag': s.amp_lead_lag + d_ll, 'left_lead_lag': s.amp_lead_lag - d_ll,
        }
        bias_by_joint = {f'{side}_{kind}': value for side in ('right', 'left')
                         for kind, value in biases.items()}
        # Mean phase potential of these offsets (unwrapped; right flap 0): for the
        # section estimate of the next tick (module doc).
        st.mean_potential = (delta21 + delta65 + delta32) / 3.0
        offsets = {
            ('right_pitch', 'right_flap'): wrap_angle(delta21),
            ('right_lead_lag', 'right_flap'): wrap_angle(delta21 + d32_right),
            ('left_pitch', 'left_flap'): wrap_angle(delta65),
            ('left_lead_lag', 'left_flap'): wrap_angle(delta65 + d32_left),
            ('left_flap', 'right_flap'): 0.0,
        }
        command = CpgCommand(
            frequency_hz=frequency, sigma=st.sigma,
            split_cycle_delta_rad_s=s.split_cycle_delta_rad_s,
            coupling_gain=s.coupling_gain, convergence_rate=s.convergence_rate,
            synchronized_ramp_s=s.synchronized_ramp_s, amplitudes_rad=amplitudes,
            biases_rad=bias_by_joint, phase_offsets_rad=offsets)
        self.last_command = command
        return command

    def beat_section_estimate(self) -> float:
        """The flap oscillator's phase estimate at this tick [rad], unwrapped (module doc)."""
        return self.state.cpg_phase - self.state.mean_potential

    def _beat_target(self, vs: VehicleState, last: np.ndarray) -> np.ndarray:
        """c_n = c* - K [y_n - y*, c_{n-1} - c*], limited in change per beat and in distance
        from c* (the `beat_*` settings' four channels; the fifth stays 0)."""
        s = self.settings
        ref = np.asarray(s.beat_input_ref)
        y = np.concatenate([vs.velocity_frd_m_s, vs.euler_rad[:2], vs.rates_frd_rad_s])
        xi = np.concatenate([y - np.asarray(s.beat_state_ref), last[:BEAT_INPUTS] - ref])
        k = np.asarray(s.beat_gain).reshape(BEAT_INPUTS, BEAT_STATES + BEAT_INPUTS)
        target = ref - k @ xi
        if s.beat_rate_limit > 0.0:
            target = last[:BEAT_INPUTS] + np.clip(target - last[:BEAT_INPUTS],
                                                  -s.beat_rate_limit, s.beat_rate_limit)
        out = np.zeros(BEAT_CHANNELS)
        out[:BEAT_INPUTS] = ref + np.clip(target - ref, -s.beat_input_limit, s.beat_input_limit)
        return out

    # -- setpoint control --------------------------------------------------------------
    def _tracking(self) -> bool:
        return self.settings.setpoint_control and self.settings.mode == 'flapping'

    def _handover(self, s: ControllerSettings, dt: float) -> ControllerSettings:
        """The settings this tick flies: under setpoint control, from `setpoint_capture_s`
        of full-amplitude flapping on, the envelope's design settings faded in and the
        per-tick laws out over `setpoint_handover_s` (docs/commanded_flight.md)."""
        st = self.state
        if not self._tracking():
            st.full_amplitude_s, st.handover, st.tracker = 0.0, 0.0, None
            return s
        st.full_amplitude_s = st.full_amplitude_s + dt if st.sigma >= 1.0 else 0.0
        if self.envelope is None:
            from .envelope import load_default
            self.envelope = load_default()
        if st.tracker is None:
            # From the capture on: it measures the beat averages the handover starts from.
            from .tracking import SetpointTracker
            st.tracker = SetpointTracker(self.envelope)
        if st.full_amplitude_s >= s.setpoint_capture_s:
            st.handover = min(1.0, st.handover + dt / s.setpoint_handover_s)
        if st.handover <= 0.0:
            return s
        key = (id(s), st.handover)
        if self._blend_cache[0] == key and self._blend_cache[1] is s:
            return self._blend_cache[2]
        a = st.handover
        design = to_internal(self.envelope.design)
        changes = {name: (1.0 - a) * getattr(s, name) + a * float(design[name])
                   for name in DESIGN_FIELDS if name in design}
        changes.update({name: (1.0 - a) * getattr(s, name) for name in PER_TICK_GAINS})
        changes.update(k_f_climb=(1.0 - a) * s.k_f_climb, hold_frequency=False)
        if a >= 1.0:
            changes.update(yaw_damping=False, roll_hold=False)
        # Direct construction: every value is a convex mix of valid ones.
        blended = s.replace(**changes)
        self._blend_cache = (key, s, blended)
        return blended

    def _measured_phase(self, t: float, sample, frequency_hz) -> float | None:
        """The flap phase at t from the CPG's report at t_s, advanced at the frequency
        commanded over [t_s, t] [rad]; None without a report."""
        if sample is None or frequency_hz is None:
            return None
        t_s, phase = sample
        if not (math.isfinite(t_s) and math.isfinite(phase)) or t_s > t + 1e-9:
            return None
        return float(phase) + 2.0 * math.pi * frequency_hz * (t - t_s)

    def _beat_corrections(self, vs: VehicleState, phase_step: float,
                          s: ControllerSettings, measured: float | None) -> np.ndarray:
        """This tick's per-beat corrections (dDelta_0, d_asym, d_rho_ll, dDelta_32,
        d_rho_flap) [rad].

        A section is the tick nearest to the flap phase crossing the section's phase
        (setpoint control: the CPG's reported phase and the envelope's section; otherwise
        the estimate and beat_section_phase); there c_n is set (rate- and size-limited)
        and reached linearly by the end of the beat. phase_step: the CPG phase this tick's
        command advances (2 pi f T_c)."""
        st = self.state
        if st.tracker is not None:
            st.tracker.tick(vs)
        tracking = st.handover > 0.0 and st.tracker is not None
        if tracking and measured is None:
            # No report of the CPG's phase (yet): no section, the corrections held.
            st.cpg_phase += phase_step
            if st.beat_elapsed is None:
                return np.array(st.beat_target)
            st.beat_elapsed += phase_step
            w = min(max(st.beat_elapsed / (2.0 * math.pi), 0.0), 1.0)
            return st.beat_start + w * (st.beat_target - st.beat_start)
        if tracking:
            section, phase = self.envelope.section_phase, measured
        else:
            section, phase = self.settings.beat_section_phase, self.beat_section_estimate()
        since = (phase - section) % (2.0 * math.pi)
        at_section = since < 0.5 * phase_step or since >= 2.0 * math.pi - 0.5 * phase_step
        if at_section and (st.beat_elapsed is None or st.beat_elapsed > math.pi):
            st.beats += 1
            st.beat_elapsed = since if since < math.pi else since - 2.0 * math.pi
            last = st.beat_target
            if tracking:
                target = st.tracker.section(vs, s, st.beat_elapsed, last)
                st.phase_lock = float(np.clip(
                    -s.setpoint_phase_lock_gain * st.beat_elapsed / (2.0 * math.pi),
                    -s.setpoint_phase_lock_limit, s.setpoint_phase_lock_limit))
            elif self.settings.beat_feedback and self.settings.mode == 'flapping':
                target = self._beat_target(vs, last)
            else:
                target = np.zeros(BEAT_CHANNELS)     # off: back to zero over the next beat
            st.beat_start, st.beat_target = last, target
        st.cpg_phase += phase_step
        if st.beat_elapsed is None:
            return np.zeros(BEAT_CHANNELS)           # before the first section
        w = min(max((st.beat_elapsed + phase_step) / (2.0 * math.pi), 0.0), 1.0)
        st.beat_elapsed += phase_step
        return st.beat_start + w * (st.beat_target - st.beat_start)
