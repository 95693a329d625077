"""What the world and the sensors do to a flight: wind and sensor models together (pure).

`Disturbances()` (the default) is still air and perfect sensors: a loop or node given it
flies exactly, bit for bit, as one given none.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Mapping

from .sensors import CHANNELS, ChannelNoise, SensorParams
from .wind import Gust, TURBULENCE_W20_M_S, WindParams

__all__ = ['Disturbances', 'disturbances_from_parameters', 'wind_params_from',
           'sensor_params_from', 'WIND_NAMES', 'SENSOR_NAMES', 'DEFAULTS']

# The sensor model's channels: (parameter unit, what) (cpg_flight_sim.sensors).
SENSOR_UNITS = {'position': ('m', 'odom position (world)'),
                'velocity': ('m_s', 'odom linear velocity (body)'),
                'attitude': ('rad', 'odom/imu orientation (a rotation about body axes)'),
                'gyro': ('rad_s', 'imu angular velocity and odom angular twist (body)'),
                'accel': ('m_s2', 'imu linear acceleration (specific force, body)')}
SENSOR_TERMS = (('white', 'white_std', 'white noise std per sample'),
                ('bias', 'bias_std', 'std of the constant bias drawn at reset'),
                ('walk', 'walk_std_per_sqrt_s', 'bias random walk std growth per sqrt(s)'))
WIND_NAMES = ('wind_steady_enu_m_s', 'wind_turbulence', 'wind_turbulence_w20_m_s',
              'wind_turbulence_airspeed_m_s', 'wind_turbulence_altitude_m',
              'wind_turbulence_heading_deg', 'wind_seed', 'wind_gusts')


def sensor_param_name(channel: str, term: str) -> str:
    """The simulator node's parameter of a channel's term ('white', 'bias', 'walk')."""
    unit = SENSOR_UNITS[channel][0]
    return f'sensor_{channel}_{term}_{unit}' + ('_per_sqrt_s' if term == 'walk' else '')


SENSOR_NAMES = tuple(sensor_param_name(c, t) for c in CHANNELS for t, _, _ in SENSOR_TERMS) + \
    ('sensor_delay_s', 'sensor_seed')
# The node's defaults (everything off), for parameter files that name only some.
DEFAULTS = dict({n: 0.0 for n in SENSOR_NAMES}, sensor_seed=0,
                wind_steady_enu_m_s=[0.0, 0.0, 0.0], wind_turbulence='none',
                wind_turbulence_w20_m_s=0.0, wind_turbulence_airspeed_m_s=5.0,
                wind_turbulence_altitude_m=50.0, wind_turbulence_heading_deg=0.0, wind_seed=0,
                wind_gusts=[0.0])


@dataclass(frozen=True)
class Disturbances:
    """wind: WindParams (the simulator's); sensors: SensorParams (odom/imu)."""

    wind: WindParams = field(default_factory=WindParams)
    sensors: SensorParams = field(default_factory=SensorParams)

    @property
    def enabled(self) -> bool:
        return self.wind.enabled or self.sensors.enabled

    @classmethod
    def from_parameters(cls, values: Mapping) -> 'Disturbances':
        """From flight_sim node parameters (names as the node declares them; missing ones
        take the node's defaults): what `config/flight_sim.yaml` makes the node fly."""
        vals = dict(DEFAULTS)
        vals.update({k: v for k, v in values.items() if k in DEFAULTS})
        return cls(wind=wind_params_from(vals), sensors=sensor_params_from(vals))


def disturbances_from_parameters(values: Mapping) -> Disturbances:
    """See Disturbances.from_parameters."""
    return Disturbances.from_parameters(values)


def wind_params_from(vals) -> WindParams:
    """WindParams of the node's parameter values (ENU and degrees at the edge, NED and
    radians inside). ValueError with the parameter's name and the reason."""
    e, n, u = (float(a) for a in vals['wind_steady_enu_m_s']) \
        if len(vals['wind_steady_enu_m_s']) == 3 else (math.nan,) * 3
    if not all(math.isfinite(a) for a in (e, n, u)):
        raise ValueError(f"wind_steady_enu_m_s = {list(vals['wind_steady_enu_m_s'])}: 3 "
                         'finite numbers (east, north, up) [m/s]')
    g = [float(a) for a in vals['wind_gusts']]
    gusts = []
    if g != [0.0]:
        if len(g) % 5 != 0 or not g:
            raise ValueError(f'wind_gusts: 5 numbers per gust (start_s, duration_s, east, '
                             f'north, up), got {len(g)} numbers; [0.0] = none')
        for i in range(0, len(g), 5):
            t0, T, ge, gn, gu = g[i:i + 5]
            try:
                gusts.append(Gust(t0, T, (gn, ge, -gu)))
            except ValueError as exc:
                raise ValueError(f'wind_gusts[{i // 5}]: {exc}') from None
    if vals['wind_turbulence'] not in TURBULENCE_W20_M_S:
        raise ValueError(f"wind_turbulence = {vals['wind_turbulence']!r}; accepted: "
                         f"{', '.join(TURBULENCE_W20_M_S)}")
    try:
        return WindParams(steady_ned_m_s=(n, e, -u), turbulence=vals['wind_turbulence'],
                          w20_m_s=float(vals['wind_turbulence_w20_m_s']),
                          airspeed_m_s=float(vals['wind_turbulence_airspeed_m_s']),
                          altitude_m=float(vals['wind_turbulence_altitude_m']),
                          heading_rad=math.radians(float(vals['wind_turbulence_heading_deg'])),
                          seed=int(vals['wind_seed']), gusts=tuple(gusts))
    except ValueError as exc:
        raise ValueError(f'wind: {exc}') from None


def sensor_params_from(vals) -> SensorParams:
    """SensorParams of the node's parameter values; ValueError with the reason."""
    kw = {c: ChannelNoise(**{f: float(vals[sensor_param_name(c, t)])
                             for t, f, _ in SENSOR_TERMS}) for c in CHANNELS}
    try:
        return SensorParams(delay_s=float(vals['sensor_delay_s']),
                            seed=int(vals['sensor_seed']), **kw)
    except ValueError as exc:
        raise ValueError(f'sensor model: {exc}') from None
