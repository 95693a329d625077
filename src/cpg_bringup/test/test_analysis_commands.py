"""The paper-run commands of cpg_analysis: split-cycle (Fig. 4), slow-dynamics (Fig. 8),
sweep-bias (Fig. 9), end to end through the command line, on short flights."""
import json
import math
import os
from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest

from cpg_bringup.analysis import cli
from cpg_bringup.analysis import paper_runs as pr
from cpg_bringup.analysis import slow_dynamics as sd

PNG_MAGIC = b'\x89PNG\r\n\x1a\n'


def assert_png(path):
    path = Path(path)
    assert path.is_file(), path
    data = path.read_bytes()
    assert data[:8] == PNG_MAGIC and len(data) > 10_000, path


@pytest.mark.parametrize('freq, frac', [(9.0909, 0.5625), (5.0, 0.65)])
def test_split_cycle_command_periods_are_two_pi_over_omega(tmp_path, capsys, freq, frac):
    rc = cli.main(['split-cycle', '--out', str(tmp_path), '--frequency-hz', str(freq),
                   '--fraction', str(frac), '--periods', '4'])
    assert rc == 0
    printed = capsys.readouterr().out
    assert 'frequency switching (Eq. 3): T =' in printed and 'pattern layer' in printed
    res = json.loads((tmp_path / 'split_cycle.json').read_text())
    period = 2 * math.pi / (2 * math.pi * freq)
    assert res['expected']['period_s'] == pytest.approx(period, rel=1e-12)
    dt = res['dt_s']
    for method in ('switching', 'pattern'):
        m = res[method]['measured']
        assert m['n_periods'] >= 3
        assert m['period_s'] == pytest.approx(period, rel=0.01)      # the brief's 1 %
        assert m['period_s'] == pytest.approx(period, rel=1e-6)      # what it really does
        # the split itself: falling = f T, rising = (1 - f) T, to the sampling step
        assert m['falling_s'] == pytest.approx(frac * period, abs=1.5 * dt)
        assert m['rising_s'] == pytest.approx((1 - frac) * period, abs=1.5 * dt)
    # Eq. 3's own half-cycles pi/(w - delta), pi/(w + sigma) are the same split
    h1, h2 = res['expected']['eq3_halves_s']
    assert h1 == pytest.approx(frac * period, rel=1e-12)
    assert h2 == pytest.approx((1 - frac) * period, rel=1e-12)
    assert_png(tmp_path / 'split_cycle.png')


def test_split_cycle_refuses_a_fraction_eq3_cannot_make(tmp_path):
    with pytest.raises(SystemExit, match='0.5 <= f < 1'):
        cli.main(['split-cycle', '--out', str(tmp_path), '--fraction', '0.4'])


def test_change_labels_round_trip_through_events():
    rng = np.random.default_rng(3)
    schedules, duration = pr.slow_dynamics_schedules(rng, settle_s=2.0, hold_s=3.0)
    again, _ = pr.slow_dynamics_schedules(np.random.default_rng(3), settle_s=2.0, hold_s=3.0)
    other, _ = pr.slow_dynamics_schedules(np.random.default_rng(4), settle_s=2.0, hold_s=3.0)
    ramps = [c.duration_s for _, s in schedules for c in s.changes if c.kind == 'ramp']
    assert len(ramps) == 2 and all(0.5 <= d <= 2.0 for d in ramps)
    assert ramps == [c.duration_s for _, s in again for c in s.changes if c.kind == 'ramp']
    assert ramps != [c.duration_s for _, s in other for c in s.changes if c.kind == 'ramp']
    with pytest.raises(TypeError):
        pr.slow_dynamics_schedules(0)
    sc = pr.slow_dynamics_scenario(schedules, duration)
    events = [(ev['t'], ev['label']) for ev in sc['timeline']]
    changes = pr.changes_from_events(events)
    want = sorted((c.t_start, c.t_end) for _, s in schedules for c in s.changes)
    np.testing.assert_allclose([(a, b) for _, a, b in changes], want, atol=1e-5)
    assert sc['settings']['delta0_deg'] == pytest.approx(-195.0)
    assert duration == pytest.approx(want[-1][1] + 3.0)


def test_slow_dynamics_command_on_a_short_flight(tmp_path, capsys):
    out = tmp_path / 'sd'
    npz = tmp_path / 'flight.npz'
    rc = cli.main(['slow-dynamics', '--out', str(out), '--inputs', 'bias', '--kinds', 'step',
                   '--settle', '2', '--hold', '4', '--signal', 'u', 'pitch',
                   '--save-npz', str(npz)])
    assert rc == 0
    printed = capsys.readouterr().out
    assert 'delta0 step -195 -> -190 deg at 2.000 s' in printed
    assert 'fits ok' in printed
    res = json.loads((out / 'slow_dynamics.json').read_text())
    assert res['source'] == 'in-process' and res['seed'] == 0
    assert res['n_fits'] == 6
    (change,) = res['changes']
    assert change['kind'] == 'step' and change['t_start_s'] == pytest.approx(2.0)
    assert change['fit_until_s'] == pytest.approx(6.0, abs=0.02)
    assert change['lateral_ok'] is True
    for s in ('u', 'pitch'):
        rec = change['signals'][s]
        for k in ('max', 'min', 'mean'):
            f = rec['fits'][k]
            assert len(f['eigenvalues']) == 2 and isinstance(f['success'], bool)
            assert f['success'] or f['reason']            # a failure always says why
            assert np.isfinite(f['y_ss'])
        assert rec['fits']['n_beats'] > 30
        assert_png(rec['figure'])
    # a less negative Delta_0 flies faster and flatter (Fig. 9's steady-state trend)
    assert change['signals']['u']['before_after']['delta_mean'] > 0.1
    assert change['signals']['pitch']['before_after']['delta_mean'] < 0.0
    # the saved flight, analysed from its events, gives the same fits
    out2 = tmp_path / 'sd2'
    assert cli.main(['slow-dynamics', '--npz', str(npz), '--out', str(out2),
                     '--signal', 'u', 'pitch']) == 0
    res2 = json.loads((out2 / 'slow_dynamics.json').read_text())
    assert res2['changes'][0]['label'] == change['label']
    for k in ('max', 'min', 'mean'):
        np.testing.assert_allclose(res2['changes'][0]['signals']['u']['fits'][k]['eigenvalues'],
                                   change['signals']['u']['fits'][k]['eigenvalues'], rtol=1e-9)


def test_sweep_bias_command_end_to_end_and_resumes(tmp_path):
    out = tmp_path / 'sweep'
    cmd = [sys.executable, '-m', 'cpg_bringup.analysis', 'sweep-bias', '--out', str(out),
           '--biases', '-195', '-190', '--settle', '2', '--record', '4', '--workers', '2']
    env = dict(os.environ, PYTHONUNBUFFERED='1')
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600, env=env)
    assert r.returncode == 0, r.stderr[-3000:]
    assert 'Delta_0 sweep 2/2 100%' in r.stderr               # the progress bar
    assert 'of 18 fits ok' in r.stdout
    assert_png(out / 'fig9_sweep.png')
    assert_png(out / 'fig9_slow_modes.png')
    res = json.loads((out / 'sweep_bias.json').read_text())
    assert [row['bias_deg'] for row in res['table']] == [-195.0, -190.0]
    for row in res['table']:
        assert 'error' not in row, row
        for s in ('u', 'w', 'pitch'):
            for k in ('max', 'min', 'mean'):
                e = row[s][k]
                assert len(e['eigenvalues']) == 2 and (e['success'] or e['reason'])
        assert row['flight']['simulated_s'] == pytest.approx(6.0, abs=0.02)
        assert row['flight']['max_abs_roll_deg'] < 5.0
    # Delta_0 -190 flies faster than -195 (Fig. 9's steady-state trend)
    speeds = [row['flight']['final_speed_m_s'] for row in res['table']]
    assert speeds[1] > speeds[0] + 0.1
    cached = sorted((out / 'cache').glob('*.json'))
    assert len(cached) == 2
    mtimes = [p.stat().st_mtime_ns for p in cached]
    # run again: both points come from the cache (no flight is flown again)
    r2 = subprocess.run(cmd + ['--no-progress'], capture_output=True, text=True, timeout=600,
                        env=env)
    assert r2.returncode == 0, r2.stderr[-3000:]
    assert [p.stat().st_mtime_ns for p in cached] == mtimes
    res2 = json.loads((out / 'sweep_bias.json').read_text())
    assert res2['table'] == res['table']


def test_sweep_points_key_the_config(tmp_path):
    cfg = tmp_path / 'config'
    cfg.mkdir()
    for name in ('flight_controller.yaml', 'vehicle.yaml', 'cpg_network.yaml'):
        (cfg / name).write_text(f'# {name}\n')
    a = pr.sweep_points([-195], config_dir=cfg)
    (cfg / 'flight_controller.yaml').write_text('# tuned\n')
    b = pr.sweep_points([-195], config_dir=cfg)
    assert a[0]['config_hash'] != b[0]['config_hash']     # a tuned config reruns the sweep
    sc, t_change = pr.bias_point_scenario(a[0])
    assert t_change == 6.0 and sc['settings']['delta0_deg'] == -200.0
    assert sc['timeline'][0]['set'] == {'delta0_deg': -195.0}
    sc, _ = pr.bias_point_scenario(dict(a[0], change='frequency', step_hz=0.4))
    assert sc['settings']['delta0_deg'] == -195.0
    assert sc['timeline'][0]['set']['frequency_hz'] == pytest.approx(9.4909)
    t = np.arange(0.0, 30.0, 0.1)
    fit = sd.fit_second_order(t, 1 + 0.5 * np.exp(-0.3 * t) - 0.8 * np.exp(-2.0 * t), 0.0)
    lam, rel = pr.slowest(fit.to_dict())
    assert lam.real == pytest.approx(-0.3, rel=1e-6) and rel < 0.01
