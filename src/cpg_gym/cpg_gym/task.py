"""The flight task of CpgFlight-v0: setpoints, observation, reward, termination.

One `FlightTask` is one vehicle's episode over a `LoopAdapter`; the single environment
holds one, the vector environment N. docs/gym.md describes every quantity; units are SI,
angles in rad, the body axes FRD and the world NED as in every core, except the turn rate,
which follows the `flight_setpoint` contract (REP-103: positive is a left turn, counter-
clockwise seen from above).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from .loop_adapter import (N_CORRECTIONS, LoopAdapter, WarmStart, default_config_dir,
                           state_with_perturbation, warm_start)

ACTION_PERIODS = ('control', 'wingbeat')
OBSERVATION_NAMES = (
    'u', 'v', 'w',                        # body velocity FRD [m/s]
    'roll', 'pitch',                      # [rad]
    'p', 'q', 'r',                        # body rates FRD [rad/s]
    'climb_rate',                         # up [m/s]
    'cpg_phase_sin', 'cpg_phase_cos',     # right flap oscillator's phase
    'setpoint_airspeed', 'setpoint_climb_rate', 'setpoint_turn_rate',
    'beat_airspeed', 'beat_climb_rate', 'beat_turn_rate',   # means over the last wingbeat
    'prev_frequency', 'prev_delta0', 'prev_asym', 'prev_lead_lag_diff',
    'prev_lead_lag_phase_diff',           # the previous action, in [-1, 1]
)
N_OBS = len(OBSERVATION_NAMES)
OBS_LIMIT = 1.0e6                         # observations are clipped to +-this (finite)


@dataclass(frozen=True)
class FlightTaskConfig:
    """Everything an episode depends on. SI units, angles in rad, rates in rad/s.

    Keyword arguments of `gymnasium.make('CpgFlight-v0', ...)` are these fields.
    """

    # The flight every episode starts from: a scenario flown for warmup_s (whole beats),
    # its settings at that time then held. Default: the choreographed main flight's
    # straight per-beat feedback flight just before its turn (synchronized offset ramp
    # on): a policy learns on fixed per-beat gains, not on the setpoint tracker.
    scenario: str = 'paper_flight_choreographed'
    warmup_s: float = 9.9
    config_dir: str | None = None
    # One action per control period (10 ms) or per wingbeat (the ticks of one beat).
    action_period: str = 'control'
    episode_s: float = 10.0
    # Physical size of an action of 1: frequency [Hz], Delta_0, Eq. 20 delta, lead-lag
    # amplitude difference, half the wings' Delta_32 difference [rad].
    correction_bounds: tuple = (0.5, math.radians(5.0), math.radians(5.0),
                                math.radians(5.0), math.radians(10.0))
    # The setpoint envelope (issue 15's minimum envelope) and how long a setpoint holds.
    airspeed_range_m_s: tuple = (5.3, 6.0)
    climb_rate_range_m_s: tuple = (-0.3, 0.6)
    turn_rate_range_rad_s: tuple = (-math.pi / 2.0, math.pi / 2.0)
    setpoint_hold_s: tuple = (2.0, 5.0)
    fixed_setpoint: tuple | None = None   # (airspeed, climb rate, turn rate): no changes
    # Start: the warm state, uniformly perturbed by up to these, at a random beat phase.
    initial_velocity_m_s: float = 0.2
    initial_attitude_rad: float = math.radians(3.0)
    initial_rate_rad_s: float = 0.2
    randomize_phase: bool = True
    initial_altitude_m: float = 100.0
    # Reward: tracking score per second, each term exp(-(error / tolerance)^2).
    tolerance_airspeed_m_s: float = 0.3
    tolerance_climb_rate_m_s: float = 0.3
    tolerance_turn_rate_rad_s: float = 0.25
    action_rate_weight: float = 0.1
    termination_penalty: float = 1.0
    # Termination: tumble beyond these (besides ground contact, divergence, non-finite).
    tumble_roll_rad: float = math.radians(90.0)
    tumble_pitch_rad: float = math.radians(80.0)
    # Not available yet (the simulator has no wind or turbulence model, and the vehicle
    # is built once per warm start): only 0 is accepted.
    turbulence_intensity: float = 0.0
    vehicle_variation: float = 0.0

    def __post_init__(self):
        if self.action_period not in ACTION_PERIODS:
            raise ValueError(f'action_period = {self.action_period!r}; accepted: '
                             f'{", ".join(ACTION_PERIODS)}')
        if len(self.correction_bounds) != N_CORRECTIONS or not all(
                math.isfinite(b) and b > 0.0 for b in self.correction_bounds):
            raise ValueError(f'correction_bounds: {N_CORRECTIONS} positive numbers (frequency '
                             f'[Hz], delta0, asym, lead_lag_diff, lead_lag_phase_diff [rad])')
        for name in ('airspeed_range_m_s', 'climb_rate_range_m_s', 'turn_rate_range_rad_s',
                     'setpoint_hold_s'):
            lo, hi = getattr(self, name)
            if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
                raise ValueError(f'{name} = {getattr(self, name)}: (low, high), low <= high')
        if self.setpoint_hold_s[0] <= 0.0:
            raise ValueError(f'setpoint_hold_s = {self.setpoint_hold_s}: must be > 0')
        if self.fixed_setpoint is not None and len(self.fixed_setpoint) != 3:
            raise ValueError('fixed_setpoint: (airspeed [m/s], climb rate [m/s], turn rate '
                             '[rad/s, positive left]) or None')
        positive = ('warmup_s', 'episode_s', 'tolerance_airspeed_m_s',
                    'tolerance_climb_rate_m_s', 'tolerance_turn_rate_rad_s',
                    'tumble_roll_rad', 'tumble_pitch_rad', 'initial_altitude_m')
        for name in positive:
            if not getattr(self, name) > 0.0:
                raise ValueError(f'{name} = {getattr(self, name)}: must be > 0')
        for name in ('initial_velocity_m_s', 'initial_attitude_rad', 'initial_rate_rad_s',
                     'action_rate_weight', 'termination_penalty'):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f'{name} = {getattr(self, name)}: must be >= 0')
        for name in ('turbulence_intensity', 'vehicle_variation'):
            if getattr(self, name) != 0.0:
                raise ValueError(f'{name} = {getattr(self, name)}: not available yet (the '
                                 'simulator has no wind model and the vehicle is fixed per '
                                 'warm start); only 0 is accepted, docs/gym.md')

    @classmethod
    def from_kwargs(cls, **kwargs) -> 'FlightTaskConfig':
        names = {f.name for f in fields(cls)}
        unknown = set(kwargs) - names
        if unknown:
            raise TypeError(f'CpgFlight-v0: unknown options {sorted(unknown)}; accepted: '
                            f'{sorted(names)}')
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in kwargs.items()})

    def warm(self) -> WarmStart:
        cdir = self.config_dir or str(default_config_dir())
        return warm_start(cdir, self.scenario, float(self.warmup_s))


def turn_rate_left(euler, rates_frd) -> float:
    """Heading rate, positive left (REP-103) [rad/s]: -(q sin(phi) + r cos(phi)) / cos(theta)."""
    phi, theta = euler[0], euler[1]
    return -float((rates_frd[1] * math.sin(phi) + rates_frd[2] * math.cos(phi))
                  / math.cos(theta))


class FlightTask:
    """One vehicle's episode: setpoint process, stepping, observation, reward, termination.

    Args:
        config: the task.
        warm: the warm start (shared between vehicles of one configuration).
    """

    def __init__(self, config: FlightTaskConfig, warm: WarmStart | None = None):
        self.config = config
        self.warm = warm or config.warm()
        self.adapter = LoopAdapter(self.warm)
        self.bounds = np.asarray(config.correction_bounds, dtype=float)
        self.ticks_per_beat = self.warm.ticks_per_beat
        self.ticks_per_step = 1 if config.action_period == 'control' else self.ticks_per_beat
        self.dt = self.warm.control_period_s
        self.max_ticks = int(round(config.episode_s / self.dt))
        self.rng: np.random.Generator | None = None
        self.prev_action = np.zeros(N_CORRECTIONS)
        self.ended = True

    # -- episode ---------------------------------------------------------------------------
    def reset(self, rng: np.random.Generator, setpoint=None) -> np.ndarray:
        """A new episode drawn from rng (and `setpoint` (3,) held throughout if given)."""
        c = self.config
        self.rng = rng
        dv = rng.uniform(-1.0, 1.0, 3) * c.initial_velocity_m_s
        de = rng.uniform(-1.0, 1.0, 3) * c.initial_attitude_rad
        de[2] = rng.uniform(-math.pi, math.pi)          # heading: any
        dw = rng.uniform(-1.0, 1.0, 3) * c.initial_rate_rad_s
        x0 = state_with_perturbation(self.warm.state, dv, de, dw, c.initial_altitude_m)
        self.adapter.restore(x0)
        self.adapter.set_correction(np.zeros(N_CORRECTIONS))
        self.fixed = setpoint if setpoint is not None else c.fixed_setpoint
        self.setpoint = self._draw_setpoint()
        self.next_change_tick = self._draw_hold()
        self.prev_action = np.zeros(N_CORRECTIONS)
        self.ended = False
        self.termination = ''
        # A random beat phase: up to a beat's ticks flown by the controller alone first.
        lead_in = int(rng.integers(0, self.ticks_per_beat)) if c.randomize_phase else 0
        self.samples = []
        for _ in range(lead_in):
            self.adapter.loop.step_tick()
            if self.adapter.event_message is not None:
                raise RuntimeError(f'the lead-in flight ended ({self.adapter.event_message})')
        self.start_tick = self.adapter.loop.tick
        self.ticks = 0
        self.event = None
        self._sample(self.adapter.sim_state)
        return self.observation()

    def _draw_setpoint(self) -> np.ndarray:
        if self.fixed is not None:
            return np.asarray(self.fixed, dtype=float)
        c = self.config
        return np.array([self.rng.uniform(*c.airspeed_range_m_s),
                         self.rng.uniform(*c.climb_rate_range_m_s),
                         self.rng.uniform(*c.turn_rate_range_rad_s)])

    def _draw_hold(self) -> int:
        return int(round(self.rng.uniform(*self.config.setpoint_hold_s) / self.dt))

    def action_to_correction(self, action) -> np.ndarray:
        """[-1, 1]^5 -> SI corrections (clipped to the box first)."""
        a = np.clip(np.asarray(action, dtype=float).reshape(N_CORRECTIONS), -1.0, 1.0)
        return a * self.bounds

    def begin_step(self, action) -> None:
        """Set the action's corrections before the loop advances."""
        a = np.clip(np.asarray(action, dtype=float).reshape(N_CORRECTIONS), -1.0, 1.0)
        self.action = a
        self.adapter.set_correction(a * self.bounds)
        self.step_ticks = 0

    def on_tick(self, state: np.ndarray, event: str | None = None) -> bool:
        """After one tick, the simulator's state and terminal event (None: flying):
        sample, check termination; True ends the step."""
        self.ticks += 1
        self.step_ticks += 1
        self.event = event
        self._sample(state)
        if self.ticks >= self.next_change_tick and self.fixed is None:
            self.setpoint = self._draw_setpoint()
            self.next_change_tick = self.ticks + self._draw_hold()
        reason = self._termination()
        if reason:
            self.termination = reason
            return True
        return self.step_ticks >= self.ticks_per_step

    def end_step(self):
        """(observation, reward, terminated, truncated, info) of the step just flown."""
        c = self.config
        terminated = bool(self.termination)
        truncated = not terminated and self.ticks >= self.max_ticks
        errors = self.beat_means() - self.setpoint
        tol = np.array([c.tolerance_airspeed_m_s, c.tolerance_climb_rate_m_s,
                        c.tolerance_turn_rate_rad_s])
        score = float(np.mean(np.exp(-(errors / tol) ** 2))) if not terminated else 0.0
        rate = float(np.mean((self.action - self.prev_action) ** 2))
        reward = self.step_ticks * self.dt * (score - c.action_rate_weight * rate)
        if terminated:
            reward -= c.termination_penalty
        self.prev_action = self.action
        self.ended = terminated or truncated
        info = {'t': self.ticks * self.dt, 'setpoint': self.setpoint.copy(),
                'errors': errors, 'termination': self.termination}
        return self.observation(), float(reward), terminated, truncated, info

    # -- measurements ------------------------------------------------------------------------
    def _sample(self, state: np.ndarray) -> None:
        vs = self.adapter.body_state(state)
        v = vs.velocity_frd_m_s
        self.vs = vs
        self.samples.append((float(np.linalg.norm(v)), vs.climb_rate_m_s,
                             turn_rate_left(vs.euler_rad, vs.rates_frd_rad_s)))
        if len(self.samples) > self.ticks_per_beat:
            del self.samples[0]

    def beat_means(self) -> np.ndarray:
        """Airspeed, climb rate, turn rate (left) averaged over the last wingbeat's ticks."""
        return np.mean(np.array(self.samples), axis=0)

    def _termination(self) -> str:
        if self.event is not None:
            return self.event
        vs = self.vs
        if not vs.is_finite():
            return 'non-finite state'
        roll, pitch = vs.euler_rad[0], vs.euler_rad[1]
        if abs(roll) > self.config.tumble_roll_rad:
            return f'tumble: roll {math.degrees(roll):.1f} deg'
        if abs(pitch) > self.config.tumble_pitch_rad:
            return f'tumble: pitch {math.degrees(pitch):.1f} deg'
        if -vs.position_ned_m[2] <= 0.0:
            return 'ground'
        return ''

    def observation(self) -> np.ndarray:
        vs = self.vs
        phase = self.adapter.cpg_phase()
        obs = np.concatenate([
            vs.velocity_frd_m_s, vs.euler_rad[:2], vs.rates_frd_rad_s, [vs.climb_rate_m_s],
            [math.sin(phase), math.cos(phase)], self.setpoint, self.beat_means(),
            self.prev_action])
        obs = np.nan_to_num(obs, nan=0.0, posinf=OBS_LIMIT, neginf=-OBS_LIMIT)
        return np.clip(obs, -OBS_LIMIT, OBS_LIMIT).astype(np.float32)
