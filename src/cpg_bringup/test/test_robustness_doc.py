"""The robustness page generator: rows from montecarlo.json content, Wilson intervals,
the generated block replaced between its markers and nothing else touched."""
import numpy as np

from cpg_bringup.studies import robustness


def _study(outcomes, t_end=6.0):
    flights = []
    for oc, n in outcomes.items():
        for _ in range(n):
            flights.append({'outcome': oc, 't_end_s': t_end if oc == 'ground' else 30.0,
                            'errors': {}, 'factors': {},
                            'departure_s': {'roll': 5.0 if oc == 'ground' else None}})
    n = len(flights)
    return {'scenario': 'paper_flight', 'duration_s': 30.0, 'seed': 0, 'n': n,
            'success_fraction': outcomes.get('ok', 0) / n, 'outcomes': outcomes,
            'tracking_error': {'roll_rms_deg': {'median': 1.5}}, 'flights': flights,
            'first_departure_of_failed': {'roll': outcomes.get('ground', 0)}}


def test_rows_report_fractions_failures_and_crash_times():
    row = robustness._row('x', 'a condition', ['--vary', '0.1'],
                          _study({'ok': 3, 'ground': 1}, t_end=7.25))
    cells = [c.strip() for c in row.strip('|').split('|')]
    assert cells[:7] == ['a condition', '`--vary 0.1`', '4', '0.75', 'ground 1', 'ground',
                         '7.2']
    assert cells[7:10] == ['roll 1', '5.0', '1.50']


def test_wilson_interval_brackets_the_fraction():
    lo, hi = robustness.wilson_interval([0.0, 0.5, 1.0], [100, 20, 1])
    assert lo[0] == 0.0 and 0.0 < hi[0] < 0.05          # 0/100: at most ~3.7 %
    assert lo[1] < 0.5 < hi[1]
    assert hi[2] == 1.0 and 0.1 < lo[2] < 0.3            # one flight says little
    assert np.all(lo <= hi)


def test_block_replaced_between_markers(tmp_path):
    page = tmp_path / 'p.md'
    page.write_text(f'# title\n\nprose\n\n{robustness.BEGIN}\nold\n{robustness.END}\n\nafter\n')
    robustness._replace_between(page, 'new table')
    text = page.read_text()
    assert 'old' not in text and 'new table' in text
    assert text.startswith('# title\n\nprose\n') and text.endswith('\nafter\n')
