"""A sweep on a cluster started from the command line (`dask scheduler`, two `dask worker`
processes on localhost): a worker killed (SIGKILL) in the middle loses no point, and every
result equals the one computed in this process."""
import json
import os
import pathlib
import shutil
import signal
import subprocess
import sys
import threading
import time

import pytest

from cpg_bringup import sweep


def _point_function():
    """A deterministic numeric point: statistics of a seeded turbulence stream (~0.3 s).
    A closure, so that it travels by value (cloudpickle): the workers cannot import this
    test module."""
    def turbulence_point(point):
        import os
        import time

        import numpy as np

        from cpg_flight_sim.wind import WindField, WindParams
        f = WindField(WindParams(turbulence='moderate', seed=point['seed']), 0.001)
        g = f.turbulence_at_steps(0, 40000)
        time.sleep(0.2)
        return {'std': [float(v) for v in g.std(axis=0)], 'last': [float(v) for v in g[-1]],
                'pid': os.getpid(), 'sum': float(np.sum(g))}
    return turbulence_point


def _dask():
    exe = shutil.which('dask') or str(pathlib.Path(sys.executable).with_name('dask'))
    if not os.path.exists(exe):
        pytest.skip('the dask command is not installed')
    return exe


def _start(args, log):
    return subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)


def _stop(proc):
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(5)


def test_cluster_sweep_survives_a_killed_worker_and_equals_the_local_run(tmp_path):
    dask = _dask()
    sched_file = tmp_path / 'scheduler.json'
    log = open(tmp_path / 'cluster.log', 'w')
    procs = [_start([dask, 'scheduler', '--scheduler-file', str(sched_file), '--host',
                     '127.0.0.1', '--port', '0', '--no-dashboard'], log)]
    try:
        for _ in range(200):
            if sched_file.exists() and sched_file.stat().st_size > 0:
                break
            time.sleep(0.1)
        address = json.loads(sched_file.read_text())['address']
        for _ in range(2):
            procs.append(_start([dask, 'worker', address, '--nthreads', '1', '--nworkers', '1',
                                 '--no-dashboard', '--host', '127.0.0.1'], log))
        from distributed import Client
        with Client(address, timeout='30s') as c:
            c.wait_for_workers(2, timeout=60)
        points = [{'seed': s} for s in range(12)]
        cache = tmp_path / 'cache'
        victim = procs[1]
        killed = threading.Event()

        def kill_after_first_results():
            while not killed.is_set():
                if len(list(cache.glob('*.json'))) >= 3:
                    os.killpg(victim.pid, signal.SIGKILL)
                    killed.set()
                    return
                time.sleep(0.02)
        watcher = threading.Thread(target=kill_after_first_results, daemon=True)
        watcher.start()
        turbulence_point = _point_function()
        remote = sweep.run_sweep(turbulence_point, points, cache, scheduler=address,
                                 progress=False)
        killed.set()
        watcher.join(5)
        assert victim.poll() is not None                         # the worker was killed
        assert all('error' not in r for r in remote), remote
        assert len({r['pid'] for r in remote}) == 2               # both workers ran points
        local = sweep.run_sweep(turbulence_point, points, None, workers=1, progress=False)
        strip = [{k: v for k, v in r.items() if k != 'pid'} for r in remote]
        assert strip == [{k: v for k, v in r.items() if k != 'pid'} for r in local]
    finally:
        for p in reversed(procs):
            _stop(p)
        log.close()
