"""Every figure function writes a non-empty PNG from a synthetic FlightLog (or arrays)."""
import math

import numpy as np
import pytest

from cpg_bringup.analysis import figures as fg
from cpg_bringup.analysis import slow_dynamics as sd
from cpg_bringup.analysis.synthetic import synthetic_flight
from cpg_bringup.flightlog import FlightLog

PNG = b'\x89PNG\r\n\x1a\n'


def assert_png(path):
    data = path.read_bytes()
    assert data[:8] == PNG
    assert len(data) > 10_000  # a blank 100-dpi figure is ~5 kB; these have content


@pytest.fixture(scope='module')
def log():
    return synthetic_flight(duration_s=4.0, dt_s=0.004, turn_start_s=1.5, roll_in_s=0.5)


@pytest.mark.parametrize('fn', [fg.body_states, fg.cpg_outputs, fg.wingtip, fg.flight_path_3d,
                                fg.ground_track])
def test_log_figures_write_pngs(fn, log, tmp_path):
    out = fn(log, tmp_path / 'sub' / f'{fn.__name__}.png')
    assert out == tmp_path / 'sub' / f'{fn.__name__}.png'
    assert_png(out)


def test_figures_of_a_log_without_joints_cpg_or_tips(tmp_path):
    t = np.linspace(0, 2, 201)
    bare = FlightLog(t=t, position_ned=np.column_stack([5 * t, 0 * t, -0.1 * t]),
                     velocity_body=np.tile([5.0, 0, 0.2], (201, 1)),
                     euler=np.zeros((201, 3)), rates_body=np.zeros((201, 3)))
    assert_png(fg.cpg_outputs(bare, tmp_path / 'c.png'))
    assert fg.wingtip(bare, tmp_path / 'w.png').stat().st_size > 0
    assert_png(fg.body_states(bare, tmp_path / 'b.png'))


def split_cycle_waveforms(omega, delta, dt=1e-4, t_end=1.2):
    """Eq. 3: the Hopf state (u, v) = (cos th, sin th) turns at w - delta while v > 0
    (u falling) and at w + sigma while v < 0, sigma = delta w / (w - 2 delta); output u."""
    sigma = delta * omega / (omega - 2 * delta)
    t = np.arange(0.0, t_end, dt)
    half1, half2 = math.pi / (omega - delta), math.pi / (omega + sigma)
    tau = np.mod(t, half1 + half2)
    theta = np.where(tau < half1, (omega - delta) * tau,
                     math.pi + (omega + sigma) * (tau - half1))
    return t, np.cos(theta), half1, half2


def test_split_cycle_period_is_two_pi_over_omega(tmp_path):
    omega = 2 * math.pi * 5.0
    t, y, half1, half2 = split_cycle_waveforms(omega, 0.2 * omega)
    p = fg.measure_period(t, y)
    assert p['period_s'] == pytest.approx(2 * math.pi / omega, abs=2e-6)
    assert p['falling_s'] + p['rising_s'] == pytest.approx(p['period_s'], abs=1e-3)
    # the split: the falling half (v > 0) lasts pi / (w - delta), the rising pi / (w + sigma)
    assert p['falling_s'] == pytest.approx(half1, abs=2e-4)
    assert p['rising_s'] == pytest.approx(half2, abs=2e-4)
    out = fg.split_cycle(t, 0.7 * y, t, 0.7 * np.cos(np.arccos(y)), tmp_path / 's.png',
                         expected_period_s=2 * math.pi / omega)
    assert_png(out)


def test_shoulder_from_tips_recovers_the_hinge(log):
    c = fg.shoulder_from_tips(log.tip_body[:, 0])
    np.testing.assert_allclose(c, [0.02, 0.03, -0.01], atol=1e-9)
    with pytest.raises(ValueError):
        fg.shoulder_from_tips(np.column_stack([np.arange(10.0), np.zeros(10), np.zeros(10)]))


def test_slow_dynamics_and_sweep_figures(tmp_path):
    t = np.arange(0, 10, 2e-3)
    lam = complex(-0.6, 2.0)
    slow = np.where(t >= 2, sd.second_order_response(t, 2, 1.0, [lam, lam.conjugate()],
                                                     [0.5, 0.5]), 2.0)
    y = slow + 0.2 * np.sin(2 * np.pi * 8 * t)
    st = sd.per_wingbeat(t, y, frequency_hz=8.0)
    fits = sd.fit_wingbeat_sets(st, 2.0)
    fits['min'] = sd.fit_second_order(st.t, np.random.default_rng(0).standard_normal(len(st)),
                                      2.0)  # a failed fit is drawn dashed
    assert not fits['min'].success
    assert_png(fg.slow_dynamics_fit(t, y, st, fits, tmp_path / 'f.png', 2.0, ylabel='u [m/s]'))
    entry = {k: f.to_dict() for k, f in fits.items()}
    results = {'u': [entry, {'error': 'ValueError: boom'}, entry],
               'theta': [entry, entry, None]}
    out = fg.sweep_eigenvalues([0.1, 0.2, 0.3], results, tmp_path / 'e.png',
                               signals=[('u', 'forward velocity u', 'm/s', 1.0),
                                        ('theta', 'pitch', 'deg', 180 / math.pi)])
    assert_png(out)


def bias_point(point):
    """A stand-in for one flight of the Fig. 9 sweep: eigenvalues that move with the bias."""
    b = point['bias']
    t = np.arange(0.0, 8.0, 2e-3)
    lam = complex(-0.5 - b, 2.0 + b)
    slow = np.where(t >= 1.0, sd.second_order_response(t, 1.0, b, [lam, lam.conjugate()],
                                                       [0.3, 0.3]), b + 0.6)
    y = slow + 0.2 * np.sin(2 * np.pi * 8 * t)
    if b > 0.25:
        raise RuntimeError('this flight diverged')  # a failed sweep point
    st = sd.per_wingbeat(t, y, frequency_hz=8.0)
    return {'u': {k: f.to_dict() for k, f in sd.fit_wingbeat_sets(st, 1.0).items()}}


def test_fig9_sweep_end_to_end(tmp_path):
    from cpg_bringup.sweep import run_sweep
    bias = [0.0, 0.1, 0.2, 0.3]
    res = run_sweep(bias_point, [{'bias': b} for b in bias], tmp_path / 'cache', workers=2,
                    progress=False)
    assert 'diverged' in res[3]['error']
    for b, r in zip(bias[:3], res[:3]):
        lam = complex(-0.5 - b, 2.0 + b)
        got = complex(*r['u']['mean']['eigenvalues'][0])
        assert abs(got - lam) / abs(lam) < 1e-3
    out = fg.sweep_eigenvalues(bias, res, tmp_path / 'fig9.png',
                               signals=[('u', 'forward velocity u', 'm/s', 1.0)])
    assert_png(out)
