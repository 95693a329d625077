"""Parallel, cached, resumable parameter sweeps on dask.distributed: `run_sweep`.

`run_sweep(fn, points, cache_dir)` evaluates `fn(point)` for every point as tasks of a
`dask.distributed` cluster: a `LocalCluster` of worker processes sized to the machine
(one thread each) by default, or a running cluster given by its scheduler's address
(``scheduler='tcp://host:8786'``, or the environment variable ``CPG_DASK_SCHEDULER``;
started with ``dask scheduler`` and ``dask worker ADDRESS``). Each finished point is
written at once, atomically, by this process, to ``cache_dir/<key>.json`` where ``key`` is
a SHA-256 of the point's canonical JSON (sorted keys, floats by `repr`), so an
interrupted sweep run again reuses every finished point and runs only the rest, and the
workers need no shared disk.

A worker that dies (killed, preempted, a segfault) loses no point: the scheduler runs its
points again on the other workers. A point that keeps killing its workers (more than the
scheduler's ``distributed.scheduler.allowed-failures``, 3 on the local cluster) gives
``{'error': 'worker process died ... (KilledWorker)'}``; the sweep goes on. A point whose
`fn` raises or returns something that is not a JSON-serializable dict gives
``{'error': '<Type>: <message>', 'traceback': '...'}``. Failed points are cached too (for
inspection) but are run again on the next call unless ``retry_failed=False``.

The result of a point does not depend on where it ran: the same function on the same
point gives the same bits on any worker (the project's numerics are deterministic,
seeded, and use no threads), so a sweep on a cluster equals the local one.

Requirements on `fn`: a callable `fn(point) -> dict`, picklable: a module-level function
goes by reference (the workers import its module: the project's modules, or the caller's
own when the workers share its sys.path, as a LocalCluster's do), a closure or lambda by
value (cloudpickle). The dashboard
address is printed when the scheduler serves one (its pages need `bokeh`, which is not a
requirement). This module imports dask only when a sweep runs on a cluster, so importing
it stays light.
"""
from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
import tempfile
import time
import traceback

from .progress import ProgressBar

#: The environment variable naming a running scheduler (`--scheduler` of the commands).
SCHEDULER_ENV = 'CPG_DASK_SCHEDULER'
#: Deaths of workers running a point that it survives (rerun elsewhere); one more and it is
#: declared their killer (KilledWorker). For clusters this process starts (LocalCluster):
#: dask's default. Fewer would also fail innocent points that were queued on the same dying
#: workers as a point that kills every worker it runs on.
ALLOWED_FAILURES = 3


def canonical(obj):
    """Plain-JSON form of a point or result: numpy scalars/arrays -> Python, tuples -> lists.

    Raises TypeError (naming the offending type) for anything JSON cannot hold.
    """
    if obj is None or isinstance(obj, (bool, str)):
        return obj
    if isinstance(obj, int):
        return int(obj)
    if isinstance(obj, float):
        return float(obj)
    if isinstance(obj, dict):
        out = {}
        for k, v in obj.items():
            if not isinstance(k, str):
                raise TypeError(f'dict keys must be str, got {type(k).__name__} {k!r}')
            out[k] = canonical(v)
        return out
    if isinstance(obj, (list, tuple)):
        return [canonical(v) for v in obj]
    # numpy without importing it: scalars have .item(), arrays .tolist()
    tolist = getattr(obj, 'tolist', None)
    if callable(tolist) and hasattr(obj, 'dtype'):
        return canonical(tolist())
    raise TypeError(f'not JSON-serializable: {type(obj).__name__} {obj!r:.80}')


def point_key(point, version: str = '') -> str:
    """Stable cache key of a point: the first 24 hex digits of SHA-256 of its canonical JSON.

    `version` is mixed in; change it when `fn` changes so old results are not reused.
    """
    text = json.dumps({'point': canonical(point), 'version': version},
                      sort_keys=True, separators=(',', ':'))
    return hashlib.sha256(text.encode('utf-8')).hexdigest()[:24]


def _write_json_atomic(path: Path, data) -> None:
    fd, tmp = tempfile.mkstemp(dir=str(path.parent), prefix='.' + path.name, suffix='.tmp')
    try:
        with os.fdopen(fd, 'w') as f:
            json.dump(data, f, sort_keys=True)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def _read_cache(path: Path, cpoint):
    """The cached record for `cpoint`, or None if absent, unreadable or for another point."""
    try:
        with open(path) as f:
            rec = json.load(f)
    except (OSError, ValueError):
        return None
    if not isinstance(rec, dict) or rec.get('point') != cpoint or 'result' not in rec:
        return None
    return rec


def _error_result(exc: BaseException, tb: str = '') -> dict:
    return {'error': f'{type(exc).__name__}: {exc}', 'traceback': tb}


def _compute(fn, point) -> dict:
    """Run one point (in a worker or in this process); never raises: the cache record
    {'result', 'elapsed_s', 'failed', 'finished_unix', 'pid'}."""
    t0 = time.monotonic()
    try:
        result = fn(point)
        if not isinstance(result, dict):
            raise TypeError(f'fn returned {type(result).__name__}, expected a dict')
        result = canonical(result)
        json.dumps(result)  # fail here, not when caching
    except Exception as exc:  # noqa: BLE001 -- every failure becomes a result
        result = _error_result(exc, traceback.format_exc())
    return {'result': result, 'elapsed_s': time.monotonic() - t0, 'failed': 'error' in result,
            'finished_unix': time.time(), 'pid': os.getpid()}


def _store(cache_path, cpoint, rec) -> dict:
    """Write a point's record to its cache file; its result (with a warning if not)."""
    result = rec['result']
    if cache_path is None:
        return result
    try:
        _write_json_atomic(Path(cache_path), dict(rec, point=cpoint))
    except (OSError, TypeError, ValueError) as exc:
        result = dict(result)
        result.setdefault('cache_warning', f'{type(exc).__name__}: {exc}')
    return result


def default_workers() -> int:
    """Default number of local worker processes: os.cpu_count()."""
    return os.cpu_count() or 1


def run_sweep(fn, points, cache_dir, workers: int | None = None, desc: str = '',
              progress: bool = True, *, version: str = '', retry_failed: bool = True,
              scheduler: str | None = None, stream=None) -> list:
    """Evaluate `fn(point)` for each point, in parallel, caching each result on disk.

    Args:
        fn: callable `fn(point) -> dict` (JSON-serializable; numpy scalars and arrays are
            converted).
        points: sequence of JSON-serializable points (dicts, numbers, lists...).
            Equal points are evaluated once.
        cache_dir: directory for the per-point JSON files (created); None disables caching.
        workers: local worker processes (default `os.cpu_count()`); 1 or 0 runs in this
            process (same caching and error capture, easier debugging). Ignored with a
            scheduler (the cluster has its own).
        desc: label of the progress bar.
        progress: show the progress bar (and the dashboard address) on stderr.
        version: mixed into every key (see `point_key`).
        retry_failed: run again the points whose cached result is an error.
        scheduler: address of a running dask scheduler ('tcp://host:port'); default the
            environment's CPG_DASK_SCHEDULER, else a LocalCluster of `workers` processes.
        stream: where the progress bar writes (default stderr).

    Returns:
        list of result dicts, one per point, in the order of `points`; a failed
        point's result is ``{'error': str, 'traceback': str}``.

    KeyboardInterrupt cancels the points not finished and re-raises; every finished point
    is already on disk. A local cluster is always shut down before this returns.
    """
    points = list(points)
    cpoints = [canonical(p) for p in points]  # raises TypeError early on a bad point
    keys = [point_key(p, version) for p in cpoints]
    cache = None
    if cache_dir is not None:
        cache = Path(cache_dir)
        cache.mkdir(parents=True, exist_ok=True)

    unique = {}  # key -> index of first occurrence
    for i, k in enumerate(keys):
        unique.setdefault(k, i)
    results = {}
    for k, i in unique.items():
        if cache is None:
            continue
        rec = _read_cache(cache / f'{k}.json', cpoints[i])
        if rec is None:
            continue
        if retry_failed and isinstance(rec['result'], dict) and 'error' in rec['result']:
            continue
        results[k] = rec['result']
    todo = [k for k in unique if k not in results]

    def path_of(k):
        return None if cache is None else str(cache / f'{k}.json')

    n_failed = sum(1 for r in results.values() if 'error' in r)
    n_cached = len(results)
    bar = ProgressBar(total=len(unique), desc=desc or 'sweep', unit='pts', stream=stream,
                      enabled=progress, initial=n_cached)

    def note():
        parts = [f'{n_cached} cached'] if n_cached else []
        if n_failed:
            parts.append(f'{n_failed} failed')
        return ', '.join(parts)

    if results:
        bar.set(n_cached, extra=note())

    def done(k, rec):
        nonlocal n_failed
        res = _store(path_of(k), cpoints[unique[k]], rec)
        results[k] = res
        if 'error' in res:
            n_failed += 1
        bar.update(1, extra=note())

    scheduler = scheduler or os.environ.get(SCHEDULER_ENV) or None
    try:
        if workers is None:
            workers = default_workers()
        if not todo:
            pass
        elif workers <= 1 and scheduler is None:
            for k in todo:
                done(k, _compute(fn, points[unique[k]]))
        else:
            _run_dask(fn, points, unique, todo, workers, scheduler, done, desc,
                      bar if progress else None)
    finally:
        bar.close()
    return [dict(results[k]) for k in keys]


def _run_dask(fn, points, unique, todo, workers, scheduler, done, desc, bar):
    import dask
    from distributed import as_completed, Client, LocalCluster
    cluster = None
    with dask.config.set({'distributed.scheduler.allowed-failures': ALLOWED_FAILURES}):
        if scheduler is None:
            import logging
            cluster = LocalCluster(n_workers=min(workers, len(todo)), threads_per_worker=1,
                                   processes=True, silence_logs=logging.ERROR,
                                   dashboard_address=':0' if _has_bokeh() else None)
            client = Client(cluster)
        else:
            client = Client(scheduler, timeout='30s')
    futures = {}
    try:
        link = _dashboard(client)
        if link and bar is not None:
            print(f'dask dashboard: {link}', file=bar.stream, flush=True)
        tag = (desc or 'sweep').replace(' ', '_')
        for k in todo:
            f = client.submit(_compute, fn, points[unique[k]], key=f'{tag}-{k}', pure=False)
            futures[f] = k
        for f in as_completed(list(futures)):
            k = futures[f]
            if f.status == 'finished':
                rec = f.result()
            else:
                exc = f.exception()
                name = type(exc).__name__
                text = (f'worker process died while running this point ({name}: {exc}); '
                        'the scheduler ran it again until allowed-failures')
                rec = {'result': {'error': text if name == 'KilledWorker' else
                                  f'{name}: {exc}', 'traceback': ''},
                       'elapsed_s': 0.0, 'failed': True, 'finished_unix': time.time(),
                       'pid': None}
            done(k, rec)
    except BaseException:
        client.cancel(list(futures), force=True)
        raise
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def use_scheduler(address: str | None) -> None:
    """A command's --scheduler: every run_sweep of this process then runs on that scheduler
    (through CPG_DASK_SCHEDULER, which the sweeps read); None changes nothing."""
    if address:
        os.environ[SCHEDULER_ENV] = address


def _has_bokeh() -> bool:
    import importlib.util
    return importlib.util.find_spec('bokeh') is not None


def _dashboard(client):
    """The dashboard's address, or None when the scheduler serves none (its pages need
    bokeh: without it here, the scheduler, of the same environment, serves only a notice)."""
    if not _has_bokeh():
        return None
    try:
        services = client.scheduler_info().get('services', {})
        return client.dashboard_link if 'dashboard' in services else None
    except Exception:  # noqa: BLE001 -- a missing dashboard is no error
        return None


def load_results(points, cache_dir, version: str = '') -> list:
    """Cached results of `points` without running anything (None where absent)."""
    cache = Path(cache_dir)
    out = []
    for p in points:
        cp = canonical(p)
        rec = _read_cache(cache / f'{point_key(cp, version)}.json', cp)
        out.append(None if rec is None else rec['result'])
    return out


def is_failure(result) -> bool:
    """True for a missing result or an ``{'error': ...}`` one."""
    return result is None or (isinstance(result, dict) and 'error' in result)


__all__ = ['run_sweep', 'point_key', 'canonical', 'load_results', 'is_failure',
           'default_workers', 'SCHEDULER_ENV', 'use_scheduler']
