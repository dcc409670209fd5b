"""The paper's rewards (Eq. 7-10) as named terms that sum to the reward.

One function computes every equation from :class:`RewardCfg`'s constants; the named configs in
``configs/rewards/eq*.toml`` set the constants each equation uses and leave the others at 0.
"""

from __future__ import annotations

import dataclasses
import math

from lhd_mujoco import paths
from lhd_mujoco.config import RewardCfg, from_dict, load_toml

TERMS = (
    "step",
    "wall",
    "clearance",
    "start_progress",
    "goal_progress",
    "mid",
    "goal",
    "crash",
)


def reward_config(name: str) -> RewardCfg:
    """The named reward config ``configs/rewards/<name>.toml`` (eq7, eq8, eq9, eq10)."""
    path = paths.CONFIGS_DIR / "rewards" / f"{name}.toml"
    if not path.is_file():
        known = sorted(p.stem for p in path.parent.glob("*.toml"))
        raise ValueError(f"{path}: no reward config named {name!r} (known: {known})")
    return from_dict(RewardCfg, load_toml(path), where=str(path))


@dataclasses.dataclass(frozen=True)
class StepFacts:
    """What the reward needs to know about one decision (distances in metres)."""

    start_before: float  # s3: distance from the start before the action
    start_after: float  # s3'
    goal_before: float  # s4 / s5 / s6: distance to the goal before the action
    goal_after: float
    mid_after: float | None  # s5 of Eq. 10: distance to the mid point, if any
    d_left: float  # D_l after the action
    d_right: float  # D_r after the action
    articulation: float  # s2 after the action [rad]
    crashed: bool
    mid_paid: bool  # whether the mid-point reward was already paid this episode


def straight(cfg: RewardCfg, articulation: float) -> bool:
    """s2 = 0: the articulation within +- straight_tolerance."""
    return abs(math.degrees(articulation)) < cfg.straight_tolerance


def goal_reached(cfg: RewardCfg, goal_distance: float, articulation: float) -> bool:
    """The goal condition (Eq. 7-9: s < epsilon; Eq. 10 also needs s2 = 0)."""
    ok = goal_distance < cfg.goal_radius
    return ok and (straight(cfg, articulation) if cfg.straight_required else True)


def mid_reached(cfg: RewardCfg, mid_distance: float | None, articulation: float) -> bool:
    if mid_distance is None:
        return False
    ok = mid_distance < cfg.mid_radius
    return ok and (straight(cfg, articulation) if cfg.straight_required else True)


def reward_terms(cfg: RewardCfg, f: StepFacts) -> dict[str, float]:
    """Each term of the reward for one decision; their sum is the reward."""
    delta = cfg.wall_distance
    too_close = f.d_left < delta or f.d_right < delta
    both_clear = f.d_left > delta and f.d_right > delta
    mid_now = mid_reached(cfg, f.mid_after, f.articulation) and not (cfg.mid_once and f.mid_paid)
    return {
        "step": cfg.step,
        "wall": cfg.wall if too_close else 0.0,
        "clearance": cfg.clearance if both_clear else 0.0,
        "start_progress": cfg.start_progress * (f.start_after - f.start_before),
        "goal_progress": cfg.goal_progress * (f.goal_before - f.goal_after),
        "mid": cfg.mid if mid_now else 0.0,
        "goal": cfg.goal if goal_reached(cfg, f.goal_after, f.articulation) else 0.0,
        "crash": cfg.crash if f.crashed else 0.0,
    }
