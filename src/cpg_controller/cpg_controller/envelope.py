"""The flight envelope: periodic orbits on a setpoint grid, each with its per-beat gain.

A setpoint s = (airspeed V [m/s], climb rate h [m/s] up, turn rate r [rad/s], world ENU:
positive is counter-clockwise seen from above, a left turn, REP-103). For every grid
point (V_i, h_j, |r|_k) the envelope holds the wingbeat map's periodic orbit with
constant per-beat corrections (cpg_bringup.gains.envelope computes them):

* c* (5): the corrections of the orbit (dDelta_0, d_asym, d_rho_ll, dDelta_32, d_rho_flap)
  [rad], over the design settings `design` (the CPG's amplitudes, biases, offsets);
* y*(phase) (n_phase x 8): the body state (u, v, w, roll, pitch, p, q, r) along the orbit
  at flap phases around the section, so the section tick may fall anywhere near it;
* K (5 x 13): the per-beat LQR gain on (y - y*, c_{n-1} - c*) at the section;
* the largest body-feedback Floquet multiplier |mu| (stable when < 1);
* M (5 x 3): the sweep feedforward, the corrections that fly a steady motion of the
  setpoint through the table (per m/s/s of airspeed and of climb rate, per rad/s/s of
  |turn rate|) [rad s^2/m, rad s^2/rad]; zeros in a table without it.

Orbits are stored for right turns (NED heading rate >= 0, ENU r <= 0); a left turn is the
mirror image: v, roll, p, r and the lateral corrections (d_asym, d_rho_ll, dDelta_32)
change sign. The left-right symmetry of the vehicle and the CPG makes this exact (the
design checks it on one orbit).

The setpoints the vehicle can hold are the union of the grid cells whose eight corners
are all valid orbits; inside, references and gains are interpolated trilinearly (gain
scheduling). `clamp` returns the nearest held setpoint (scaled by `scale`).
"""
from __future__ import annotations

import dataclasses
import json
import math
import pathlib

import numpy as np

# The per-beat correction channels (controller.BEAT_CHANNEL_NAMES).
CHANNELS = 5
STATES = 8
LATERAL_STATES = (1, 3, 5, 7)       # v, roll, p, r
LATERAL_CHANNELS = (1, 2, 3)        # d_asym, d_rho_ll, dDelta_32
AXES = ('airspeed_m_s', 'climb_rate_m_s', 'turn_rate_rad_s')

_MIRROR_Y = np.ones(STATES)
_MIRROR_Y[list(LATERAL_STATES)] = -1.0
_MIRROR_C = np.ones(CHANNELS)
_MIRROR_C[list(LATERAL_CHANNELS)] = -1.0
_MIRROR_XI = np.concatenate([_MIRROR_Y, _MIRROR_C])


@dataclasses.dataclass(frozen=True)
class Reference:
    """What the controller flies at one setpoint: c*, y* along the phases, K."""

    c_ref: np.ndarray          # (5,)
    y_ref: np.ndarray          # (n_phase, 8)
    gain: np.ndarray           # (5, 13)
    phases: np.ndarray         # (n_phase,) flap phase offsets from the section [rad]
    # (5, 3) sweep feedforward: corrections [rad] per rate of the setpoint (airspeed
    # [m/s^2], climb rate [m/s^2], turn rate ENU [rad/s^2]).
    feedforward: np.ndarray | None = None

    def state_at(self, phase_offset: float) -> np.ndarray:
        """y* at a flap phase `phase_offset` [rad] from the section (linear in phase)."""
        p = self.phases
        x = float(np.clip(phase_offset, p[0], p[-1]))
        return np.array([np.interp(x, p, self.y_ref[:, i]) for i in range(STATES)])


class Envelope:
    """The table (module doc). Build with `load`, or from arrays (the design's output).

    Args:
        airspeed, climb, turn: grid axes (turn: |NED heading rate| >= 0, from 0) [m/s, rad/s].
        valid: (nV, nh, nr) bool, the orbit exists and its per-beat loop is stable.
        c_ref (..., 5), y_ref (..., n_phase, 8), gain (..., 5, 13), mu (...): per point.
        feedforward (..., 5, 3): the sweep feedforward per point (None: zeros).
        phases: (n_phase,) offsets of y_ref's samples from the section [rad].
        section_phase: the right flap oscillator's phase at the section [rad].
        design: the controller settings the orbits were computed with (people's names).
    """

    def __init__(self, airspeed, climb, turn, valid, c_ref, y_ref, gain, mu, phases,
                 section_phase: float, design: dict, meta: dict | None = None,
                 feedforward=None):
        self.axes = tuple(np.asarray(a, float) for a in (airspeed, climb, turn))
        for name, a in zip(AXES, self.axes):
            if a.ndim != 1 or a.size < 2 or np.any(np.diff(a) <= 0):
                raise ValueError(f'envelope axis {name}: at least 2 ascending values')
        if self.axes[2][0] != 0.0:
            raise ValueError('envelope turn axis must start at 0 (left turns are mirrored)')
        shape = tuple(a.size for a in self.axes)
        self.valid = np.asarray(valid, bool).reshape(shape)
        self.c_ref = np.asarray(c_ref, float).reshape(shape + (CHANNELS,))
        self.phases = np.asarray(phases, float)
        self.y_ref = np.asarray(y_ref, float).reshape(shape + (self.phases.size, STATES))
        self.gain = np.asarray(gain, float).reshape(shape + (CHANNELS, STATES + CHANNELS))
        self.mu = np.asarray(mu, float).reshape(shape)
        self.feedforward = (np.zeros(shape + (CHANNELS, 3)) if feedforward is None else
                            np.asarray(feedforward, float).reshape(shape + (CHANNELS, 3)))
        self.section_phase = float(section_phase)
        self.design = dict(design)
        self.meta = dict(meta or {})
        # A cell (i, j, k) is held when its 8 corners are valid.
        v = self.valid
        self.cells = (v[:-1, :-1, :-1] & v[1:, :-1, :-1] & v[:-1, 1:, :-1] & v[:-1, :-1, 1:]
                      & v[1:, 1:, :-1] & v[1:, :-1, 1:] & v[:-1, 1:, 1:] & v[1:, 1:, 1:])
        self._cell_index = np.argwhere(self.cells)
        # Scale for "nearest": 1 m/s of airspeed ~ 1 m/s of climb ~ 50 deg/s of turn.
        self.scale = np.array([1.0, 1.0, math.radians(50.0)])

    # -- what the envelope holds ---------------------------------------------------------
    def _ned(self, s) -> np.ndarray:
        """(V, h, |r_ned|) and the side (+1 right, -1 left) of an ENU setpoint."""
        v, h, r = (float(x) for x in s)
        return np.array([v, h, abs(r)]), (-1.0 if r > 0.0 else 1.0)

    def contains(self, s) -> bool:
        """Whether the setpoint (V, h, r_enu) lies in a held cell."""
        p, _ = self._ned(s)
        return self._cell_of(p) is not None

    def _cell_of(self, p):
        """A held cell containing p (on a face shared by two cells, either held one: the
        interpolation on the face uses the face's corners only), or None."""
        options = []
        for a, x in zip(self.axes, p):
            if x < a[0] - 1e-12 or x > a[-1] + 1e-12:
                return None
            i = int(min(max(np.searchsorted(a, x, side='right') - 1, 0), a.size - 2))
            near = {i}
            if i > 0 and abs(x - a[i]) <= 1e-12:
                near.add(i - 1)
            if i + 1 < a.size - 1 and abs(x - a[i + 1]) <= 1e-12:
                near.add(i + 1)
            options.append(sorted(near))
        for i in options[0]:
            for j in options[1]:
                for k in options[2]:
                    if self.cells[i, j, k]:
                        return (i, j, k)
        return None

    def clamp(self, s) -> tuple[np.ndarray, bool]:
        """The held setpoint nearest to s (scaled distance), and whether s was moved."""
        p, side = self._ned(s)
        if self._cell_of(p) is not None:
            return np.array([p[0], p[1], -side * p[2]]), False
        if self._cell_index.size == 0:
            raise ValueError('the envelope holds no setpoint')
        lo = np.array([[self.axes[d][c[d]] for d in range(3)] for c in self._cell_index])
        hi = np.array([[self.axes[d][c[d] + 1] for d in range(3)] for c in self._cell_index])
        q = np.clip(p, lo, hi)
        best = q[np.argmin(np.sum(((q - p) / self.scale) ** 2, axis=1))]
        return np.array([best[0], best[1], -side * best[2]]), True

    def bounds(self) -> dict:
        """Per axis, the range every held cell spans (airspeed, climb, |turn rate|)."""
        if self._cell_index.size == 0:
            return {}
        out = {}
        for d, name in enumerate(AXES):
            a = self.axes[d]
            out[name] = (float(a[self._cell_index[:, d].min()]),
                         float(a[self._cell_index[:, d].max() + 1]))
        return out

    def box(self) -> dict:
        """The largest axis-aligned box of grid values held in full: {axis: (lo, hi)}, the
        turn range symmetric (+-). Setpoints inside it are held in every combination."""
        nv, nh, nr = self.cells.shape
        best, best_vol = None, -1.0
        for i0 in range(nv):
            for i1 in range(i0, nv):
                for j0 in range(nh):
                    for j1 in range(j0, nh):
                        block = self.cells[i0:i1 + 1, j0:j1 + 1, :]
                        k = 0
                        while k < nr and block[:, :, k].all():
                            k += 1
                        if k == 0:
                            continue
                        a = self.axes
                        vol = ((a[0][i1 + 1] - a[0][i0]) * (a[1][j1 + 1] - a[1][j0])
                               * a[2][k])
                        if vol > best_vol:
                            best_vol = vol
                            best = {AXES[0]: (float(a[0][i0]), float(a[0][i1 + 1])),
                                    AXES[1]: (float(a[1][j0]), float(a[1][j1 + 1])),
                                    AXES[2]: (-float(a[2][k]), float(a[2][k]))}
        return best or {}

    # -- interpolation -------------------------------------------------------------------
    def reference(self, s) -> Reference:
        """References and gain at setpoint s (clamped into the envelope first)."""
        s, _ = self.clamp(s)
        p, side = self._ned(s)
        cell = self._cell_of(p)
        if cell is None:        # on a boundary by rounding: the nearest cell's corner
            raise ValueError(f'setpoint {s} is outside the envelope')
        weights = []
        for d in range(3):
            a, i = self.axes[d], cell[d]
            t = (p[d] - a[i]) / (a[i + 1] - a[i])
            weights.append(min(max(t, 0.0), 1.0))
        c = np.zeros(CHANNELS)
        y = np.zeros_like(self.y_ref[0, 0, 0])
        k = np.zeros((CHANNELS, STATES + CHANNELS))
        ff = np.zeros((CHANNELS, 3))
        i, j, m = cell
        for di in (0, 1):
            wi = weights[0] if di else 1.0 - weights[0]
            for dj in (0, 1):
                wj = weights[1] if dj else 1.0 - weights[1]
                for dm in (0, 1):
                    w = wi * wj * (weights[2] if dm else 1.0 - weights[2])
                    if w == 0.0:
                        continue
                    idx = (i + di, j + dj, m + dm)
                    c += w * self.c_ref[idx]
                    y += w * self.y_ref[idx]
                    k += w * self.gain[idx]
                    ff += w * self.feedforward[idx]
        # The feedforward's rate axis is |r_ned|: d|r_ned|/dt = -side * dr_enu/dt.
        ff = ff * np.array([1.0, 1.0, -side])[None, :]
        if side < 0.0:      # a left turn: the mirror image of the right one
            c = c * _MIRROR_C
            y = y * _MIRROR_Y
            k = _MIRROR_C[:, None] * k * _MIRROR_XI[None, :]
            ff = _MIRROR_C[:, None] * ff
        return Reference(c, y, k, self.phases, ff)

    # -- files ---------------------------------------------------------------------------
    def save(self, path) -> None:
        path = pathlib.Path(path)
        np.savez_compressed(
            path, airspeed=self.axes[0], climb=self.axes[1], turn=self.axes[2],
            valid=self.valid, c_ref=self.c_ref, y_ref=self.y_ref, gain=self.gain, mu=self.mu,
            phases=self.phases, section_phase=self.section_phase,
            design=json.dumps(self.design), meta=json.dumps(self.meta),
            feedforward=self.feedforward)

    @classmethod
    def load(cls, path) -> 'Envelope':
        path = pathlib.Path(path)
        try:
            d = np.load(path, allow_pickle=False)
        except (OSError, ValueError) as error:
            raise ValueError(f'envelope {path}: cannot be read ({error}); regenerate it with '
                             '`python -m cpg_bringup.gains.envelope`') from None
        return cls(d['airspeed'], d['climb'], d['turn'], d['valid'], d['c_ref'], d['y_ref'],
                   d['gain'], d['mu'], d['phases'], float(d['section_phase']),
                   json.loads(str(d['design'])), json.loads(str(d['meta'])),
                   feedforward=d['feedforward'] if 'feedforward' in d.files else None)


def default_envelope_path() -> pathlib.Path:
    """config/envelope.npz: the installed share first, then the source tree."""
    candidates = []
    try:
        from ament_index_python.packages import get_package_share_directory
        candidates.append(pathlib.Path(get_package_share_directory('cpg_controller'))
                          / 'config' / 'envelope.npz')
    except Exception:       # not installed (plain pytest from the source tree)
        pass
    candidates.append(pathlib.Path(__file__).resolve().parents[3] / 'config' / 'envelope.npz')
    for c in candidates:
        if c.is_file():
            return c
    return candidates[-1]


_CACHE: dict = {}


def load_default() -> Envelope:
    """The committed envelope (cached per path)."""
    path = default_envelope_path()
    if path not in _CACHE:
        _CACHE[path] = Envelope.load(path)
    return _CACHE[path]
