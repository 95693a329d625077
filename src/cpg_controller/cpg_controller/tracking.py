"""Setpoint tracking on the envelope: the per-beat law with scheduled references and gains.

Once per wingbeat, at the section (the tick nearest the CPG's flap phase crossing the
envelope's section phase), `SetpointTracker.section`:

1. measures the last beat's averages: climb rate (altitude change over the beat's time),
   heading rate (yaw change, ENU sign), airspeed (mean |v| over its control ticks);
2. moves the reference setpoint s_ref toward the commanded one, clamped into the
   envelope, at most `setpoint_*_accel` per second (the reference filter: a step is
   flown as a sweep through the table's orbits, never as a jump of references);
3. integrates the tracking error s_ref - measured on each axis whose reference has
   arrived (conditional integration: no wind-up while the filter moves), at
   `setpoint_integral_gain` per second, within `setpoint_integral_limit` of each
   axis's range;
4. looks the references and the gain up at s_ref + integral (trilinear, mirrored for
   left turns): c*, y*(phase), K; and returns
   c_n = c* - K [y_n - y*(phase_n), c_{n-1} - c*], limited as the `beat_*` settings say.

Why the integral moves the scheduling point rather than adding to c: a steady error
means the vehicle flies a neighbouring orbit of the table; looking up the orbit of a
corrected setpoint keeps c, y* and K consistent with each other (the per-beat loop
stays linearized about an orbit that exists).
"""
from __future__ import annotations

import math

import numpy as np

from .envelope import CHANNELS, Envelope


def _wrap(x: float) -> float:
    return (x + math.pi) % (2.0 * math.pi) - math.pi


class SetpointTracker:
    """The tracker's state between sections (module doc)."""

    def __init__(self, envelope: Envelope):
        self.envelope = envelope
        a = envelope.axes
        self.range = np.array([a[0][-1] - a[0][0], a[1][-1] - a[1][0], 2.0 * a[2][-1]])
        self.s_ref: np.ndarray | None = None      # filtered setpoint (V, h, r_enu)
        self.integral = np.zeros(3)
        self.commanded = np.zeros(3)              # the clamped command of the last section
        self.clamped = False                      # whether it was moved into the envelope
        self.measured: np.ndarray | None = None   # the last beat's averages
        self.lookup = np.zeros(3)
        self._samples = []                        # (t, altitude, yaw, |v|) of recent ticks
        self._last_t = None                       # the last section's time
        self.sections = 0

    def tick(self, vs) -> None:
        """Keep the last beat's samples (every control tick)."""
        self._samples.append((vs.t, -float(vs.position_ned_m[2]), float(vs.euler_rad[2]),
                              float(np.linalg.norm(vs.velocity_frd_m_s))))
        if len(self._samples) > 64:
            del self._samples[:len(self._samples) - 64]

    def _measure(self, vs, beat_s: float) -> np.ndarray | None:
        """The averages over the beat that ends now (one beat_s back): climb rate and
        heading rate from the end points, airspeed the mean over its ticks (this one
        excluded), or None before one beat of samples."""
        t = vs.t
        old = [q for q in self._samples if q[0] <= t - beat_s + 1e-9]
        if not old:
            return None
        t0, alt0, yaw0, _ = old[-1]
        inside = [q[3] for q in self._samples if t0 <= q[0] < t - 1e-9]
        dt = t - t0
        alt, yaw = -float(vs.position_ned_m[2]), float(vs.euler_rad[2])
        return np.array([float(np.mean(inside)), (alt - alt0) / dt,
                         -_wrap(yaw - yaw0) / dt])            # NED yaw rate -> ENU

    def section(self, vs, settings, phase_offset: float, last: np.ndarray) -> np.ndarray:
        """The corrections for the beat that starts here [rad] (module doc).

        phase_offset: the flap phase at this tick minus the section's [rad]."""
        env, s = self.envelope, settings
        measured = self._measure(vs, 1.0 / s.frequency_hz)
        command = np.array([s.setpoint_airspeed, s.setpoint_climb_rate, s.setpoint_turn_rate])
        self.commanded, self.clamped = env.clamp(command)
        if self.s_ref is None:
            # Start from what the vehicle flies (clamped in), so the handover is a sweep too.
            start = measured if measured is not None else self.commanded
            self.s_ref = env.clamp(start)[0]
        dt = (vs.t - self._last_t) if self._last_t is not None else 0.0
        self._last_t = vs.t
        limit = np.array([s.setpoint_airspeed_accel, s.setpoint_climb_accel,
                          s.setpoint_turn_accel]) * dt
        self.s_ref = self.s_ref + np.clip(self.commanded - self.s_ref, -limit, limit)
        arrived = np.abs(self.commanded - self.s_ref) < 1e-12
        if measured is not None and s.setpoint_integral_gain > 0.0:
            self.measured = measured
            bound = s.setpoint_integral_limit * self.range
            step = s.setpoint_integral_gain * dt * (self.s_ref - measured)
            self.integral = np.where(arrived, np.clip(self.integral + step, -bound, bound),
                                     self.integral)
        self.lookup = env.clamp(self.s_ref + self.integral)[0]
        ref = env.reference(self.lookup)
        y = np.concatenate([vs.velocity_frd_m_s, vs.euler_rad[:2], vs.rates_frd_rad_s])
        # The first section takes over from the per-tick laws, not from a beat of its own:
        # its memory term starts at the orbit's c* (the corrections still ramp from where
        # they are).
        memory = ref.c_ref if self.sections == 0 else last
        self.sections += 1
        xi = np.concatenate([y - ref.state_at(phase_offset), memory - ref.c_ref])
        target = ref.c_ref - ref.gain @ xi
        if s.beat_rate_limit > 0.0:
            target = last + np.clip(target - last, -s.beat_rate_limit, s.beat_rate_limit)
        out = ref.c_ref + np.clip(target - ref.c_ref, -s.beat_input_limit, s.beat_input_limit)
        assert out.shape == (CHANNELS,)
        return out
