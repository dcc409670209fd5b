"""Scene composition: the LHD plus any tunnel, as one MjModel built with MjSpec.

The LHD spec is the parent (its options and defaults hold); the tunnel MJCF is attached under the
name prefix :data:`TUNNEL_NAMESPACE`, and the machine's free joint is placed at the given pose.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Collection
from pathlib import Path

import mujoco
import numpy as np

from lhd_mujoco import names as C
from lhd_mujoco.config import LhdCfg, RadarCfg, SimCfg
from lhd_mujoco.machine.lhd import lhd_spec
from lhd_mujoco.machine.radar import configure_radar
from lhd_mujoco.machine.tyre_planes import add_tyre_planes
from lhd_mujoco.tunnel.procedural import ProceduralTunnel

#: Name prefix of every tunnel element inside a composed scene.
TUNNEL_NAMESPACE = "tunnel/"

TunnelSource = str | Path | mujoco.MjSpec | ProceduralTunnel | None


@dataclasses.dataclass(frozen=True)
class Pose:
    """Where the machine stands: its articulation joint at (x, y) [m] on a floor at height z
    [m], heading ``yaw`` [rad] (counter-clockwise from +x), frames straight."""

    x: float
    y: float
    yaw: float = 0.0
    z: float = 0.0


def tunnel_spec(tunnel: TunnelSource) -> mujoco.MjSpec:
    """The tunnel as an MjSpec: a flat floor if ``None``, else the given tunnel."""
    if tunnel is None:
        spec = mujoco.MjSpec()
        floor = spec.worldbody.add_geom(
            name=f"{C.TUNNEL_FLOOR_PREFIX}0",
            type=mujoco.mjtGeom.mjGEOM_PLANE,
            size=[0.0, 0.0, 0.05],
            rgba=[0.35, 0.32, 0.3, 1.0],
        )
        floor.contype, floor.conaffinity = C.TUNNEL_CONTYPE, C.TUNNEL_CONAFFINITY
        floor.friction = [0.9, 0.005, 0.0001]
        return spec
    if isinstance(tunnel, ProceduralTunnel):
        return tunnel.spec()
    if isinstance(tunnel, mujoco.MjSpec):
        return tunnel
    path = Path(tunnel)
    if path.is_dir():
        path = path / "tunnel.xml"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no tunnel MJCF here")
    return mujoco.MjSpec.from_file(str(path))


#: A plan-view rectangle (xmin, ymin, xmax, ymax) [m].
PlanBox = tuple[float, float, float, float]


def scene_spec(
    tunnel: TunnelSource = None,
    pose: Pose | None = None,
    lhd: LhdCfg | None = None,
    radar: RadarCfg | None = None,
    sim: SimCfg | None = None,
    keep_walls: Collection[str] | None = None,
    radar_box: PlanBox | None = None,
) -> mujoco.MjSpec:
    """The composed scene as an MjSpec (call ``.compile()`` for the model).

    ``keep_walls``: the names of the tunnel's wall geoms (``wall_<n>``, without the scene
    prefix) to keep; the others are left out with their meshes (a tile of the tunnel, see
    :mod:`lhd_mujoco.envs.tiles`). ``None`` keeps them all. ``radar_box``: an imported
    tunnel's radar surface keeps only the triangles whose plan bounding boxes meet this plan
    rectangle (a tile's: every ray the radar can cast from it ends inside)."""
    lhd, radar, sim = lhd or LhdCfg(), radar or RadarCfg(), sim or SimCfg()
    pose = pose or Pose(0.0, 0.0)
    spec = lhd_spec(lhd)
    spec.modelname = "lhd_scene"
    spec.option.timestep = sim.timestep
    if sim.static_once:
        # MuJoCo skips the geoms of static bodies in mj_kinematics when sleeping is enabled
        # (mj_resetData places them); the machine's tree must then never sleep, so the
        # dynamics are MuJoCo's default ones (bit-identical, tests/test_fast_model.py).
        spec.option.enableflags |= int(mujoco.mjtEnableBit.mjENBL_SLEEP)
        spec.body(C.REAR_FRAME).sleep = mujoco.mjtSleepPolicy.mjSLEEP_NEVER
    configure_radar(spec, radar, sensors=sim.radar_sensors)
    _add_world_dressing(spec)
    frame = spec.worldbody.add_frame()
    if isinstance(tunnel, str | Path):
        keep = None if keep_walls is None else set(keep_walls)
        tspec = _tunnel_subset(tunnel, keep, radar_box)
    else:
        tspec = tunnel_spec(tunnel)
        if keep_walls is not None:
            _drop_walls(tspec, set(keep_walls))
    if (sim.floor_piece > 0 or sim.tyre_planes) and _floor_pieces(spec, tspec, sim.floor_piece):
        if sim.tyre_planes:
            add_tyre_planes(spec, tspec)
    spec.attach(tspec, frame=frame, prefix=TUNNEL_NAMESPACE)
    place_root(spec, pose, lhd)
    return spec


def place_root(spec: mujoco.MjSpec, pose: Pose, lhd: LhdCfg) -> None:
    """Stand the machine of ``spec`` at ``pose``: its root body (the rear frame, on the free
    joint) with its wheels on a floor at ``pose.z``."""
    root = spec.body(C.REAR_FRAME)
    root.pos = [pose.x, pose.y, pose.z + lhd.wheel_radius]
    root.quat = [math.cos(pose.yaw / 2), 0.0, 0.0, math.sin(pose.yaw / 2)]


def root_placement(pose: Pose, lhd: LhdCfg | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The root body's position and unit quaternion as MuJoCo's compiler makes them of
    ``pose`` (the machine compiled alone: milliseconds), for :func:`move_machine`."""
    lhd = lhd or LhdCfg()
    spec = lhd_spec(lhd)
    place_root(spec, pose, lhd)
    model = spec.compile()
    root = model.body(C.REAR_FRAME).id
    return model.body_pos[root].copy(), model.body_quat[root].copy()


def move_machine(model: mujoco.MjModel, placement: tuple[np.ndarray, np.ndarray]) -> None:
    """Make ``model`` the model compiled with the machine at another pose, array for array
    (tests/test_tiles.py): the root body's position and quaternion (``root_placement``), its
    free joint's reference and spring positions, and the constants MuJoCo derives at the
    reference configuration (``mj_setConst``: the inverse weights the constraint solver
    regularises with, the actuator and tendon lengths, the cameras' reference frames; and the
    spring lengths the compiler took from the tendons' lengths there, which differ in the
    last bit from pose to pose). The
    bounding-volume hierarchy is kept: the machine's is in its bodies' frames, the tunnel's
    may be this project's tighter one (``SimCfg.tight_bvh``), which ``mj_setConst``
    rebuilds."""
    pos, quat = placement
    root = model.body(C.REAR_FRAME).id
    adr = int(model.jnt_qposadr[model.body_jntadr[root]])
    bvh = model.bvh_aabb.copy()
    # tendons whose spring length the compiler took from their reference length
    auto = (model.tendon_lengthspring == model.tendon_length0[:, None]).all(axis=1)
    model.body_pos[root], model.body_quat[root] = pos, quat
    for q in (model.qpos0, model.qpos_spring):
        q[adr : adr + 3], q[adr + 3 : adr + 7] = pos, quat
    mujoco.mj_setConst(model, mujoco.MjData(model))
    model.bvh_aabb[:] = bvh
    model.tendon_lengthspring[auto] = model.tendon_length0[auto, None]


def _floor_pieces(spec: mujoco.MjSpec, tspec: mujoco.MjSpec, piece: float) -> bool:
    """Floor contact through pieces (``SimCfg.floor_piece``), where the floor is a height
    field (imported tunnels; returns whether it is): the floor geoms of ``tspec`` get the
    FLOOR bits (``piece`` 0: and nothing else changes). Boxes that
    reach below the wheel axles (the machine at rest on level ground) and are longer than
    ``piece`` along the machine collide with the walls whole and with the floor through
    ``n`` boxes that fill them exactly, side by side along the body's x axis (same contact
    parameters, no mass); every other collision geom collides with both as before. MuJoCo
    tests every height-field prism under a geom whose top is above the geom's lowest point:
    on a ramp, most of those under a long box however high it stands."""
    floors = [g for g in tspec.geoms if g.name.startswith(C.TUNNEL_FLOOR_PREFIX)]
    if not any(g.type == mujoco.mjtGeom.mjGEOM_HFIELD for g in floors):
        return False  # planes and boxes: one test a geom, pieces would only add pairs
    for g in floors:
        g.contype, g.conaffinity = C.FLOOR_CONTYPE, C.FLOOR_CONAFFINITY
    # the lowest point of every geom above the ground, the machine at rest on level ground
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    tyres = [model.geom(t).id for t in C.TYRE_GEOMS]
    axle = float(model.geom_size[tyres[0], 0])
    ground = min(data.geom_xpos[t, 2] - model.geom_size[t, 0] for t in tyres)
    for name in C.LHD_BODIES:
        body = spec.body(name)
        for g in list(body.geoms):
            if not (g.contype & C.LHD_CONTYPE):
                continue
            gid = model.geom(g.name).id
            zrow = data.geom_xmat[gid].reshape(3, 3)[2]
            low = data.geom_xpos[gid, 2] + zrow @ model.geom_aabb[gid, :3]
            low -= np.abs(zrow) @ model.geom_aabb[gid, 3:] + ground
            n = math.ceil(2.0 * g.size[0] / piece - 1e-9) if piece > 0 else 1
            is_box = g.type == mujoco.mjtGeom.mjGEOM_BOX
            straight = np.allclose(g.quat, [1.0, 0.0, 0.0, 0.0])
            if not is_box or n <= 1 or not straight or low >= axle:
                g.conaffinity |= C.FLOOR_CONTYPE
                continue
            half = [g.size[0] / n, g.size[1], g.size[2]]
            for i in range(n):
                p = body.add_geom()
                for attr in (
                    "type", "condim", "priority", "friction", "solref", "solimp", "adhesion",
                    "margin", "gap", "group", "rgba",
                ):  # fmt: skip
                    setattr(p, attr, getattr(g, attr))
                p.name = f"{g.name}{C.FLOOR_PIECE_SUFFIX}{i}"
                p.size = half
                p.pos = [g.pos[0] - g.size[0] + (2 * i + 1) * half[0], g.pos[1], g.pos[2]]
                p.density, p.mass = 0.0, 0.0
                p.contype, p.conaffinity = 0, C.FLOOR_CONTYPE
    return True


def build_scene(
    tunnel: TunnelSource = None,
    pose: Pose | None = None,
    lhd: LhdCfg | None = None,
    radar: RadarCfg | None = None,
    sim: SimCfg | None = None,
    keep_walls: Collection[str] | None = None,
    radar_box: PlanBox | None = None,
) -> mujoco.MjModel:
    """Compile the LHD standing at ``pose`` in ``tunnel`` (a flat floor when ``None``);
    ``keep_walls`` and ``radar_box`` as in :func:`scene_spec`."""
    model = scene_spec(tunnel, pose, lhd, radar, sim, keep_walls, radar_box).compile()
    sim = sim or SimCfg()
    if sim.tight_bvh:
        tighten_static_bvh(model)
    if sim.sah_bvh:
        rebuild_static_bvh(model)
    return model


def tighten_static_bvh(model: mujoco.MjModel) -> None:
    """Shrink the world body's bounding-volume hierarchy to the mesh geoms' own vertices
    (``SimCfg.tight_bvh``): MuJoCo's leaf box of a mesh geom is its box in the mesh's
    principal-axes frame turned into the world frame (median 2.5 times the volume of the
    vertices' box for the wall hulls), and every node above holds its children. Tighter boxes
    only prune more node pairs in the midphase and the radar's rays: every box still holds its
    geoms (their convex hulls are of those vertices), so the contacts are the same."""
    adr, num = int(model.body_bvhadr[0]), int(model.body_bvhnum[0])
    if num <= 0:
        return
    aabb = model.bvh_aabb[adr : adr + num]
    lo, hi = aabb[:, :3] - aabb[:, 3:], aabb[:, :3] + aabb[:, 3:]
    geom = model.bvh_nodeid[adr : adr + num]
    leaf = np.flatnonzero(geom >= 0)
    leaf = leaf[model.geom_type[geom[leaf]] == mujoco.mjtGeom.mjGEOM_MESH]
    if len(leaf):
        g = geom[leaf]
        mesh = model.geom_dataid[g]
        start, count = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
        owner = np.repeat(np.arange(len(g)), count)
        first = np.cumsum(count) - count
        vert = model.mesh_vert[np.repeat(start - first, count) + np.arange(count.sum())]
        q = model.geom_quat[g]
        w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
        rot = np.stack(
            [
                [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
            ]
        ).transpose(2, 0, 1)
        world = np.einsum("nij,nj->ni", rot[owner], vert.astype(float)) + model.geom_pos[g][owner]
        pad = 1e-6  # [m] rounding
        lo[leaf] = np.minimum.reduceat(world, first) - pad
        hi[leaf] = np.maximum.reduceat(world, first) + pad
    depth = model.bvh_depth[adr : adr + num]
    child = model.bvh_child[adr : adr + num]
    for level in range(int(depth.max()) - 1, -1, -1):
        inner = np.flatnonzero((depth == level) & (geom < 0))
        c1, c2 = child[inner, 0], child[inner, 1]
        lo[inner] = np.minimum(lo[c1], lo[c2])
        hi[inner] = np.maximum(hi[c1], hi[c2])
    model.bvh_aabb[adr : adr + num] = np.hstack([(lo + hi) / 2, (hi - lo) / 2])


def rebuild_static_bvh(model: mujoco.MjModel) -> None:
    """Rebuild the world body's bounding-volume tree over the same leaf boxes with the surface
    area heuristic (``SimCfg.sah_bvh``). MuJoCo splits every node at the median of its leaves
    along its longest axis; in a tunnel that cuts through the hulls of one wall patch wherever
    the median falls, and the machine's bodies, always within a few metres of a wall, walk
    into both halves. Each node here is split where the sum over the two children of their
    boxes' surface areas times their leaf counts is least (every split of the leaves sorted
    along each axis by their centres is tried), the split that makes a random box the fewest
    node tests. The leaves, their boxes and the node count are MuJoCo's, so every geom pair
    the midphase tests is tested as before, and MuJoCo sorts each body pair's contacts after
    the walk: the contacts are the same, in the same order."""
    adr, num = int(model.body_bvhadr[0]), int(model.body_bvhnum[0])
    if num <= 3:
        return
    aabb = model.bvh_aabb[adr : adr + num]
    leaf = np.flatnonzero(model.bvh_nodeid[adr : adr + num] >= 0)
    n = len(leaf)
    if num != 2 * n - 1:  # not a binary tree of one geom a leaf: leave MuJoCo's
        return
    geom = model.bvh_nodeid[adr : adr + num][leaf].copy()
    lo, hi = aabb[leaf, :3] - aabb[leaf, 3:], aabb[leaf, :3] + aabb[leaf, 3:]
    centre = lo + hi
    # the leaves sorted along each axis once; a node's subsets keep that order
    orders = [np.argsort(centre[:, ax], kind="stable") for ax in range(3)]
    out_lo, out_hi = np.empty((num, 3)), np.empty((num, 3))
    child = np.full((num, 2), -1, dtype=model.bvh_child.dtype)
    nodeid = np.full(num, -1, dtype=model.bvh_nodeid.dtype)
    depth = np.zeros(num, dtype=model.bvh_depth.dtype)
    side = np.zeros(n, dtype=bool)

    def area(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        e = b - a
        return e[:, 0] * e[:, 1] + e[:, 1] * e[:, 2] + e[:, 2] * e[:, 0]

    # (the parent node, the depth, the node's leaves sorted along each axis)
    stack: list[tuple[int, int, list[np.ndarray]]] = [(-1, 0, orders)]
    count = 0
    while stack:
        parent, level, axes = stack.pop()
        me, count = count, count + 1
        if parent >= 0:
            child[parent, int(child[parent, 0] >= 0)] = me
        depth[me] = level
        items = axes[0]
        out_lo[me], out_hi[me] = lo[items].min(axis=0), hi[items].max(axis=0)
        if len(items) == 1:
            nodeid[me] = geom[items[0]]
            continue
        if len(items) == 2:  # one split only
            stack.append((me, level + 1, [items[1:]] * 3))
            stack.append((me, level + 1, [items[:1]] * 3))
            continue
        best = (np.inf, 0, 0)
        k = np.arange(1, len(items))
        for ax, s in enumerate(axes):
            left = area(np.minimum.accumulate(lo[s[:-1]]), np.maximum.accumulate(hi[s[:-1]]))
            right = area(
                np.minimum.accumulate(lo[s[:0:-1]])[::-1],
                np.maximum.accumulate(hi[s[:0:-1]])[::-1],
            )
            cost = left * k + right * (len(items) - k)
            j = int(np.argmin(cost))
            if cost[j] < best[0]:
                best = (float(cost[j]), ax, j + 1)
        _, ax, cut = best
        side[axes[ax][:cut]] = True
        split = [(s[side[s]], s[~side[s]]) for s in axes]
        side[axes[ax][:cut]] = False
        # pre-order as MuJoCo numbers its nodes: the first child next, the second after it
        stack.append((me, level + 1, [b for _, b in split]))
        stack.append((me, level + 1, [a for a, _ in split]))
    model.bvh_child[adr : adr + num] = child
    model.bvh_nodeid[adr : adr + num] = nodeid
    model.bvh_depth[adr : adr + num] = depth
    model.bvh_aabb[adr : adr + num] = np.hstack([(out_lo + out_hi) / 2, (out_hi - out_lo) / 2])


def _tunnel_subset(
    tunnel: str | Path, keep: set[str] | None, radar_box: PlanBox | None = None
) -> mujoco.MjSpec:
    """An imported tunnel's MJCF read with only the wall geoms (and meshes) in ``keep`` (all
    where ``None``), its radar surface cropped to ``radar_box`` (:func:`_crop_radar`; whole
    where ``None``) and its height-field floor geoms moved from the world body onto the
    static body :data:`~lhd_mujoco.names.TUNNEL_FLOOR_BODY` at the origin (the same place):
    the document is edited before parsing (deleting thousands of elements from an MjSpec one
    by one takes minutes); file paths are made absolute.

    Why the floor body: MuJoCo walks the world body's bounding-volume tree against each
    machine body every step, and the field's box, the whole tile, makes every walk reach
    it through the tree of the wall hulls. On its own body the field is one box against each
    machine body (mine map, 14-t class, wall-follower: CPU-time RTF 125 -> 133, median of
    8 interleaved runs; the trajectory differs by the contacts' order only, 5e-9 m in 40 s)."""
    import xml.etree.ElementTree as ET

    path = Path(tunnel)
    path = path / "tunnel.xml" if path.is_dir() else path
    root = ET.parse(path).getroot()
    base = path.resolve().parent
    for compiler in root.iter("compiler"):
        compiler.set("meshdir", str(base / compiler.get("meshdir", ".")))
    for parent in root.iter():
        for child in list(parent):
            name = child.get("name", "")
            if child.tag in ("geom", "mesh") and name.startswith(C.TUNNEL_WALL_PREFIX):
                if keep is not None and name not in keep:
                    parent.remove(child)
    world = root.find("worldbody")
    floors = [] if world is None else [g for g in world.findall("geom") if g.get("hfield")]
    if floors:
        body = ET.SubElement(world, "body", name=C.TUNNEL_FLOOR_BODY)
        for g in floors:
            world.remove(g)
            body.append(g)
    for hf in root.iter("hfield"):
        if hf.get("file") and not Path(hf.get("file")).is_absolute():
            hf.set("file", str(base / hf.get("file")))
    crops = {}
    if radar_box is not None:
        compiler = root.find("compiler")
        meshdir = Path(compiler.get("meshdir", base)) if compiler is not None else base
        asset = root.find("asset")
        for mesh in [] if asset is None else list(asset.findall("mesh")):
            name = mesh.get("name", "")
            if not (name.startswith(C.TUNNEL_RADAR_PREFIX) and mesh.get("file")):
                continue
            crop = _crop_radar(meshdir / mesh.get("file"), radar_box)
            if crop is None:  # nothing the rays can reach: no surface
                asset.remove(mesh)
                for parent in list(root.iter()):
                    for g in [g for g in parent.findall("geom") if g.get("mesh") == name]:
                        parent.remove(g)
            else:
                crops[name] = crop
    spec = mujoco.MjSpec.from_string(ET.tostring(root, encoding="unicode"))
    for name, (vert, face) in crops.items():
        mesh = spec.mesh(name)
        mesh.file = ""
        mesh.uservert = vert.ravel().tolist()
        mesh.userface = face.ravel().tolist()
    return spec


@functools.lru_cache(maxsize=2)
def _radar_surface(path: str, stamp: tuple[int, int]) -> tuple[np.ndarray, ...]:
    """A radar surface OBJ's vertices (V, 3), triangles (F, 3) and the triangles' plan
    bounding boxes (F, 4: xmin, ymin, xmax, ymax), read once per file version (``stamp``:
    its modification time and size)."""
    import trimesh

    mesh = trimesh.load(path, process=False, force="mesh")
    vert, face = np.asarray(mesh.vertices, dtype=float), np.asarray(mesh.faces, dtype=np.int64)
    plan = vert[face][:, :, :2]
    return vert, face, np.hstack([plan.min(axis=1), plan.max(axis=1)])


def _crop_radar(path: Path, box: PlanBox) -> tuple[np.ndarray, np.ndarray] | None:
    """The triangles of the radar surface at ``path`` whose plan bounding boxes meet the plan
    rectangle ``box`` (every triangle a ray that stays inside it can hit), as vertices and
    triangles indexing them; None where there are none. A tile's rays come from within its
    cell and end inside its box, so they hit what they hit in the whole surface: only the
    radar surface's bounding-volume tree is smaller (the mine map's 400,000 triangles made
    every tile 8-11 s to compile and tens of MB to keep)."""
    stat = path.stat()
    vert, face, plan = _radar_surface(str(path), (stat.st_mtime_ns, stat.st_size))
    x0, y0, x1, y1 = box
    meet = (plan[:, 2] >= x0) & (plan[:, 0] <= x1) & (plan[:, 3] >= y0) & (plan[:, 1] <= y1)
    if not meet.any():
        return None
    used, local = np.unique(face[meet], return_inverse=True)
    return vert[used], local.reshape(-1, 3)


def _drop_walls(spec: mujoco.MjSpec, keep: set[str]) -> None:
    """Delete the wall geoms (and their meshes) of a tunnel spec whose names are not in
    ``keep``; the kept ones stay in their order."""
    drop = [g for g in spec.geoms if g.name.startswith(C.TUNNEL_WALL_PREFIX) and g.name not in keep]
    meshes = {g.meshname for g in drop if g.type == mujoco.mjtGeom.mjGEOM_MESH}
    for g in drop:
        spec.delete(g)
    for name in meshes:
        mesh = spec.mesh(name)
        if mesh is not None:
            spec.delete(mesh)


def scene_xml(spec: mujoco.MjSpec, tunnel: TunnelSource) -> str:
    """The composed scene as one MJCF document that loads on its own from any folder (the
    tunnel's mesh and height-field files referred to by absolute path)."""
    base = None
    if isinstance(tunnel, str | Path):
        base = Path(tunnel).resolve()
        base = base if base.is_dir() else base.parent
    if base is not None:
        for asset in [*spec.meshes, *spec.hfields]:
            if asset.file and not Path(asset.file).is_absolute():
                asset.file = str(base / asset.file)
    spec.compile()  # the document is what compiles
    return spec.to_xml()


def _add_world_dressing(spec: mujoco.MjSpec) -> None:
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.headlight.diffuse = [0.6, 0.6, 0.6]
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 720
    spec.worldbody.add_light(
        name="lamp",
        pos=[0.0, 0.0, 8.0],
        dir=[0.0, 0.0, -1.0],
        type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
    )


def tunnel_geom_name(model: mujoco.MjModel, geom_id: int) -> str:
    """A tunnel geom's own name (without the scene's tunnel prefix)."""
    name = model.geom(geom_id).name
    return name[len(TUNNEL_NAMESPACE) :] if name.startswith(TUNNEL_NAMESPACE) else name


@dataclasses.dataclass(frozen=True)
class Contact:
    """A contact between the vehicle and the tunnel."""

    lhd_geom: str
    tunnel_geom: str
    pos: tuple[float, float, float]
    depth: float  # penetration [m] (positive = overlapping)


class ContactClassifier:
    """Sorts a scene's contacts into driving (tyre on floor) and crashes (everything else
    between the vehicle and the tunnel)."""

    def __init__(self, model: mujoco.MjModel) -> None:
        lhd_bodies = {model.body(name).id for name in C.LHD_BODIES}
        self.is_lhd = np.array([model.geom_bodyid[g] in lhd_bodies for g in range(model.ngeom)])
        tyres = {model.geom(name).id for name in C.TYRE_GEOMS}
        self.is_tyre = np.array([g in tyres for g in range(model.ngeom)])
        self.is_floor = np.array(
            [
                (not self.is_lhd[g])
                and tunnel_geom_name(model, g).startswith(C.TUNNEL_FLOOR_PREFIX)
                for g in range(model.ngeom)
            ]
        )
        # each geom's kind (0 the tunnel, 1 its floor, 2 the vehicle, 3 a tyre) and which
        # pairs of kinds crash: the vehicle against the tunnel, but a tyre on the floor
        self._kind = np.where(self.is_lhd, 2 + self.is_tyre, self.is_floor.astype(int))
        self._crash = np.zeros((4, 4), dtype=bool)
        self._crash[2:, :2] = self._crash[:2, 2:] = True
        self._crash[3, 1] = self._crash[1, 3] = False

    def crash_mask(self, data: mujoco.MjData) -> np.ndarray:
        """Boolean per active contact: True where it is a vehicle-tunnel crash."""
        if data.ncon == 0:
            return np.zeros(0, dtype=bool)
        kind = self._kind.take(data.contact.geom[: data.ncon])
        return self._crash[kind[:, 0], kind[:, 1]]

    def crashed(self, data: mujoco.MjData) -> bool:
        """Whether any vehicle-tunnel contact other than a tyre on the floor exists now."""
        return bool(self.crash_mask(data).any())

    def clearance(self, model: mujoco.MjModel, data: mujoco.MjData) -> StartClearance:
        """The deepest crash contact now (after ``mj_forward``), if any."""
        mask = self.crash_mask(data)
        if not mask.any():
            return StartClearance(False, 0.0, "")
        i = min(np.flatnonzero(mask), key=lambda k: float(data.contact.dist[k]))
        g1, g2 = (int(g) for g in data.contact.geom[i])
        pair = f"{model.geom(g1).name or g1} / {model.geom(g2).name or g2}"
        return StartClearance(True, -float(data.contact.dist[i]), pair)


@dataclasses.dataclass(frozen=True)
class StartClearance:
    """Whether the machine touches the tunnel where it stands, how deep [m] and where."""

    touching: bool
    depth: float
    geoms: str

    def describe(self) -> str:
        return f"{self.geoms} overlap by {100 * self.depth:.0f} cm" if self.touching else "free"


def vehicle_tunnel_contacts(model: mujoco.MjModel, data: mujoco.MjData) -> list[Contact]:
    """The crash contacts now: vehicle-tunnel contacts other than tyres on the floor."""
    classifier = ContactClassifier(model)
    out = []
    for i in np.flatnonzero(classifier.crash_mask(data)):
        con = data.contact[i]
        g1, g2 = int(con.geom[0]), int(con.geom[1])
        lhd_g, tun_g = (g1, g2) if classifier.is_lhd[g1] else (g2, g1)
        out.append(
            Contact(
                lhd_geom=model.geom(lhd_g).name,
                tunnel_geom=tunnel_geom_name(model, tun_g),
                pos=tuple(float(v) for v in con.pos),
                depth=float(-con.dist),
            )
        )
    return out
