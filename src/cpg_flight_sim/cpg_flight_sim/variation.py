"""Vehicle variation: the vehicle's mass, inertia, wing size, root offset and aerodynamic
coefficients scaled by given or sampled factors (pure; no rclpy).

A factor of 1.0 leaves its quantity unchanged (and `apply` with every factor 1.0 returns
the config itself). Sampled factors are uniform in [1 - s, 1 + s] per factor, drawn in the
order of FACTORS from an injected numpy Generator (one draw per factor, whichever are
varied, so a study that varies fewer factors keeps the others' numbers).

Factors (all dimensionless):

* ``mass``: m. ``inertia``: every entry of I_b (its shape kept).
* ``span``: R (the wing's length; the element layout scales with it).
* ``chord``: the mean chord c (the chord law's shape kept).
* ``root_offset``: d (the wing root's position from the c.g.).
* ``lift``: Dickinson's C_L offset and amplitude (Eq. 6) together, ``drag``: C_D's,
  ``pitch_moment``: c_m0 (Eq. 13).
"""

from __future__ import annotations

from dataclasses import replace
import math
from typing import Mapping, Optional

import numpy as np

from .params import VehicleConfig

__all__ = ['FACTORS', 'apply_factors', 'sample_factors']

FACTORS = ('mass', 'inertia', 'span', 'chord', 'root_offset', 'lift', 'drag', 'pitch_moment')


def _check(factors: Mapping[str, float]) -> dict:
    out = {}
    for k, v in factors.items():
        if k not in FACTORS:
            raise ValueError(f'unknown variation factor {k!r}; accepted: {", ".join(FACTORS)}')
        v = float(v)
        if not (math.isfinite(v) and 0.2 <= v <= 5.0):
            raise ValueError(f'variation factor {k} = {v}: within [0.2, 5]')
        out[k] = v
    return out


def apply_factors(cfg: VehicleConfig, factors: Mapping[str, float]) -> VehicleConfig:
    """cfg with its quantities scaled by factors (name -> factor; missing names: 1.0)."""
    f = _check(factors)
    if all(v == 1.0 for v in f.values()):
        return cfg
    g = lambda k: f.get(k, 1.0)  # noqa: E731
    vp = cfg.vehicle
    wing = replace(vp.wing, span_m=vp.wing.span_m * g('span'),
                   chord_m=vp.wing.chord_m * g('chord'),
                   root_offset_m=tuple(v * g('root_offset') for v in vp.wing.root_offset_m),
                   fold_joint_radius_m=vp.wing.fold_joint_radius_m * g('span'))
    dk = vp.aero.dickinson
    dk = replace(dk, cl_offset=dk.cl_offset * g('lift'), cl_amplitude=dk.cl_amplitude * g('lift'),
                 cd_offset=dk.cd_offset * g('drag'), cd_amplitude=dk.cd_amplitude * g('drag'))
    aero = replace(vp.aero, dickinson=dk, c_m0=vp.aero.c_m0 * g('pitch_moment'))
    inertia = tuple(tuple(v * g('inertia') for v in row) for row in vp.inertia_kg_m2)
    vp = replace(vp, mass_kg=vp.mass_kg * g('mass'), inertia_kg_m2=inertia, wing=wing,
                 aero=aero)
    return cfg.replace(vehicle=vp)


def sample_factors(rng: np.random.Generator, spread: float,
                   names: Optional[tuple] = None) -> dict:
    """Factors uniform in [1 - spread, 1 + spread] for `names` (default: all), 1.0 for the
    others; one draw per factor of FACTORS in order."""
    if not (math.isfinite(spread) and 0.0 <= spread < 0.8):
        raise ValueError(f'variation spread = {spread}: within [0, 0.8)')
    names = FACTORS if names is None else tuple(names)
    _check({n: 1.0 for n in names})
    u = rng.uniform(-1.0, 1.0, len(FACTORS))
    return {n: (1.0 + spread * float(u[i])) if n in names else 1.0
            for i, n in enumerate(FACTORS)}
