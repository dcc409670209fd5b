"""The fast model (tiles: only the wall hulls near the machine, ``SimCfg.tiles``) drives the
same route as the full model: the same trajectory within tolerance, the same crash steps, and
determinism (same seed, same trajectory)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from lhd_mujoco import names as C
from lhd_mujoco.envs.scenario import scan_path, scenario_config
from lhd_mujoco.envs.tiles import machine_reach
from lhd_mujoco.envs.tunnel_env import LhdTunnelEnv
from lhd_mujoco.machine.presets import machine as preset

#: Largest difference of any qpos entry between the full and the tiled model along the route.
QPOS_TOL = 0.05
#: Largest difference of the front axle's plan position [m].
XY_TOL = 0.05
STEPS = 30


def drive(env: LhdTunnelEnv, seed: int = 0) -> tuple[np.ndarray, list[bool]]:
    env.reset(seed=seed)
    qpos, crashes = [], []
    for _ in range(STEPS):
        _, _, term, trunc, info = env.step(env.follow_action)
        qpos.append(np.r_[info["front_axle"], env.data.qpos])
        crashes.append(bool(info["crashed"]))
        if term or trunc:
            break
    return np.array(qpos), crashes


def intersection(tiles: bool = True, radar: dict | None = None, **sim) -> LhdTunnelEnv:
    """The wall-follower in the ``intersection`` scenario, crashes not ending it, 8 m tiles
    (or the full model), these RadarCfg and other SimCfg settings."""
    return LhdTunnelEnv(
        scenario="intersection",
        follower_action=True,
        terminate_on_crash=False,
        sim={"tiles": tiles, "tile_size": 8.0, **sim},
        radar=radar or {},
    )


@pytest.fixture(scope="module")
def envs() -> dict[bool, LhdTunnelEnv]:
    return {tiles: intersection(tiles) for tiles in (False, True)}


def test_tiles_are_fewer_geoms(envs):
    assert envs[True].tiles is not None and envs[False].tiles is None
    assert envs[True].model.ngeom < envs[False].model.ngeom / 2


def test_same_route_same_physics(envs):
    full, full_crash = drive(envs[False])
    fast, fast_crash = drive(envs[True])
    assert envs[True].tiles.switches > 0  # the route crosses tiles
    assert len(full) == len(fast)
    assert full_crash == fast_crash
    assert np.abs(full[:, :2] - fast[:, :2]).max() < XY_TOL
    assert np.abs(full - fast).max() < QPOS_TOL


def test_tiles_deterministic(envs):
    a, ca = drive(envs[True], seed=3)
    b, cb = drive(envs[True], seed=3)
    assert ca == cb
    np.testing.assert_array_equal(a, b)


def test_margin_checked():
    with pytest.raises(ValueError, match="tile_margin"):
        LhdTunnelEnv(scenario="intersection", sim={"tiles": True, "tile_margin": 3.0})


def test_default_margin_follows_every_machine_class():
    """The default tile_margin (0) is each class's reach from its joint in the scene plus the
    slack and the hysteresis, rounded up to 0.1 m: the 3-t class's tiles hold fewer hulls
    than the 18-t class's."""
    from lhd_mujoco.envs.tiles import REACH_PAD
    from lhd_mujoco.machine.presets import PRESETS

    hulls = {}
    for name, lhd in PRESETS.items():
        env = LhdTunnelEnv(scenario="intersection", lhd=lhd, sim={"tiles": True})
        tiles = env.tiles
        assert tiles is not None, name
        mujoco.mj_kinematics(env.model, env.data)
        reach = machine_reach(env.model, env.data, env.model.body(C.REAR_FRAME).id)
        least = reach + REACH_PAD + tiles.hysteresis
        assert least <= tiles.margin < least + 0.1 + 1e-6, name
        hulls[name] = len(tiles.walls(tiles.key(env.front_axle()[:2])))
        env.close()
    assert hulls["lhd_3t"] < hulls["lhd_14t"] <= hulls["lhd_18t"], hulls


def test_tile_holds_every_hull_within_reach(envs):
    """For joint positions anywhere a tile keeps the machine (its cell grown by the
    hysteresis), every hull whose plan bounding box comes within the largest allowed reach
    (margin - hysteresis - REACH_PAD) of the joint is in that tile."""
    from lhd_mujoco.envs.tiles import REACH_PAD

    tiles = envs[True].tiles
    reach = tiles.margin - tiles.hysteresis - REACH_PAD
    rng = np.random.default_rng(0)
    b = tiles.boxes
    centres = (b[:, :2] + b[:, 2:]) / 2
    for key in {tiles.key(c) for c in centres[rng.choice(len(centres), 20)]}:
        kept = set(tiles.walls(key))
        lo = np.array(key, dtype=float) * tiles.size - tiles.hysteresis
        for xy in lo + rng.uniform(0, tiles.size + 2 * tiles.hysteresis, (50, 2)):
            assert tiles.inside(key, xy)
            dx = np.maximum(0.0, np.maximum(b[:, 0] - xy[0], xy[0] - b[:, 2]))
            dy = np.maximum(0.0, np.maximum(b[:, 1] - xy[1], xy[1] - b[:, 3]))
            near = {tiles.names[i] for i in np.flatnonzero(np.hypot(dx, dy) <= reach)}
            assert near <= kept


def test_static_geoms_placed_once_same_trajectory(envs):
    """``sim.static_once`` (MuJoCo's sleep flag: the world body's geoms placed by mj_resetData,
    not every step) drives the same route to the bit, in the tiled and the full model, and
    leaves the wall hulls where MuJoCo's default places them."""
    for tiles in (False, True):
        every = intersection(tiles, static_once=False)
        assert not every.model.opt.enableflags & mujoco.mjtEnableBit.mjENBL_SLEEP
        assert envs[tiles].model.opt.enableflags & mujoco.mjtEnableBit.mjENBL_SLEEP
        a, ca = drive(every)
        b, cb = drive(envs[tiles])
        assert ca == cb
        np.testing.assert_array_equal(a, b)
        static = envs[tiles].model.body_weldid[envs[tiles].model.geom_bodyid] == 0
        np.testing.assert_array_equal(
            every.data.geom_xpos[static], envs[tiles].data.geom_xpos[static]
        )
        every.close()


def test_floor_pieces_fill_the_long_boxes_and_scrape_like_them():
    """``sim.floor_piece``: on a height-field floor the long low boxes collide with the floor
    through pieces that fill them exactly (massless, floor-only bits) and with the walls
    whole; a belly lowered onto the floor is a crash with the pieces as with the whole box.
    A plane floor keeps the whole boxes."""
    from lhd_mujoco.config import SimCfg
    from lhd_mujoco.machine.scene import ContactClassifier, Pose, build_scene

    flat = build_scene(None, Pose(0.0, 0.0))
    assert not any(C.FLOOR_PIECE_SUFFIX in flat.geom(g).name for g in range(flat.ngeom))
    envs = {
        key: LhdTunnelEnv(scenario="intersection", sim={"tiles": False, "floor_piece": piece})
        for key, piece in (("whole", 0.0), ("cut", 1.5))
    }
    whole, cut = envs["whole"].model, envs["cut"].model
    assert SimCfg().floor_piece == 1.5
    np.testing.assert_array_equal(whole.body_mass, cut.body_mass)
    box = cut.geom("rear_chassis").id
    prefix = "rear_chassis" + C.FLOOR_PIECE_SUFFIX
    pieces = [g for g in range(cut.ngeom) if cut.geom(g).name.startswith(prefix)]
    assert len(pieces) == 4
    assert cut.geom_conaffinity[box] == C.LHD_CONAFFINITY  # walls only
    for g in pieces:
        assert (cut.geom_contype[g], cut.geom_conaffinity[g]) == (0, C.FLOOR_CONTYPE)
        np.testing.assert_allclose(cut.geom_size[g, 1:], cut.geom_size[box, 1:])
    length = sum(2 * cut.geom_size[g, 0] for g in pieces)
    np.testing.assert_allclose(length, 2 * cut.geom_size[box, 0])
    lo = min(cut.geom_pos[g, 0] - cut.geom_size[g, 0] for g in pieces)
    assert abs(lo - (cut.geom_pos[box, 0] - cut.geom_size[box, 0])) < 1e-9
    for tyre in C.TYRE_GEOMS:  # the tyres still drive on it
        assert cut.geom_conaffinity[cut.geom(tyre).id] & C.FLOOR_CONTYPE
    crashed = {}
    for key, env in envs.items():
        env.reset(seed=0)
        m, d = env.model, env.data
        d.qpos[2] -= 0.6  # the belly, 0.45 m above the ground, 0.15 m into the floor
        mujoco.mj_forward(m, d)
        names = {m.geom(int(g)).name for g in d.contact.geom[: d.ncon].ravel()}
        assert any(n.startswith("rear_chassis") for n in names), (key, names)
        crashed[key] = ContactClassifier(m).crashed(d)
        env.close()
    assert crashed == {"whole": True, "cut": True}


def test_tight_static_bvh_holds_the_hulls_and_changes_nothing(envs):
    """``sim.tight_bvh``: every leaf box of the world body holds its mesh's vertices, every
    box lies within MuJoCo's own, and the route is driven to the bit as with MuJoCo's boxes."""
    loose = intersection(tight_bvh=False)
    a, ca = drive(loose)
    b, cb = drive(envs[True])
    assert ca == cb
    np.testing.assert_array_equal(a, b)
    m, mo = envs[True].model, loose.model
    if m.ngeom != mo.ngeom:  # the two ended in different tiles: compare the same one
        m = envs[True].tiles.tile(loose._tile_key)[0]
    adr, num = m.body_bvhadr[0], m.body_bvhnum[0]

    def leaves(model):  # each geom's leaf box (the trees differ in shape: sah_bvh)
        nodes = model.bvh_nodeid[adr : adr + num]
        at = np.flatnonzero(nodes >= 0)
        return model.bvh_aabb[adr + at[np.argsort(nodes[at])]]

    new, old = leaves(m), leaves(mo)
    assert np.all(new[:, 3:] <= old[:, 3:] + 2e-6) and (new[:, 3:] < old[:, 3:] - 1e-3).any()
    data = mujoco.MjData(m)
    mujoco.mj_kinematics(m, data)
    for i in range(adr, adr + num):
        g = m.bvh_nodeid[i]
        if g < 0 or m.geom_type[g] != mujoco.mjtGeom.mjGEOM_MESH:
            continue
        k = m.geom_dataid[g]
        v = m.mesh_vert[m.mesh_vertadr[k] : m.mesh_vertadr[k] + m.mesh_vertnum[k]]
        w = v @ data.geom_xmat[g].reshape(3, 3).T + data.geom_xpos[g]
        assert np.all(np.abs(w - m.bvh_aabb[i, :3]) <= m.bvh_aabb[i, 3:] + 1e-9)
    loose.close()


def test_sah_static_bvh_is_a_tree_of_the_same_leaves_and_changes_nothing(envs):
    """``sim.sah_bvh``: the world body's tree is a binary tree over MuJoCo's leaves (each geom
    once, in pre-order, every box holding its children's), and the route is driven to the
    bit as with MuJoCo's median-split tree."""
    median = intersection(sah_bvh=False)
    a, ca = drive(median)
    b, cb = drive(envs[True])
    assert ca == cb
    np.testing.assert_array_equal(a, b)
    m = envs[True].tiles.tile(median._tile_key)[0]
    mo = median.model
    adr, num = m.body_bvhadr[0], m.body_bvhnum[0]
    assert (adr, num) == (mo.body_bvhadr[0], mo.body_bvhnum[0])
    node, old = m.bvh_nodeid[adr : adr + num], mo.bvh_nodeid[adr : adr + num]
    assert sorted(node[node >= 0]) == sorted(old[old >= 0])
    assert not np.array_equal(m.bvh_child[adr : adr + num], mo.bvh_child[adr : adr + num])
    box = m.bvh_aabb[adr : adr + num]
    lo, hi = box[:, :3] - box[:, 3:], box[:, :3] + box[:, 3:]
    seen = np.zeros(num, dtype=int)
    for i in range(num):
        kids = m.bvh_child[adr + i]
        if node[i] >= 0:
            assert np.all(kids == -1)
            # the leaf's box is MuJoCo's (tightened) box of that geom
            j = int(np.flatnonzero(old == node[i])[0])
            np.testing.assert_allclose(box[i], mo.bvh_aabb[adr + j])
            continue
        assert np.all(kids > i)
        assert np.all(m.bvh_depth[adr + kids] == m.bvh_depth[adr + i] + 1)
        seen[kids] += 1
        assert np.all(lo[kids] >= lo[i] - 1e-12) and np.all(hi[kids] <= hi[i] + 1e-12)
    assert seen[0] == 0 and np.all(seen[1:] == 1)  # every node but the root has one parent
    median.close()


#: Radar settings that reach farthest: look-ahead rays and a raised front fan.
FAR_RADAR = {"lookahead_range": 6.0, "lookahead_angle": 60.0, "front_layers": (1.0,)}


def test_tile_radar_surface_holds_every_ray_the_tile_can_cast():
    """``TileSet.radar_box``: with the root anywhere it can be in a tile (the cell grown by the
    hysteresis), any heading and articulation, every ray of every fan (the raised one too) and
    both look-ahead rays end inside the tile's radar box, and a tile's radar surface has fewer
    triangles than the tunnel's."""
    env = LhdTunnelEnv(
        scenario="intersection", follower_action=True, sim={"tiles": True}, radar=FAR_RADAR
    )
    env.reset(seed=0)
    tiles, radar, m = env.tiles, env.radar, env.model
    full = LhdTunnelEnv(scenario="intersection", sim={"tiles": False}, radar=FAR_RADAR)

    def radar_faces(model: mujoco.MjModel) -> int:
        return int(model.mesh_facenum[model.geom_dataid[model.geom("tunnel/radar_0").id]])

    assert 0 < radar_faces(m) < radar_faces(full.model) / 2
    data = mujoco.MjData(m)
    rng = np.random.default_rng(0)
    key = env._tile_key
    x0, y0, x1, y1 = tiles.radar_box(key)
    root = m.jnt_qposadr[m.joint(C.ROOT_JOINT).id]
    hinge = m.jnt_qposadr[m.joint(C.ARTICULATION_JOINT).id]
    limit = m.jnt_range[m.joint(C.ARTICULATION_JOINT).id]
    cfg = env.cfg.radar
    for _ in range(200):
        data.qpos[:] = m.qpos0
        lo = np.array(key) * tiles.size - tiles.hysteresis
        data.qpos[root : root + 2] = lo + rng.uniform(0, tiles.size + 2 * tiles.hysteresis, 2)
        yaw = rng.uniform(-np.pi, np.pi)
        data.qpos[root + 3 : root + 7] = [np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)]
        data.qpos[hinge] = rng.uniform(*limit)
        mujoco.mj_kinematics(m, data)
        mujoco.mj_camlight(m, data)
        ends = []
        for name, fan in radar.fans.items():
            origin, dirs = radar.ray_frames(data, name)
            up = data.cam_xmat[radar.cam_ids[name]].reshape(3, 3)[:, 1]
            for h in (0.0, *(cfg.front_layers if name == C.RADAR_FRONT else ())):
                ends.append(origin + h * up + dirs * fan.cutoff)
        ahead = -data.cam_xmat[radar.cam_ids[C.RADAR_FRONT]].reshape(3, 3)[:, 2]
        angle = np.radians(cfg.lookahead_angle)
        for name in (C.RADAR_LEFT, C.RADAR_RIGHT):  # the look-ahead rays, as Radar casts them
            side = -data.cam_xmat[radar.cam_ids[name]].reshape(3, 3)[:, 2]
            ray = np.cos(angle) * ahead + np.sin(angle) * side
            ends.append(
                data.cam_xpos[radar.cam_ids[name]] + cfg.lookahead_range * ray / np.linalg.norm(ray)
            )
        ends = np.vstack(ends)
        inside = (ends[:, 0] >= x0) & (ends[:, 0] <= x1) & (ends[:, 1] >= y0) & (ends[:, 1] <= y1)
        assert inside.all()
    env.close()
    full.close()


def test_tile_radar_reads_what_the_whole_surface_gives():
    """Along a drive through several tiles, the radar cast in the tile (its cropped surface)
    and in the full model at the same state read the same, look-ahead rays included."""
    tiled = intersection(radar=FAR_RADAR)
    full = LhdTunnelEnv(scenario="intersection", sim={"tiles": False}, radar=FAR_RADAR)
    tiled.reset(seed=0)
    fm, fd = full.model, full.data
    for _ in range(STEPS):
        tiled.step(tiled.follow_action)
        tm = tiled.model
        td = mujoco.MjData(tm)
        for m, d in ((tm, td), (fm, fd)):  # the same state placed in both
            d.qpos[:] = tiled.data.qpos
            mujoco.mj_kinematics(m, d)
            mujoco.mj_camlight(m, d)
        a, b = tiled.radar.cast(tm, td), full.radar.cast(fm, fd)
        np.testing.assert_allclose(a.all_rays(), b.all_rays(), atol=1e-5)
        np.testing.assert_allclose(a.lookahead, b.lookahead, atol=1e-5)
    assert tiled.tiles.switches > 1
    tiled.close()
    full.close()


def test_imported_floor_is_a_static_body_of_its_own(envs):
    """In the full and the tiled model the height-field floor is the one geom of the static
    body ``tunnel/floor`` at the origin (the world body keeps the wall hulls), the floor the
    tyre planes and the floor cull read, and the tyres touching it are driving, not crashing."""
    for env in envs.values():
        m = env.model
        body = m.body(f"tunnel/{C.TUNNEL_FLOOR_BODY}").id
        assert m.body_weldid[body] == 0 and m.body_geomnum[body] == 1
        np.testing.assert_array_equal(m.body_pos[body], 0.0)
        floor = m.body_geomadr[body]
        assert m.geom_type[floor] == mujoco.mjtGeom.mjGEOM_HFIELD
        world = m.geom_bodyid == 0
        assert not np.any(m.geom_type[world] == mujoco.mjtGeom.mjGEOM_HFIELD)
        walls = [g for g in range(m.ngeom) if m.geom(g).name.startswith("tunnel/wall_")]
        assert walls and np.all(m.geom_bodyid[walls] == 0)
        assert env.planes.active and env.floor_cull.active
        env.reset(seed=0)
        for _ in range(3):
            env.step(env.follow_action)
        m, d = env.model, env.data  # the tile the machine is in now
        floor = m.body_geomadr[m.body(f"tunnel/{C.TUNNEL_FLOOR_BODY}").id]
        tyres = {m.geom(n).id for n in C.TYRE_GEOMS}
        under = {
            int(b if a in tyres else a)
            for a, b in d.contact.geom[: d.ncon]
            if a in tyres or b in tyres
        }
        planes = {g for g in range(m.ngeom) if "floor_tyre_plane_" in m.geom(g).name}
        on_floor = under and under <= {floor} | planes
        assert on_floor, "the tyres stand on the floor"
        assert not env.contacts.crashed(d)


def _scan_present(name: str) -> bool:
    return scan_path(scenario_config(name).tunnel.partition(":")[2]).is_file()


@pytest.mark.parametrize(
    "name",
    [
        pytest.param(n, marks=pytest.mark.skipif(not _scan_present(n), reason=f"{n}: no scan"))
        for n in ("jinchuan_drift", "jinchuan_mine")
    ],
)
def test_real_scan_same_route_same_physics(name):
    """The given real drift (7,800 geoms, the follower touching the walls in most decisions)
    and the mine map (25,500): the 3-t class driven by the real-scan follower along the bundled
    route in the full model and in the tiled one (a twentieth to a thirtieth of the geoms)
    crosses tiles on the same trajectory with the same crash steps."""
    envs = {
        tiles: LhdTunnelEnv(
            scenario=name,
            lhd=preset("lhd_3t"),
            follower_action=True,
            follower={"steering": "centre"},
            radar={"front_rays": 33, "front_layers": (0.2, 0.45, 0.9)},
            terminate_on_crash=False,
            sim={"tiles": tiles},
        )
        for tiles in (False, True)
    }
    full, full_crash = drive(envs[False])
    fast, fast_crash = drive(envs[True])
    assert envs[True].model.ngeom < envs[False].model.ngeom / 10
    assert envs[True].tiles.switches > 0
    assert len(full) == len(fast) == STEPS
    assert np.linalg.norm(full[-1, :2] - full[0, :2]) > 10.0  # it drove on
    assert full_crash == fast_crash
    assert np.abs(full[:, :2] - fast[:, :2]).max() < XY_TOL
    assert np.abs(full - fast).max() < QPOS_TOL
    for env in envs.values():
        env.close()
