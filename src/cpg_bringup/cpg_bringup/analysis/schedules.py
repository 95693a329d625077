"""Input schedules of the slow-dynamics experiments: steps and ramps whose lengths are
drawn from an injected, seeded `numpy.random.Generator` (`InputSchedule`). Part of
`slow_dynamics`."""
from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np


@dataclass(frozen=True)
class InputChange:
    """A change of one input from `value_before` to `value_after`.

    A step (duration_s == 0) at t_start, or a linear ramp over [t_start, t_start + duration_s].
    After `t_end` the input is constant: the time from which a second-order free
    response is fitted (`fit_second_order(..., t0=change.t_end)`).
    """

    t_start: float
    value_before: float
    value_after: float
    duration_s: float = 0.0

    def __post_init__(self):
        if not self.duration_s >= 0:
            raise ValueError(f'InputChange.duration_s={self.duration_s!r} must be >= 0')

    @property
    def kind(self) -> str:
        """'step' or 'ramp'."""
        return 'step' if self.duration_s == 0 else 'ramp'

    @property
    def t_end(self) -> float:
        """End of the change [s] (= t_start for a step)."""
        return self.t_start + self.duration_s

    def value(self, t):
        """Input value at t (array); value_before before t_start."""
        t = np.asarray(t, float)
        if self.duration_s == 0:
            return np.where(t < self.t_start, self.value_before, self.value_after)
        s = np.clip((t - self.t_start) / self.duration_s, 0.0, 1.0)
        return self.value_before + s * (self.value_after - self.value_before)

    def to_dict(self) -> dict:
        """JSON-serializable form."""
        return {'kind': self.kind, 't_start': self.t_start, 't_end': self.t_end,
                'duration_s': self.duration_s, 'value_before': self.value_before,
                'value_after': self.value_after}


@dataclass(frozen=True)
class InputSchedule:
    """Piecewise input: `initial` until the first change, then the changes in time order."""

    initial: float
    changes: tuple = ()
    name: str = ''

    def __post_init__(self):
        prev_end = -math.inf
        level = self.initial
        for c in self.changes:
            if c.t_start < prev_end:
                raise ValueError(f'InputSchedule {self.name!r}: change at {c.t_start} s '
                                 f'starts before the previous one ends ({prev_end} s)')
            if not math.isclose(c.value_before, level, rel_tol=1e-12, abs_tol=1e-12):
                raise ValueError(f'InputSchedule {self.name!r}: change at {c.t_start} s starts '
                                 f'from {c.value_before}, but the input is {level} there')
            prev_end = c.t_end
            level = c.value_after

    def value(self, t):
        """Input value at t (scalar or array)."""
        t = np.asarray(t, float)
        v = np.full(t.shape, float(self.initial))
        for c in self.changes:
            m = t >= c.t_start
            v[m] = c.value(t[m])
        return v if v.ndim else float(v)

    @classmethod
    def step(cls, t_change: float, before: float, after: float, name: str = ''):
        """A single step from `before` to `after` at t_change."""
        return cls(before, (InputChange(t_change, before, after, 0.0),), name)

    @classmethod
    def ramp(cls, t_start: float, before: float, after: float, rng: np.random.Generator,
             min_duration_s: float, max_duration_s: float, name: str = ''):
        """A ramp whose length is drawn uniformly in [min, max] from `rng`."""
        d = _draw_duration(rng, min_duration_s, max_duration_s)
        return cls(before, (InputChange(t_start, before, after, d),), name)

    @classmethod
    def random(cls, rng: np.random.Generator, levels, t_first: float, hold_s: float,
               kinds=('step', 'ramp'), ramp_s=(0.2, 2.0), name: str = ''):
        """A sequence of changes through `levels` (levels[0] is the initial value).

        Each change starts `hold_s` after the previous one ended (the first at
        t_first); its kind is drawn from `kinds` and a ramp's length uniformly
        from `ramp_s` = (min, max) [s], both from the injected generator `rng`.
        """
        if not isinstance(rng, np.random.Generator):
            raise TypeError('rng must be a numpy.random.Generator (seeded by the caller)')
        levels = [float(v) for v in levels]
        t = float(t_first)
        changes = []
        for a, b in zip(levels[:-1], levels[1:]):
            kind = kinds[int(rng.integers(len(kinds)))]
            if kind not in ('step', 'ramp'):
                raise ValueError(f"kinds: {kind!r}; expected 'step' or 'ramp'")
            d = 0.0 if kind == 'step' else _draw_duration(rng, *ramp_s)
            changes.append(InputChange(t, a, b, d))
            t = t + d + hold_s
        return cls(levels[0], tuple(changes), name)

    def to_dict(self) -> dict:
        """JSON-serializable form."""
        return {'name': self.name, 'initial': self.initial,
                'changes': [c.to_dict() for c in self.changes]}

    def to_timeline(self, setting: str, deg: bool = False, label: str = '') -> list:
        """The changes as scenario timeline events (config/scenarios format).

        Each change becomes ``{'t', 'label', 'ramp_s', 'set': {setting: value}}``
        (`ramp_s` only for ramps). With deg, values are in rad here and written
        in degrees under ``<setting>_deg``, as the scenario files take angles.
        The initial value belongs in the scenario's `settings`.
        """
        key = f'{setting}_deg' if deg else setting
        out = []
        for c in self.changes:
            v = math.degrees(c.value_after) if deg else c.value_after
            ev = {'t': float(c.t_start), 'label': label or f'{setting} {c.kind}',
                  'set': {key: float(v)}}
            if c.kind == 'ramp':
                ev['ramp_s'] = float(c.duration_s)
            out.append(ev)
        return out


def _draw_duration(rng, lo, hi) -> float:
    if not isinstance(rng, np.random.Generator):
        raise TypeError('rng must be a numpy.random.Generator (seeded by the caller)')
    if not 0 < lo <= hi:
        raise ValueError(f'ramp durations ({lo}, {hi}) must satisfy 0 < min <= max')
    return float(rng.uniform(lo, hi))
