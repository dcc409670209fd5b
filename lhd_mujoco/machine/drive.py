"""One drive interface: speed and articulation commands, or the paper's discrete actions, turned
into actuator controls within the Table 1 limits.

Every actuator of the LHD integrates its control (see ``assets/lhd/lhd.xml``): the drive's
control is the commanded wheel acceleration, the steering and bucket cylinders' the commanded rate.
:meth:`Drive.plan` turns a target (speed, articulation, bucket pose) and a duration into a few
piecewise-constant control segments that ramp each activation to its target as fast as the limits
allow and land on it exactly, so a 1 s decision costs a handful of ``mj_step(nstep=...)`` calls:

* speed rises at ``acceleration`` and falls at ``deceleration`` (Table 1: 1 and 1.5 m/s^2),
  capped at ``max_speed`` (6 km/h); going from forward to reverse brakes to rest first;
* articulation moves at ``articulation_rate`` (20 deg/s) within +-``articulation_max`` (38 deg);
* lift and tilt cylinders move at ``cylinder_rate`` between the bucket poses.
"""

from __future__ import annotations

import dataclasses
import enum
import math

import mujoco
import numpy as np

from lhd_mujoco.config import LhdCfg
from lhd_mujoco.machine.lhd import BUCKET_POSES, LhdHandles, bucket_pose

#: Time for a lift or tilt cylinder to reach full rate from rest [s].
CYLINDER_RISE_TIME = 0.3


class Action(enum.IntEnum):
    """The paper's discrete actions, each held for one decision period (1 s in the paper).

    DQN (Sec. 3.1): FORWARD, BACKWARD, LEFT, RIGHT. TCB-DQN (Sec. 3.2): DECREASE and INCREASE
    the articulation angle while driving forward. LEFT/INCREASE turn the front frame to the left
    (positive articulation in this right-handed model; see README for the paper's convention).
    """

    FORWARD = 0
    BACKWARD = 1
    LEFT = 2
    RIGHT = 3
    DECREASE = 4
    INCREASE = 5


@dataclasses.dataclass(frozen=True)
class DriveCommand:
    """Targets for the next period. ``None`` keeps the current command."""

    speed: float | None = None
    """Target speed [m/s], negative = reverse; clipped to +-max_speed."""
    articulation: float | None = None
    """Target articulation [rad], positive = left; clipped to +-articulation_max."""
    bucket: str | None = None
    """Target bucket pose, a key of :data:`lhd_mujoco.machine.lhd.BUCKET_POSES`."""


@dataclasses.dataclass(frozen=True)
class Segment:
    """Controls held constant for ``steps`` physics steps."""

    ctrl: np.ndarray
    steps: int


def _ramp(a0: float, a1: float, rate: float, dt: float, n: int) -> np.ndarray:
    """Per-step controls (n,) that move an integrator from a0 to a1 at ``rate`` and stop there."""
    out = np.zeros(n)
    delta = a1 - a0
    if delta == 0.0 or rate <= 0.0:
        return out
    per_step = rate * dt
    full = min(int(abs(delta) // per_step), n)
    sign = math.copysign(1.0, delta)
    out[:full] = sign * rate
    if full < n:
        out[full] = (delta - sign * per_step * full) / dt
    return out


def _smooth_ramp(
    a0: float, a1: float, r0: float, rate: float, rise: float, dt: float, n: int
) -> np.ndarray:
    """Per-step rates (n,) that carry an integrator from a0 (moving at rate r0) to a1 and stop
    there: the rate changes by at most ``rate / rise`` per second (hydraulic valves open and
    close progressively), never exceeds ``rate``, and the last step lands exactly on a1."""
    out = np.zeros(n)
    if a0 == a1 and r0 == 0.0:
        return out
    accel = rate / rise
    a, r = a0, r0
    for k in range(n):
        e = a1 - a
        if e == 0.0 and r == 0.0:
            break
        want = math.copysign(min(rate, math.sqrt(2.0 * accel * abs(e))), e)
        r = r + float(np.clip(want - r, -accel * dt, accel * dt))
        if abs(r) * dt >= abs(e) or (e * r < 0.0 and abs(e) < accel * dt * dt):
            r = e / dt
        out[k] = r
        a += r * dt
        if a == a1 or abs(a - a1) < 1e-12:
            a, r = a1, 0.0
            if k + 1 < n:
                out[k + 1 :] = 0.0
            break
    return out


def _speed_ramp(v0: float, v1: float, accel: float, decel: float, dt: float, n: int) -> np.ndarray:
    """Per-step speed rates: brake (decel) while |v| falls, accelerate (accel) while it rises."""
    if v0 == v1:
        return np.zeros(n)
    if v0 * v1 < 0.0 or (v0 != 0.0 and abs(v1) < abs(v0) and v0 * v1 >= 0.0):
        # first slow down towards v1 (or to rest when the direction changes)
        stop = 0.0 if v0 * v1 < 0.0 else v1
        first = _ramp(v0, stop, decel, dt, n)
        used = int(np.count_nonzero(first))
        if used >= n or stop == v1:
            return first
        v_mid = v0 + float(first.sum()) * dt
        rest = _ramp(v_mid, v1, accel, dt, n - used)
        return np.concatenate([first[:used], rest])
    return _ramp(v0, v1, accel, dt, n)


class Drive:
    """Turns commands into the LHD's actuator controls (see the module docstring)."""

    def __init__(self, model: mujoco.MjModel, cfg: LhdCfg | None = None) -> None:
        self.cfg = cfg or LhdCfg()
        self.handles = LhdHandles(model, self.cfg)
        self.ids = self.handles.actuators
        self.dt = float(model.opt.timestep)
        self._nu = model.nu
        self._poses = {pose: bucket_pose(model, pose) for pose in BUCKET_POSES}

    # --- commands -------------------------------------------------------------------------
    def clip(
        self, cmd: DriveCommand, data: mujoco.MjData
    ) -> tuple[float, float, tuple[float, float]]:
        """The command's targets within the limits: (speed [m/s], articulation [rad],
        (lift, tilt) cylinder lengths [m]); ``None`` fields keep the current command."""
        cfg = self.cfg
        speed = self.handles.speed_command(data) if cmd.speed is None else cmd.speed
        speed = float(np.clip(speed, -cfg.max_speed, cfg.max_speed))
        gmax = math.radians(cfg.articulation_max)
        gamma = (
            self.handles.articulation_command(data)
            if cmd.articulation is None
            else cmd.articulation
        )
        gamma = float(np.clip(gamma, -gmax, gmax))
        if cmd.bucket is None:
            bucket = (float(data.act[self.ids.lift_act]), float(data.act[self.ids.tilt_act]))
        elif cmd.bucket in BUCKET_POSES:
            bucket = self._poses[cmd.bucket]
        else:
            raise KeyError(f"unknown bucket pose {cmd.bucket!r}; poses are {sorted(BUCKET_POSES)}")
        return speed, gamma, bucket

    def command_for(
        self,
        action: Action | int,
        data: mujoco.MjData,
        period: float,
        tcb_step: float | None = None,
        tcb_speed: float | None = None,
    ) -> DriveCommand:
        """The command one of the paper's actions gives for a decision of ``period`` [s].

        FORWARD raises the speed command by ``acceleration * period`` and BACKWARD lowers it by
        ``deceleration * period`` (into reverse once stopped); LEFT/RIGHT change the articulation
        command by ``articulation_rate * period`` (20 deg for the paper's 1 s) and hold the speed;
        DECREASE/INCREASE change the articulation likewise while driving forward at top speed.
        """
        cfg, h = self.cfg, self.handles
        action = Action(action)
        v, g = h.speed_command(data), h.articulation_command(data)
        dg = math.radians(cfg.articulation_rate) * period
        dg_tcb = dg if tcb_step is None else min(dg, math.radians(tcb_step))
        if action is Action.FORWARD:
            return DriveCommand(speed=v + cfg.acceleration * period)
        if action is Action.BACKWARD:
            return DriveCommand(speed=v - cfg.deceleration * period)
        if action is Action.LEFT:
            return DriveCommand(articulation=g + dg)
        if action is Action.RIGHT:
            return DriveCommand(articulation=g - dg)
        v_tcb = cfg.max_speed if tcb_speed is None else min(tcb_speed, cfg.max_speed)
        if action is Action.DECREASE:
            return DriveCommand(speed=v_tcb, articulation=g - dg_tcb)
        return DriveCommand(speed=v_tcb, articulation=g + dg_tcb)

    # --- control segments -----------------------------------------------------------------
    def plan(self, data: mujoco.MjData, cmd: DriveCommand, duration: float) -> list[Segment]:
        """Piecewise-constant controls that carry out ``cmd`` over ``duration`` [s]."""
        cfg, ids, dt = self.cfg, self.ids, self.dt
        n = max(1, round(duration / dt))
        speed, gamma, (lift, tilt) = self.clip(cmd, data)
        r = cfg.wheel_radius
        ctrl = np.zeros((n, self._nu))
        ctrl[:, ids.drive] = _speed_ramp(
            float(data.act[ids.drive_act]),
            speed / r,
            cfg.acceleration / r,
            cfg.deceleration / r,
            dt,
            n,
        )
        ctrl[:, ids.articulation] = _ramp(
            float(data.act[ids.articulation_act]), gamma, math.radians(cfg.articulation_rate), dt, n
        )
        for act, target, ctl in ((ids.lift_act, lift, ids.lift), (ids.tilt_act, tilt, ids.tilt)):
            ctrl[:, ctl] = _smooth_ramp(
                float(data.act[act]),
                target,
                float(data.ctrl[ctl]),
                cfg.cylinder_rate,
                CYLINDER_RISE_TIME,
                dt,
                n,
            )
        change = np.flatnonzero(np.any(np.diff(ctrl, axis=0) != 0.0, axis=1)) + 1
        starts = np.concatenate([[0], change])
        ends = np.concatenate([change, [n]])
        return [Segment(ctrl[s].copy(), int(e - s)) for s, e in zip(starts, ends, strict=True)]

    def run(
        self, model: mujoco.MjModel, data: mujoco.MjData, cmd: DriveCommand, duration: float
    ) -> int:
        """Step the physics for ``duration`` [s] under ``cmd``; returns the physics steps taken."""
        steps = 0
        for seg in self.plan(data, cmd, duration):
            data.ctrl[:] = seg.ctrl
            mujoco.mj_step(model, data, nstep=seg.steps)
            steps += seg.steps
        return steps
