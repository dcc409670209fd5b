"""A pure-pursuit route follower for the articulated machine (a scripted driver for demos,
benchmarks and tests; the paper's reactive controller is ``wall_follow.py``)."""

from __future__ import annotations

import math

import numpy as np

from lhd_mujoco.config import LhdCfg
from lhd_mujoco.util.polyline import Polyline


def articulation_for_curvature(kappa: float, cfg: LhdCfg) -> float:
    """The steady articulation [rad] whose front-axle path has curvature ``kappa`` [1/m].

    Inverts 1/R_f = sin g / (L_f cos g + L_r): with phi = atan(kappa L_f),
    g = phi + asin(kappa L_r / sqrt(1 + (kappa L_f)^2)).
    """
    lf, lr = cfg.front_axle_to_joint, cfg.rear_axle_to_joint
    phi = math.atan(kappa * lf)
    s = kappa * lr / math.sqrt(1.0 + (kappa * lf) ** 2)
    return phi + math.asin(max(-1.0, min(1.0, s)))


class PurePursuit:
    """Steers the front axle towards the path point ``lookahead`` metres ahead."""

    def __init__(self, path: Polyline, cfg: LhdCfg | None = None, lookahead: float = 4.0):
        self.path, self.cfg, self.lookahead = path, cfg or LhdCfg(), lookahead

    def articulation(self, front_axle_xy: np.ndarray, front_heading: float) -> float:
        """Target articulation [rad] for the current front axle position and heading."""
        s = self.path.project(front_axle_xy)
        target = self.path.position(s + self.lookahead)[:2]
        dx, dy = target - front_axle_xy
        alpha = math.remainder(math.atan2(dy, dx) - front_heading, math.tau)
        dist = max(math.hypot(dx, dy), 1e-6)
        kappa = 2.0 * math.sin(alpha) / dist
        gmax = math.radians(self.cfg.articulation_max)
        return max(-gmax, min(gmax, articulation_for_curvature(kappa, self.cfg)))

    def progress(self, front_axle_xy: np.ndarray) -> float:
        """Distance along the path [m]."""
        return self.path.project(front_axle_xy)
