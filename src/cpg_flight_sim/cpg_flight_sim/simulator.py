"""The in-process vehicle simulator: fixed-step RK4 on Eq. (4)-(17), (21)-(22).

Typical closed loop (docs/architecture.md)::

    sim = Simulator.from_yaml()                       # config/vehicle.yaml
    for k in range(n):
        pos, vel = cpg_output_at(sim.t)               # 6 (or 8) joint angles [rad], rates
        event = sim.step(pos, vel)                    # integrates [t, t + h]
        if event: print(event.message); break
        s = sim.state                                 # (13,) see rigid_body.py

Joint commands are held between calls: over a step the joints follow
``position + velocity * (tau - stamp)`` from the latest command (stamp defaults to
the time it was given), or, with the actuator model on, a first-order lag with a
rate limit driven by that. Commands beyond the joint limits are clamped.

Time is kept as an integer step count (t = k h) so that the node and the
in-process loop see bit-identical times. Terminal events (ground, NaN, absurd
speed or rate) stop the run with a :class:`TerminalEvent`; the state stays at the
last finite value (never NaN).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Callable, Optional, Tuple

import numpy as np

from . import _kernels as K
from .aero import aero_wrench_numpy, ModelData
from .kinematics import wingtip_positions_body
from .params import InitialState, load_vehicle_config, VehicleConfig
from .rigid_body import rhs as rhs_numpy, STATE_SIZE
from .wind import WindField, WindParams

__all__ = ['Simulator', 'TerminalEvent', 'SimulationTerminated', 'ImuReading', 'ImuNoise',
           'state_from_initial', 'euler_from_state']

_EMPTY = np.zeros(0)
_NO_WIND = np.zeros((1, 3))
_EVENT_KIND = {K.ST_GROUND: 'ground', K.ST_NAN: 'nan', K.ST_SPEED: 'speed', K.ST_RATE: 'rate'}


@dataclass(frozen=True)
class TerminalEvent:
    """Why a run ended: kind in {'ground', 'nan', 'speed', 'rate'}, time t [s], message."""

    kind: str
    t: float
    message: str


class SimulationTerminated(RuntimeError):
    """Raised when stepping a simulator whose run has ended (or with raise_on_event)."""

    def __init__(self, event: TerminalEvent):
        super().__init__(event.message)
        self.event = event


@dataclass(frozen=True)
class ImuNoise:
    """White noise standard deviations of the IMU outputs (0 = noiseless)."""

    gyro_std_rad_s: float = 0.0
    accel_std_m_s2: float = 0.0


@dataclass(frozen=True)
class ImuReading:
    """IMU at the c.g., body FRD: angular_velocity [rad/s], specific_force [m/s^2]
    (non-gravitational acceleration: reads -g up, i.e. (0, 0, -9.81), at rest level),
    orientation body->world NED quaternion (x, y, z, w)."""

    angular_velocity: np.ndarray
    specific_force: np.ndarray
    orientation: np.ndarray


def state_from_initial(init: InitialState) -> np.ndarray:
    """The (13,) state of an InitialState."""
    from .frames import quat_from_euler
    x = np.zeros(STATE_SIZE)
    x[0:3] = init.position_ned_m
    x[3:6] = init.velocity_body_m_s
    x[6:10] = quat_from_euler(*init.euler_rad)
    x[10:13] = init.omega_body_rad_s
    return x


def euler_from_state(x) -> np.ndarray:
    """(phi_b, theta_b, psi_b) roll, pitch, yaw [rad], aerospace ZYX, of a state's quaternion."""
    qx, qy, qz, qw = x[6], x[7], x[8], x[9]
    roll = math.atan2(2.0 * (qw * qx + qy * qz), 1.0 - 2.0 * (qx * qx + qy * qy))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (qw * qy - qz * qx))))
    yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    return np.array([roll, pitch, yaw])


def _joint_vector(values, name: str) -> np.ndarray:
    v = np.asarray(values, dtype=float).reshape(-1)
    if v.shape[0] == 6:
        v = np.concatenate([v, np.zeros(2)])
    if v.shape[0] != 8:
        raise ValueError(f'{name} must have 6 joints (right_flap, right_pitch, right_lead_lag, '
                         f'left_flap, left_pitch, left_lead_lag) or 8 (+ right_wing_fold, '
                         f'left_wing_fold), got {v.shape[0]}')
    if not np.all(np.isfinite(v)):
        raise ValueError(f'{name} contains NaN or inf: {v}')
    return v


class Simulator:
    """Fixed-step RK4 vehicle simulator (see module docstring).

    config: a VehicleConfig (default: config/vehicle.yaml if found, else the built-in
    defaults). step_s overrides config.sim.step_s. backend: 'compiled' (numba kernels)
    or 'numpy' (the reference right-hand side; ~50x slower). hold_attitude: freeze the
    attitude (forces-only runs, as in MODEL-NOTES' level-attitude experiments).
    rng: numpy Generator for IMU noise. raise_on_event: raise SimulationTerminated at a
    terminal event instead of returning it. wind: WindParams (None or all off: still air,
    the windless arithmetic exactly); the wind at step k acts through the blade elements'
    air-relative velocity over the step [k h, (k + 1) h] (compiled backend only).
    """

    def __init__(self, config: Optional[VehicleConfig] = None, *, step_s: Optional[float] = None,
                 backend: str = 'compiled', hold_attitude: bool = False,
                 imu_noise: ImuNoise = ImuNoise(), rng: Optional[np.random.Generator] = None,
                 raise_on_event: bool = False, wind: Optional[WindParams] = None):
        if config is None:
            try:
                config = load_vehicle_config()
            except ValueError:
                config = VehicleConfig()
        if backend not in ('compiled', 'numpy'):
            raise ValueError(f"backend = {backend!r}; accepted: 'compiled', 'numpy'")
        self.config = config
        self.h = float(config.sim.step_s if step_s is None else step_s)
        if not (math.isfinite(self.h) and 1e-6 <= self.h <= 0.05):
            raise ValueError(f'step_s = {self.h} outside the accepted range [1e-6, 0.05] s')
        self.backend = backend
        lo, hi = config.joints.arrays()
        self.joint_lower, self.joint_upper = lo, hi
        self.model = ModelData.from_params(config.vehicle, hold_attitude=hold_attitude,
                                           joint_limits=(lo, hi))
        self._m = (self.model.p, self.model.r, self.model.c, self.model.dr, self.model.outer)
        self._lim = np.array([config.sim.ground_altitude_m, config.sim.max_speed_m_s,
                              config.sim.max_rate_rad_s])
        act = config.actuator
        self._act = bool(act.enabled)
        self._bw = float(act.bandwidth_rad_s)
        self._rl = float(act.rate_limit_rad_s)
        self.imu_noise = imu_noise
        self.rng = rng
        self.raise_on_event = raise_on_event
        self._dist = np.zeros(6)
        self._wrench = np.zeros(18)
        self.n_clamped = 0
        self.wind: Optional[WindField] = None
        if wind is not None and wind.enabled:
            if backend != 'compiled':
                raise ValueError("wind needs the compiled backend (backend='compiled')")
            self.wind = WindField(wind, self.h)
        self.reset()

    # ------------------------------------------------------------ construction / state
    @classmethod
    def from_yaml(cls, path: Optional[str] = None, **kw) -> 'Simulator':
        """Simulator from a vehicle YAML file (default config/vehicle.yaml)."""
        return cls(load_vehicle_config(path), **kw)

    def reset(self, state: Optional[np.ndarray] = None,
              initial: Optional[InitialState] = None) -> None:
        """Back to t = 0 with the config's initial state (or ``initial``, or a (13,) state).

        Joints: zero command, actuator at zero; disturbance kept.
        """
        if state is not None:
            x = np.array(state, dtype=float).reshape(-1)
            if x.shape != (STATE_SIZE,) or not np.all(np.isfinite(x)):
                raise ValueError(f'state must be 13 finite numbers, got {x}')
            x[6:10] /= np.linalg.norm(x[6:10])
        else:
            x = state_from_initial(initial or self.config.initial_state)
        self._x = x
        self._xa = np.zeros(8)
        self._k = 0
        self._cmd = np.zeros((2, 8))        # held command: positions, velocities
        self._cpos, self._cvel = self._cmd[0], self._cmd[1]
        self._ct = 0.0
        self.event: Optional[TerminalEvent] = None
        self._wrench_valid = False

    @property
    def k(self) -> int:
        """Steps taken since reset."""
        return self._k

    @property
    def t(self) -> float:
        """Simulated time [s] = k h."""
        return self._k * self.h

    @property
    def state(self) -> np.ndarray:
        """Copy of the (13,) state [p_w NED, v_b FRD, q body->world (x,y,z,w), omega_b FRD]."""
        return self._x.copy()

    @property
    def position_ned(self) -> np.ndarray:
        return self._x[0:3].copy()

    @property
    def velocity_body(self) -> np.ndarray:
        return self._x[3:6].copy()

    @property
    def quaternion(self) -> np.ndarray:
        return self._x[6:10].copy()

    @property
    def omega_body(self) -> np.ndarray:
        return self._x[10:13].copy()

    @property
    def euler(self) -> np.ndarray:
        """(roll phi_b, pitch theta_b, yaw psi_b) [rad], outputs only (Eq. 17)."""
        return euler_from_state(self._x)

    @property
    def actuator_state(self) -> np.ndarray:
        return self._xa.copy()

    @property
    def terminated(self) -> bool:
        return self.event is not None

    def check_command_period(self, period_s: float) -> int:
        """Steps per command period; ValueError unless the step h divides period_s."""
        n = period_s / self.h
        if not (math.isfinite(n) and n >= 1.0 - 1e-9 and abs(n - round(n)) < 1e-6):
            raise ValueError(f'command period {period_s} s is not a whole multiple of the '
                             f'simulator step {self.h} s')
        return int(round(n))

    def set_disturbance(self, force_b=(0.0, 0.0, 0.0), torque_b=(0.0, 0.0, 0.0)) -> None:
        """Constant disturbance force A [N] and torque B [N m], body FRD (Eq. 15-16)."""
        d = np.concatenate([np.asarray(force_b, float), np.asarray(torque_b, float)])
        if d.shape != (6,) or not np.all(np.isfinite(d)):
            raise ValueError('disturbance force and torque must be 3 finite numbers each')
        self._dist = d

    # ------------------------------------------------------------ commands
    def set_command(self, positions, velocities=None, stamp: Optional[float] = None) -> int:
        """Hold a joint command (6 or 8 joints, architecture order) from time ``stamp``
        (default: now). Returns how many angles were clamped to the joint limits.

        Raises ValueError (the held command unchanged) for a wrong length or NaN/inf."""
        pos = np.asarray(positions, dtype=float)
        vel = _EMPTY if velocities is None else np.asarray(velocities, dtype=float)
        if pos.ndim != 1 or vel.ndim != 1:
            pos, vel = pos.reshape(-1), vel.reshape(-1)
        n = K.prep_command(pos, vel, self.joint_lower, self.joint_upper, self._cpos,
                           self._cvel)
        if n < 0:
            _joint_vector(pos, 'joint positions')          # raises with the reason
            if velocities is not None:
                _joint_vector(vel, 'joint velocities')
            raise ValueError('joint velocities must match the positions (6 or 8 values)')
        self.n_clamped += n
        self._ct = self._k * self.h if stamp is None else float(stamp)
        return n

    def joints(self, t: Optional[float] = None) -> Tuple[np.ndarray, np.ndarray]:
        """Joint angles and rates (8,) at time t (default now) under the held command."""
        t = self.t if t is None else t
        if self._act:
            cmd, _ = self._saturate(self._cpos + self._cvel * (t - self._ct), self._cvel)
            rate = np.clip(self._bw * (cmd - self._xa), -self._rl, self._rl)
            return self._xa.copy(), rate
        return self._saturate(self._cpos + self._cvel * (t - self._ct), self._cvel)

    def _saturate(self, pos, vel):
        """The extrapolated command saturated at the joint limits (rate 0 where saturated)."""
        out = (pos < self.joint_lower) | (pos > self.joint_upper)
        return (np.clip(pos, self.joint_lower, self.joint_upper),
                np.where(out, 0.0, vel))

    # ------------------------------------------------------------ wind
    def _wind_steps(self, n_steps: int):
        """The wind of the next n_steps steps for the kernels, and its on flag."""
        if self.wind is None:
            return _NO_WIND, 0
        return self.wind.at_steps(self._k, max(int(n_steps), 1)), 1

    def wind_ned(self, k: Optional[int] = None) -> np.ndarray:
        """The wind at step k (default: now), world NED [m/s] (zeros in still air)."""
        if self.wind is None:
            return np.zeros(3)
        return self.wind.at_step(self._k if k is None else int(k))

    def air_velocity_body(self) -> np.ndarray:
        """The velocity relative to the air, body FRD [m/s]: V_b - R^T W."""
        v = self._x[3:6].copy()
        if self.wind is None:
            return v
        from .rigid_body import dcm
        return v - dcm(self._x[6:10]).T @ self.wind_ned()

    # ------------------------------------------------------------ stepping
    def step(self, positions=None, velocities=None, stamp: Optional[float] = None
             ) -> Optional[TerminalEvent]:
        """Integrate [t, t + h]; with positions given, first hold that command (see
        set_command). Returns None, or the TerminalEvent that ended the run."""
        if positions is not None:
            self.set_command(positions, velocities, stamp)
        return self.advance(1)

    def advance(self, n_steps: int) -> Optional[TerminalEvent]:
        """Integrate n_steps steps with the held command. Returns None or the TerminalEvent."""
        if self.event is not None:
            raise SimulationTerminated(self.event)
        n_steps = int(n_steps)
        if n_steps <= 0:
            return None
        if self.backend == 'compiled':
            wind, on = self._wind_steps(n_steps)
            done, st = K.run_held(self._x, self._xa, self._k, self.h, n_steps, self._cpos,
                                  self._cvel, self._ct, self._act, self._bw, self._rl, *self._m,
                                  self._dist, self._lim, self._wrench, wind, on)
        else:
            done, st = self._advance_numpy(n_steps, self._k)
        self._k += int(done)
        self._wrench_valid = False
        if st != K.ST_OK:
            return self._terminate(st)
        return None

    def run_schedule(self, cmd_t, cmd_pos, cmd_vel, n_steps: int, record_every: int = 0,
                     interpolation: str = 'hold'):
        """Integrate n_steps following a command table (the closed loop, sweeps, open loop).

        cmd_t (m,) stamps [s] ascending; cmd_pos, cmd_vel (m, 6|8). At each step start t
        the latest row j stamped <= t applies. interpolation 'hold': row j extrapolated by
        its velocity, exactly as repeated :meth:`step` calls with those commands would
        (first order in the command period). 'hermite': the cubic Hermite interpolant
        through rows j and j + 1, evaluated at every RK4 stage (the last row is
        extrapolated), so a table sampled from a smooth joint motion drives the vehicle to
        O(T^3) in the command period T (docs/architecture.md). Rows beyond the limits are
        clamped. Returns (traj, event): traj (rows, 13) holds the state every record_every
        steps starting with the initial one (empty if record_every = 0).
        """
        if interpolation not in ('hold', 'hermite'):
            raise ValueError(f"interpolation = {interpolation!r}; accepted: 'hold', 'hermite'")
        hermite = interpolation == 'hermite'
        if self.event is not None:
            raise SimulationTerminated(self.event)
        cmd_t = np.ascontiguousarray(cmd_t, dtype=float).reshape(-1)
        cp = np.asarray(cmd_pos, dtype=float)
        cv = np.asarray(cmd_vel, dtype=float)
        if cp.ndim != 2 or cp.shape != cv.shape or cp.shape[0] != cmd_t.shape[0] \
                or cp.shape[1] not in (6, 8):
            raise ValueError('cmd_pos and cmd_vel must be (m, 6|8) arrays matching cmd_t (m,)')
        cpc = np.empty((cp.shape[0], 8))
        cv8 = np.empty((cp.shape[0], 8))
        nc = K.prep_table(cmd_t, cp, cv, self.joint_lower, self.joint_upper, cpc, cv8)
        if nc == -1:
            raise ValueError('command table must be finite with 6 or 8 joints')
        if nc == -2:
            raise ValueError('cmd_t must be ascending')
        self.n_clamped += int(nc)
        cv = cv8
        rows = (n_steps // record_every + 1) if record_every > 0 else 1
        traj = np.zeros((rows, STATE_SIZE))
        if self.backend == 'compiled':
            wind, on = self._wind_steps(int(n_steps))
            done, st, nrec = K.run_schedule(self._x, self._xa, self._k, self.h, int(n_steps),
                                            cmd_t, cpc, cv, int(hermite), self._act, self._bw,
                                            self._rl,
                                            *self._m, self._dist, self._lim, int(record_every),
                                            traj, self._wrench, wind, on)
        else:
            done, st, nrec = 0, K.ST_OK, 0
            if record_every > 0:
                traj[0] = self._x
                nrec = 1
            j = 0
            for s in range(int(n_steps)):
                t = (self._k + done) * self.h
                while j + 1 < len(cmd_t) and cmd_t[j + 1] <= t + 1e-9 * self.h:
                    j += 1
                self._cpos[:], self._cvel[:], self._ct = cpc[j], cv[j], cmd_t[j]
                j1 = min(j + 1, len(cmd_t) - 1)
                seg = (cmd_t[j1], cpc[j1], cv[j1]) if hermite and j1 > j else None
                d, st = self._advance_numpy(1, self._k + done, seg)
                if st != K.ST_OK:
                    break
                done += 1
                if record_every > 0 and (s + 1) % record_every == 0:
                    traj[nrec] = self._x
                    nrec += 1
        # leave the last applied command held
        t_end = (self._k + done) * self.h
        j = int(np.searchsorted(cmd_t, t_end + 1e-9 * self.h, side='right')) - 1
        j = max(0, min(j, len(cmd_t) - 1))
        self._cpos[:] = cpc[j]
        self._cvel[:] = cv[j]
        self._ct = float(cmd_t[j])
        self._k += int(done)
        self._wrench_valid = False
        event = self._terminate(st) if st != K.ST_OK else None
        return traj[:nrec], event

    def run_function(self, n_steps: int,
                     joints_fn: Callable[[float], Tuple[np.ndarray, np.ndarray]],
                     ) -> Optional[TerminalEvent]:
        """Integrate n_steps with joints_fn(t) -> (positions, rates) evaluated at every RK4
        stage (a smooth input, no hold). Slower (Python per stage); used to compare with
        solve_ivp on the same ODE. The actuator model is bypassed."""
        if self.event is not None:
            raise SimulationTerminated(self.event)
        h = self.h
        x = self._x
        for s in range(int(n_steps)):
            t = self._k * h
            k1 = self._f(t, x, joints_fn)
            k2 = self._f(t + 0.5 * h, x + 0.5 * h * k1, joints_fn)
            k3 = self._f(t + 0.5 * h, x + 0.5 * h * k2, joints_fn)
            k4 = self._f(t + h, x + h * k3, joints_fn)
            xn = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
            xn[6:10] /= np.linalg.norm(xn[6:10])
            st = K.check_state(xn, self._lim)
            if st != K.ST_OK:
                self._x = x
                return self._terminate(st)
            x = xn
            self._k += 1
        self._x = x
        self._wrench_valid = False
        return None

    def _f(self, t, x, joints_fn):
        jp, jr = joints_fn(t)
        jp = _joint_vector(jp, 'joint positions')
        jr = _joint_vector(jr, 'joint rates')
        return self.rhs(t, x, jp, jr)

    def rhs(self, t: float, x: np.ndarray, jpos: np.ndarray, jrate: np.ndarray) -> np.ndarray:
        """xdot (13,) of the vehicle at state x with joint angles/rates (8,), this backend."""
        if self.backend == 'numpy':
            return rhs_numpy(t, x, (jpos, jrate), self.model, (self._dist[:3], self._dist[3:]))
        xd = np.empty(STATE_SIZE)
        air = np.zeros(4)
        if self.wind is not None:
            air[0:3] = self.wind.at_step(int(round(t / self.h)))
            air[3] = 1.0
        K.rhs(np.ascontiguousarray(x, dtype=float), np.ascontiguousarray(jpos, dtype=float),
              np.ascontiguousarray(jrate, dtype=float), *self._m, self._dist, air, np.empty(18),
              xd)
        return xd

    def _command_at(self, tau, seg=None):
        """The commanded joint angles and rates (8,) at tau, before saturation: the held
        command extrapolated, or (seg = (t1, pos1, vel1)) the cubic Hermite interpolant
        from it to seg (the reference of _kernels._joints_at)."""
        if seg is None or not seg[0] > self._ct:
            return self._cpos + self._cvel * (tau - self._ct), self._cvel
        t1, p1, v1 = seg
        dt = t1 - self._ct
        s = (tau - self._ct) / dt
        h00, h10 = 2 * s**3 - 3 * s**2 + 1, (s**3 - 2 * s**2 + s) * dt
        h01, h11 = 3 * s**2 - 2 * s**3, (s**3 - s**2) * dt
        pos = h00 * self._cpos + h10 * self._cvel + h01 * p1 + h11 * v1
        vel = ((6 * s**2 - 6 * s) / dt * (self._cpos - p1) + (3 * s**2 - 4 * s + 1) * self._cvel
               + (3 * s**2 - 2 * s) * v1)
        return pos, vel

    def _advance_numpy(self, n_steps: int, k0: int, seg=None):
        """Pure-numpy RK4 with the held command from step k0 (reference path); seg: the
        next command point for Hermite interpolation (see _command_at).
        Returns (steps done, status); does not change self._k."""
        h = self.h
        for s in range(n_steps):
            t = (k0 + s) * h
            x, xa = self._x, self._xa

            def jts(tau, xa_):
                cmd, crate = self._saturate(*self._command_at(tau, seg))
                if self._act:
                    rate = np.clip(self._bw * (cmd - xa_), -self._rl, self._rl)
                    return xa_, rate, rate
                return cmd, crate, np.zeros(8)

            def f(tau, x_, xa_):
                jp, jr, ad = jts(tau, xa_)
                return rhs_numpy(tau, x_, (jp, jr), self.model,
                                 (self._dist[:3], self._dist[3:])), ad

            k1, a1 = f(t, x, xa)
            k2, a2 = f(t + h / 2, x + h / 2 * k1, xa + h / 2 * a1)
            k3, a3 = f(t + h / 2, x + h / 2 * k2, xa + h / 2 * a2)
            k4, a4 = f(t + h, x + h * k3, xa + h * a3)
            xn = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            xan = xa + h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
            xn[6:10] /= np.linalg.norm(xn[6:10])
            st = K.check_state(xn, self._lim) if K.HAVE_NUMBA else _check_py(xn, self._lim)
            if st != K.ST_OK:
                return s, st
            self._x, self._xa = xn, xan
        return n_steps, K.ST_OK

    def _terminate(self, st: int) -> TerminalEvent:
        kind = _EVENT_KIND[int(st)]
        x = self._x
        t_fail = self.t + self.h
        if kind == 'ground':
            # linear interpolation of the altitude over the failed step
            xd = self.rhs(self.t, x, *self.joints())
            alt, climb = -x[2], -xd[2]
            floor = self._lim[0]
            dt = (alt - floor) / -climb if climb < 0 else self.h
            t_fail = self.t + min(max(dt, 0.0), self.h)
            msg = f'hit the ground at t = {t_fail:.2f} s (altitude floor {floor:g} m)'
        elif kind == 'nan':
            msg = f'state became non-finite in the step ending at t = {t_fail:.4f} s'
        elif kind == 'speed':
            msg = (f'diverged: speed beyond {self._lim[1]:g} m/s in the step ending at '
                   f't = {t_fail:.4f} s')
        else:
            msg = (f'diverged: body rate beyond {self._lim[2]:g} rad/s in the step ending at '
                   f't = {t_fail:.4f} s')
        self.event = TerminalEvent(kind=kind, t=t_fail, message=msg)
        if self.raise_on_event:
            raise SimulationTerminated(self.event)
        return self.event

    # ------------------------------------------------------------ outputs
    def aero_wrench(self, per_wing: bool = False):
        """Aerodynamic force [N] and moment about the c.g. [N m], body FRD, at (t, state).

        per_wing=True: arrays (2, 3) for (right, left)."""
        jp, jr = self.joints()
        if self.backend == 'numpy':
            return aero_wrench_numpy(self._x[3:6], self._x[10:13], jp, jr, self.model,
                                     per_wing=per_wing)
        out = np.empty(18)
        K.aero_wrench(self.air_velocity_body(), self._x[10:13].copy(), jp, jr, *self._m, out)
        if per_wing:
            return (np.stack([out[6:9], out[12:15]]), np.stack([out[9:12], out[15:18]]))
        return out[0:3].copy(), out[3:6].copy()

    def outputs_along(self, states, joint_pos, joint_rate, steps=None):
        """The aerodynamic wrench and the wingtips along a recorded series, in one call:
        states (m, 13), joint angles and rates (m, 8) as `joints()` gave them there.
        Returns (force (m, 3) [N], moment (m, 3) [N m], both body FRD; tips body (m, 2, 3),
        tips world NED (m, 2, 3) [m]) - what `aero_wrench`, `wingtips_body` and
        `wingtips_world` give at each row. steps (m,): the rows' step indices, for the
        wind (needed when the simulator has wind)."""
        x = np.ascontiguousarray(states, dtype=float).reshape(-1, STATE_SIZE)
        x_air = x
        if self.wind is not None:
            if steps is None:
                raise ValueError('outputs_along: with wind, give the rows\' step indices')
            from .rigid_body import dcm
            x_air = x.copy()
            for i, k in enumerate(steps):
                x_air[i, 3:6] -= dcm(x[i, 6:10]).T @ self.wind.at_step(int(k))
        jp = np.ascontiguousarray(joint_pos, dtype=float).reshape(-1, 8)
        jr = np.ascontiguousarray(joint_rate, dtype=float).reshape(-1, 8)
        if self.backend == 'numpy':
            fm = [aero_wrench_numpy(xi[3:6], xi[10:13], p, r, self.model)
                  for xi, p, r in zip(x, jp, jr)]
            force = np.array([f for f, _ in fm]).reshape(-1, 3)
            moment = np.array([m for _, m in fm]).reshape(-1, 3)
        else:
            out = np.empty((x.shape[0], 18))
            K.aero_wrench_rows(x_air, jp, jr, *self._m, out)
            force, moment = out[:, 0:3].copy(), out[:, 3:6].copy()
        from .rigid_body import dcm
        tips_b = wingtip_positions_body(self.config.vehicle.wing, jp)
        tips_w = x[:, None, 0:3] + np.einsum('mkj,mij->mki', tips_b,
                                              np.array([dcm(q) for q in x[:, 6:10]]))
        return force, moment, tips_b, tips_w

    def wingtips_body(self) -> np.ndarray:
        """Wingtip positions (right, left) in body FRD axes [m], shape (2, 3) (Fig. 10)."""
        jp, _ = self.joints()
        return wingtip_positions_body(self.config.vehicle.wing, jp)

    def wingtips_world(self, body: np.ndarray | None = None) -> np.ndarray:
        """Wingtip positions (right, left) in world NED [m], shape (2, 3); `body`: the
        `wingtips_body()` of this state if already at hand."""
        from .rigid_body import dcm
        if body is None:
            body = self.wingtips_body()
        return self._x[0:3] + body @ dcm(self._x[6:10]).T

    def imu(self) -> ImuReading:
        """IMU reading at (t, state); noise from the injected Generator if configured."""
        F, _ = self.aero_wrench()
        f = (F + self._dist[:3]) / self.config.vehicle.mass_kg
        w = self._x[10:13].copy()
        n = self.imu_noise
        if self.rng is not None and (n.gyro_std_rad_s > 0 or n.accel_std_m_s2 > 0):
            w = w + self.rng.normal(0.0, n.gyro_std_rad_s, 3)
            f = f + self.rng.normal(0.0, n.accel_std_m_s2, 3)
        return ImuReading(angular_velocity=w, specific_force=f, orientation=self._x[6:10].copy())

    def reference_solve_ivp(self, duration_s: float, joints_fn, rtol: float = 1e-11,
                            atol: float = 1e-12, method: str = 'DOP853'):
        """Reference: solve_ivp from the current state over duration_s with joints_fn(t) ->
        (positions, rates) (the same ODE as :meth:`run_function`). Returns the final state
        (quaternion renormalized). Does not change the simulator."""
        from scipy.integrate import solve_ivp

        def f(t, x):
            return self._f(t, x, joints_fn)
        sol = solve_ivp(f, (self.t, self.t + duration_s), self._x.copy(), method=method,
                        rtol=rtol, atol=atol)
        if not sol.success:
            raise RuntimeError(f'solve_ivp failed: {sol.message}')
        x = sol.y[:, -1].copy()
        x[6:10] /= np.linalg.norm(x[6:10])
        return x


def _check_py(x, lim):  # pragma: no cover - only without numba
    return K.check_state(x, lim)
