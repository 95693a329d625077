"""One flight as arrays: what every analysis and figure reads.

A `FlightLog` comes from the in-process closed loop (`closed_loop.run`) or from a
recording (`from_recording`), so every figure and fit runs on both. Axes are the
paper's (world NED, body FRD), SI units, angles in rad; each series has its own
time base because topics have their own rates.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from cpg_node_common import rep103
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


# -- from a recording -------------------------------------------------------------------
# The REP-103 changes of axes (cpg_node_common.rep103) as matrices: a recording's columns
# turn back to NED/FRD as arrays (and its attitudes as matrices).
_R_NED_ENU = rep103.R_NED_ENU
_R_FLU_FRD = rep103.R_FLU_FRD


def _vec(table, prefix: str) -> np.ndarray:
    return np.stack([table[f'{prefix}.{a}'] for a in 'xyz'], axis=1).astype(float)


def _until(t: np.ndarray, t_end: float | None) -> np.ndarray:
    return np.ones(len(t), bool) if t_end is None else t <= t_end + 1e-9


def from_recording(path, t_end: float | None = None) -> FlightLog:
    """A FlightLog from a recording of the stack (bag directory or .mcap file).

    Odometry (world ENU, body FLU on the topic) is turned back into the paper's
    NED/FRD axes; samples are sorted by header stamp and repeated stamps (the
    simulator republishes its state while it waits in lockstep) are dropped. With the
    simulator's sensor model on, /odom is what the sensors deliver and
    /ground_truth/odom the vehicle's state: the log is then of the latter.
    """
    from scipy.spatial.transform import Rotation

    from .recording.reader import load
    tables = load(path)
    if '/odom' not in tables:
        raise ValueError(f'{path}: no /odom in the recording; topics: {sorted(tables)}')
    odom = tables.get('/ground_truth/odom') or tables['/odom']
    t, keep = np.unique(np.round(odom.t, 9), return_index=True)
    sel = _until(t, t_end)
    t, keep = t[sel], keep[sel]
    p_enu = _vec(odom, 'pose.pose.position')[keep]
    q_enu = np.stack([odom[f'pose.pose.orientation.{a}'] for a in 'xyzw'], axis=1)[keep]
    v_flu = _vec(odom, 'twist.twist.linear')[keep]
    w_flu = _vec(odom, 'twist.twist.angular')[keep]
    r_ned_frd = _R_NED_ENU @ Rotation.from_quat(q_enu).as_matrix() @ _R_FLU_FRD
    yaw, pitch, roll = Rotation.from_matrix(r_ned_frd).as_euler('ZYX').T
    log = FlightLog(t=t, position_ned=p_enu @ _R_NED_ENU.T, velocity_body=v_flu @ _R_FLU_FRD,
                    euler=np.stack([roll, pitch, yaw], axis=1), rates_body=w_flu @ _R_FLU_FRD)
    joints = joint_commands(tables)
    if joints is not None:
        jt, names, pos, vel = joints
        m = _until(jt, t_end)
        log.joint_t, log.joint_names = jt[m], names
        log.joint_position, log.joint_velocity = pos[m], vel[m]
    cs = tables.get('/cpg_state')
    if cs is not None and len(cs):
        ct, ck = np.unique(np.round(cs.t, 9), return_index=True)
        m = _until(ct, t_end)
        log.cpg_t = ct[m]
        log.sync_errors = np.asarray(cs['sync_errors_rad'], float)[ck][m]
        leaders, followers = cs['edge_leaders'][0], cs['edge_followers'][0]
        log.sync_edges = tuple(f'{a}->{b}' for a, b in zip(leaders, followers))
    cp = tables.get('/cpg_parameters')
    if cp is not None and len(cp):
        pt, pk = np.unique(np.round(cp.t, 9), return_index=True)
        m = _until(pt, t_end)
        log.param_t = pt[m]
        log.frequency_hz = np.asarray(cp['frequency_hz'], float)[pk][m]
        log.sigma = np.asarray(cp['sigma'], float)[pk][m]
        offs = np.asarray(cp['phase_offsets_rad'], float)[pk][m]
        leaders = list(cp['phase_leaders'][0])
        followers = list(cp['phase_followers'][0])
        pairs = list(zip(leaders, followers))

        def col(a, b):
            return offs[:, pairs.index((a, b))]
        try:
            log.delta32 = col('right_lead_lag', 'right_flap') - col('right_pitch', 'right_flap')
            log.asym_delta = 0.5 * (col('left_pitch', 'left_flap')
                                    - col('right_pitch', 'right_flap'))
        except ValueError:
            pass
        names = list(cp['joint_names'][0])
        amps = np.asarray(cp['amplitudes_rad'], float)[pk][m]
        if 'right_lead_lag' in names and 'left_lead_lag' in names:
            log.lead_lag_diff = 0.5 * (amps[:, names.index('right_lead_lag')]
                                       - amps[:, names.index('left_lead_lag')])
    wr = tables.get('/aero_wrench')
    if wr is not None and len(wr):
        wt, wk = np.unique(np.round(wr.t, 9), return_index=True)
        m = _until(wt, t_end)
        log.wrench_t = wt[m]
        log.aero_force_body = (_vec(wr, 'wrench.force') @ _R_FLU_FRD)[wk][m]
        log.aero_moment_body = (_vec(wr, 'wrench.torque') @ _R_FLU_FRD)[wk][m]
    tips = tables.get('/wingtips')
    tips_w = tables.get('/wingtips_world')
    if tips is not None and len(tips):
        tt, tk = np.unique(np.round(tips.t, 9), return_index=True)
        m = _until(tt, t_end)
        log.tip_t = tt[m]
        log.tip_body = _pose_array(tips)[tk][m] @ _R_FLU_FRD
        if tips_w is not None and len(tips_w) == len(tips):
            log.tip_world = _pose_array(tips_w)[tk][m] @ _R_NED_ENU.T
    return log


def joint_commands(tables):
    """The CPG's joint commands of a recording as (t (M,), joint names, positions (M, N),
    velocities (M, N)) sorted by time without repeats, from /joint_commands (one
    JointState a step) or else from /joint_trajectory (each stretch's points but its last,
    which is the next stretch's first: the points the in-process log holds); None if
    neither was recorded."""
    js = tables.get('/joint_commands')
    if js is not None and len(js):
        jt, jk = np.unique(np.round(js.t, 9), return_index=True)
        return (jt, tuple(js.columns.get('position') or ()),
                np.asarray(js['position'], float)[jk], np.asarray(js['velocity'], float)[jk])
    tr = tables.get('/joint_trajectory')
    if tr is None or not len(tr):
        return None
    offsets = np.asarray(tr['points.time_from_start'], float)
    t, pos, vel = [], [], []
    for i in range(len(tr)):
        n = int(np.count_nonzero(np.isfinite(offsets[i]))) - 1
        t.append(tr.t[i] + offsets[i, :n])
        pos.append(np.asarray(tr['points.positions'][i][:n], float))
        vel.append(np.asarray(tr['points.velocities'][i][:n], float))
    jt, jk = np.unique(np.round(np.concatenate(t), 9), return_index=True)
    return (jt, tuple(tr['joint_names'][0]), np.concatenate(pos)[jk],
            np.concatenate(vel)[jk])


def _pose_array(table) -> np.ndarray:
    """PoseArray positions as (N, 2, 3): poses[0] right, poses[1] left."""
    return np.stack([np.asarray(table[f'poses.position.{a}'], float)[:, :2] for a in 'xyz'],
                    axis=2)
