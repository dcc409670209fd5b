"""Tiles: a simulation cost that does not grow with the mine.

Every geom that exists in a MuJoCo model costs time each step (``mj_kinematics`` places it,
the broad phase sorts it), whether or not anything can touch it. A tile is the scene compiled
with only the tunnel's wall hulls near one cell of a square grid over the plan view: the hulls
whose bounding boxes come within ``SimCfg.tile_margin`` of the cell. The machine is in a tile
while its articulation joint is within ``SimCfg.tile_hysteresis`` of the cell; when it leaves,
the integration state (``mj_getState(mjSTATE_INTEGRATION)``: time, qpos, qvel, act, warm start,
ctrl, applied forces) moves into the tile of the cell it is in now. The machine's bodies,
joints and actuators are the same in every tile (the tunnel has no degrees of freedom), and
every hull any part of the machine can touch is in the tile it is in: a tile holds the hulls
within ``tile_margin - tile_hysteresis`` (a disk, not a square) of where the joint can be, and
the margin must exceed the hysteresis plus the machine's reach from its joint plus REACH_PAD
(checked), so the physics is the full model's (see tests/test_fast_model.py for how close).

Tiles are compiled when first entered and kept (at most ``SimCfg.tile_cache`` of them, least
recently used dropped). A compiled tile is also saved to disk (:class:`TileDiskCache`, MuJoCo's
binary model format, keyed by everything the compilation reads), so that the next environment
on the same tunnel, machine and settings, in this process or another, loads it in about 1 % of
the time a compilation takes (mine map: 16 ms against 1.2-1.8 s).
"""

from __future__ import annotations

import collections
import contextlib
import ctypes
import functools
import hashlib
import json
import math
import os
import warnings
from collections.abc import Callable
from pathlib import Path

import mujoco
import numpy as np

from lhd_mujoco import names as C
from lhd_mujoco import paths
from lhd_mujoco.config import LhdCfg, RadarCfg, SimCfg, to_dict
from lhd_mujoco.machine.lhd import lhd_spec
from lhd_mujoco.machine.radar import fan_geometry
from lhd_mujoco.machine.scene import (
    PlanBox,
    Pose,
    TunnelSource,
    move_machine,
    root_placement,
    tunnel_spec,
)

#: What moves from one tile's MjData into the next.
STATE = mujoco.mjtState.mjSTATE_INTEGRATION
#: Slack on the machine's reach [m]: contact margins, the boom and bucket moving.
REACH_PAD = 0.5
#: The environment variable that bounds the disk the saved tiles take [GiB] (0: none saved).
DISK_CACHE_ENV = "LHD_TILE_CACHE_GB"
#: Its default [GiB]: the routes report's mine-map tiles of one machine class take 3.2.
DISK_CACHE_GB = 4.0


def _tunnel_xml(tunnel: str | Path) -> Path:
    """An imported tunnel's MJCF: the file, or ``tunnel.xml`` in the folder."""
    path = Path(tunnel)
    return path / "tunnel.xml" if path.is_dir() else path


def wall_boxes(tunnel: TunnelSource) -> tuple[list[str], np.ndarray]:
    """The tunnel's wall geom names and their world-frame plan bounding boxes (N, 4:
    xmin, ymin, xmax, ymax), cached by the tunnel MJCF's content hash for imported tunnels."""
    cache = None
    if isinstance(tunnel, str | Path):
        key = hashlib.sha256(_tunnel_xml(tunnel).read_bytes()).hexdigest()[:20]
        cache = paths.CACHE_DIR / "tiles" / f"{key}.npz"
        if cache.is_file():
            z = np.load(cache)
            return [str(n) for n in z["names"]], z["boxes"]
    model = tunnel_spec(tunnel).compile()
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    names, boxes = [], []
    for g in range(model.ngeom):
        name = model.geom(g).name
        if not name.startswith(C.TUNNEL_WALL_PREFIX):
            continue
        rot = data.geom_xmat[g].reshape(3, 3)
        centre = data.geom_xpos[g] + rot @ model.geom_aabb[g, :3]
        half = np.abs(rot) @ model.geom_aabb[g, 3:]
        names.append(name)
        boxes.append([*(centre[:2] - half[:2]), *(centre[:2] + half[:2])])
    arr = np.array(boxes, dtype=float).reshape(-1, 4)
    if cache is not None:
        cache.parent.mkdir(parents=True, exist_ok=True)
        tmp = cache.with_suffix(".tmp.npz")
        np.savez(tmp, names=np.array(names), boxes=arr)
        tmp.replace(cache)
    return names, arr


def machine_reach(model: mujoco.MjModel, data: mujoco.MjData, root_body: int) -> float:
    """How far any machine geom reaches from the root body's origin in the plan view [m]
    (after ``mj_kinematics``); the tunnel's geoms (on the world body and its mocap bodies) do
    not count."""
    lhd = model.body_rootid[model.geom_bodyid] == model.body_rootid[root_body]
    d = np.linalg.norm(data.geom_xpos[lhd, :2] - data.xpos[root_body, :2], axis=1)
    return float((d + model.geom_rbound[lhd]).max())


def _machine_alone(lhd: LhdCfg) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """The machine ``lhd`` compiled without a tunnel, placed at rest (geoms and cameras)."""
    model = lhd_spec(lhd).compile()
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    mujoco.mj_camlight(model, data)  # the cameras are placed here, not in mj_kinematics
    return model, data


def lhd_reach(lhd: LhdCfg) -> float:
    """:func:`machine_reach` of the machine ``lhd`` alone (compiled without a tunnel) [m]."""
    model, data = _machine_alone(lhd)
    return machine_reach(model, data, model.body(C.REAR_FRAME).id)


def radar_reach(lhd: LhdCfg, radar: RadarCfg) -> float:
    """How far [m] in the plan view a radar ray can end from the machine's root body origin:
    the radar cameras' farthest plan distance from it (the machine compiled alone, straight:
    the front frame turned about the hinge only comes nearer), the highest extra front fan,
    the longest ray (a fan's box boundary or the look-ahead range) and REACH_PAD."""
    model, data = _machine_alone(lhd)
    root = model.body(C.REAR_FRAME).id
    cams = [model.camera(name).id for name in C.RADARS]
    origin = float(np.linalg.norm(data.cam_xpos[cams, :2] - data.xpos[root, :2], axis=1).max())
    layers = max((abs(h) for h in radar.front_layers), default=0.0)
    ray = max(max(fan_geometry(name, radar).cutoff for name in C.RADARS), radar.lookahead_range)
    return origin + layers + ray + REACH_PAD


def auto_margin(lhd: LhdCfg, hysteresis: float) -> float:
    """The least ``tile_margin`` [m] for the machine ``lhd`` (:meth:`TileSet.check_reach`),
    rounded up to 0.1 m: what ``SimCfg.tile_margin = 0`` gives."""
    return math.ceil((lhd_reach(lhd) + REACH_PAD + hysteresis) * 10.0 + 1e-9) / 10.0


@functools.cache
def code_fingerprint() -> str:
    """A hash of what turns a tunnel and configs into a compiled model besides them: MuJoCo's
    version, this package's Python source and the hand-written MJCF and meshes in
    ``assets/`` (any change to them makes every saved tile stale)."""
    h = hashlib.sha256(mujoco.__version__.encode())
    files = [*sorted(paths.PACKAGE_DIR.rglob("*.py")), *sorted(paths.ASSETS_DIR.rglob("*"))]
    for f in files:
        if f.is_file():
            h.update(str(f.relative_to(paths.REPO_DIR)).encode())
            h.update(f.read_bytes())
    return h.hexdigest()


def tunnel_fingerprint(tunnel: TunnelSource) -> str | None:
    """A hash of an imported tunnel's ``tunnel.xml`` and ``manifest.json`` (the import writes
    both, its hulls and floor with them); None for a tunnel that is not a file."""
    if not isinstance(tunnel, str | Path):
        return None
    xml = _tunnel_xml(tunnel)
    h = hashlib.sha256(xml.read_bytes())
    manifest = xml.parent / "manifest.json"
    if manifest.is_file():
        h.update(manifest.read_bytes())
    return h.hexdigest()


class TileDiskCache:
    """Compiled tiles saved as MJB files in ``folder``, named by a hash of ``fingerprint`` (the
    tunnel and the configs the environment compiles with, :meth:`for_scene`) and the tile's
    walls and radar box. The machine's pose is not in the name: a loaded tile is moved to
    ``placement`` (:func:`~lhd_mujoco.machine.scene.move_machine`), which gives the model a
    compilation at that pose gives, array for array (tests/test_tiles.py), so every route's
    environment in a tunnel shares the tiles. Files are written to a temporary name and
    renamed into place, so processes can share the folder; the least recently used are
    deleted when the folder holds more than ``limit_bytes``. A file that does not load is
    compiled again."""

    def __init__(
        self,
        folder: Path,
        fingerprint: str,
        limit_bytes: int,
        placement: tuple[np.ndarray, np.ndarray],
    ) -> None:
        self.folder, self.fingerprint, self.limit = Path(folder), fingerprint, int(limit_bytes)
        self.placement = placement
        self.loads = 0
        self.stores = 0
        self._warned = False

    @classmethod
    def for_scene(
        cls,
        tunnel: TunnelSource,
        pose: Pose,
        lhd: LhdCfg,
        radar: RadarCfg,
        sim: SimCfg,
        folder: Path | None = None,
        limit_gb: float | None = None,
    ) -> TileDiskCache | None:
        """The cache for tiles of ``tunnel`` compiled by ``build_scene(tunnel, pose, lhd,
        radar, sim, walls, box)``, under ``paths.CACHE_DIR / "tiles"`` and at most
        ``LHD_TILE_CACHE_GB`` (4) GiB unless given; None where the tunnel is not a file or
        the bound is 0."""
        tunnel_hash = tunnel_fingerprint(tunnel)
        if limit_gb is None:
            raw = os.environ.get(DISK_CACHE_ENV, str(DISK_CACHE_GB))
            try:
                limit_gb = float(raw)
            except ValueError:
                raise ValueError(f"{DISK_CACHE_ENV}={raw!r}: not a number of GiB") from None
        if tunnel_hash is None or limit_gb <= 0:
            return None
        key = json.dumps(
            [code_fingerprint(), tunnel_hash, to_dict(lhd), to_dict(radar), to_dict(sim)],
            sort_keys=True,
            default=str,
        )
        return cls(
            folder if folder is not None else paths.CACHE_DIR / "tiles",
            hashlib.sha256(key.encode()).hexdigest(),
            round(limit_gb * 2**30),
            root_placement(pose, lhd),
        )

    def path(self, walls: list[str], box: PlanBox | None) -> Path:
        h = hashlib.sha256(self.fingerprint.encode())
        h.update(json.dumps([walls, None if box is None else list(map(float, box))]).encode())
        return self.folder / f"{h.hexdigest()[:32]}.mjb"

    def load(self, walls: list[str], box: PlanBox | None) -> mujoco.MjModel | None:
        """The saved tile of these walls and radar box, or None (not saved, or unreadable)."""
        path = self.path(walls, box)
        if not path.is_file():
            return None
        try:
            model = mujoco.MjModel.from_binary_path(str(path))
        except ValueError:  # damaged or truncated (MuJoCo says why): compiled and saved again
            path.unlink(missing_ok=True)
            return None
        with contextlib.suppress(FileNotFoundError):
            os.utime(path)  # its age is its last use (least recently used deleted first)
        move_machine(model, self.placement)
        self.loads += 1
        return model

    def store(self, walls: list[str], box: PlanBox | None, model: mujoco.MjModel) -> None:
        """Save a freshly compiled tile, then keep the folder within its bound. A write that
        fails (a full disk, a read-only folder) is warned of once and the run goes on."""
        path = self.path(walls, box)
        tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp")
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            mujoco.mj_saveModel(model, str(tmp), None)
            tmp.replace(path)
        except (OSError, ValueError, RuntimeError) as e:
            tmp.unlink(missing_ok=True)
            if not self._warned:
                warnings.warn(f"{self.folder}: compiled tiles are not saved ({e})", stacklevel=2)
                self._warned = True
            return
        self.stores += 1
        self.prune()

    def prune(self) -> None:
        """Delete the least recently used tiles while the folder holds more than the bound."""
        files = []
        for f in self.folder.glob("*.mjb"):
            with contextlib.suppress(FileNotFoundError):
                st = f.stat()
                files.append((st.st_mtime_ns, st.st_size, f))
        total = sum(size for _, size, _ in files)
        for _, size, f in sorted(files, key=lambda t: t[0]):
            if total <= self.limit:
                break
            f.unlink(missing_ok=True)
            total -= size


class TileSet:
    """The tiles of one tunnel: which hulls each holds, their compiled models and data."""

    def __init__(
        self,
        tunnel: TunnelSource,
        sim: SimCfg,
        compile_tile: Callable[[list[str], PlanBox | None], mujoco.MjModel],
        radar_reach: float | None = None,
        disk: TileDiskCache | None = None,
    ) -> None:
        """``compile_tile(walls, radar_box)`` compiles a tile with those wall geoms and the
        radar surface cropped to that plan box (:meth:`radar_box`; None: not cropped, where
        ``radar_reach`` is None). ``disk``: where compiled tiles are saved and loaded from
        (its fingerprint must cover everything ``compile_tile`` reads besides its
        arguments)."""
        self.size = float(sim.tile_size)
        self.margin = float(sim.tile_margin)
        self.hysteresis = float(sim.tile_hysteresis)
        if self.size <= 0 or self.hysteresis < 0 or self.margin <= self.hysteresis:
            raise ValueError(
                f"sim: tile_size {self.size} must be > 0 and tile_margin {self.margin} > "
                f"tile_hysteresis {self.hysteresis} >= 0"
            )
        self.names, self.boxes = wall_boxes(tunnel)
        self._compile = compile_tile
        self.radar_reach = radar_reach
        self._cache: collections.OrderedDict[tuple[int, int], tuple] = collections.OrderedDict()
        self.capacity = max(1, int(sim.tile_cache))
        self.disk = disk
        self.switches = 0
        #: Tiles compiled by this set (the others came from memory or ``disk``).
        self.compilations = 0

    def key(self, xy: np.ndarray) -> tuple[int, int]:
        return (math.floor(xy[0] / self.size), math.floor(xy[1] / self.size))

    def inside(self, key: tuple[int, int], xy: np.ndarray) -> bool:
        """Whether ``xy`` is within the hysteresis of cell ``key``."""
        x, y = float(xy[0]), float(xy[1])  # scalar code: called every crash-check chunk
        lo_x, lo_y = key[0] * self.size - self.hysteresis, key[1] * self.size - self.hysteresis
        span = self.size + 2 * self.hysteresis
        return lo_x <= x <= lo_x + span and lo_y <= y <= lo_y + span

    def walls(self, key: tuple[int, int]) -> list[str]:
        """The wall geoms the machine can reach from cell ``key``: those whose plan bounding
        boxes come within ``margin - hysteresis`` (Euclidean) of the cell grown by the
        hysteresis, where the joint can be while the machine is in this tile. Every point of
        the machine is within its reach of the joint, and the reach plus REACH_PAD is at most
        that distance (:meth:`check_reach`); a square grown by the margin (the selection of
        earlier versions) holds 4-7 % more hulls (real drift, mine map) that no part of the
        machine can reach."""
        lo = np.array(key, dtype=float) * self.size - self.hysteresis
        hi = lo + self.size + 2 * self.hysteresis
        b = self.boxes
        dx = np.maximum(0.0, np.maximum(b[:, 0] - hi[0], lo[0] - b[:, 2]))
        dy = np.maximum(0.0, np.maximum(b[:, 1] - hi[1], lo[1] - b[:, 3]))
        near = np.hypot(dx, dy) <= self.margin - self.hysteresis
        return [self.names[i] for i in np.flatnonzero(near)]

    def radar_box(self, key: tuple[int, int]) -> PlanBox | None:
        """The plan box [m] every radar ray cast while the machine is in tile ``key`` stays
        in: the cell grown by the hysteresis (where the root can be) and ``radar_reach``."""
        if self.radar_reach is None:
            return None
        grow = self.hysteresis + self.radar_reach
        x0, y0 = key[0] * self.size - grow, key[1] * self.size - grow
        return (x0, y0, x0 + self.size + 2 * grow, y0 + self.size + 2 * grow)

    def check_reach(self, reach: float) -> None:
        if reach + REACH_PAD + self.hysteresis > self.margin:
            raise ValueError(
                f"sim.tile_margin {self.margin} m is too small: the machine reaches {reach:.1f} m "
                f"from its joint, plus {REACH_PAD} m slack and tile_hysteresis "
                f"{self.hysteresis} m"
            )

    def keep_only(self, key: tuple[int, int] | None) -> None:
        """Drop every cached tile but ``key``'s (a copy of the environment then copies one
        tile's data; the others are compiled again when the machine returns to them)."""
        for other in [k for k in self._cache if k != key]:
            del self._cache[other]

    def release(self) -> None:
        """Drop every cached tile (the environment is closed) and give the freed memory back
        to the operating system (:func:`return_freed_memory`)."""
        self._cache.clear()
        return_freed_memory()

    def compiled(self) -> list[mujoco.MjModel]:
        """The tiles' models compiled so far and still cached."""
        return [model for model, _ in self._cache.values()]

    def tile(self, key: tuple[int, int]) -> tuple[mujoco.MjModel, mujoco.MjData]:
        """The compiled model and its data of cell ``key`` (compiled when first asked)."""
        if key in self._cache:
            self._cache.move_to_end(key)
            return self._cache[key]
        walls, box = self.walls(key), self.radar_box(key)
        model = self.disk.load(walls, box) if self.disk is not None else None
        if model is None:
            model = self._compile(walls, box)
            self.compilations += 1
            if self.disk is not None:
                self.disk.store(walls, box, model)
        entry = (model, mujoco.MjData(model))
        self._cache[key] = entry
        while len(self._cache) > self.capacity:
            self._cache.popitem(last=False)
        return entry


def return_freed_memory() -> None:
    """Give the C heap's free memory back to the operating system (glibc's ``malloc_trim``;
    elsewhere nothing). A tile's model is one block of about 13 MB; once one is freed, glibc
    serves the next from its heap instead of a mapping of its own, and a heap it cannot
    shrink from the top keeps the pages: an evaluation that built its routes' environments
    left 1.3 GB resident after they were freed, 0.37 GB with this."""
    try:
        ctypes.CDLL(None).malloc_trim(0)
    except (OSError, AttributeError):  # not glibc
        pass


def move_state(
    m_from: mujoco.MjModel, d_from: mujoco.MjData, m_to: mujoco.MjModel, d_to: mujoco.MjData
) -> None:
    """Copy the integration state (and the warning counters) from one tile's data into
    another's and bring the derived quantities up to date (``mj_forward``)."""
    size = mujoco.mj_stateSize(m_from, STATE)
    if size != mujoco.mj_stateSize(m_to, STATE):
        raise RuntimeError("tiles differ in their state size: the machine is not the same")
    state = np.empty(size)
    mujoco.mj_getState(m_from, d_from, state, STATE)
    mujoco.mj_setState(m_to, d_to, state, STATE)
    for i in range(len(d_from.warning)):
        d_to.warning[i].number = d_from.warning[i].number
        d_to.warning[i].lastinfo = d_from.warning[i].lastinfo
    mujoco.mj_forward(m_to, d_to)
