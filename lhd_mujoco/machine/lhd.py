"""The LHD model: load ``assets/lhd/lhd.xml`` as an MjSpec and apply an :class:`LhdCfg`.

The XML holds the default machine; :func:`lhd_spec` rewrites the wheel positions, tyre size,
payload and the Table 1 limits (the actuators' control and activation ranges) from the config,
so every dimension and limit has one source: ``LhdCfg``.
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np

from lhd_mujoco import names as C
from lhd_mujoco import paths
from lhd_mujoco.config import LhdCfg

#: Tyre half width [m] (26.5R25: 0.67 m section width).
TYRE_HALF_WIDTH = 0.335
#: Rim radius as a share of the tyre radius (visual only).
RIM_SHARE = 0.57

#: Bucket poses as (lift cylinder length, tilt cylinder length) [m]: the activation targets of
#: the ``lift`` and ``tilt`` actuators. ``carry`` is the pose the XML is drawn in.
BUCKET_POSES: dict[str, tuple[float, float]] = {
    "carry": (1.41882, 1.61698),
    "raise": (2.10, 1.62),
    "dump": (2.25, 1.36),
}


@dataclasses.dataclass(frozen=True)
class ActuatorIds:
    """Indices of the LHD actuators and their activations in a compiled model."""

    drive: int
    articulation: int
    lift: int
    tilt: int
    drive_act: int
    articulation_act: int
    lift_act: int
    tilt_act: int

    @classmethod
    def of(cls, model: mujoco.MjModel) -> ActuatorIds:
        ids = [model.actuator(name).id for name in C.ACTUATORS]
        acts = [int(model.actuator_actadr[i]) for i in ids]
        return cls(*ids, *acts)


def lhd_spec(cfg: LhdCfg | None = None) -> mujoco.MjSpec:
    """The LHD as an MjSpec (no world, no floor) with ``cfg`` applied."""
    cfg = cfg or LhdCfg()
    spec = mujoco.MjSpec.from_file(str(paths.LHD_XML))
    _apply(spec, cfg)
    return spec


def _apply(spec: mujoco.MjSpec, cfg: LhdCfg) -> None:
    r, half_track = cfg.wheel_radius, cfg.track / 2.0
    axle_x = {"front": cfg.front_axle_to_joint, "rear": -cfg.rear_axle_to_joint}
    for wheel in C.WHEEL_BODIES:
        axle, side = wheel.split("_")[:2]
        spec.body(wheel).pos = [axle_x[axle], half_track if side == "left" else -half_track, 0.0]
        spec.geom(f"{axle}_{side}_tyre").size = [r, r, TYRE_HALF_WIDTH]
        spec.geom(f"{axle}_{side}_tyre_vis").size = [r, TYRE_HALF_WIDTH, 0.0]
        spec.geom(f"{axle}_{side}_rim_vis").size = [RIM_SHARE * r, TYRE_HALF_WIDTH + 0.005, 0.0]
    spec.site(C.FRONT_AXLE_SITE).pos = [cfg.front_axle_to_joint, 0.0, 0.0]
    spec.site(C.REAR_AXLE_SITE).pos = [-cfg.rear_axle_to_joint, 0.0, 0.0]
    spec.body(C.REAR_FRAME).pos = [0.0, 0.0, r]
    if cfg.payload > 0:
        bucket = spec.body(C.BUCKET)
        scale = (bucket.mass + cfg.payload) / bucket.mass
        bucket.mass *= scale
        bucket.inertia = [v * scale for v in bucket.inertia]

    drive = spec.actuator(C.DRIVE_ACTUATOR)
    drive.ctrlrange = [-cfg.deceleration / r, cfg.deceleration / r]
    drive.actrange = [-cfg.max_speed / r, cfg.max_speed / r]
    rate, gmax = math.radians(cfg.articulation_rate), math.radians(cfg.articulation_max)
    artic = spec.actuator(C.ARTICULATION_ACTUATOR)
    artic.ctrlrange = [-rate, rate]
    artic.actrange = [-gmax, gmax]
    spec.joint(C.ARTICULATION_JOINT).range = [-cfg.articulation_max, cfg.articulation_max]
    for name in (C.LIFT_ACTUATOR, C.TILT_ACTUATOR):
        spec.actuator(name).ctrlrange = [-cfg.cylinder_rate, cfg.cylinder_rate]


def reset_actuator_state(model: mujoco.MjModel, data: mujoco.MjData, pose: str = "carry") -> None:
    """Set the activations to a machine at rest, straight, with the bucket in ``pose``."""
    ids = ActuatorIds.of(model)
    lift, tilt = BUCKET_POSES[pose]
    data.act[ids.drive_act] = 0.0
    data.act[ids.articulation_act] = 0.0
    data.act[ids.lift_act] = lift
    data.act[ids.tilt_act] = tilt
    data.ctrl[:] = 0.0


def zbar_loop_violation(model: mujoco.MjModel, data: mujoco.MjData) -> float:
    """Distance between the two pins the Z-bar loop closure joins [m] (0 = closed)."""
    del model
    a = data.site(C.LINK_END_SITE).xpos
    b = data.site(C.BUCKET_LINK_SITE).xpos
    return float(np.linalg.norm(a - b))


class LhdHandles:
    """Physics accessors for the LHD in a compiled scene (ids resolved once)."""

    def __init__(self, model: mujoco.MjModel, cfg: LhdCfg | None = None) -> None:
        self.cfg = cfg or LhdCfg()
        self.actuators = ActuatorIds.of(model)
        joint = model.joint(C.ARTICULATION_JOINT)
        self.articulation_qpos = int(joint.qposadr[0])
        self.articulation_dof = int(joint.dofadr[0])
        root = model.joint(C.ROOT_JOINT)
        self.root_qpos = int(root.qposadr[0])
        self.root_dof = int(root.dofadr[0])
        self.drive_tendon = model.tendon(C.DRIVE_TENDON).id
        self.front_axle = model.site(C.FRONT_AXLE_SITE).id
        self.rear_axle = model.site(C.REAR_AXLE_SITE).id
        self.hinge = model.site(C.HINGE_SITE).id
        self.front_frame = model.body(C.FRONT_FRAME).id
        self.rear_frame = model.body(C.REAR_FRAME).id
        self.bodies = np.array([model.body(name).id for name in C.LHD_BODIES])

    def articulation(self, data: mujoco.MjData) -> float:
        """Articulation angle gamma [rad], positive = front frame turned left."""
        return float(data.qpos[self.articulation_qpos])

    def articulation_rate(self, data: mujoco.MjData) -> float:
        """d gamma / dt [rad/s]."""
        return float(data.qvel[self.articulation_dof])

    def wheel_speed(self, data: mujoco.MjData) -> float:
        """Mean wheel rim speed [m/s] (the drive's measured speed; negative in reverse)."""
        return float(data.ten_velocity[self.drive_tendon]) * self.cfg.wheel_radius

    def speed_command(self, data: mujoco.MjData) -> float:
        """The drive's commanded speed (its activation) [m/s]."""
        return float(data.act[self.actuators.drive_act]) * self.cfg.wheel_radius

    def articulation_command(self, data: mujoco.MjData) -> float:
        """The steering cylinders' commanded articulation (their activation) [rad]."""
        return float(data.act[self.actuators.articulation_act])

    def heading(self, data: mujoco.MjData, body: int) -> float:
        """Yaw of a body's x axis in the world xy plane [rad]."""
        x_axis = data.xmat[body].reshape(3, 3)[:, 0]
        return float(math.atan2(x_axis[1], x_axis[0]))

    def front_heading(self, data: mujoco.MjData) -> float:
        """theta_f of the paper's Eq. 6: heading of the front frame [rad]."""
        return self.heading(data, self.front_frame)

    def rear_heading(self, data: mujoco.MjData) -> float:
        return self.heading(data, self.rear_frame)

    def front_axle_xy(self, data: mujoco.MjData) -> np.ndarray:
        return data.site_xpos[self.front_axle, :2].copy()

    def hinge_xyz(self, data: mujoco.MjData) -> np.ndarray:
        return data.site_xpos[self.hinge].copy()

    def front_axle_speed(self, model: mujoco.MjModel, data: mujoco.MjData) -> float:
        """v_f of Eq. 6: front axle centre velocity along the front frame heading [m/s]."""
        vel = np.zeros(6)
        mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_SITE, self.front_axle, vel, 0)
        fwd = data.xmat[self.front_frame].reshape(3, 3)[:, 0]
        return float(vel[3:] @ fwd)

    def state_is_finite(self, data: mujoco.MjData) -> bool:
        return bool(np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all())
