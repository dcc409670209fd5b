"""The one polyline type: points (N, 2) or (N, 3) [m] with arc-length queries in the plan.

Used for scenario routes, the pure-pursuit path and the tunnel's route-graph routes
(:class:`lhd_mujoco.tunnel.topology.Route` adds drift widths and nodes to it)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np


class Polyline:
    """A polyline; distances ``s`` [m] are measured along its plan (xy) projection."""

    def __init__(self, points: np.ndarray | Sequence[Sequence[float]]) -> None:
        self.points = np.asarray(points, dtype=np.float64)
        if self.points.ndim != 2 or self.points.shape[1] not in (2, 3) or len(self.points) < 2:
            raise ValueError(f"a polyline needs at least 2 points of 2 or 3 coordinates, got "
                             f"shape {self.points.shape}")  # fmt: skip
        seg = np.linalg.norm(np.diff(self.points[:, :2], axis=0), axis=1)
        self._seg = seg
        self._s = np.concatenate([[0.0], np.cumsum(seg)])

    @property
    def length(self) -> float:
        """Plan length [m]."""
        return float(self._s[-1])

    @property
    def s(self) -> np.ndarray:
        """Distance along the polyline of each point [m]."""
        return self._s.copy()

    def position(self, s: float) -> np.ndarray:
        """The point at distance ``s`` [m] (clamped to the polyline), as many coordinates as
        the points have."""
        s = float(np.clip(s, 0.0, self.length))
        return np.array(
            [np.interp(s, self._s, self.points[:, i]) for i in range(self.points.shape[1])]
        )

    def heading_at(self, s: float, window: float = 1.0) -> float:
        """Direction of travel [rad] (atan2 in the plan) at ``s`` [m], over +-``window`` m."""
        a = self.position(max(s - window, 0.0))
        b = self.position(min(s + window, self.length))
        return float(math.atan2(b[1] - a[1], b[0] - a[0]))

    def project(self, xy: Sequence[float] | np.ndarray) -> float:
        """Distance [m] of the polyline's point closest to the plan point ``xy``."""
        q = np.asarray(xy, dtype=np.float64)[:2]
        a, b = self.points[:-1, :2], self.points[1:, :2]
        d = b - a
        den = np.maximum((d * d).sum(axis=1), 1e-12)
        t = np.clip(((q - a) * d).sum(axis=1) / den, 0.0, 1.0)
        i = int(np.argmin(np.linalg.norm(a + t[:, None] * d - q, axis=1)))
        return float(self._s[i] + t[i] * self._seg[i])

    def sample(self, spacing: float) -> np.ndarray:
        """Distances [m] from 0 to the length, every ``spacing`` [m] (both ends included)."""
        n = max(math.ceil(self.length / spacing), 1)
        return np.linspace(0.0, self.length, n + 1)
