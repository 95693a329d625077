"""Shared helpers for the cpg_network tests (a uniquely named module, not a conftest: the
workspace runs every package's tests in one pytest process)."""
import math

import numpy as np


def run(net, duration_s, h=1e-3, hook=None):
    """Sample outputs at t_k then step (the ordering of docs/architecture.md).

    Returns ts (K,), positions (K, N), velocities (K, N). hook(net) runs before each
    sample (to change parameters at t_k).
    """
    n_steps = int(round(duration_s / h))
    ts = np.empty(n_steps)
    pos = np.empty((n_steps, len(net.joint_names)))
    vel = np.empty_like(pos)
    for k in range(n_steps):
        if hook is not None:
            hook(net)
        ts[k] = net.t
        pos[k], vel[k] = net.outputs()
        net.step(h)
    return ts, pos, vel


def fundamental(ts, y, omega):
    """Mean, amplitude and phase of y ~ m + A cos(omega t + phase), least squares."""
    basis = np.stack([np.ones_like(ts), np.cos(omega * ts), np.sin(omega * ts)], axis=1)
    (m, c, s), *_ = np.linalg.lstsq(basis, y, rcond=None)
    return float(m), float(math.hypot(c, s)), float(math.atan2(-s, c))


def wrap(x):
    return (np.asarray(x) + np.pi) % (2.0 * np.pi) - np.pi


def crossing_times(net, duration_s, signal, h=1e-3, direction=0, tol=1e-13):
    """Times at which signal(net) changes sign in [t, t + duration], by bisection.

    Each bracketing step is re-integrated from a copy of the network with shorter
    steps, so the times have the integrator's accuracy, not the sampling's.
    direction: +1 upward only, -1 downward only, 0 both. Returns (times, directions).
    """
    times, dirs = [], []
    s_prev = signal(net)
    for _ in range(int(round(duration_s / h))):
        before = net.copy()
        net.step(h)
        s_now = signal(net)
        if s_prev != 0.0 and np.sign(s_now) != np.sign(s_prev):
            d = 1 if s_now > s_prev else -1
            if direction in (0, d):
                lo, hi = 0.0, h
                while hi - lo > tol:
                    mid = 0.5 * (lo + hi)
                    c = before.copy()
                    c.step(mid)
                    if np.sign(signal(c)) == np.sign(s_prev):
                        lo = mid
                    else:
                        hi = mid
                times.append(before.t + 0.5 * (lo + hi))
                dirs.append(d)
        s_prev = s_now
    return np.array(times), np.array(dirs)
