"""cpg_montecarlo: flights seeded per index (the same flight whatever N), the JSON the same
bytes on a rerun, the outcome and errors of an undisturbed flight are those of the nominal."""
import json

import numpy as np

from cpg_bringup.studies import montecarlo


def _run(tmp_path, name, *extra):
    out = tmp_path / name
    assert montecarlo.main(['--scenario', 'paper_flight', '--duration-s', '0.5', '--workers',
                            '1', '--out', str(out), *extra]) == 0
    return out, json.loads((out / 'montecarlo.json').read_text())


def test_seeds_are_per_flight_and_the_json_reproduces(tmp_path):
    args = ('--turbulence', 'light', '--sensor-noise', '1', '--vary', '0.1', '--seed', '3')
    a_dir, a = _run(tmp_path, 'a', '--n', '2', *args)
    b_dir, b = _run(tmp_path, 'b', '--n', '3', *args)
    c_dir, _ = _run(tmp_path, 'c', '--n', '2', *args)
    assert a['flights'] == b['flights'][:2]
    assert (a_dir / 'montecarlo.json').read_bytes() == (c_dir / 'montecarlo.json').read_bytes()
    f0, f1 = a['flights']
    assert f0['seeds'] != f1['seeds'] and f0['factors'] != f1['factors']
    assert all(0.9 <= v <= 1.1 for v in f0['factors'].values())
    assert (a_dir / 'errors.png').is_file() and (a_dir / 'factors.png').is_file()


def test_undisturbed_flights_equal_the_nominal(tmp_path):
    _, s = _run(tmp_path, 'none', '--n', '1')
    f = s['flights'][0]
    assert f['outcome'] == 'ok' and s['success_fraction'] == 1.0
    assert all(v == 0.0 for v in f['errors'].values())


def test_flight_seeds_come_from_the_study_seed_and_index():
    assert montecarlo.flight_seeds(0, 5) == montecarlo.flight_seeds(0, 5)
    assert montecarlo.flight_seeds(0, 5) != montecarlo.flight_seeds(1, 5)
    assert len(set(montecarlo.flight_seeds(0, 5).values())) == 3
    assert np.all(np.diff([montecarlo.flight_seeds(0, i)['wind'] for i in range(3)]) != 0)
