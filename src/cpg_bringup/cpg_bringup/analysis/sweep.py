"""Parallel, cached, resumable parameter sweeps: `run_sweep`.

`run_sweep(fn, points, cache_dir)` evaluates `fn(point)` for every point in
worker processes (`concurrent.futures.ProcessPoolExecutor`, 'spawn' start
method by default: no fork of a process that may hold threads or open
matplotlib/ROS state). Each finished point is written at once, atomically, to
``cache_dir/<key>.json`` where ``key`` is a SHA-256 of the point's canonical JSON
(sorted keys, floats by `repr`), so an interrupted sweep run again reuses every
finished point and runs only the rest.

A point whose `fn` raises, returns something that is not a JSON-serializable
dict, or kills its worker process gives the result
``{'error': '<Type>: <message>', 'traceback': '...'}``; the sweep goes on.
Failed points are cached too (for inspection) but are run again on the next
call unless ``retry_failed=False``.

Requirements on `fn`: a module-level function (picklable by reference, importable
by a fresh interpreter); a script that calls `run_sweep` needs the usual
``if __name__ == '__main__':`` guard. This module imports only the standard
library, so workers start light; they run with one BLAS/OpenMP thread each
(unless the environment already says otherwise) so that `workers` processes do
not oversubscribe the cores.
"""
from __future__ import annotations

import concurrent.futures as cf
from concurrent.futures.process import BrokenProcessPool
import hashlib
import json
import multiprocessing
import os
from pathlib import Path
import tempfile
import time
import traceback

from .progress import ProgressBar

_THREAD_VARS = ('OMP_NUM_THREADS', 'OPENBLAS_NUM_THREADS', 'MKL_NUM_THREADS',
                'NUMEXPR_NUM_THREADS')
#: A point whose worker died this many times is run alone in its own process.
_MAX_SHARED_CRASHES = 2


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


def _evaluate(fn, point, cpoint, cache_path: str | None) -> dict:
    """Run one point (in a worker or in-process); never raises; writes the cache file."""
    t0 = time.monotonic()
    try:
        result = fn(point)
        if not isinstance(result, dict):
            raise TypeError(f'fn returned {type(result).__name__}, expected a dict')
        result = canonical(result)
        json.dumps(result)  # fail here, not when caching
    except Exception as exc:  # noqa: BLE001 -- every failure becomes a result
        result = _error_result(exc, traceback.format_exc())
    rec = {'point': cpoint, 'result': result, 'elapsed_s': time.monotonic() - t0,
           'failed': 'error' in result, 'finished_unix': time.time()}
    if cache_path is not None:
        try:
            _write_json_atomic(Path(cache_path), rec)
        except (OSError, TypeError, ValueError) as exc:
            result = dict(result)
            result.setdefault('cache_warning', f'{type(exc).__name__}: {exc}')
    return result


def _worker_init() -> None:
    for var in _THREAD_VARS:
        os.environ.setdefault(var, '1')


def default_workers() -> int:
    """Default number of worker processes: os.cpu_count()."""
    return os.cpu_count() or 1


def run_sweep(fn, points, cache_dir, workers: int | None = None, desc: str = '',
              progress: bool = True, *, version: str = '', retry_failed: bool = True,
              mp_context: str = 'spawn', stream=None) -> list:
    """Evaluate `fn(point)` for each point, in parallel, caching each result on disk.

    Args:
        fn: module-level callable `fn(point) -> dict` (JSON-serializable; numpy
            scalars and arrays are converted).
        points: sequence of JSON-serializable points (dicts, numbers, lists...).
            Equal points are evaluated once.
        cache_dir: directory for the per-point JSON files (created); None disables caching.
        workers: number of processes (default `os.cpu_count()`); 1 or 0 runs
            in this process (same caching and error capture, easier debugging).
        desc: label of the progress bar.
        progress: show the progress bar on stderr.
        version: mixed into every key (see `point_key`).
        retry_failed: run again the points whose cached result is an error.
        mp_context: multiprocessing start method, 'spawn' (default) or 'forkserver'.
        stream: where the progress bar writes (default stderr).

    Returns:
        list of result dicts, one per point, in the order of `points`; a failed
        point's result is ``{'error': str, 'traceback': str}``.

    KeyboardInterrupt cancels the points not started and re-raises; every
    finished point is already on disk.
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

    def done(k, res):
        nonlocal n_failed
        results[k] = res
        if 'error' in res:
            n_failed += 1
        bar.update(1, extra=note())

    try:
        if workers is None:
            workers = default_workers()
        if workers <= 1:
            for k in todo:
                i = unique[k]
                done(k, _evaluate(fn, points[i], cpoints[i], path_of(k)))
        else:
            _check_main_importable(mp_context)
            _run_pool(fn, points, cpoints, unique, todo, workers, mp_context, path_of, done)
    finally:
        bar.close()
    return [dict(results[k]) for k in keys]


def _check_main_importable(mp_context: str) -> None:
    """Spawned workers re-run the main script by path; refuse early when there is none.

    Otherwise every point would fail in its worker (e.g. a sweep started from
    `python - < script` or a notebook cell saved nowhere) and be cached as an error.
    """
    import sys
    main = sys.modules.get('__main__')
    path = getattr(main, '__file__', None)
    if mp_context in ('spawn', 'forkserver') and path and not os.path.isfile(path):
        raise RuntimeError(f'run_sweep: worker processes ({mp_context}) re-import the main '
                           f'script, but __main__ is {path!r}, not a file; run the sweep '
                           'from a script file or a module (python -m ...), or pass workers=1')


def _run_pool(fn, points, cpoints, unique, todo, workers, mp_context, path_of, done):
    ctx = multiprocessing.get_context(mp_context)
    crashes = {k: 0 for k in todo}
    pending = list(todo)
    while pending:
        shared = [k for k in pending if crashes[k] < _MAX_SHARED_CRASHES]
        alone = [k for k in pending if crashes[k] >= _MAX_SHARED_CRASHES]
        pending = []
        # points that already killed shared pools: one process each, so they hurt no other
        for k in alone:
            i = unique[k]
            with cf.ProcessPoolExecutor(1, mp_context=ctx, initializer=_worker_init) as ex:
                try:
                    res = ex.submit(_evaluate, fn, points[i], cpoints[i], path_of(k)).result()
                except BrokenProcessPool as exc:
                    res = {'error': f'worker process died (BrokenProcessPool: {exc}); '
                                    f'the point crashed its process {crashes[k] + 1} times',
                           'traceback': ''}
                except Exception as exc:  # noqa: BLE001 -- e.g. fn or point not picklable
                    res = _error_result(exc, traceback.format_exc())
            done(k, res)
        if not shared:
            break
        ex = cf.ProcessPoolExecutor(min(workers, len(shared)), mp_context=ctx,
                                    initializer=_worker_init)
        try:
            futs = {ex.submit(_evaluate, fn, points[unique[k]], cpoints[unique[k]],
                              path_of(k)): k for k in shared}
            for fut in cf.as_completed(futs):
                k = futs[fut]
                try:
                    res = fut.result()
                except BrokenProcessPool:
                    crashes[k] += 1
                    pending.append(k)
                    continue
                except Exception as exc:  # noqa: BLE001 -- pickling errors and the like
                    res = _error_result(exc, traceback.format_exc())
                done(k, res)
        except BaseException:
            ex.shutdown(wait=False, cancel_futures=True)
            raise
        else:
            ex.shutdown(wait=True)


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
           'default_workers']
