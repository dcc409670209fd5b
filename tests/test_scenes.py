"""Every scene compiles and survives random controls; the same commands replay bit for bit."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from lhd_mujoco import names as C
from lhd_mujoco import paths
from lhd_mujoco.machine.drive import Drive, DriveCommand
from lhd_mujoco.machine.lhd import reset_actuator_state
from lhd_mujoco.machine.scene import ContactClassifier, Pose, build_scene, vehicle_tunnel_contacts
from lhd_mujoco.tunnel.procedural import straight_drift, t_junction
from tests.conftest import fresh

SCENE_FILES = sorted(paths.ASSETS_DIR.rglob("scene*.xml"))


def warnings_of(d: mujoco.MjData) -> dict[str, int]:
    return {
        mujoco.mjtWarning(i).name: int(d.warning[i].number)
        for i in range(len(d.warning))
        if d.warning[i].number
    }


def random_drive(m: mujoco.MjModel, d: mujoco.MjData, seconds: float, seed: int) -> None:
    """Random controls within each actuator's control range, changed every 0.1 s."""
    rng = np.random.default_rng(seed)
    lo, hi = m.actuator_ctrlrange[:, 0], m.actuator_ctrlrange[:, 1]
    for _ in range(round(seconds / 0.1)):
        d.ctrl[:] = rng.uniform(lo, hi)
        mujoco.mj_step(m, d, nstep=round(0.1 / m.opt.timestep))


def test_there_is_a_standalone_scene() -> None:
    assert paths.LHD_SCENE_XML in SCENE_FILES


@pytest.mark.parametrize("path", SCENE_FILES, ids=lambda p: p.name)
def test_scene_file_compiles_and_steps_under_random_controls(path) -> None:
    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key(C.HOME_KEY).id)
    random_drive(m, d, 10.0, seed=1)
    assert warnings_of(d) == {}
    assert np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()
    assert d.time == pytest.approx(10.0)


@pytest.mark.parametrize("tunnel", [straight_drift(), t_junction()], ids=lambda t: t.name)
def test_composed_tunnel_scene_steps_under_random_controls(tunnel) -> None:
    x, y, yaw = tunnel.start
    m = build_scene(tunnel, Pose(x, y, yaw))
    d = fresh(m)
    assert not ContactClassifier(m).crashed(d)  # placed clear of the walls
    random_drive(m, d, 10.0, seed=2)
    assert warnings_of(d) == {}
    assert np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()


def test_driving_into_a_wall_is_a_crash_that_names_the_wall() -> None:
    tunnel = straight_drift(length=30.0)
    m = build_scene(tunnel, Pose(20.0, 0.0, 0.0))
    d = fresh(m)
    classifier = ContactClassifier(m)
    assert not classifier.crashed(d)
    drive = Drive(m)
    crashed_at = None
    for _ in range(200):  # drive straight at the end wall (x = 30)
        drive.run(m, d, DriveCommand(speed=1.0), 0.1)
        if classifier.crashed(d):
            crashed_at = d.site(C.BUCKET_LIP_SITE).xpos[0]
            break
    assert crashed_at is not None
    assert crashed_at == pytest.approx(30.0, abs=0.3)
    contacts = vehicle_tunnel_contacts(m, d)
    assert contacts and all(c.tunnel_geom.startswith(C.TUNNEL_WALL_PREFIX) for c in contacts)
    assert not any(c.lhd_geom in C.TYRE_GEOMS for c in contacts)


def _trajectory(seed: int) -> np.ndarray:
    tunnel = t_junction()
    m = build_scene(tunnel, Pose(*tunnel.start))
    d = mujoco.MjData(m)
    reset_actuator_state(m, d)
    drive = Drive(m)
    rng = np.random.default_rng(seed)
    states = []
    for _ in range(40):
        cmd = DriveCommand(
            speed=float(rng.uniform(-1.0, 1.7)), articulation=math.radians(rng.uniform(-38, 38))
        )
        drive.run(m, d, cmd, 0.5)
        states.append(np.concatenate([d.qpos, d.qvel, d.act]))
    return np.array(states)


def test_same_commands_give_a_bitwise_identical_trajectory() -> None:
    a, b = _trajectory(7), _trajectory(7)
    assert a.tobytes() == b.tobytes()
    assert not np.array_equal(a, _trajectory(8))
