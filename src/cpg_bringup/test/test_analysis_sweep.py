"""run_sweep: parallel results in order (a local dask cluster), caching and resume,
failures recorded, progress text. tests: test_sweep_cluster.py runs one on a cluster
started from the command line and kills a worker."""
import io
import json
import os
import tempfile

import pytest

from cpg_bringup import progress
from cpg_bringup import sweep


# Module-level; the workers get them by value (cloudpickle: this module is not installed).
def square(point):
    if point.get('marker_dir'):
        fd, _ = tempfile.mkstemp(dir=point['marker_dir'], prefix=f"{point['x']}.")
        os.close(fd)
    return {'x': point['x'], 'y': point['x'] ** 2, 'pid': os.getpid()}


def flaky(point):
    if point['x'] == 3:
        raise ValueError('x = 3 is not allowed')
    if point['x'] == 4:
        return 'not a dict'
    if point['x'] == 5:
        return {'bad': object()}
    return {'y': point['x'] * 10}


def crash(point):
    if point['x'] == 1:
        os._exit(3)  # kills the worker process, as a segfault would
    return {'y': point['x']}


def test_parallel_results_in_order_and_in_two_processes(tmp_path):
    pts = [{'x': x} for x in range(8)]
    res = sweep.run_sweep(square, pts, tmp_path / 'c', workers=2, progress=False)
    assert [r['y'] for r in res] == [x * x for x in range(8)]
    assert all(r['pid'] != os.getpid() for r in res)
    assert len(list((tmp_path / 'c').glob('*.json'))) == 8


def test_resume_reuses_finished_points(tmp_path):
    marks = tmp_path / 'marks'
    marks.mkdir()
    cache = tmp_path / 'c'
    first = [{'x': x, 'marker_dir': str(marks)} for x in range(3)]
    sweep.run_sweep(square, first, cache, workers=1, progress=False)
    assert len(list(marks.iterdir())) == 3
    # "interrupted" sweep of 5 points, 3 already done: only 2 run
    more = [{'x': x, 'marker_dir': str(marks)} for x in range(5)]
    res = sweep.run_sweep(square, more, cache, workers=1, progress=False)
    assert [r['y'] for r in res] == [0, 1, 4, 9, 16]
    assert len(list(marks.iterdir())) == 5
    # a changed version string invalidates the cache
    sweep.run_sweep(square, more[:1], cache, workers=1, progress=False, version='v2')
    assert len(list(marks.iterdir())) == 6


def test_key_is_stable_and_order_insensitive():
    import numpy as np
    a = sweep.point_key({'bias': 0.1, 'freq_hz': 5.0})
    b = sweep.point_key({'freq_hz': np.float64(5.0), 'bias': 0.1})
    assert a == b
    assert a != sweep.point_key({'bias': 0.1, 'freq_hz': 5.000001})
    assert a == sweep.point_key({'bias': 0.1, 'freq_hz': 5.0})  # deterministic, no salt
    with pytest.raises(TypeError, match='not JSON-serializable'):
        sweep.point_key({'f': object()})


def test_failures_become_error_results_and_are_retried(tmp_path):
    pts = [{'x': x} for x in range(6)]
    res = sweep.run_sweep(flaky, pts, tmp_path, workers=2, progress=False)
    assert res[3]['error'].startswith('ValueError: x = 3')
    assert 'expected a dict' in res[4]['error']
    assert 'not JSON-serializable' in res[5]['error']
    assert [r['y'] for r in res[:3]] == [0, 10, 20]
    rec = json.loads((tmp_path / f"{sweep.point_key({'x': 3})}.json").read_text())
    assert rec['failed'] is True
    assert sweep.is_failure(sweep.load_results([{'x': 3}], tmp_path)[0])


def test_a_worker_that_dies_does_not_end_the_sweep(tmp_path):
    pts = [{'x': x} for x in range(4)]
    res = sweep.run_sweep(crash, pts, tmp_path, workers=2, progress=False)
    assert 'worker process died' in res[1]['error']
    assert [res[i]['y'] for i in (0, 2, 3)] == [0, 2, 3]


def test_progress_bar_log_mode_prints_about_every_ten_percent():
    buf = io.StringIO()
    bar = progress.ProgressBar(total=100, desc='t', unit='it', stream=buf, tty=False)
    for _ in range(100):
        bar.update()
    bar.close()
    lines = buf.getvalue().splitlines()
    assert 9 <= len(lines) <= 11
    assert lines[-1].startswith('t 100/100 100%') and 'it/s' in lines[-1]


def test_progress_bar_tty_mode_shows_eta_for_simulated_time():
    buf = io.StringIO()
    bar = progress.ProgressBar(total=2.0, desc='flight', unit='s sim', stream=buf, tty=True,
                               min_interval_s=0.0)
    bar.set(0.5)
    assert 'ETA' in bar.text() and '0.5/2' in bar.text() and '25%' in bar.text()
    bar.close()
    assert buf.getvalue().count('\r') >= 2 and buf.getvalue().endswith('\n')


def test_analysis_modules_import_no_rclpy_and_no_pyplot():
    import subprocess
    import sys
    code = ('import sys\n'
            'from cpg_bringup import progress\n'
            'from cpg_bringup.analysis import cli, figures, metrics, slow_dynamics, synthetic\n'
            'from cpg_bringup import sweep\n'
            'bad = [m for m in ("rclpy", "matplotlib.pyplot") if m in sys.modules]\n'
            'print(",".join(bad))\n')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == ''
