"""Shared fixtures: compiled scenes and fresh state for the physics tests."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")
# The tests compile their tiles (tests/test_tiles.py saves them in a folder of its own): a run
# does not fill the repository's cache, and no test passes on what an earlier run left there.
os.environ.setdefault("LHD_TILE_CACHE_GB", "0")

import mujoco
import pytest

from lhd_mujoco import paths
from lhd_mujoco.machine.envelope import import_params
from lhd_mujoco.machine.lhd import reset_actuator_state
from lhd_mujoco.machine.scene import Pose, build_scene
from lhd_mujoco.tunnel.pipeline import import_tunnel


def fresh(model: mujoco.MjModel) -> mujoco.MjData:
    """A new MjData at the model's initial pose, at rest, bucket carried, settled 0.5 s."""
    data = mujoco.MjData(model)
    reset_actuator_state(model, data)
    mujoco.mj_forward(model, data)
    mujoco.mj_step(model, data, nstep=round(0.5 / model.opt.timestep))
    return data


@pytest.fixture(scope="session")
def flat_model() -> mujoco.MjModel:
    """The default LHD on an infinite flat floor at the origin, heading +x."""
    return build_scene(None, Pose(0.0, 0.0, 0.0))


@pytest.fixture(scope="session")
def jinchuan():
    """The given real drift (read in place from ../shared/data), imported once per session."""
    if not paths.JINCHUAN_SCAN.is_file():
        pytest.skip(f"real scan not present: {paths.JINCHUAN_SCAN}")
    return import_tunnel(
        paths.JINCHUAN_SCAN,
        paths.MESHES_DIR / "jinchuan_drift_0421",
        import_params(),
        progress=False,
    )
