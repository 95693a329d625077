"""What the live view draws beyond the forwarded topics, as plain numbers (no rclpy, no Foxglove).

* :class:`Trail`: the c.g.'s path in ``odom`` (ENU), a point every ``spacing_m`` of travel,
  the last ``max_points`` kept.
* :func:`wing_force_arrows`: per wing, the arrow of its aerodynamic force: from the point
  at the radius of the second moment of area (r_2, where a quasi-steady force of
  ``q ~ r^2`` concentrates; ``sqrt(sum c r^2 dr / sum c dr)`` over the blade elements) on
  the pitch axis, along the force (base_link, FLU), ``scale_m_per_n`` metres per newton.
* :func:`chain_pose`: a frame's pose in another from a set of parent -> child transforms
  (what a /tf message carries).
"""

from __future__ import annotations

from collections import deque
import math
from typing import Dict, Iterable, List, Optional, Tuple

import numpy as np

__all__ = ['Trail', 'chain_pose', 'wing_force_arrows', 'second_moment_radius',
           'quat_x_to', 'quat_to_matrix']


def quat_to_matrix(q) -> np.ndarray:
    """Rotation matrix of a unit quaternion (x, y, z, w)."""
    x, y, z, w = (float(v) for v in q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def quat_x_to(direction) -> Tuple[float, float, float, float]:
    """Unit quaternion (x, y, z, w) turning +x onto ``direction`` (shortest arc)."""
    d = np.asarray(direction, dtype=float)
    n = float(np.linalg.norm(d))
    if n == 0.0 or not math.isfinite(n):
        return (0.0, 0.0, 0.0, 1.0)
    d = d / n
    c = float(d[0])                      # cos of the angle between x and d
    if c < -1.0 + 1e-12:                 # opposite: half a turn about z
        return (0.0, 0.0, 1.0, 0.0)
    axis = np.array([0.0, -d[2], d[1]])  # x cross d
    w = 1.0 + c
    q = np.array([axis[0], axis[1], axis[2], w])
    q /= np.linalg.norm(q)
    return tuple(float(v) for v in q)


def chain_pose(transforms: Dict[str, Tuple[str, np.ndarray, np.ndarray]], child: str,
               root: str) -> Optional[Tuple[np.ndarray, np.ndarray]]:
    """Pose (p, R) of frame ``child`` in ``root`` from ``{child: (parent, t, q)}``; None if
    the chain does not reach ``root``."""
    p, r = np.zeros(3), np.eye(3)
    seen = 0
    while child != root:
        if child not in transforms or seen > len(transforms):
            return None
        parent, t, q = transforms[child]
        rr = quat_to_matrix(q)
        p, r = rr @ p + np.asarray(t, dtype=float), rr @ r
        child = parent
        seen += 1
    return p, r


def second_moment_radius(r: np.ndarray, c: np.ndarray, dr: np.ndarray) -> float:
    """r_2 = sqrt(sum c r^2 dr / sum c dr) of the blade elements [m]."""
    area = float(np.sum(c * dr))
    return math.sqrt(float(np.sum(c * r * r * dr)) / area) if area > 0 else 0.0


def wing_force_arrows(wing_poses: Iterable[Tuple[np.ndarray, np.ndarray]],
                      forces_flu: Iterable[np.ndarray], r2_m: float, scale_m_per_n: float
                      ) -> List[Tuple[np.ndarray, Tuple[float, float, float, float], float]]:
    """(origin in base_link, orientation turning +x along the force, length [m]) per wing.

    wing_poses: (p, R) of each wing's chord link in base_link, right then left (their span
    runs along -y and +y of the link respectively).
    """
    out = []
    for (p, r), f, sign in zip(wing_poses, forces_flu, (-1.0, 1.0)):
        origin = p + r @ np.array([0.0, sign * r2_m, 0.0])
        f = np.asarray(f, dtype=float)
        out.append((origin, quat_x_to(f), float(np.linalg.norm(f)) * scale_m_per_n))
    return out


class Trail:
    """The recent path of a point: a new point once it has moved ``spacing_m``."""

    def __init__(self, max_points: int = 3000, spacing_m: float = 0.05):
        self.max_points = int(max_points)
        self.spacing_m = float(spacing_m)
        self._points: deque = deque(maxlen=max(self.max_points, 1))
        self.count = 0           # points kept since the start (the oldest may be gone)

    def add(self, p) -> bool:
        """Offer a position; True if it was kept."""
        p = tuple(float(v) for v in p)
        if not all(math.isfinite(v) for v in p) or self.max_points == 0:
            return False
        if self._points:
            last = self._points[-1]
            if math.dist(last, p) < self.spacing_m:
                return False
        self._points.append(p)
        self.count += 1
        return True

    def chunks(self, size: int, since: int = 0) -> List[Tuple[int, List[Tuple[float, ...]]]]:
        """(k, points) of the chunks k (points k size .. (k + 1) size - 1 of those kept
        since the start, each with the last point of the chunk before it, so the pieces
        join) that hold a point added at or after number ``since``, oldest first."""
        pts = list(self._points)
        first = self.count - len(pts)          # number of pts[0]
        if not pts:
            return []
        out = []
        for k in range(max(since, first) // size, (self.count - 1) // size + 1):
            a = max(k * size - 1, first)
            b = min((k + 1) * size, self.count)
            seg = pts[a - first:b - first]
            if len(seg) >= 2:
                out.append((k, seg))
        return out

    def first_chunk(self, size: int) -> int:
        """The oldest chunk that still holds a kept point."""
        return (self.count - len(self._points)) // size

    @property
    def points(self) -> List[Tuple[float, float, float]]:
        return list(self._points)
