"""The machine's geoms above its tyres kept off the height field while they cannot reach it
(``SimCfg.floor_cull``): the table's planes against closed-form floors, every geom the cull
takes off the floor clear of it by more than it can fall in the stretch, and the same drive
to the bit with and without the cull."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from tunnel_fixtures import main_drift_follower

from lhd_mujoco import paths
from lhd_mujoco.envs.tunnel_env import LhdTunnelEnv
from lhd_mujoco.machine import floor_cull
from lhd_mujoco.machine.floor_cull import ClearanceTable, FloorCull
from lhd_mujoco.machine.hfield import FloorField
from lhd_mujoco.machine.presets import machine as preset

CELL, RADIUS = 0.4, 2.0  # [m]


def _grid(n: int = 41) -> tuple[np.ndarray, np.ndarray]:
    x = np.arange(n) * CELL
    return np.meshgrid(x, x)  # rows along y, columns along x


def _above(t: ClearanceTable, row: int, col: int, p: np.ndarray) -> float:
    """How far [m] point p stands above vertex (row, col)'s raised plane (field indices)."""
    n, offset = t.plane[row + 1, col + 1, :3], t.plane[row + 1, col + 1, 3]
    return float(n @ p - offset)


def test_clearance_table_of_a_tilted_floor_and_a_bump():
    """On a plane (grades 10 % and -5 %) every vertex's plane is the floor (its points are 0
    above it, a point 0.3 m up along the normal is 0.3 m above it); a 0.2 m bump raises the
    planes of the vertices within the radius so that it lies on or under them, and leaves
    those farther away as they were. Vertices whose disk leaves the field have no plane."""
    x, y = _grid()
    z = 0.5 + 0.1 * x - 0.05 * y
    t = ClearanceTable(z, (CELL, CELL), RADIUS)
    half = math.ceil(RADIUS / CELL)
    normal = np.array([-0.1, 0.05, 1.0]) / math.sqrt(1 + 0.01 + 0.0025)
    for r, c in [(half, half), (20, 20), (25, 12), (40 - half, 40 - half)]:
        p = np.array([x[r, c], y[r, c], z[r, c]])
        np.testing.assert_allclose(t.plane[r + 1, c + 1, :3], normal, atol=1e-12)
        assert abs(_above(t, r, c, p)) < 1e-9
        assert _above(t, r, c, p + 0.3 * normal) == pytest.approx(0.3, abs=1e-9)
    assert np.isinf(t.plane[half, :, 3]).all() and np.isinf(t.plane[:, -half - 1, 3]).all()
    bumped = z.copy()
    bumped[20, 20] += 0.2
    tb = ClearanceTable(bumped, (CELL, CELL), RADIUS)
    top = np.array([x[20, 20], y[20, 20], bumped[20, 20]])
    for r, c in [(20, 20), (20, 24), (17, 19)]:  # within 2 m of the bump
        assert _above(tb, r, c, top) <= 1e-9
        assert _above(tb, r, c, np.array([x[r, c], y[r, c], z[r, c]])) < -0.01  # raised
    far = (20, 27)  # 2.8 m away
    np.testing.assert_allclose(tb.plane[far[0] + 1, far[1] + 1], t.plane[far[0] + 1, far[1] + 1])


def _floor_height(field: FloorField, xy: np.ndarray) -> np.ndarray:
    """The height field's surface at plan points (N, 2) [m]: the higher of the two triangles'
    planes through each point's cell (an upper bound of MuJoCo's triangulation)."""
    (x0, y0), (dx, dy) = field.origin, field.spacing
    u, v = (xy[:, 0] - x0) / dx, (xy[:, 1] - y0) / dy
    c = np.clip(np.floor(u).astype(int), 0, field.shape[1] - 2)
    r = np.clip(np.floor(v).astype(int), 0, field.shape[0] - 2)
    fu, fv = u - c, v - r
    z00, z10 = field.z[r, c], field.z[r, c + 1]
    z01, z11 = field.z[r + 1, c], field.z[r + 1, c + 1]
    a = np.where(
        fu >= fv,
        z00 + fu * (z10 - z00) + fv * (z11 - z10),
        z00 + fv * (z01 - z00) + fu * (z11 - z01),
    )
    b = np.where(
        fu + fv <= 1,
        z00 + fu * (z10 - z00) + fv * (z01 - z00),
        z11 + (1 - fu) * (z01 - z11) + (1 - fv) * (z10 - z11),
    )
    return np.maximum(a, b)


def _box_points(model: mujoco.MjModel, data: mujoco.MjData, g: int, n: int = 9) -> np.ndarray:
    """Points (M, 3) on the faces of geom ``g``'s bounding box, world frame."""
    centre, half = model.geom_aabb[g, :3], model.geom_aabb[g, 3:]
    s = np.linspace(-1.0, 1.0, n)
    faces = []
    for axis in range(3):
        a, b = [i for i in range(3) if i != axis]
        ga, gb = np.meshgrid(s, s)
        for side in (-1.0, 1.0):
            p = np.zeros((n * n, 3))
            p[:, axis], p[:, a], p[:, b] = side, ga.ravel(), gb.ravel()
            faces.append(p)
    local = centre + np.concatenate(faces) * half
    return data.geom_xpos[g] + local @ data.geom_xmat[g].reshape(3, 3).T


def test_a_geom_taken_off_the_floor_cannot_reach_it(monkeypatch):
    """The 3-t class placed all along the synthetic intersection's route, raised and lowered
    by up to 0.3 m and pitched by up to 6 degrees, at rest, the cull tried on any grade:
    every geom the cull takes off the floor for the next 0.1 s stands clear of the height
    field by more than it can fall in that time (measured on its bounding box's faces against
    the field's triangles), and the cull takes geoms off and leaves geoms on."""
    monkeypatch.setattr(floor_cull, "MIN_GRADE", 0.0)
    env = LhdTunnelEnv(scenario="intersection", lhd=preset("lhd_3t"), sim={"tiles": False})
    env.reset(seed=0)
    m, d, cull = env.model, env.data, env.floor_cull
    field = FloorField.of(m)
    assert cull.active and field is not None
    route, rng = env.scenario.route, np.random.default_rng(3)
    adr = env.handles.root_qpos
    rest = d.qpos[adr + 2] - _floor_height(field, d.qpos[None, adr : adr + 2])[0]
    horizon, fall = 0.1, FloorCull.fall(0.1 + m.opt.timestep)
    taken = kept = 0
    for s in np.linspace(2.0, route.length - 2.0, 40):
        xyz, heading = route.position(float(s)), route.heading_at(float(s))
        pitch = math.radians(rng.uniform(-6.0, 6.0))
        yaw = np.array([math.cos(heading / 2), 0.0, 0.0, math.sin(heading / 2)])
        tilt = np.array([math.cos(pitch / 2), 0.0, math.sin(pitch / 2), 0.0])
        quat = np.zeros(4)
        mujoco.mju_mulQuat(quat, yaw, tilt)
        floor = _floor_height(field, np.array([xyz[:2]]))[0]
        qpos = np.r_[xyz[0], xyz[1], floor + rest + rng.uniform(-0.3, 0.3), quat]
        env.place(qpos)
        cull.update(m, d, horizon)
        for g, off in zip(cull.ids, cull.culled, strict=True):
            if not off:
                kept += 1
                continue
            taken += 1
            p = _box_points(m, d, int(g))
            clearance = float((p[:, 2] - _floor_height(field, p[:, :2])).min())
            assert clearance > fall, (m.geom(int(g)).name, s, clearance)
    assert taken > 100 and kept > 20


def _drive(env: LhdTunnelEnv, steps: int) -> tuple[np.ndarray, list[bool], float]:
    env.reset(seed=0)
    states, crashes, culled = [], [], []
    for _ in range(steps):
        _, _, term, trunc, info = env.step(env.follow_action)
        states.append(np.r_[env.data.qpos, env.data.qvel])
        crashes.append(bool(info["crashed"]))
        culled.append(env.floor_cull.culled.mean() if env.floor_cull.active else 0.0)
        if term or trunc:
            break
    return np.array(states), crashes, float(np.mean(culled))


def test_the_same_drive_to_the_bit_with_and_without_the_cull(monkeypatch):
    """The wall-follower drives the synthetic intersection for 40 s (into the wall and along
    it: crashes do not end the run): with the cull (tried on any grade) the states are those
    without it to the bit, and the same steps crash; most geoms are off the floor most of the
    time. On the intersection's level floor the cull is not tried by default."""
    env = LhdTunnelEnv(scenario="intersection", follower_action=True, sim={"tiles": False})
    env.reset(seed=0)
    env.step(env.follow_action)
    assert env.floor_cull.active and not env.floor_cull.culled.any()
    monkeypatch.setattr(floor_cull, "MIN_GRADE", 0.0)

    def make(cull: bool) -> LhdTunnelEnv:
        return LhdTunnelEnv(
            scenario="intersection",
            follower_action=True,
            terminate_on_crash=False,
            sim={"tiles": False, "floor_cull": cull},
        )

    (a, ca, share_a), (b, cb, share_b) = (_drive(make(c), 40) for c in (False, True))
    assert share_a == 0.0 and share_b > 0.7 and any(cb)
    assert ca == cb and np.array_equal(a, b)


SCAN = paths.SHARED_DATA_DIR / "jinchuan_drift_0421"


@pytest.mark.slow
@pytest.mark.skipif(not SCAN.is_dir(), reason=f"real drift not present: {SCAN}")
def test_the_real_drifts_main_drift_to_the_bit_with_and_without_the_cull(monkeypatch):
    """``jinchuan_main_drift`` (68 m, a 4-6 % grade, three junctions) with the 3-t class and
    the layered front radar, tiled, the cull tried on any grade: the same states to the bit,
    the goal without contact."""
    monkeypatch.setattr(floor_cull, "MIN_GRADE", 0.0)
    runs = (_drive(main_drift_follower({"floor_cull": c}), 120) for c in (False, True))
    (a, ca, _), (b, cb, share) = runs
    assert ca == cb and not any(cb) and share > 0.5
    assert np.array_equal(a, b)
