"""Latency statistics of the realtime loop, kept in the loop at O(1) per sample.

A realtime loop reports its own timing (as ros2_control's controller manager does): how
late each physics step's state was ready and how long each command took to take effect.
Sorting the samples for a percentile once a second would itself delay a 1 kHz tick by a
millisecond, so the samples go into a fixed histogram (10 us bins to 50 ms, one overflow
bin); a percentile is the upper edge of the bin that reaches it (so it errs by at most one
bin, on the late side) and the maximum is kept exactly.

No rclpy.
"""
from __future__ import annotations

import math

import numpy as np

BIN_S = 1e-5
N_BINS = 5000          # 0 .. 50 ms, then one overflow bin


class LatencyHistogram:
    """Non-negative durations [s] (negative ones count as 0): count, percentiles, max."""

    def __init__(self, bin_s: float = BIN_S, n_bins: int = N_BINS):
        if not (bin_s > 0.0 and n_bins >= 1):
            raise ValueError(f'bin_s = {bin_s!r}, n_bins = {n_bins!r}: both must be > 0')
        self.bin_s = float(bin_s)
        self._counts = np.zeros(int(n_bins) + 1, dtype=np.int64)
        self.count = 0
        self.max_s = 0.0

    def add(self, seconds: float) -> None:
        """One sample [s]; a non-finite one is ignored."""
        if not math.isfinite(seconds):
            return
        s = max(seconds, 0.0)
        self._counts[min(int(s / self.bin_s), self._counts.size - 1)] += 1
        self.count += 1
        if s > self.max_s:
            self.max_s = s

    def percentile(self, p: float) -> float:
        """Upper edge [s] of the bin holding the p-th percentile (0 < p <= 100); for a
        sample in the overflow bin, the maximum. NaN without samples."""
        if not 0.0 < p <= 100.0:
            raise ValueError(f'percentile p = {p!r}: must be in (0, 100]')
        if self.count == 0:
            return math.nan
        rank = math.ceil(p / 100.0 * self.count)
        b = int(np.searchsorted(np.cumsum(self._counts), rank))
        if b >= self._counts.size - 1:
            return self.max_s
        return min((b + 1) * self.bin_s, self.max_s)

    def count_above(self, seconds: float) -> int:
        """Samples later than `seconds`, to within one bin (a bin counts when its lower
        edge is at or beyond `seconds`); `seconds` should be a multiple of the bin."""
        b = int(math.ceil(seconds / self.bin_s - 1e-9))
        return int(self._counts[min(b, self._counts.size - 1):].sum())

    def reset(self) -> None:
        self._counts[:] = 0
        self.count = 0
        self.max_s = 0.0
