"""Slow dynamics (Section IV): per-wingbeat extraction, second-order fit, schedules, spectra.

The synthetic signals have known eigenvalues; the checks are the 1 % recovery
the issue asks for and that a bad case reports failure instead of a number.
"""
import json

import numpy as np
import pytest

from cpg_bringup.analysis import slow_dynamics as sd

UNDER = (complex(-0.5, 2.0), complex(-0.5, -2.0)), (0.4 - 0.5j, 0.4 + 0.5j)
OVER = (-0.4, -1.6), (1.5, -0.9)
T0 = 2.0


def rel_err(fit, lams):
    got = np.sort_complex(np.asarray(fit.eigenvalues, complex))
    want = np.sort_complex(np.asarray(lams, complex))
    return np.max(np.abs(got - want) / np.abs(want))


def slow_signal(t, lams, cs, y_ss=1.0):
    """y_ss + c1 e^{l1 (t - T0)} + c2 e^{l2 (t - T0)} after T0, its start value before."""
    y = sd.second_order_response(t, T0, y_ss, lams, cs)
    return np.where(t >= T0, y, y_ss + float(np.sum(np.real(cs))))


@pytest.mark.parametrize('case', [UNDER, OVER], ids=['underdamped', 'overdamped'])
def test_fit_recovers_eigenvalues_of_a_sampled_response(case):
    lams, cs = case
    t = np.arange(T0, 14.0, 0.1)
    y = slow_signal(t, lams, cs)
    exact = sd.fit_second_order(t, y, T0)
    assert exact.success, exact.reason
    assert rel_err(exact, lams) < 1e-6
    assert exact.y_ss == pytest.approx(1.0, abs=1e-8)
    assert exact.kind == ('underdamped' if np.iscomplex(lams[0]) else 'overdamped')
    np.testing.assert_allclose(np.sort_complex(exact.coefficients),
                               np.sort_complex(np.asarray(cs, complex)), atol=1e-6)
    np.testing.assert_allclose(exact.predict(t), y, atol=1e-8)
    rng = np.random.default_rng(0)
    noisy = sd.fit_second_order(t, y + 1e-3 * rng.standard_normal(len(t)), T0)
    assert noisy.success, noisy.reason
    assert rel_err(noisy, lams) < 0.01
    assert noisy.r2 > 0.999


def test_fit_reports_damping_and_natural_frequency():
    lams, cs = UNDER
    t = np.arange(T0, 14.0, 0.1)
    fit = sd.fit_second_order(t, slow_signal(t, lams, cs), T0)
    wn = abs(lams[0])
    assert fit.wn_rad_s == pytest.approx(wn, rel=1e-6)
    assert fit.zeta == pytest.approx(0.5 / wn, rel=1e-6)


def flight_like(t, lams, cs, rng, noise, f_hz=10.0, flap_noise=0.002):
    """Slow response + wingbeat ripple (with a harmonic) + noise, and a biased noisy flap angle."""
    ph = 2 * np.pi * f_hz * t
    y = (slow_signal(t, lams, cs) + 0.3 * np.sin(ph + 0.7) + 0.05 * np.sin(2 * ph)
         + noise * rng.standard_normal(len(t)))
    flap = 0.1 + 0.8 * np.sin(ph) + flap_noise * rng.standard_normal(len(t))
    return y, flap


@pytest.mark.parametrize('case,noise', [(UNDER, 0.005), (OVER, 0.001)],
                         ids=['underdamped', 'overdamped'])
def test_per_wingbeat_max_min_mean_each_fit_within_one_percent(case, noise):
    lams, cs = case
    t = np.arange(0.0, 14.0, 1e-3)
    y, flap = flight_like(t, lams, cs, np.random.default_rng(3), noise)
    stats = sd.per_wingbeat(t, y, flap=flap)
    assert 135 <= len(stats) <= 140
    fits = sd.fit_wingbeat_sets(stats, T0)
    for name, fit in fits.items():
        assert fit.success, (name, fit.reason)
        assert rel_err(fit, lams) < 0.01, (name, fit.eigenvalues)
    # steady states: mean -> y_ss, max/min offset by the ripple's extremes
    assert fits['mean'].y_ss == pytest.approx(1.0, abs=2e-3)
    assert fits['max'].y_ss > 1.2 and fits['min'].y_ss < 0.8


def test_beat_boundaries_from_flap_follow_a_frequency_step_despite_bias_drift_noise():
    t = np.arange(0.0, 6.0, 1e-3)
    f = np.where(t < 3.0, 8.0, 10.0)
    phase = 2 * np.pi * np.cumsum(f) * 1e-3
    phase -= phase[0]
    rng = np.random.default_rng(1)
    flap = 0.2 + 0.05 * t + 0.7 * np.sin(phase) + 0.02 * rng.standard_normal(len(t))
    b = sd.beat_boundaries_from_flap(t, flap)
    true = np.interp(2 * np.pi * np.arange(1, int(phase[-1] / (2 * np.pi)) + 1), phase, t)
    assert abs(len(b) - len(true)) <= 1
    # every detected boundary is within 1.5 ms of a true upward crossing
    d = np.min(np.abs(b[:, None] - true[None, :]), axis=1)
    assert d.max() < 1.5e-3
    # and from the commanded frequency (integrated) the boundaries are exact
    bf = sd.beat_boundaries_from_frequency(0.0, 6.0, f, freq_t=t)
    np.testing.assert_allclose(bf[1:len(true) + 1], true, atol=2e-3)


def test_per_wingbeat_of_a_pure_ripple():
    t = np.arange(0.0, 2.0, 1e-3)
    y = 1.5 + 0.4 * np.sin(2 * np.pi * 5 * t)
    st = sd.per_wingbeat(t, y, frequency_hz=5.0)
    assert len(st) == 9  # full beats inside [0, 1.999]
    np.testing.assert_allclose(st.mean, 1.5, atol=1e-6)
    np.testing.assert_allclose(st.max, 1.9, atol=1e-4)
    np.testing.assert_allclose(st.min, 1.1, atol=1e-4)
    np.testing.assert_allclose(st.t_end - st.t_start, 0.2, atol=1e-12)


def test_bad_cases_report_failure_with_a_reason():
    rng = np.random.default_rng(2)
    t = np.arange(T0, 14.0, 0.1)
    noise = sd.fit_second_order(t, rng.standard_normal(len(t)), T0)
    assert not noise.success and 'poor fit' in noise.reason
    few = sd.fit_second_order(t[:5], t[:5], T0)
    assert not few.success and 'too few points' in few.reason
    # barely decaying over the record: the steady state would be an extrapolation
    lam = complex(-0.01, 2.0)
    slow = sd.fit_second_order(t, slow_signal(t, (lam, lam.conjugate()), (0.5, 0.5)), T0)
    assert not slow.success and 'record too short' in slow.reason
    grow = complex(0.3, 2.0)
    unstable = sd.fit_second_order(t, slow_signal(t, (grow, grow.conjugate()), (0.5, 0.5)), T0)
    assert not unstable.success and 'unstable' in unstable.reason
    assert unstable.eigenvalues[0].real == pytest.approx(0.3, rel=1e-6)  # the values are kept
    flat = sd.fit_second_order(t, np.full(len(t), 2.0), T0)
    assert not flat.success and 'does not change' in flat.reason
    d = slow.to_dict()
    json.dumps(d)
    back = sd.SecondOrderFit.from_dict(d)
    assert back.reason == slow.reason and np.allclose(back.eigenvalues, slow.eigenvalues)


def test_schedules_are_seeded_and_continuous():
    a = sd.InputSchedule.random(np.random.default_rng(7), [0.1, 0.3, 0.2, 0.4], 1.0, 2.0,
                                ramp_s=(0.5, 1.5))
    b = sd.InputSchedule.random(np.random.default_rng(7), [0.1, 0.3, 0.2, 0.4], 1.0, 2.0,
                                ramp_s=(0.5, 1.5))
    assert a == b
    for c in a.changes:
        assert c.kind == 'step' or 0.5 <= c.duration_s <= 1.5
    t = np.linspace(0, 20, 20001)
    v = a.value(t)
    assert v[0] == 0.1 and v[-1] == 0.4
    ramp = sd.InputSchedule.ramp(1.0, 0.0, 1.0, np.random.default_rng(0), 0.5, 1.5)
    d = ramp.changes[0].duration_s
    assert ramp.value(1.0 + d / 2) == pytest.approx(0.5)
    assert sd.InputSchedule.step(1.0, 0.0, 2.0).value(0.999) == 0.0
    with pytest.raises(TypeError):
        sd.InputSchedule.ramp(1.0, 0.0, 1.0, 42, 0.5, 1.5)
    with pytest.raises(ValueError, match='starts from'):
        sd.InputSchedule(0.0, (sd.InputChange(1.0, 0.5, 1.0),))


def test_before_after_means_and_spectral_peaks():
    t = np.arange(0.0, 20.0, 1e-3)
    y = np.where(t < 10, 1.0 + 0.2 * np.sin(2 * np.pi * 3 * t),
                 2.0 + 0.5 * np.sin(2 * np.pi * 5 * t))
    r = sd.before_after(t, y, (2.0, 10.0), (12.0, 20.0), n_peaks=1)
    assert r['before']['mean'] == pytest.approx(1.0, abs=1e-3)
    assert r['delta_mean'] == pytest.approx(1.0, abs=2e-3)
    (fb, ab), = r['before']['peaks']
    (fa, aa), = r['after']['peaks']
    assert fb == pytest.approx(3.0, abs=0.13) and ab == pytest.approx(0.2, rel=0.02)
    assert fa == pytest.approx(5.0, abs=0.13) and aa == pytest.approx(0.5, rel=0.02)


def test_extrema_of_a_coarsely_sampled_wingbeat_are_refined():
    # the loop logs at the control rate: ~10 samples per beat at 9.3 Hz
    t = np.arange(0.0, 10.0, 0.01)
    y = 1.0 + 0.5 * np.sin(2 * np.pi * 9.3 * t)
    st = sd.per_wingbeat(t, y, frequency_hz=9.3)
    # raw samples would miss the peak by up to 0.5 (1 - cos(pi 9.3 / 100)) = 0.021
    assert np.abs(st.max - 1.5).max() < 2e-3
    assert np.abs(st.min - 0.5).max() < 2e-3
    assert np.abs(st.mean - 1.0).max() < 1e-4


def test_schedule_to_scenario_timeline():
    sched = sd.InputSchedule.random(np.random.default_rng(4), [0.1, 0.3, 0.2], 2.0, 3.0,
                                    kinds=('ramp',), ramp_s=(0.5, 1.0))
    tl = sched.to_timeline('bias_lead_lag', deg=True)
    assert [e['t'] for e in tl] == [c.t_start for c in sched.changes]
    assert tl[0]['set'] == {'bias_lead_lag_deg': pytest.approx(np.degrees(0.3))}
    assert all(0.5 <= e['ramp_s'] <= 1.0 for e in tl)
    step = sd.InputSchedule.step(1.0, 9.0, 10.0).to_timeline('frequency_hz')
    assert step == [{'t': 1.0, 'label': 'frequency_hz step', 'set': {'frequency_hz': 10.0}}]


def test_fit_flight_signal_on_a_log():
    from cpg_bringup.analysis.synthetic import synthetic_flight
    log = synthetic_flight(duration_s=4.0, dt_s=0.004, yaw_rate_rad_s=0.0)
    # give the forward speed a known second-order response after t = 1 s
    lam = complex(-1.0, 3.0)
    bump = sd.second_order_response(log.t, 1.0, 0.0, [lam, lam.conjugate()], [0.2, 0.2])
    log.velocity_body[:, 0] += np.where(log.t >= 1.0, bump, 0.4)
    res = sd.fit_flight_signal(log, 'u', 1.0)
    assert res['beats_from'] == 'right_flap joint command'
    mean = res['fits']['mean']
    assert mean.success, mean.reason
    assert rel_err(mean, (lam, lam.conjugate())) < 0.01
    d = sd.fits_to_dict(res)
    json.dumps(d)
    assert d['n_beats'] == len(res['stats'])
    with pytest.raises(ValueError, match='unknown signal'):
        sd.fit_flight_signal(log, 'nope', 1.0)
