"""Tyre contact through fitted planes (``SimCfg.tyre_planes``): the table of planes against
closed-form floors, the scene's planes unused until the environment places them, and the same
drive as on the height field within stated tolerances."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from tunnel_fixtures import main_drift_follower

from lhd_mujoco import names as C
from lhd_mujoco import paths
from lhd_mujoco.envs.scenario import resolve_scenario, scenario_config
from lhd_mujoco.envs.tunnel_env import LhdTunnelEnv
from lhd_mujoco.machine.scene import Pose, build_scene
from lhd_mujoco.machine.tyre_planes import PlaneTable

CELL = 0.4  # [m]
RADIUS, SLACK, TOL = 0.875, 0.45, 0.02  # [m]
#: Largest difference of the front axle's plan position between the two floors [m].
XY_TOL = 0.05
#: The same over the real drift's 68 m: the follower (closed loop) steers by thresholds, and
#: where a decision sits on one (at junction 1, along the traces at x 20-28) the floors' few
#: millimetres become centimetres for a decision or two (measured 3.5 cm on one import and
#: 9.1 cm on the next, the floor under the route unchanged; the height within 6 mm).
REAL_XY_TOL = 0.12
#: Largest difference of the root's height [m] (the tolerance of the fit, 0.02 m, and the
#: contacts' softness: the height field's several contacts a tyre against the plane's one).
Z_TOL = 0.02


def _grid(n: int = 41) -> tuple[np.ndarray, np.ndarray]:
    x = np.arange(n) * CELL
    return np.meshgrid(x, x)  # rows along y, columns along x


def test_plane_table_fits_a_tilted_floor_exactly():
    """On a plane (grades 10 % and -5 %) every vertex whose window lies on the height field
    is flat; the plane's height is the floor's there and its quaternion turns +z onto the
    floor's normal. Vertices whose window leaves the height field are not."""
    x, y = _grid()
    z = 0.5 + 0.1 * x - 0.05 * y
    t = PlaneTable(z, (CELL, CELL), RADIUS, SLACK, TOL)
    half = math.ceil((RADIUS + SLACK + math.hypot(CELL, CELL)) / CELL)
    inner = (slice(half, -half), slice(half, -half))
    assert t.flat[inner].all() and not t.flat[:half].any() and not t.flat[:, -half:].any()
    np.testing.assert_allclose(t.height[inner], z[inner], atol=1e-12)
    np.testing.assert_allclose(t.slope[inner], np.broadcast_to([0.1, -0.05], t.slope[inner].shape))
    normal = np.array([-0.1, 0.05, 1.0]) / math.sqrt(1 + 0.01 + 0.0025)
    for q in t.quat[inner].reshape(-1, 4)[::97]:
        mat = np.zeros(9)
        mujoco.mju_quat2Mat(mat, q)
        np.testing.assert_allclose(mat.reshape(3, 3)[:, 2], normal, atol=1e-12)


def test_a_bump_under_the_tyre_keeps_it_on_the_height_field():
    """A 5 cm bump on a level floor: no vertex whose contact triangles hold it is flat, every
    vertex beyond the tyre's reach of it is; a 1 cm bump (under the tolerance) changes
    nothing; a 5 cm bump just past the contact region is below the tyre's underside there
    (a sphere of the tyre's radius) and changes nothing either."""
    x, y = _grid()
    bump = (20, 20)
    far = np.hypot(x - x[bump], y - y[bump])
    contact = SLACK + math.hypot(CELL, CELL)
    for height in (0.05, 0.01):
        z = np.zeros_like(x)
        z[bump] = height
        t = PlaneTable(z, (CELL, CELL), RADIUS, SLACK, TOL)
        near = t.flat[far <= contact]
        assert near.all() if height < TOL else not near.any()
        assert t.flat[(far > RADIUS + contact + CELL) & ~np.isnan(t.height)].all()
    # past the contact region the allowance grows as the sphere rises: r - sqrt(r^2 - q^2)
    q = 0.5  # [m] beyond the contact region
    rise = RADIUS - math.sqrt(RADIUS**2 - q**2)  # 0.157 m
    z = np.zeros_like(x)
    z[bump] = 0.5 * rise
    t = PlaneTable(z, (CELL, CELL), RADIUS, SLACK, TOL)
    ring = (far > contact + q + 1e-9) & (far < contact + q + CELL) & ~np.isnan(t.height)
    assert ring.any() and t.flat[ring].all()
    assert not t.flat[far <= contact].any()


def test_the_planes_are_unused_until_the_environment_places_them():
    """A composed scene on a height field has one plane per tyre, far below the tunnel, and
    tyres that collide with the height field: code that steps a scene without updating the
    planes drives on the height field."""
    tunnel = resolve_scenario(scenario_config("intersection")).tunnel  # imported if need be
    model = build_scene(tunnel, Pose(0.0, 0.0))
    for i, tyre in enumerate(C.TYRE_GEOMS):
        g = model.geom(tyre).id
        plane = model.geom(f"tunnel/{C.TUNNEL_FLOOR_PREFIX}{C.TYRE_PLANE_PREFIX}{i}")
        assert model.geom_conaffinity[g] & C.FLOOR_CONTYPE
        assert plane.type == mujoco.mjtGeom.mjGEOM_PLANE
        assert plane.contype == C.TYRE_PLANE_CONTYPE << i
        assert model.body_pos[plane.bodyid[0], 2] < -1000.0
    flat = build_scene(None, Pose(0.0, 0.0))  # a plane floor: no tyre planes
    assert not any(C.TYRE_PLANE_PREFIX in flat.geom(g).name for g in range(flat.ngeom))


def _drive(env: LhdTunnelEnv, steps: int) -> tuple[np.ndarray, list[bool], float, bool]:
    env.reset(seed=0)
    rows, crashes, on = [], [], []
    info: dict = {}
    for _ in range(steps):
        _, _, term, trunc, info = env.step(env.follow_action)
        rows.append(np.r_[info["front_axle"], env.data.qpos[:3]])
        crashes.append(bool(info["crashed"]))
        on.append(env.planes.on_plane.mean())
        if term or trunc:
            break
    return np.array(rows), crashes, float(np.mean(on)), bool(info.get("is_success"))


def _compare(make, steps: int, xy_tol: float = XY_TOL) -> tuple[float, bool, bool]:
    (a, ca, on_a, goal_a), (b, cb, on_b, goal_b) = (
        _drive(make(planes), steps) for planes in (False, True)
    )
    assert on_a == 0.0
    assert len(a) == len(b) and ca == cb and goal_a == goal_b
    assert np.abs(a[:, :2] - b[:, :2]).max() < xy_tol
    assert np.abs(a[:, 4] - b[:, 4]).max() < Z_TOL
    return on_b, goal_b, any(cb)


def test_synthetic_intersection_same_drive_on_planes():
    """The wall-follower drives the synthetic intersection for 40 s (into the wall and along
    it: crashes do not end the run) on the planes as on the height field: the same crash
    steps, the front axle within XY_TOL, the root within Z_TOL; the level floor puts the
    tyres on their planes almost everywhere, and a tyre on its plane is driving."""

    def make(planes: bool) -> LhdTunnelEnv:
        return LhdTunnelEnv(
            scenario="intersection",
            follower_action=True,
            terminate_on_crash=False,
            sim={"tiles": False, "tyre_planes": planes},
        )

    on, _, crashed = _compare(make, 40)
    assert on > 0.9 and crashed
    env = make(True)
    env.reset(seed=0)
    m, d = env.model, env.data
    pairs = {(m.geom(int(a)).name, m.geom(int(b)).name) for a, b in d.contact.geom[: d.ncon]}
    planes = {p for p in pairs if any(C.TYRE_PLANE_PREFIX in n for n in p)}
    assert len(planes) >= 3 and not env.contacts.crashed(d)  # (one tyre may rest lightly)


SCAN = paths.SHARED_DATA_DIR / "jinchuan_drift_0421"


@pytest.mark.skipif(not SCAN.is_dir(), reason=f"real drift not present: {SCAN}")
def test_real_drift_main_drift_same_drive_on_planes():
    """``jinchuan_main_drift`` (68 m, a 4-6 % grade, three junctions) with the 3-t class and
    the layered front radar: on the planes as on the height field the follower reaches the
    goal without contact, the front axle within REAL_XY_TOL and the root within Z_TOL all
    along; the tyres are on their planes most of the way."""
    on, goal, crashed = _compare(
        lambda planes: main_drift_follower({"tyre_planes": planes}), 120, REAL_XY_TOL
    )
    assert goal and not crashed and on > 0.8
