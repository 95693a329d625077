"""The measured tables in README.md and docs/ are what cpg_bringup.docs_tables generates
from the committed run outputs in docs/results/ (no number copied by hand)."""
import json
import pathlib

from cpg_bringup import docs_tables

ROOT = pathlib.Path(__file__).resolve().parents[3]


def test_every_generated_block_matches_its_data():
    assert docs_tables.stale(ROOT) == [], (
        'run python -m cpg_bringup.docs_tables (the data are in docs/results/)')


def test_every_table_is_in_the_docs():
    text = ''.join(p.read_text() for p in docs_tables.markdown_files(ROOT) if p.is_file())
    for name in docs_tables.BLOCKS:
        assert f'<!-- docs_tables: {name} -->' in text, name


def test_the_printout_is_the_summary_s_figures():
    summary = json.loads((ROOT / 'docs/results/paper_flight.summary.json').read_text())
    text = docs_tables.paper_flight_printout(ROOT)
    turn = summary['flight']['turn_steady']
    line = next(x for x in text.splitlines() if x.startswith('turn_steady'))
    assert f"{turn['mean_roll_deg']:.1f}" in line and f"{turn['mean_yaw_rate_deg_s']:.1f}" in line
    lost = sum(c['lost'] for c in summary['topic_counts'].values())
    assert f'{lost} lost' in text


def test_the_fit_count_is_counted_from_the_fits():
    data = json.loads((ROOT / 'docs/results/slow_dynamics.json').read_text())
    ok = sum(fit['success'] for c in data['changes'] for s in c['signals'].values()
             for fit in s.values())
    text = docs_tables.slow_dynamics_fits(ROOT)
    assert f"{ok} of {data['n_fits']} fits pass" in text
    assert text.count('(failed)') == data['n_fits'] - ok


def test_render_refuses_an_unknown_block():
    text = '<!-- docs_tables: nope -->\nx\n<!-- /docs_tables -->\n'
    try:
        docs_tables.render(text, ROOT)
    except ValueError as error:
        assert 'nope' in str(error)
    else:
        raise AssertionError('an unknown block was accepted')
