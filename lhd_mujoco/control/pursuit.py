"""A pure-pursuit route follower for the articulated machine (a scripted driver for demos,
benchmarks and tests; the paper's reactive controller is ``wall_follow.py``)."""

from __future__ import annotations

import math

import numpy as np

from lhd_mujoco.config import LhdCfg


def articulation_for_curvature(kappa: float, cfg: LhdCfg) -> float:
    """The steady articulation [rad] whose front-axle path has curvature ``kappa`` [1/m].

    Inverts 1/R_f = sin g / (L_f cos g + L_r): with phi = atan(kappa L_f),
    g = phi + asin(kappa L_r / sqrt(1 + (kappa L_f)^2)).
    """
    lf, lr = cfg.front_axle_to_joint, cfg.rear_axle_to_joint
    phi = math.atan(kappa * lf)
    s = kappa * lr / math.sqrt(1.0 + (kappa * lf) ** 2)
    return phi + math.asin(max(-1.0, min(1.0, s)))


class PolylinePath:
    """A 2-D polyline with arc-length queries [m]."""

    def __init__(self, points: np.ndarray) -> None:
        pts = np.asarray(points, dtype=float)[:, :2]
        keep = np.concatenate([[True], np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-9])
        self.points = pts[keep]
        seg = np.diff(self.points, axis=0)
        self.seg_len = np.linalg.norm(seg, axis=1)
        self.s = np.concatenate([[0.0], np.cumsum(self.seg_len)])
        self.length = float(self.s[-1])

    def project(self, xy: np.ndarray) -> float:
        """Arc length of the point of the path closest to ``xy``."""
        a, b = self.points[:-1], self.points[1:]
        ab = b - a
        t = np.clip(np.einsum("ij,ij->i", xy - a, ab) / np.maximum(self.seg_len**2, 1e-12), 0, 1)
        closest = a + t[:, None] * ab
        i = int(np.argmin(np.linalg.norm(closest - xy, axis=1)))
        return float(self.s[i] + t[i] * self.seg_len[i])

    def point_at(self, s: float) -> np.ndarray:
        s = min(max(s, 0.0), self.length)
        i = min(int(np.searchsorted(self.s, s, side="right") - 1), len(self.seg_len) - 1)
        t = (s - self.s[i]) / max(self.seg_len[i], 1e-12)
        return self.points[i] + t * (self.points[i + 1] - self.points[i])


class PurePursuit:
    """Steers the front axle towards the path point ``lookahead`` metres ahead."""

    def __init__(self, path: PolylinePath, cfg: LhdCfg | None = None, lookahead: float = 4.0):
        self.path, self.cfg, self.lookahead = path, cfg or LhdCfg(), lookahead

    def articulation(self, front_axle_xy: np.ndarray, front_heading: float) -> float:
        """Target articulation [rad] for the current front axle position and heading."""
        s = self.path.project(front_axle_xy)
        target = self.path.point_at(s + self.lookahead)
        dx, dy = target - front_axle_xy
        alpha = math.remainder(math.atan2(dy, dx) - front_heading, math.tau)
        dist = max(math.hypot(dx, dy), 1e-6)
        kappa = 2.0 * math.sin(alpha) / dist
        gmax = math.radians(self.cfg.articulation_max)
        return max(-gmax, min(gmax, articulation_for_curvature(kappa, self.cfg)))

    def progress(self, front_axle_xy: np.ndarray) -> float:
        """Distance along the path [m]."""
        return self.path.project(front_axle_xy)
