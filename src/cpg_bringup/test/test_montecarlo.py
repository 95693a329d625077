"""cpg_montecarlo: flights seeded per index (the same flight whatever N), the JSON the same
bytes on a rerun, an undisturbed flight's outcome and errors those of the nominal."""
import argparse
import json

import numpy as np

from cpg_bringup.studies import montecarlo


def _run(tmp_path, name, *extra):
    out = tmp_path / name
    assert montecarlo.main(['--scenario', 'paper_flight', '--duration-s', '0.3', '--workers',
                            '1', '--out', str(out), *extra]) == 0
    return out, json.loads((out / 'montecarlo.json').read_text())


def test_seeded_flights_and_the_json_reproduces(tmp_path):
    args = ('--n', '2', '--turbulence', 'light', '--sensor-noise', '1', '--vary', '0.1',
            '--seed', '3')
    a_dir, a = _run(tmp_path, 'a', *args)
    c_dir, _ = _run(tmp_path, 'c', *args)
    assert (a_dir / 'montecarlo.json').read_bytes() == (c_dir / 'montecarlo.json').read_bytes()
    f0, f1 = a['flights']
    assert f0['seeds'] != f1['seeds'] and f0['factors'] != f1['factors']
    assert all(0.9 <= v <= 1.1 for v in f0['factors'].values())
    assert f0['errors']['altitude_rms_m'] > 0.0
    assert (a_dir / 'errors.png').is_file() and (a_dir / 'factors.png').is_file()


def test_flight_i_does_not_depend_on_n():
    ns = montecarlo.parser().parse_args(['--out', 'x', '--vary', '0.1', '--n', '2'])
    scenario = argparse.Namespace(initial_state={})
    two = montecarlo.make_points(ns, 'f.yaml', scenario)
    ns.n = 5
    five = montecarlo.make_points(ns, 'f.yaml', scenario)
    assert two == five[:2]
    assert montecarlo.flight_seeds(0, 5) != montecarlo.flight_seeds(1, 5)
    assert len(set(montecarlo.flight_seeds(0, 5).values())) == 3
    assert np.all(np.diff([montecarlo.flight_seeds(0, i)['wind'] for i in range(3)]) != 0)


def test_undisturbed_flights_equal_the_nominal(tmp_path):
    _, s = _run(tmp_path, 'none', '--n', '1')
    f = s['flights'][0]
    assert f['outcome'] == 'ok' and s['success_fraction'] == 1.0
    assert all(v == 0.0 for v in f['errors'].values())
