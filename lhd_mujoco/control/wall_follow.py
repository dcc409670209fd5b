"""The paper's reactive wall-following controller (its Algorithm 1, the "traditional control").

While the radar shows the straight-drift pattern (nothing ahead, walls on both sides) the machine
drives forward; with both sides safe it brings the articulation back to 0 once it is beyond
``straighten_above``; it steers away from an unsafe side by ``steer_step`` per decision.

Sign convention: positive articulation turns left here (right-handed MuJoCo). The paper's
"D_l unsafe → increase γ" (left-handed UE4, γ positive to the right) is "steer right" = decrease γ.
"""

from __future__ import annotations

import math

from lhd_mujoco.config import WallFollowerCfg
from lhd_mujoco.machine.drive import DriveCommand
from lhd_mujoco.machine.radar import RadarReading

#: The hand-overs :meth:`WallFollower.in_control` knows (``WallFollowerCfg.handover``).
HANDOVERS = ("paper", "lookahead")


class WallFollower:
    """Algorithm 1 as a function of the radar reading and the articulation command."""

    def __init__(self, cfg: WallFollowerCfg | None = None) -> None:
        self.cfg = cfg or WallFollowerCfg()
        if self.cfg.handover not in HANDOVERS:
            raise ValueError(
                f"follower.handover: {self.cfg.handover!r} is not one of {', '.join(HANDOVERS)}"
            )

    def in_control(self, reading: RadarReading) -> bool:
        """Algorithm 1, line 2: L_f false, L_l true and L_r true (the ``paper`` hand-over);
        with the ``lookahead`` hand-over, besides, no opening seen ahead by the forward-looking
        side rays."""
        if self.cfg.handover == "lookahead":
            return reading.straight_pattern and not reading.opening_ahead
        return reading.straight_pattern

    def command(self, reading: RadarReading, articulation: float) -> DriveCommand:
        """The drive command for the next decision (``articulation`` = current command [rad])."""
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
