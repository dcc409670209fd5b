"""The radar: the paper's box traces (Fig. 8) as fans of rangefinder rays.

Each radar is a camera in ``assets/lhd/lhd.xml`` (its origin and orientation) whose resolution
``n x 1`` makes MuJoCo's rangefinder cast ``n`` horizontal rays, one per pixel. A ray counts as a
detection when it hits something inside the radar's detection box:

* ``radar_front``: a box ``front_range`` deep ahead of the bucket and ``2 front_half_width`` wide;
* ``radar_left`` / ``radar_right``: from the front frame's centre line out to ``side_range``;
* with ``lookahead_range > 0``, one more ray from each side radar's origin, ``lookahead_angle``
  from straight ahead, up to ``lookahead_range``: it sees an opening in a wall a few metres
  before the side fans do (the ``lookahead`` TCB hand-over). It is cast only by
  :meth:`Radar.cast` and is no part of any fan or observation;
* with ``front_layers``, more front fans at those heights above the front radar: each front
  ray reads the nearest hit of its layers (the front box trace as a volume, as in the paper;
  :meth:`Radar.cast` only).

Readings can come from two equivalent paths: the compiled rangefinder sensors (evaluated by
MuJoCo every physics step) or :meth:`Radar.cast`, which casts the same rays with
``mj_multiRay`` against the tunnel's radar surfaces only when asked (at the control rate). A test
checks that both give the same distances.
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np

from lhd_mujoco import names as C
from lhd_mujoco.config import RadarCfg


def fan_tangents(n_rays: int, half_angle_deg: float) -> np.ndarray:
    """Tangents of the ray angles of an ``n_rays`` fan whose outermost ray is at the half angle.

    These are the pixel centres of a camera of resolution ``n x 1``: evenly spaced in tangent,
    i.e. evenly spaced along a wall facing the radar.
    """
    if n_rays == 1:
        return np.zeros(1)
    t = math.tan(math.radians(half_angle_deg))
    return np.linspace(-t, t, n_rays)


def fan_fovy(n_rays: int, half_angle_deg: float) -> float:
    """The camera fovy [deg] whose ``n x 1`` pixel centres give :func:`fan_tangents`."""
    if n_rays == 1:
        return 1.0
    tan_edge = math.tan(math.radians(half_angle_deg)) * n_rays / (n_rays - 1)
    return math.degrees(2.0 * math.atan(tan_edge / n_rays))


@dataclasses.dataclass(frozen=True)
class FanGeometry:
    """One radar's rays in its camera frame and its detection box along each ray."""

    name: str
    tangents: np.ndarray  # (n,) tan of each ray's angle from the radar axis
    dirs_cam: np.ndarray  # (n, 3) unit ray directions in the camera frame
    limits: np.ndarray  # (n,) distance from the origin to the box boundary along each ray [m]
    depth: float  # box depth along the radar axis [m]

    @property
    def cutoff(self) -> float:
        return float(self.limits.max())


def fan_geometry(name: str, cfg: RadarCfg) -> FanGeometry:
    """The rays and detection box of radar ``name`` under ``cfg``."""
    if name == C.RADAR_FRONT:
        tans = fan_tangents(cfg.front_rays, cfg.front_half_angle)
        depth = cfg.front_range
        cos = 1.0 / np.sqrt(1.0 + tans**2)
        sin = np.abs(tans) * cos
        with np.errstate(divide="ignore"):
            lateral = np.where(sin > 0, cfg.front_half_width / np.maximum(sin, 1e-12), np.inf)
        limits = np.minimum(depth / cos, lateral)
    elif name in (C.RADAR_LEFT, C.RADAR_RIGHT):
        tans = fan_tangents(cfg.side_rays, cfg.side_half_angle)
        depth = cfg.side_range
        limits = depth * np.sqrt(1.0 + tans**2)
    else:
        raise KeyError(f"unknown radar {name!r}; radars are {C.RADARS}")
    dirs = np.stack([tans, np.zeros_like(tans), -np.ones_like(tans)], axis=1)
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    return FanGeometry(name, tans, dirs, limits, depth)


def configure_radar(spec: mujoco.MjSpec, cfg: RadarCfg, sensors: bool) -> None:
    """Set each radar camera's fan and its rangefinder's cutoff from ``cfg`` (the XML holds the
    defaults); without ``sensors`` the rangefinders are left out of the compiled model (the
    environment casts the same rays at the control rate)."""
    counts = {
        C.RADAR_FRONT: cfg.front_rays,
        C.RADAR_LEFT: cfg.side_rays,
        C.RADAR_RIGHT: cfg.side_rays,
    }
    halves = {
        C.RADAR_FRONT: cfg.front_half_angle,
        C.RADAR_LEFT: cfg.side_half_angle,
        C.RADAR_RIGHT: cfg.side_half_angle,
    }
    for name in C.RADARS:
        if counts[name] < 1:
            raise ValueError(f"radar {name}: needs at least one ray, got {counts[name]}")
        cam = spec.camera(name)
        cam.resolution = [counts[name], 1]
        cam.fovy = fan_fovy(counts[name], halves[name])
        sensor = spec.sensor(name)
        if sensors:
            sensor.cutoff = fan_geometry(name, cfg).cutoff
        else:
            spec.delete(sensor)


@dataclasses.dataclass
class RadarReading:
    """What the radar saw at one instant.

    ``dist[name]`` holds each ray's distance to the first radar surface it hits [m], NaN where it
    hits nothing within its detection box. ``detected`` are the paper's L_f, L_l, L_r;
    ``d_front``, ``d_left``, ``d_right`` the distances along each radar axis to the nearest
    detection (the box depth when nothing is detected) [m].
    """

    dist: dict[str, np.ndarray]
    front_detected: bool
    left_detected: bool
    right_detected: bool
    d_front: float
    d_left: float
    d_right: float
    lookahead: tuple[float, float] | None = None
    """Distances along the left and right forward-looking rays to the wall [m], NaN where a ray
    sees nothing within ``lookahead_range``; None without such rays."""
    points: dict[str, np.ndarray] | None = None
    """Where each ray hits (n, 2), in its detection box or beyond it up to the fan's reach
    (the longest ray of its box), in the front frame's horizontal plane [m]: x forward, y to
    the left, from the frame's origin (the articulation hinge); NaN where it hits nothing."""
    origins: dict[str, np.ndarray] | None = None
    """Each fan's origin (2,) in that plane [m]."""

    @property
    def straight_pattern(self) -> bool:
        """The wall-following pattern: nothing ahead, walls on both sides (Algorithm 1, line 2)."""
        return (not self.front_detected) and self.left_detected and self.right_detected

    @property
    def opening_ahead(self) -> bool:
        """A forward-looking side ray sees no wall within its reach (needs look-ahead rays)."""
        return self.opening_on(C.RADAR_LEFT) or self.opening_on(C.RADAR_RIGHT)

    def opening_on(self, side: str) -> bool:
        """The forward-looking ray on ``side`` (``C.RADAR_LEFT`` or ``C.RADAR_RIGHT``) sees no
        wall within its reach (needs look-ahead rays)."""
        if self.lookahead is None:
            raise ValueError("this reading has no look-ahead rays (RadarCfg.lookahead_range = 0)")
        return bool(math.isnan(self.lookahead[(C.RADAR_LEFT, C.RADAR_RIGHT).index(side)]))

    def all_rays(self) -> np.ndarray:
        """Every ray's distance in a fixed order (front, left, right), NaN for no detection."""
        return np.concatenate([self.dist[name] for name in C.RADARS])


class Radar:
    """Reads the three radars of a compiled scene (see the module docstring)."""

    def __init__(self, model: mujoco.MjModel, cfg: RadarCfg) -> None:
        self.cfg = cfg
        self.fans = {name: fan_geometry(name, cfg) for name in C.RADARS}
        self.cam_ids = {name: model.camera(name).id for name in C.RADARS}
        for name, fan in self.fans.items():
            res = tuple(model.cam_resolution[self.cam_ids[name]])
            if res != (len(fan.tangents), 1):
                raise ValueError(f"radar {name}: camera resolution {res} does not match the config")
        self.sensor_adr: dict[str, int] = {}
        for name in C.RADARS:
            sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, name)
            if sid >= 0:
                self.sensor_adr[name] = int(model.sensor_adr[sid])
        self._geomgroup = np.zeros(6, dtype=np.uint8)
        self._geomgroup[C.RADAR_GEOM_GROUP] = 1
        self._geomid = {n: np.zeros(len(f.tangents), dtype=np.int32) for n, f in self.fans.items()}
        self._ray_geom = np.zeros(1, dtype=np.int32)
        # each fan's origin and ray directions in its body's (the front frame's) plane
        self._plane: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        for name, fan in self.fans.items():
            cid = self.cam_ids[name]
            rot = np.zeros(9)
            mujoco.mju_quat2Mat(rot, model.cam_quat[cid])
            dirs = fan.dirs_cam @ rot.reshape(3, 3).T
            self._plane[name] = (np.array(model.cam_pos[cid][:2]), dirs[:, :2])
        # per fan, what a cast needs, looked up once: its camera, ray directions, cutoff, the
        # heights of its layers and a distance buffer for each, and for the reading the
        # factor from a ray's length to its depth along the axis
        self._casts = []
        for name, fan in self.fans.items():
            heights = (0.0, *(cfg.front_layers if name == C.RADAR_FRONT else ()))
            buffers = [np.zeros(len(fan.tangents)) for _ in heights]
            self._casts.append(
                (name, self.cam_ids[name], fan.dirs_cam, fan.cutoff, heights, buffers)
            )
        self._axial = {n: np.sqrt(1.0 + f.tangents**2) for n, f in self.fans.items()}
        self._cutoff = {n: f.cutoff for n, f in self.fans.items()}

    @property
    def has_sensors(self) -> bool:
        return len(self.sensor_adr) == len(C.RADARS)

    @property
    def n_rays(self) -> int:
        return sum(len(f.tangents) for f in self.fans.values())

    def ray_frames(self, data: mujoco.MjData, name: str) -> tuple[np.ndarray, np.ndarray]:
        """World origin (3,) and unit directions (n, 3) of radar ``name``'s rays."""
        cid = self.cam_ids[name]
        rot = data.cam_xmat[cid].reshape(3, 3)
        return data.cam_xpos[cid].copy(), self.fans[name].dirs_cam @ rot.T

    def cast(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        rng: np.random.Generator | None = None,
    ) -> RadarReading:
        """Cast every ray now against the radar geom group (needs a current ``mj_kinematics``).

        With ``RadarCfg.noise`` > 0 and ``rng``, every hit's distance is perturbed by that
        generator's Gaussian noise (the forward-looking rays' too)."""
        noise = rng if self.cfg.noise > 0 else None
        raw = {}
        xpos, xmat, group = data.cam_xpos, data.cam_xmat, self._geomgroup
        for name, cid, dirs_cam, cutoff, heights, buffers in self._casts:
            rot = xmat[cid].reshape(3, 3)
            dirs = (dirs_cam @ rot.T).reshape(-1)  # as ray_frames
            origin, ids, n = xpos[cid], self._geomid[name], len(buffers[0])
            for height, dist in zip(heights, buffers, strict=True):
                at = origin + height * rot[:, 1] if height else origin  # along the fan's up
                mujoco.mj_multiRay(model, data, at, dirs, group, 1, -1, ids, dist, None, n, cutoff)
            if len(buffers) == 1:
                near = buffers[0].copy()
            else:  # each ray's nearest hit over the layers (-1: no hit in any)
                hits = np.stack(buffers)
                hits[hits < 0.0] = np.inf
                near = hits.min(axis=0)
                near[near == np.inf] = -1.0
            raw[name] = near if noise is None else self._perturbed(near, noise)
        reading = self._reading(raw)
        if self.cfg.lookahead_range > 0:
            reading.lookahead = self._cast_lookahead(model, data, noise)
        return reading

    def _perturbed(self, d: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """``d`` [m] (-1: no hit) with Gaussian noise of ``RadarCfg.noise`` on its hits."""
        noisy = np.maximum(d + rng.normal(0.0, self.cfg.noise, d.shape), 0.0)
        return np.where(d >= 0.0, noisy, d)

    def _cast_lookahead(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        rng: np.random.Generator | None = None,
    ) -> tuple[float, float]:
        """The left and right forward-looking rays (see the module docstring), with noise
        drawn from ``rng`` where given."""
        cfg = self.cfg
        ahead = -data.cam_xmat[self.cam_ids[C.RADAR_FRONT]].reshape(3, 3)[:, 2]  # front axis
        a = math.radians(cfg.lookahead_angle)
        out = []
        for name in (C.RADAR_LEFT, C.RADAR_RIGHT):
            cid = self.cam_ids[name]
            side = -data.cam_xmat[cid].reshape(3, 3)[:, 2]  # the side radar's axis
            ray = math.cos(a) * ahead + math.sin(a) * side
            ray /= np.linalg.norm(ray)
            d = mujoco.mj_ray(
                model, data, data.cam_xpos[cid], ray, self._geomgroup, 1, -1, self._ray_geom
            )
            if rng is not None:
                d = float(self._perturbed(np.array([d]), rng)[0])
            out.append(d if 0.0 <= d < cfg.lookahead_range else math.nan)
        return out[0], out[1]

    def read_sensors(self, data: mujoco.MjData) -> RadarReading:
        """The readings of the compiled rangefinder sensors (as of the last physics step)."""
        if not self.has_sensors:
            raise RuntimeError(
                "this scene was compiled without radar sensors (SimCfg.radar_sensors)"
            )
        if self.cfg.front_layers:
            raise RuntimeError(
                "the rangefinder sensors cast one front fan: RadarCfg.front_layers needs Radar.cast"
            )
        raw = {
            name: np.array(data.sensordata[adr : adr + len(self.fans[name].tangents)])
            for name, adr in self.sensor_adr.items()
        }
        return self._reading(raw)

    def _reading(self, raw: dict[str, np.ndarray]) -> RadarReading:
        dist: dict[str, np.ndarray] = {}
        along: dict[str, float] = {}
        points: dict[str, np.ndarray] = {}
        for name, fan in self.fans.items():
            d = raw[name]
            hit = (d >= 0.0) & (d < fan.limits)
            dist[name] = np.where(hit, d, np.nan)
            origin, dirs = self._plane[name]
            seen = np.where((d >= 0.0) & (d < self._cutoff[name]), d, np.nan)
            points[name] = origin + seen[:, None] * dirs
            along[name] = float((d[hit] / self._axial[name][hit]).min()) if hit.any() else fan.depth
        return RadarReading(
            dist=dist,
            front_detected=bool(np.isfinite(dist[C.RADAR_FRONT]).any()),
            left_detected=bool(np.isfinite(dist[C.RADAR_LEFT]).any()),
            right_detected=bool(np.isfinite(dist[C.RADAR_RIGHT]).any()),
            d_front=along[C.RADAR_FRONT],
            d_left=along[C.RADAR_LEFT],
            d_right=along[C.RADAR_RIGHT],
            points=points,
            origins={name: plane[0] for name, plane in self._plane.items()},
        )
