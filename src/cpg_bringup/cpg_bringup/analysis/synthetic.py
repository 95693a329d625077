"""A synthetic, kinematically consistent `FlightLog` with known answers.

For tests and for trying the figures without running the simulator: straight
flapping flight that rolls into a constant-rate level turn (a coordinated turn
at airspeed V, yaw rate r, bank angle atan(V r / g)) and climbs at a constant
rate, with the wingbeat ripple on every state, six joint commands, CPG
synchronization errors, controller parameters and wingtip positions of a rigid
wing hinged at a shoulder. Not a flight model: the numbers are chosen, not
simulated.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.spatial.transform import Rotation

from ..flightlog import FlightLog

JOINTS = ('right_flap', 'right_pitch', 'right_lead_lag', 'left_flap', 'left_pitch',
          'left_lead_lag')


def synthetic_flight(duration_s: float = 8.0, dt_s: float = 0.002, flap_hz: float = 5.0,
                     speed_m_s: float = 5.0, turn_start_s: float = 3.0, roll_in_s: float = 1.0,
                     yaw_rate_rad_s: float = 0.3, climb_rate_m_s: float = 0.2,
                     pitch0_rad: float = 0.1, aoa0_rad: float = 0.05,
                     flap_amp_rad: float = 0.7, lead_lag_amp_rad: float = 0.15,
                     shoulder_body: tuple = (0.02, 0.03, -0.01), wing_length_m: float = 0.25,
                     rng: np.random.Generator | None = None, noise: float = 0.0) -> FlightLog:
    """Build the log. Yaw rate ramps from 0 to `yaw_rate_rad_s` over [turn_start, +roll_in].

    Known answers: after the roll-in the heading rate is `yaw_rate_rad_s`
    (plus a wingbeat ripple that averages out over whole beats), the mean roll
    is atan(V r / g), the altitude rises at `climb_rate_m_s`.
    """
    t = np.arange(0.0, duration_s + 0.5 * dt_s, dt_s)
    n = len(t)
    wb = 2 * np.pi * flap_hz * t
    s = np.clip((t - turn_start_s) / roll_in_s, 0.0, 1.0)
    r_cmd = yaw_rate_rad_s * s
    psi = np.concatenate([[0.0], np.cumsum(0.5 * (r_cmd[1:] + r_cmd[:-1]) * np.diff(t))])
    psi = psi + 0.01 * np.sin(wb)  # ripple: zero mean over a beat
    roll = np.arctan(speed_m_s * r_cmd / 9.81) + 0.02 * np.sin(wb + 0.3)
    pitch = pitch0_rad + 0.04 * np.sin(wb + 1.0)
    euler = np.column_stack([roll, pitch, psi])
    alpha = aoa0_rad + 0.03 * np.sin(wb + 0.5)
    v_b = np.column_stack([speed_m_s * np.cos(alpha), 0.05 * np.sin(wb),
                           speed_m_s * np.sin(alpha)])
    # position: horizontal along the heading, climbing at the given rate
    vn = speed_m_s * np.cos(psi)
    ve = speed_m_s * np.sin(psi)
    pn = np.concatenate([[0.0], np.cumsum(0.5 * (vn[1:] + vn[:-1]) * dt_s)])
    pe = np.concatenate([[0.0], np.cumsum(0.5 * (ve[1:] + ve[:-1]) * dt_s)])
    pd = -climb_rate_m_s * t - 0.01 * np.sin(wb)
    pos = np.column_stack([pn, pe, pd])
    rates = np.column_stack([np.gradient(roll, t), np.gradient(pitch, t), np.gradient(psi, t)])
    if rng is not None and noise > 0:
        euler = euler + noise * rng.standard_normal(euler.shape)
        rates = rates + noise * rng.standard_normal(rates.shape)

    # joints: flap, pitch (quarter period ahead), lead-lag; the left wing mirrors the right
    flap = flap_amp_rad * np.sin(wb)
    wpitch = 0.5 * np.sin(wb + np.pi / 2)
    ll = lead_lag_amp_rad * np.sin(wb + np.pi / 2)
    asym = 0.1 * s
    jp = np.column_stack([flap, wpitch + asym, ll, flap, wpitch - asym, ll])
    jv = np.gradient(jp, t, axis=0)
    cpg_t = t[::5]
    k = len(cpg_t)
    edges = ('right_flap->right_pitch', 'right_flap->right_lead_lag', 'right_flap->left_flap')
    decay = np.exp(-cpg_t / 0.5)[:, None]
    sync = np.column_stack([0.3, -0.2, 0.1])[0] * decay + 0.002 * np.sin(
        2 * np.pi * flap_hz * cpg_t)[:, None]
    param_t = t[::5]
    sp = np.clip((param_t - turn_start_s) / roll_in_s, 0.0, 1.0)

    # wingtips of rigid wings hinged at the shoulders: flap about x, lead-lag about z
    sh = np.asarray(shoulder_body, float)
    tips_b = np.zeros((n, 2, 3))
    for side, sgn in ((0, 1.0), (1, -1.0)):
        x = wing_length_m * np.sin(ll) * np.cos(flap)
        y = sgn * wing_length_m * np.cos(ll) * np.cos(flap)
        z = -wing_length_m * np.sin(flap)
        tips_b[:, side] = np.column_stack([x, y, z]) + sh * np.array([1.0, sgn, 1.0])
    R = Rotation.from_euler('ZYX', euler[:, ::-1])
    tips_w = np.stack([pos + R.apply(tips_b[:, i]) for i in range(2)], axis=1)

    events = [(turn_start_s, 'turn start'), (turn_start_s + roll_in_s, 'turn established')]
    return FlightLog(
        t=t, position_ned=pos, velocity_body=v_b, euler=euler, rates_body=rates,
        joint_t=t.copy(), joint_names=JOINTS, joint_position=jp, joint_velocity=jv,
        cpg_t=cpg_t, sync_edges=edges, sync_errors=sync, param_t=param_t,
        frequency_hz=np.full(len(param_t), flap_hz), sigma=np.ones(len(param_t)),
        delta32=np.full(len(param_t), math.pi / 2), asym_delta=0.1 * sp,
        lead_lag_diff=np.full(len(param_t), 0.2),
        wrench_t=t.copy(), aero_force_body=np.column_stack([0.1 * np.sin(wb), 0 * t,
                                                             -2.0 - np.sin(wb)]),
        aero_moment_body=np.zeros((n, 3)), tip_t=t.copy(), tip_body=tips_b,
        tip_world=tips_w, events=events, termination='end of scenario')


def level_turn_bank_rad(speed_m_s: float, yaw_rate_rad_s: float, g: float = 9.81) -> float:
    """Bank angle of a coordinated level turn, atan(V r / g) [rad]."""
    return math.atan(speed_m_s * yaw_rate_rad_s / g)
