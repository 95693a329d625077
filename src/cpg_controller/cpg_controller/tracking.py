"""Setpoint tracking on the envelope: the per-beat law with scheduled references and gains.

Once per wingbeat, at the section (the tick nearest the CPG's flap phase crossing the
envelope's section phase), `SetpointTracker.section`:

1. measures the last beat's averages: climb rate (altitude change over the beat's time),
   heading rate (yaw change, ENU sign), airspeed (mean |v| over its control ticks);
2. moves the reference setpoint s_ref toward the commanded one, clamped into the
   envelope, at most `setpoint_*_accel` per second, its rate changing by at most
   `setpoint_*_jerk` per second where that is set (the reference filter: a step is
   flown as a sweep through the table's orbits, never as a jump of references; with a
   jerk limit the sweep starts and ends smoothly, braking so that it arrives at rest;
   the turn sweep's rate is lowered while the measured airspeed is more than
   `setpoint_turn_governor` off the reference, a reference governor);
3. integrates the tracking error s_ref - measured on each axis whose reference has
   been still for `setpoint_integral_delay_s` (conditional integration: no wind-up
   while the filter moves or the loop settles after a step), at
   `setpoint_integral_gain` per second, within `setpoint_integral_limit` of each
   axis's range;
4. looks the references and the gain up at s_ref + integral (trilinear, mirrored for
   left turns): c*, y*(phase), K; and returns
   c_n = c* - K [y_n - y*(phase_n), c_{n-1} - c*] + g M ds/dt, limited as the `beat_*`
   settings say; M ds/dt (the envelope's sweep feedforward times the reference's rate
   over the coming beat, g = `setpoint_feedforward`) are the corrections that carry the
   vehicle along the moving reference, so that the per-beat loop does not see the
   sweep's own motion as an error.

Why the integral moves the scheduling point rather than adding to c: a steady error
means the vehicle flies a neighbouring orbit of the table; looking up the orbit of a
corrected setpoint keeps c, y* and K consistent with each other (the per-beat loop
stays linearized about an orbit that exists).
"""
from __future__ import annotations

import math

import numpy as np

from .envelope import CHANNELS, Envelope


GOVERNOR_FLOOR = 0.25     # the smallest fraction of the turn sweep's rate the governor leaves


def _wrap(x: float) -> float:
    return (x + math.pi) % (2.0 * math.pi) - math.pi


def filter_step(x, v, goal, accel, jerk, dt):
    """One step of the reference filter, per axis: the reference x moves toward goal at a
    rate v of at most accel; where jerk > 0 the rate changes by at most jerk * dt and
    follows the (discrete) braking curve, so that the reference arrives at rest (at the
    step that would reach or pass the goal: x = goal, v = 0); where jerk is
    0 the rate is set at once (a ramp). Returns (x, v)."""
    x, v, goal = (np.asarray(a, float) for a in (x, v, goal))
    accel, jerk = np.asarray(accel, float), np.asarray(jerk, float)
    e = goal - x
    if dt <= 0.0:
        return x.copy(), np.zeros_like(x)
    ramp = np.clip(e, -accel * dt, accel * dt)
    smooth = jerk > 0.0
    j = np.where(smooth, jerk, 1.0)
    # The largest rate toward the goal from which braking at `jerk` (in steps of dt, the
    # reference moving by the mean rate of each step) still stops at the goal: w with
    # |e| - (v + w) dt / 2 >= w^2 / (2 jerk) + w dt / 2.
    along = v * np.sign(e)
    room = np.maximum(dt * dt + (2.0 * np.abs(e) - along * dt) / j, 0.0)
    vd = np.sign(e) * np.minimum(accel, np.maximum(j * (np.sqrt(room) - dt), 0.0))
    vj = v + np.clip(vd - v, -jerk * dt, jerk * dt)
    xj = x + 0.5 * (v + vj) * dt
    # Arrived: at the step that reaches or passes the goal, or within a twentieth of one
    # jerk step of it (the braking curve's tail would only creep closer).
    arrive = ((goal - xj) * e <= 0.0) | (np.abs(goal - xj) <= 0.05 * j * dt * dt)
    xj, vj = np.where(arrive, goal, xj), np.where(arrive, 0.0, vj)
    return np.where(smooth, xj, x + ramp), np.where(smooth, vj, ramp / dt)


class SetpointTracker:
    """The tracker's state between sections (module doc)."""

    def __init__(self, envelope: Envelope):
        self.envelope = envelope
        a = envelope.axes
        self.range = np.array([a[0][-1] - a[0][0], a[1][-1] - a[1][0], 2.0 * a[2][-1]])
        self.s_ref: np.ndarray | None = None      # filtered setpoint (V, h, r_enu)
        self.s_rate = np.zeros(3)                 # its rate (the filter's second state)
        self.feedforward = np.zeros(CHANNELS)     # the last section's sweep feedforward
        self.integral = np.zeros(3)
        self.commanded = np.zeros(3)              # the clamped command of the last section
        self.clamped = False                      # whether it was moved into the envelope
        self.measured: np.ndarray | None = None   # the last beat's averages
        self.lookup = np.zeros(3)
        self._samples = []                        # (t, altitude, yaw, |v|) of recent ticks
        self._last_t = None                       # the last section's time
        self.sections = 0
        self.still_s = np.zeros(3)                # how long each reference has been still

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
        accel = np.array([s.setpoint_airspeed_accel, s.setpoint_climb_accel,
                          s.setpoint_turn_accel])
        jerk = np.array([s.setpoint_airspeed_jerk, s.setpoint_climb_jerk, s.setpoint_turn_jerk])
        if s.setpoint_turn_governor > 0.0 and measured is not None:
            # Reference governor: a fast turn sweep costs lift (the wings' asymmetry), the
            # vehicle gains airspeed and, with a climb or slow-down commanded at once, the
            # longitudinal loop saturates and departs. The sweep's largest rate falls
            # linearly from the governor's airspeed error to a quarter at twice it.
            err = abs(float(measured[0]) - float(self.s_ref[0]))
            accel[2] *= float(np.clip(2.0 - err / s.setpoint_turn_governor,
                                      GOVERNOR_FLOOR, 1.0))
        self.s_ref, self.s_rate = filter_step(self.s_ref, self.s_rate, self.commanded, accel,
                                              jerk, dt)
        # The reference's rate over the beat that starts here (the filter's next step).
        ahead = (filter_step(self.s_ref, self.s_rate, self.commanded, accel, jerk, dt)[0]
                 - self.s_ref) / dt if dt > 0.0 else np.zeros(3)
        arrived = np.abs(self.commanded - self.s_ref) < 1e-12
        # Integrate once every reference has been still for setpoint_integral_delay_s:
        # the transient after a step is the per-beat loop's, not a steady error (and a
        # turn's transient moves the airspeed and climb too).
        self.still_s = np.where(arrived, self.still_s + dt, 0.0)
        arrived = np.full(3, bool(np.all(self.still_s >= s.setpoint_integral_delay_s)))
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
        self.feedforward = s.setpoint_feedforward * (ref.feedforward @ ahead
                                                     if ref.feedforward is not None else 0.0)
        target = ref.c_ref - ref.gain @ xi + self.feedforward
        if s.beat_rate_limit > 0.0:
            target = last + np.clip(target - last, -s.beat_rate_limit, s.beat_rate_limit)
        out = ref.c_ref + np.clip(target - ref.c_ref, -s.beat_input_limit, s.beat_input_limit)
        assert out.shape == (CHANNELS,)
        return out
