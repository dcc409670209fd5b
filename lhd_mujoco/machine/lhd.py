"""The LHD model: load the machine's MJCF as an MjSpec and apply an :class:`LhdCfg`.

``assets/lhd/lhd.xml`` is the 14-t machine; the other classes of
:data:`lhd_mujoco.machine.presets.PRESETS` are generated from it into
``assets/lhd/presets/<name>.xml`` by :func:`scale_machine` (``tools/gen_machines.py``).
:func:`lhd_spec` loads the file of ``cfg.preset`` and rewrites the wheel positions, tyre size,
payload and the Table 1 limits (the actuators' control and activation ranges) from the config,
so every dimension and limit has one source: ``LhdCfg``. For a preset as it stands, that rewrite
changes nothing: the file is the machine.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import mujoco
import numpy as np

from lhd_mujoco import names as C
from lhd_mujoco import paths
from lhd_mujoco.config import LhdCfg
from lhd_mujoco.machine.presets import PRESETS

#: Rim radius as a share of the tyre radius (visual only).
RIM_SHARE = 0.57

#: Bucket poses as (lift cylinder length, tilt cylinder length) [m]: the activation targets of
#: the ``lift`` and ``tilt`` actuators of the 14-t machine. ``carry`` is the pose the XML is
#: drawn in. A scaled machine's linkage is a scaled copy: :func:`bucket_pose` scales these.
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


#: Upper end of the 14-t lift cylinder's stroke [m] (``lhd.xml``): the reference for
#: :func:`bucket_pose_scale`.
LIFT_STROKE_MAX = 2.25
#: The bodies of the bucket linkage (scaled as one rigid mechanism by :func:`scale_machine`).
LINKAGE_BODIES = (C.BOOM, C.BUCKET, C.BELL_CRANK, C.TILT_LINK)
#: Sites and geoms of the front frame that belong to the linkage (its cylinder bases).
_LINKAGE_FRAME_SITES = (C.LIFT_BASE_SITE, C.TILT_BASE_SITE)
_LINKAGE_FRAME_GEOMS = ("lift_cylinder_vis",)


def machine_xml(preset: str) -> Path:
    """The MJCF file of the machine class ``preset``."""
    if preset == "lhd_14t":
        return paths.LHD_XML
    return paths.LHD_PRESETS_DIR / f"{preset}.xml"


def lhd_spec(cfg: LhdCfg | None = None) -> mujoco.MjSpec:
    """The LHD as an MjSpec (no world, no floor) with ``cfg`` applied: the MJCF of
    ``cfg.preset``, rescaled only where ``cfg`` departs from that preset's frame scales or mass."""
    cfg = cfg or LhdCfg()
    base = PRESETS.get(cfg.preset)
    if base is None:
        raise ValueError(f"unknown machine {cfg.preset!r}; machines are {sorted(PRESETS)}")
    spec = mujoco.MjSpec.from_file(str(machine_xml(cfg.preset)))
    ratios = (
        cfg.length_scale / base.length_scale,
        cfg.width_scale / base.width_scale,
        cfg.height_scale / base.height_scale,
        cfg.operating_mass / base.operating_mass,
        cfg.wheel_radius / base.wheel_radius,
    )
    if any(abs(r - 1.0) > 1e-12 for r in ratios):
        scale_machine(spec, *ratios)
    _apply(spec, cfg)
    return spec


def scale_machine(
    spec: mujoco.MjSpec, sx: float, sy: float, sz: float, mass: float, wheel: float
) -> None:
    """Scale the machine's frames by ``sx, sy, sz`` along x, y, z about the hinge, every mass by
    ``mass`` (inertias by the mass and the squared lengths), the wheels' inertia by ``wheel``
    (the tyre radius ratio). The bucket linkage (boom, bucket, bell crank, tilt link and the
    cylinder bases) is scaled by ``(sx, sy, sx)`` about the boom pivot: a scaling that is equal
    in x and z commutes with the linkage's rotations about y, so the Z-bar loop stays closed and
    the cylinder lengths scale by ``sx`` (:func:`bucket_pose_scale`). Wheel positions, tyre sizes
    and limits are :func:`_apply`'s; gains and damping are scaled so the machine responds as the
    14-t one does (same time constants)."""
    frame = np.array([sx, sy, sz])
    link = np.array([sx, sy, sx])
    wheels = set(C.WHEEL_BODIES)
    linkage = set(LINKAGE_BODIES)
    boom = spec.body(C.BOOM)
    pivot = np.array(boom.pos)
    pivot_new = pivot * frame
    for body in spec.bodies:
        if body.name == "world":
            continue
        s = link if body.name in linkage else frame
        if body.name in wheels:
            s = np.array([wheel, 1.0, wheel])  # positions are _apply's
        elif body.name == C.BOOM:
            body.pos = pivot_new
        elif body.name != C.REAR_FRAME:
            body.pos = np.array(body.pos) * s
        body.ipos = np.array(body.ipos) * s
        second = 0.5 * (np.sum(body.inertia) - 2.0 * np.array(body.inertia))  # int x_i^2 dm
        second = np.maximum(second, 0.0) * s**2 * mass
        body.inertia = [second[1] + second[2], second[0] + second[2], second[0] + second[1]]
        body.mass = body.mass * mass
        for geom in body.geoms:
            if body.name in wheels:
                continue  # _apply sizes the tyres and rims
            if geom.name in _LINKAGE_FRAME_GEOMS:
                ends = np.array(geom.fromto).reshape(2, 3)
                geom.fromto = ((ends - pivot) * link + pivot_new).ravel()
                geom.size = np.array(geom.size) * np.array([sx, 1.0, 1.0])
                continue
            geom.pos = np.array(geom.pos) * s
            if np.isfinite(geom.fromto[0]):
                geom.fromto = (np.array(geom.fromto).reshape(2, 3) * s).ravel()
            if geom.type == mujoco.mjtGeom.mjGEOM_BOX:
                geom.size = np.array(geom.size) * s
            else:  # capsules: the radius follows the length scale
                geom.size = np.array(geom.size) * np.array([sx, 1.0, 1.0])
        for site in body.sites:
            if site.name in _LINKAGE_FRAME_SITES:
                site.pos = (np.array(site.pos) - pivot) * link + pivot_new
            else:
                site.pos = np.array(site.pos) * s
        for cam in body.cameras:
            cam.pos = np.array(cam.pos) * s
    length2 = mass * sx**2  # yaw inertia of the frames and the linkage's pitch inertia
    for joint in spec.joints:
        if joint.name == C.ARTICULATION_JOINT or joint.name in LINKAGE_JOINTS:
            joint.damping = joint.damping * length2
        elif joint.name in C.WHEEL_JOINTS:
            joint.damping = joint.damping * mass * wheel**2
            joint.armature = joint.armature * mass * wheel**2
    for name in C.DIFFERENTIAL_TENDONS:  # the couplings' torque follows the drive's
        tendon = spec.tendon(name)
        tendon.damping = tendon.damping * mass * wheel**2
    gains = {
        C.DRIVE_ACTUATOR: (mass * wheel**2, mass * wheel),
        C.ARTICULATION_ACTUATOR: (length2, length2),
        C.LIFT_ACTUATOR: (mass, mass),
        C.TILT_ACTUATOR: (mass, mass),
    }
    for name, (gain, force) in gains.items():
        act = spec.actuator(name)
        act.gainprm = np.array(act.gainprm) * gain
        act.biasprm = np.array(act.biasprm) * gain
        act.forcerange = np.array(act.forcerange) * force
        if name in (C.LIFT_ACTUATOR, C.TILT_ACTUATOR):
            act.actrange = np.array(act.actrange) * sx


#: The linkage's hinges.
LINKAGE_JOINTS = (C.BOOM_JOINT, C.BUCKET_JOINT, C.BELL_CRANK_JOINT, C.TILT_LINK_JOINT)


def bucket_pose_scale(model: mujoco.MjModel) -> float:
    """How much longer this machine's cylinders are than the 14-t machine's (the linkage's
    length scale), read from the lift cylinder's stroke."""
    return float(model.actuator_actrange[model.actuator(C.LIFT_ACTUATOR).id][1]) / LIFT_STROKE_MAX


def bucket_pose(model: mujoco.MjModel, pose: str) -> tuple[float, float]:
    """(lift, tilt) cylinder lengths of ``pose`` on this machine [m]."""
    k = bucket_pose_scale(model)
    lift, tilt = BUCKET_POSES[pose]
    return lift * k, tilt * k


def _apply(spec: mujoco.MjSpec, cfg: LhdCfg) -> None:
    r, half_track, half_width = cfg.wheel_radius, cfg.track / 2.0, cfg.tyre_width / 2.0
    axle_x = {"front": cfg.front_axle_to_joint, "rear": -cfg.rear_axle_to_joint}
    for wheel in C.WHEEL_BODIES:
        axle, side = wheel.split("_")[:2]
        spec.body(wheel).pos = [axle_x[axle], half_track if side == "left" else -half_track, 0.0]
        spec.geom(f"{axle}_{side}_tyre").size = [r, r, half_width]
        spec.geom(f"{axle}_{side}_tyre_vis").size = [r, half_width, 0.0]
        spec.geom(f"{axle}_{side}_rim_vis").size = [RIM_SHARE * r, half_width + 0.005, 0.0]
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
    gjoint = cfg.articulation_max if spec.compiler.degree else gmax  # the file's angle unit
    spec.joint(C.ARTICULATION_JOINT).range = [-gjoint, gjoint]
    for name in (C.LIFT_ACTUATOR, C.TILT_ACTUATOR):
        spec.actuator(name).ctrlrange = [-cfg.cylinder_rate, cfg.cylinder_rate]


def reset_actuator_state(model: mujoco.MjModel, data: mujoco.MjData, pose: str = "carry") -> None:
    """Set the activations to a machine at rest, straight, with the bucket in ``pose``."""
    ids = ActuatorIds.of(model)
    lift, tilt = bucket_pose(model, pose)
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
        # a NaN or an infinity anywhere makes the sum one (inf - inf is NaN)
        return math.isfinite(float(data.qpos.sum()) + float(data.qvel.sum()))
