"""cpg_analysis command line: --help, and each subcommand on a saved synthetic FlightLog."""
import json
import math

import pytest

from cpg_bringup.analysis import cli
from cpg_bringup.analysis.synthetic import synthetic_flight


@pytest.fixture(scope='module')
def npz(tmp_path_factory):
    path = tmp_path_factory.mktemp('log') / 'flight.npz'
    synthetic_flight(duration_s=6.0, dt_s=0.004, turn_start_s=2.0, roll_in_s=1.0,
                     yaw_rate_rad_s=0.3).save_npz(path)
    return path


def test_help_lists_the_subcommands(capsys):
    with pytest.raises(SystemExit) as e:
        cli.main(['--help'])
    assert e.value.code == 0
    out = capsys.readouterr().out
    for sub in ('figures', 'metrics', 'fit', 'spectra'):
        assert sub in out


def test_metrics_from_npz(npz, tmp_path, capsys):
    assert cli.main(['metrics', '--npz', str(npz), '--window', 'turn:4:6',
                     '--json', str(tmp_path / 'm.json')]) == 0
    m = json.loads((tmp_path / 'm.json').read_text())
    assert m['turn']['mean_yaw_rate_rad_s'] == pytest.approx(0.3, abs=1e-6)
    assert m['turn']['mean_yaw_rate_deg_s'] == pytest.approx(math.degrees(0.3), abs=1e-4)
    assert json.loads(capsys.readouterr().out) == m


def test_figures_and_fit_from_npz(npz, tmp_path, capsys):
    assert cli.main(['figures', '--npz', str(npz), '--out', str(tmp_path),
                     '--only', 'ground_track']) == 0
    assert (tmp_path / 'ground_track.png').stat().st_size > 10_000
    assert cli.main(['fit', '--npz', str(npz), '--signal', 'yaw', '--event', 'turn start',
                     '--out', str(tmp_path)]) == 0
    res = json.loads((tmp_path / 'fit_yaw.json').read_text())
    assert set(res['fits']) == {'max', 'min', 'mean'}
    # a heading ramp is no converging second-order response: reported, not hidden
    assert not any(f['success'] for f in res['fits'].values())
    assert all(f['reason'] for f in res['fits'].values())
    assert (tmp_path / 'fit_yaw.png').stat().st_size > 10_000
    with pytest.raises(SystemExit, match='no event'):
        cli.main(['fit', '--npz', str(npz), '--event', 'nope', '--out', str(tmp_path)])
