"""One flight as arrays: what every analysis and figure reads.

A `FlightLog` comes from the in-process closed loop (`closed_loop.run`) or from a
recording (`from_recording`), so every figure and fit runs on both. Axes are the
paper's (world NED, body FRD), SI units, angles in rad; each series has its own
time base because topics have their own rates.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class FlightLog:
    """Time series of one flight. Shapes: n body samples, m joint samples, k CPG samples.

    Body (at the odometry rate):
        t (n,), position_ned (n, 3) [m], velocity_body (n, 3) FRD [m/s],
        euler (n, 3) roll, pitch, yaw [rad] (Z-Y-X), rates_body (n, 3) FRD [rad/s].
    Joints (at the command rate):
        joint_t (m,), joint_names (nj,), joint_position (m, nj) [rad],
        joint_velocity (m, nj) [rad/s].
    CPG (at the cpg_state rate):
        cpg_t (k,), sync_edges (ne,) as 'leader->follower', sync_errors (k, ne) [rad].
    Controller (at the control rate):
        param_t (c,), frequency_hz (c,), sigma (c,), delta32 (c,) [rad] (right wing),
        asym_delta (c,) [rad] (Eq. 20 delta), lead_lag_diff (c,) [rad].
    Aerodynamics and wingtips (optional, may be empty):
        wrench_t (w,), aero_force_body (w, 3) [N], aero_moment_body (w, 3) [N m],
        tip_t (p,), tip_body (p, 2, 3) [m] right, left wingtip in body FRD,
        tip_world (p, 2, 3) [m] in world NED.
    events: list of (t, label) of the scenario.
    """

    t: np.ndarray
    position_ned: np.ndarray
    velocity_body: np.ndarray
    euler: np.ndarray
    rates_body: np.ndarray
    joint_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    joint_names: tuple = ()
    joint_position: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    joint_velocity: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    cpg_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    sync_edges: tuple = ()
    sync_errors: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    param_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    frequency_hz: np.ndarray = field(default_factory=lambda: np.zeros(0))
    sigma: np.ndarray = field(default_factory=lambda: np.zeros(0))
    delta32: np.ndarray = field(default_factory=lambda: np.zeros(0))
    asym_delta: np.ndarray = field(default_factory=lambda: np.zeros(0))
    lead_lag_diff: np.ndarray = field(default_factory=lambda: np.zeros(0))
    wrench_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    aero_force_body: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    aero_moment_body: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    tip_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    tip_body: np.ndarray = field(default_factory=lambda: np.zeros((0, 2, 3)))
    tip_world: np.ndarray = field(default_factory=lambda: np.zeros((0, 2, 3)))
    events: list = field(default_factory=list)
    termination: str = ''

    @property
    def altitude(self) -> np.ndarray:
        """Height above the start's reference [m] (-z NED)."""
        return -self.position_ned[:, 2]

    @property
    def speed(self) -> np.ndarray:
        return np.linalg.norm(self.velocity_body, axis=1)

    @property
    def climb_rate(self) -> np.ndarray:
        """Vertical speed upward [m/s], by differentiating the altitude."""
        if len(self.t) < 2:
            return np.zeros_like(self.t)
        return np.gradient(self.altitude, self.t)

    @property
    def body_angle_of_attack(self) -> np.ndarray:
        """atan2(w, u) [rad]."""
        return np.arctan2(self.velocity_body[:, 2], self.velocity_body[:, 0])

    def yaw_unwrapped(self) -> np.ndarray:
        return np.unwrap(self.euler[:, 2])

    def window(self, t0: float, t1: float) -> np.ndarray:
        """Boolean mask of body samples with t0 <= t < t1."""
        return (self.t >= t0) & (self.t < t1)

    def joint(self, name: str) -> np.ndarray:
        return self.joint_position[:, self.joint_names.index(name)]

    def save_npz(self, path) -> None:
        data = {k: np.asarray(v) for k, v in self.__dict__.items()
                if k not in ('events', 'termination')}
        data['event_t'] = np.array([e[0] for e in self.events], dtype=float)
        data['event_label'] = np.array([e[1] for e in self.events], dtype=str)
        data['termination'] = np.array(self.termination)
        np.savez_compressed(path, **data)

    @classmethod
    def load_npz(cls, path) -> 'FlightLog':
        with np.load(path, allow_pickle=False) as z:
            kw = {k: z[k] for k in z.files if k not in ('event_t', 'event_label', 'termination')}
            kw['joint_names'] = tuple(str(x) for x in kw.get('joint_names', ()))
            kw['sync_edges'] = tuple(str(x) for x in kw.get('sync_edges', ()))
            events = list(zip(z['event_t'].tolist(), [str(x) for x in z['event_label']]))
            return cls(events=events, termination=str(z['termination']), **kw)
