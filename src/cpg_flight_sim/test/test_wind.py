"""Wind: the Dryden spectra, the exact discretization, reproducibility, 1-cosine gusts and
the blade elements' air-relative velocity (Galilean invariance in a steady wind)."""
import math

import numpy as np
import pytest
from scipy import signal

from cpg_flight_sim.bench import flap
from cpg_flight_sim.params import load_vehicle_config
from cpg_flight_sim.rigid_body import dcm
from cpg_flight_sim.simulator import Simulator
from cpg_flight_sim.wind import (dryden_psd, dryden_scales, Gust, TURBULENCE_W20_M_S,
                                 WindField, WindParams)


def _band_ratios(x, fs, L, sigma, V, comp, f_lo, f_hi, nperseg):
    f, pxx = signal.welch(x, fs=fs, nperseg=nperseg, detrend=False)
    # Welch's one-sided PSD per Hz = 2 pi Phi(2 pi f) (Phi one-sided per rad/s)
    model = 2.0 * math.pi * dryden_psd(2.0 * math.pi * f, L, sigma, V, comp)
    edges = np.geomspace(f_lo, f_hi, 9)
    out = []
    for a, b in zip(edges[:-1], edges[1:]):
        sel = (f >= a) & (f < b)
        out.append(pxx[sel].mean() / model[sel].mean())
    return np.array(out)


def test_dryden_psd_integrates_to_the_variance():
    om = np.linspace(0.0, 2000.0, 2_000_001)
    for comp in 'uvw':
        phi = dryden_psd(om, 7.0, 1.3, 5.0, comp)
        assert np.trapezoid(phi, om) == pytest.approx(1.3 ** 2, rel=2e-3)


def test_scales_follow_mil_f_8785c():
    s = dryden_scales(50.0, TURBULENCE_W20_M_S['moderate'])
    h_ft = 50.0 / 0.3048
    assert s.length_m[2] == pytest.approx(50.0)
    assert s.sigma_m_s[2] == pytest.approx(0.1 * 30 * 1852 / 3600)
    k = 0.177 + 0.000823 * h_ft
    assert s.length_m[0] / s.length_m[2] == pytest.approx(1 / k ** 1.2)
    assert s.sigma_m_s[0] / s.sigma_m_s[2] == pytest.approx(1 / k ** 0.4)
    # clamped below 10 ft
    assert dryden_scales(0.0, 1.0).length_m[2] == pytest.approx(3.048)


def test_simulated_turbulence_matches_the_dryden_spectrum():
    """Welch PSD of 2^19 samples (h = 0.02 s, 2.9 h) against the Dryden form, in 8
    log-spaced bands from 0.05 to 5 Hz. The estimate's scatter, measured over 30 seeds, is
    at most 7, 4.2, 3.1, 2.7, 1.8, 1.6, 1 and 0.7 % from the lowest band up (its mean 1.00
    to 1.02: aliasing adds up to 2 % at 5 Hz): each band must be within 2 % plus 4 times
    that scatter, and the bands' mean within 3 %."""
    p = WindParams(turbulence='moderate', altitude_m=3.0, airspeed_m_s=5.0, seed=11)
    h = 0.02
    f = WindField(p, h)
    g = f.turbulence_at_steps(0, 2 ** 19)
    sc = f.scales
    tol = 0.02 + 4.0 * np.array([0.07, 0.042, 0.031, 0.027, 0.018, 0.016, 0.010, 0.007])
    for i, comp in enumerate('uvw'):
        r = _band_ratios(g[:, i], 1.0 / h, sc.length_m[i], sc.sigma_m_s[i], 5.0, comp,
                         0.05, 5.0, 2 ** 12)
        assert np.all(np.abs(r - 1.0) < tol), (comp, r)
        assert abs(r.mean() - 1.0) < 0.03, (comp, r)


def test_stream_is_seeded_and_independent_of_the_chunking():
    p = WindParams(turbulence='light', seed=5,
                   gusts=(Gust(0.5, 0.4, (0.0, 2.0, -1.0)),))
    a = WindField(p, 0.001).at_steps(0, 9000)
    f = WindField(p, 0.001)
    b = np.concatenate([f.at_steps(k, 10) for k in range(0, 9000, 10)])
    assert np.array_equal(a, b)
    f.at_steps(8990, 10)
    assert np.array_equal(f.at_steps(0, 100), a[:100])         # back in time: regenerated
    c = WindField(WindParams(turbulence='light', seed=6), 0.001).at_steps(0, 9000)
    assert not np.allclose(a, c)


def test_one_minus_cosine_gust():
    A = np.array([1.0, -2.0, 0.5])
    p = WindParams(gusts=(Gust(0.2, 0.1, tuple(A)),))
    w = WindField(p, 0.001).at_steps(0, 400)
    t = np.arange(400) * 0.001
    s = (t - 0.2) / 0.1
    ref = np.where(((s >= 0) & (s <= 1))[:, None],
                   0.5 * (1 - np.cos(2 * np.pi * s))[:, None] * A, 0.0)
    assert np.allclose(w, ref, atol=1e-15)
    assert np.allclose(w[250], A)                                # the peak at mid-gust


def test_off_is_still_air():
    assert not WindParams().enabled
    assert Simulator(load_vehicle_config(), wind=WindParams()).wind is None


@pytest.mark.parametrize('bad', [dict(turbulence='gale'), dict(airspeed_m_s=0.0),
                                 dict(steady_ned_m_s=(0.0, math.nan, 0.0)),
                                 dict(w20_m_s=-1.0)])
def test_invalid_parameters_are_refused(bad):
    with pytest.raises(ValueError):
        WindParams(**bad)


def test_steady_wind_is_galilean():
    """Flying in a steady wind W from an air-relative velocity v0 is the still-air flight
    carried along by W: p(t) = p_0(t) + W t, v_b(t) = v_0b(t) + R(t)^T W, same attitude."""
    cfg = load_vehicle_config()
    W = np.array([1.5, -0.8, 0.3])
    a = Simulator(cfg)
    b = Simulator(cfg, wind=WindParams(steady_ned_m_s=tuple(W)))
    x0 = a.state
    xb = x0.copy()
    xb[3:6] += dcm(x0[6:10]).T @ W
    b.reset(state=xb)
    n = 300
    t_cmd = np.arange(n + 1) * a.h
    pos, vel = flap(t_cmd)
    for sim in (a, b):
        ev = sim.run_schedule(t_cmd, pos, vel, n, interpolation='hermite')[1]
        assert ev is None
    xa, xb = a.state, b.state
    assert np.allclose(xb[6:13], xa[6:13], atol=1e-9)
    assert np.allclose(xb[0:3], xa[0:3] + W * n * a.h, atol=1e-9)
    assert np.allclose(xb[3:6], xa[3:6] + dcm(xa[6:10]).T @ W, atol=1e-9)
    Fa, Ma = a.aero_wrench()
    Fb, Mb = b.aero_wrench()
    assert np.allclose(Fa, Fb, atol=1e-9) and np.allclose(Ma, Mb, atol=1e-9)
