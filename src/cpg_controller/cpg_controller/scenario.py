"""Scenarios: a YAML timeline of flight-mode changes and setpoints for the controller.

A scenario file::

    name: paper_flight
    duration_s: 30.0
    initial_state: {speed_m_s: 5.0, altitude_m: 20.0, pitch_deg: 0.0}
    settings: {frequency_hz: 9.0, k_theta: 2.0, ...}     # applied at t = 0
    command_path: trajectory     # or joint_state (docs/architecture.md); default: the loop's
    timeline:
      - {t: 2.0, label: take off, set: {mode: flapping}}
      - {t: 10.0, label: turn entry, set: {asym_delta_deg: 3.0, hold_frequency: true}}

Each event sets controller settings (names as in `ControllerSettings`, angles as
`<name>_deg`) at time `t`. With `ramp_s`, numeric settings (and the elements of the
vector ones) move linearly from their values at `t` to the new ones over `ramp_s`
seconds; booleans and the mode switch at `t`. An event that starts while another
still ramps applies at its own time; for a setting both move, the later takes over
from the value at its time. `command_path` names the CPG -> simulator path the scenario
is flown on: `trajectory` (a control period's points, Hermite-interpolated, second order
and better) or `joint_state` (per-step commands held and extrapolated, first order in
the CPG step); without it, the default of the tools (`closed_loop.command_path`). The file
is validated when loaded: an unknown setting, an event out of order or outside the
duration is refused with the event named.
"""
from __future__ import annotations

import math
import pathlib
from dataclasses import dataclass, field
from typing import Mapping

import yaml

from .controller import ControllerSettings, to_internal

# The CPG -> simulator command paths a scenario can be flown on (docs/architecture.md).
COMMAND_PATHS = ('trajectory', 'joint_state')


@dataclass(frozen=True)
class Event:
    t: float
    changes: Mapping          # internal field names -> values (rad)
    ramp_s: float = 0.0
    label: str = ''


@dataclass(frozen=True)
class Scenario:
    name: str
    duration_s: float
    initial_state: Mapping
    changes: Mapping          # the scenario's own settings at t = 0 (internal names)
    events: tuple
    command_path: str | None = None
    _caches: dict = field(default_factory=dict, compare=False, repr=False)

    @property
    def settings(self) -> ControllerSettings:
        """The settings at t = 0 over the defaults."""
        return self.settings_at(0.0)

    def settings_at(self, t: float, base: ControllerSettings | None = None
                    ) -> ControllerSettings:
        """The controller settings in force at time t (ramps interpolated), over `base`.

        Events apply in order; an event that starts while an earlier one still ramps applies
        too (for the settings it names it takes over, from their values at its time).
        """
        return self._settings_before(len(self.events), t, base or ControllerSettings())

    def _settings_before(self, upto: int, t: float, base: ControllerSettings
                         ) -> ControllerSettings:
        """The settings at t from the scenario's own and its first `upto` events."""
        events = self.events[:upto]
        started = 0
        while started < len(events) and events[started].t <= t:
            started += 1
        # Events before the first one still ramping are done: their result is cached.
        first = next((i for i in range(started) if events[i].ramp_s > 0.0
                      and t < events[i].t + events[i].ramp_s), started)
        current = self._done(first, base)
        for i in range(first, started):
            event = events[i]
            if event.ramp_s > 0.0 and t < event.t + event.ramp_s:
                w = (t - event.t) / event.ramp_s
                start = self._ramp_start(i, base)
                changes = {}
                for key, value in event.changes.items():
                    old = getattr(start, key)
                    if isinstance(value, float) and not isinstance(old, bool):
                        changes[key] = old + w * (value - old)
                    elif isinstance(value, tuple) and len(value) == len(old):
                        # vectors (the per-beat gains and references) element by element
                        changes[key] = tuple(a + w * (b - a) for a, b in zip(old, value))
                    else:
                        changes[key] = value
                current = current.replace(**changes)
            else:
                current = current.replace(**event.changes)
        return current

    def _cache(self, base: ControllerSettings) -> dict:
        """Settings derived from `base`, kept while the base stays the same (settings are
        validated when built, and the closed loop asks every tick): 'done' by count of
        events applied in full, 'ramp' by event index."""
        cache = self._caches
        if cache.get('base') is not base and cache.get('base') != base:
            cache.clear()
            cache.update(base=base, done={}, ramp={})
        return cache

    def _done(self, n: int, base: ControllerSettings) -> ControllerSettings:
        """The scenario's own settings and its first n events, all applied in full, over
        `base`."""
        done = self._cache(base)['done']
        k = n
        while k > 0 and k not in done:
            k -= 1
        current = done[k] if k in done else base.replace(**self.changes)
        done[k] = current
        for i in range(k, n):          # iteratively: a scenario may have many events
            current = current.replace(**self.events[i].changes)
            done[i + 1] = current
        return current

    def _ramp_start(self, i: int, base: ControllerSettings) -> ControllerSettings:
        """The settings event i ramps from: those of the events before it, at its time."""
        ramp = self._cache(base)['ramp']
        if i not in ramp:
            ramp[i] = self._settings_before(i, self.events[i].t, base)
        return ramp[i]

    def label_at(self, t: float) -> str:
        label = ''
        for event in self.events:
            if t >= event.t and event.label:
                label = event.label
        return label


def scenario_from_mapping(data: Mapping, source: str = '<mapping>') -> Scenario:
    """Build and validate a scenario; errors name the source and the event."""
    if not isinstance(data, Mapping):
        raise ValueError(f'{source}: a scenario is a mapping with name, duration_s, timeline')
    known = {'name', 'duration_s', 'initial_state', 'settings', 'timeline', 'description',
             'command_path'}
    unknown = set(data) - known
    if unknown:
        raise ValueError(f'{source}: unknown keys {sorted(unknown)}; accepted: {sorted(known)}')
    command_path = data.get('command_path')
    if command_path is not None and command_path not in COMMAND_PATHS:
        raise ValueError(f'{source}: command_path = {command_path!r}; accepted: '
                         f'{", ".join(COMMAND_PATHS)}')
    duration = float(data.get('duration_s', 30.0))
    if not (math.isfinite(duration) and duration > 0.0):
        raise ValueError(f'{source}: duration_s = {duration} must be a positive number')
    try:
        initial = to_internal(data.get('settings') or {})
        settings = ControllerSettings().replace(**initial)
    except (ValueError, TypeError) as error:
        raise ValueError(f'{source}: settings: {error}') from None
    events = []
    last_t = 0.0
    current = settings
    for n, raw in enumerate(data.get('timeline') or []):
        where = f'{source}: timeline[{n}]'
        if not isinstance(raw, Mapping) or 't' not in raw or not (
                'set' in raw or 'setpoint' in raw):
            raise ValueError(f'{where}: each event needs t and set (or setpoint)')
        t = float(raw['t'])
        ramp = float(raw.get('ramp_s', 0.0))
        if not (0.0 <= t <= duration) or t < last_t:
            raise ValueError(f'{where}: t = {t} must lie in [{last_t}, {duration}] (in order)')
        if ramp < 0.0 or not math.isfinite(ramp):
            raise ValueError(f'{where}: ramp_s = {ramp} must be >= 0')
        try:
            changes = to_internal(raw.get('set') or {})
            changes.update(setpoint_changes(raw.get('setpoint')))
            current = current.replace(**changes)  # validates the combination
        except (ValueError, TypeError) as error:
            raise ValueError(f'{where} ({raw.get("label", "")}): {error}') from None
        events.append(Event(t=t, changes=changes, ramp_s=ramp, label=str(raw.get('label', ''))))
        last_t = t
    return Scenario(name=str(data.get('name', pathlib.Path(source).stem)), duration_s=duration,
                    initial_state=dict(data.get('initial_state') or {}), changes=initial,
                    events=tuple(events), command_path=command_path)


# A setpoint event's fields (people's names) and the settings they set.
SETPOINT_FIELDS = {'mode': 'mode', 'airspeed_m_s': 'setpoint_airspeed',
                   'climb_rate_m_s': 'setpoint_climb_rate',
                   'turn_rate_deg_s': 'setpoint_turn_rate'}


def setpoint_changes(values) -> dict:
    """Settings of a `setpoint:` event ({mode, airspeed_m_s, climb_rate_m_s,
    turn_rate_deg_s}, ENU turn rate: positive left); fields not named keep their value,
    and the event turns setpoint control on."""
    if values is None:
        return {}
    if not isinstance(values, Mapping):
        raise ValueError('setpoint: a mapping of ' + ', '.join(SETPOINT_FIELDS))
    unknown = set(values) - set(SETPOINT_FIELDS)
    if unknown:
        raise ValueError(f'setpoint: unknown fields {sorted(unknown)}; accepted: '
                         f'{", ".join(SETPOINT_FIELDS)}')
    out = {'setpoint_control': True}
    for key, value in values.items():
        if key == 'mode':
            out['mode'] = str(value)
        elif key == 'turn_rate_deg_s':
            out['setpoint_turn_rate'] = math.radians(float(value))
        else:
            out[SETPOINT_FIELDS[key]] = float(value)
    return out


def load_scenario(path) -> Scenario:
    """Load a scenario YAML file; a missing or invalid file raises ValueError with the path."""
    path = pathlib.Path(path)
    if not path.is_file():
        raise ValueError(f'scenario file {path} does not exist; scenarios are in config/scenarios/')
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as error:
        raise ValueError(f'{path}: not valid YAML: {error}') from None
    return scenario_from_mapping(data, str(path))
