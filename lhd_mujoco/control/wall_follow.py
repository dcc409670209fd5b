"""The paper's reactive wall-following controller (its Algorithm 1, the "traditional control").

While the radar shows the straight-drift pattern (nothing ahead, walls on both sides) the machine
drives forward; with both sides safe it brings the articulation back to 0 once it is beyond
``straighten_above``; it steers away from an unsafe side by ``steer_step`` per decision.

Sign convention: positive articulation turns left here (right-handed MuJoCo). The paper's
"D_l unsafe → increase γ" (left-handed UE4, γ positive to the right) is "steer right" = decrease γ.
"""

from __future__ import annotations

import math

import numpy as np

from lhd_mujoco import names as C
from lhd_mujoco.config import WallFollowerCfg
from lhd_mujoco.machine.drive import DriveCommand
from lhd_mujoco.machine.radar import RadarReading

#: The hand-overs :meth:`WallFollower.in_control` knows (``WallFollowerCfg.handover``).
HANDOVERS = ("paper", "lookahead", "route")
#: The steering laws :meth:`WallFollower.command` knows (``WallFollowerCfg.steering``).
STEERINGS = ("paper", "centre")
#: Least spread along the machine [m] of a side fan's detections that gives a wall's direction.
_MIN_WALL_SPREAD = 0.5
#: Room [m] a thing seen by the front fan gives per metre it lies ahead of the fan.
_AHEAD_ROOM = 0.3
#: Largest rms distance [m] of a side fan's detections from their fitted line for a wall.
_MAX_WALL_SCATTER = 0.15


def check_config(cfg: WallFollowerCfg, where: str = "follower") -> None:
    """Raise a ValueError naming ``where`` (the config's path) for an unknown hand-over or
    steering law, or a ``route_within`` that is not a positive distance."""
    for key, known in (("handover", HANDOVERS), ("steering", STEERINGS)):
        value = getattr(cfg, key)
        if value not in known:
            raise ValueError(f"{where}.{key}: {value!r} is not one of {', '.join(known)}")
    if not cfg.route_within > 0.0:
        raise ValueError(f"{where}.route_within: {cfg.route_within!r} m is not a positive distance")


class WallFollower:
    """Algorithm 1 as a function of the radar reading and the articulation command."""

    def __init__(self, cfg: WallFollowerCfg | None = None) -> None:
        self.cfg = cfg or WallFollowerCfg()
        check_config(self.cfg)

    def in_control(self, reading: RadarReading, next_turn: float | None = None) -> bool:
        """Algorithm 1, line 2: L_f false, L_l true and L_r true (the ``paper`` hand-over);
        with the ``lookahead`` hand-over, besides, no opening seen ahead by the forward-looking
        side rays; with the ``route`` hand-over, besides, no opening seen ahead by the ray on
        the side of ``next_turn`` (the route's turn at its next junction [deg], positive left)
        when that turn is sharper than ``route_min_turn`` (else the paper's)."""
        if not reading.straight_pattern:
            return False
        if self.cfg.handover == "lookahead":
            return not reading.opening_ahead
        if self.cfg.handover == "route":
            if next_turn is None or abs(next_turn) <= self.cfg.route_min_turn:
                return True
            return not reading.opening_on(C.RADAR_LEFT if next_turn > 0 else C.RADAR_RIGHT)
        return True

    def command(self, reading: RadarReading, articulation: float) -> DriveCommand:
        """The drive command for the next decision (``articulation`` = current command [rad])."""
        if self.cfg.steering == "centre":
            return DriveCommand(speed=self.cfg.speed, articulation=self._centre(reading))
        cfg = self.cfg
        left_unsafe = reading.d_left < cfg.safe_distance
        right_unsafe = reading.d_right < cfg.safe_distance
        step = math.radians(cfg.steer_step)
        if left_unsafe and right_unsafe:
            # both too close (a narrow spot): turn towards the side with more room
            target = articulation + math.copysign(step, reading.d_left - reading.d_right)
        elif left_unsafe:
            target = articulation - step  # away from the left wall (steer right)
        elif right_unsafe:
            target = articulation + step  # away from the right wall (steer left)
        elif abs(articulation) > math.radians(cfg.straighten_above):
            target = 0.0  # both safe: decrease (or increase) the articulation to 0
        else:
            target = articulation
        limit = math.radians(cfg.max_steer)
        if abs(target) > limit and abs(target) > abs(articulation):
            target = math.copysign(max(limit, min(abs(articulation), abs(target))), target)
        return DriveCommand(speed=cfg.speed, articulation=target)

    def _centre(self, reading: RadarReading) -> float:
        """``centre`` steering: ``centre_align`` x the walls' direction plus atan(gain x
        offset / speed), where the offset [m] is half the difference of the room on the left
        and on the right: each side's nearest hit of its side fan or of the front fan on that
        side (a front hit counting ``_AHEAD_ROOM`` more per metre ahead), at most
        ``centre_room``."""
        cfg = self.cfg
        if reading.points is None or reading.origins is None:
            raise ValueError("centre steering needs the radar's detection points")
        pts = {k: v[np.isfinite(v[:, 0])] for k, v in reading.points.items()}
        left, right, front = pts[C.RADAR_LEFT], pts[C.RADAR_RIGHT], pts[C.RADAR_FRONT]
        # the walls' direction from fans that see a wall with every ray (not an opening's edge)
        walls = [
            pts[k] for k in (C.RADAR_LEFT, C.RADAR_RIGHT) if len(pts[k]) == len(reading.points[k])
        ]
        # room on each side up to centre_room: more (an opening, a wide drift) does
        # not pull the machine over. A thing in the front fan counts on the side it lies,
        # as more room the farther ahead it is (a wall far ahead is a bend, not a threat).
        ahead = np.maximum(front[:, 0] - reading.origins[C.RADAR_FRONT][0], 0.0)
        seen = np.abs(front[:, 1]) + _AHEAD_ROOM * ahead
        on_left = front[:, 1] >= 0.0
        room_left = min([cfg.centre_room, *left[:, 1], *seen[on_left]])
        room_right = min([cfg.centre_room, *(-right[:, 1]), *seen[~on_left]])
        offset = 0.5 * (room_left - room_right)
        target = cfg.centre_align * _walls_heading(*walls) + math.atan(
            cfg.centre_gain * offset / max(cfg.speed, 0.5)
        )
        limit = math.radians(cfg.centre_max_steer)
        return float(np.clip(target, -limit, limit))


def _walls_heading(*walls: np.ndarray) -> float:
    """The walls' mean direction [rad] relative to the machine's heading (positive: they
    turn left), from straight-line fits of each side fan's detections (0 without any)."""
    slopes = []
    for pts in walls:
        if len(pts) < 3 or np.ptp(pts[:, 0]) < _MIN_WALL_SPREAD:
            continue
        fit, res, *_ = np.polyfit(pts[:, 0], pts[:, 1], 1, full=True)
        if len(res) and math.sqrt(res[0] / len(pts)) > _MAX_WALL_SCATTER:
            continue  # no straight wall (a corner, an opening's edge)
        slopes.append(fit[0])
    return math.atan(float(np.mean(slopes))) if slopes else 0.0
