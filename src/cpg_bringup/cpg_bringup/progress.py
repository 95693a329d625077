"""A tiny progress bar on stderr, for sweeps and for long single runs.

No dependencies. On a terminal it redraws one line (done/total, percent, rate,
ETA) at most every `min_interval_s`; when the stream is not a terminal (CI logs,
pipes) it stays quiet except for one line each time another ~10 % is done and a
final line, so logs remain readable.

Use it for iterations of simulated time as well as for counted items::

    bar = ProgressBar(total=t_end_s, desc='flight', unit='s sim')
    while t < t_end_s:
        ...
        bar.set(t)
    bar.close()
"""
from __future__ import annotations

import sys
import time


def _format_duration(seconds: float) -> str:
    if seconds != seconds or seconds in (float('inf'), float('-inf')):  # NaN or inf
        return '?'
    seconds = int(round(max(seconds, 0.0)))
    h, rem = divmod(seconds, 3600)
    m, s = divmod(rem, 60)
    return f'{h:d}:{m:02d}:{s:02d}' if h else f'{m:02d}:{s:02d}'


def _format_amount(x: float) -> str:
    return f'{int(round(x))}' if abs(x - round(x)) < 1e-9 else f'{x:.3g}'


class ProgressBar:
    """Progress of `total` units of work (items, or seconds of simulated time).

    Args:
        total: the amount at completion (> 0; 0 is allowed and means "nothing to do").
        desc: a short label printed first.
        unit: the unit of `total` for the rate ('it', 's sim', 'pts').
        stream: where to write (default `sys.stderr`).
        enabled: False makes every call a no-op.
        tty: force terminal (True) or log (False) mode; None asks `stream.isatty()`.
        min_interval_s: minimum wall time between two terminal redraws.
        log_step: in log mode, print when another `log_step` fraction is done.
        initial: amount already done (e.g. cached sweep points); it does not
            count towards the rate.
    """

    def __init__(self, total: float, desc: str = '', unit: str = 'it', stream=None,
                 enabled: bool = True, tty: bool | None = None,
                 min_interval_s: float = 0.1, log_step: float = 0.1,
                 initial: float = 0.0, width: int = 24):
        if total < 0:
            raise ValueError(f'ProgressBar: total={total!r} must be >= 0')
        self.total = float(total)
        self.desc = desc
        self.unit = unit
        self.stream = sys.stderr if stream is None else stream
        self.enabled = enabled
        if tty is None:
            isatty = getattr(self.stream, 'isatty', None)
            try:
                tty = bool(isatty()) if isatty else False
            except (ValueError, OSError):
                tty = False
        self.tty = tty
        self.min_interval_s = min_interval_s
        self.log_step = log_step
        self.width = width
        self.initial = float(initial)
        self.n = float(initial)
        self.extra = ''
        self._t0 = time.monotonic()
        self._last_draw = -float('inf')
        self._next_log = self._log_threshold(self.n)
        self._closed = False
        if self.enabled and self.tty:
            self._draw(force=True)

    # -- public -------------------------------------------------------------------------
    def update(self, n: float = 1.0, extra: str | None = None) -> None:
        """Add `n` units done; `extra` replaces the trailing note (e.g. '2 failed')."""
        self.set(self.n + n, extra)

    def set(self, value: float, extra: str | None = None) -> None:
        """Set the amount done to `value` (for simulated time: the current t)."""
        self.n = float(value)
        if extra is not None:
            self.extra = extra
        if not self.enabled or self._closed:
            return
        if self.tty:
            self._draw()
        elif self.n >= self._next_log and self.n < self.total:
            self._write_line()
            self._next_log = self._log_threshold(self.n)

    def __call__(self, value: float, total: float | None = None) -> None:
        """Callback form, `progress(t, duration)` as `ClosedLoop.run(progress=...)` calls it."""
        if total is not None and total != self.total:
            self.total = float(total)
            self._next_log = self._log_threshold(self.n)
        self.set(value)

    def close(self) -> None:
        """Print the final state (once)."""
        if self._closed:
            return
        self._closed = True
        if not self.enabled:
            return
        if self.tty:
            self._draw(force=True)
            self.stream.write('\n')
        else:
            self._write_line()
        self.stream.flush()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    # -- text ---------------------------------------------------------------------------
    @property
    def elapsed_s(self) -> float:
        """Wall seconds since the bar was made."""
        return time.monotonic() - self._t0

    def rate(self) -> float:
        """Units per wall second since the start (cached initial work excluded)."""
        el = self.elapsed_s
        return (self.n - self.initial) / el if el > 0 else float('nan')

    def eta_s(self) -> float:
        """Estimated wall seconds to completion at the current rate (NaN if unknown)."""
        r = self.rate()
        if not r or r != r or r <= 0:
            return float('nan')
        return max(self.total - self.n, 0.0) / r

    def text(self) -> str:
        """The status line, e.g. 'sweep  12/40  30% [#######...] 1.5 pts/s ETA 00:19'."""
        frac = self.n / self.total if self.total > 0 else 1.0
        frac = min(max(frac, 0.0), 1.0)
        filled = int(round(frac * self.width))
        bar = '#' * filled + '.' * (self.width - filled)
        r = self.rate()
        rate = f'{r:.3g} {self.unit}/s' if r == r else f'? {self.unit}/s'
        parts = [self.desc] if self.desc else []
        parts.append(f'{_format_amount(self.n)}/{_format_amount(self.total)}')
        parts.append(f'{100 * frac:3.0f}%')
        parts.append(f'[{bar}]')
        parts.append(rate)
        if self.n >= self.total:
            parts.append(f'in {_format_duration(self.elapsed_s)}')
        else:
            parts.append(f'ETA {_format_duration(self.eta_s())}')
        if self.extra:
            parts.append(self.extra)
        return ' '.join(parts)

    def _log_threshold(self, n: float) -> float:
        if self.total <= 0:
            return float('inf')
        step = self.log_step * self.total
        return (int(n / step + 1e-9) + 1) * step

    def _draw(self, force: bool = False) -> None:
        now = time.monotonic()
        if not force and now - self._last_draw < self.min_interval_s:
            return
        self._last_draw = now
        self.stream.write('\r' + self.text() + '\x1b[K')
        self.stream.flush()

    def _write_line(self) -> None:
        self.stream.write(self.text() + '\n')
        self.stream.flush()
