"""Shared fixtures: compiled scenes and fresh state for the physics tests."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import pytest

from lhd_mujoco.machine.lhd import reset_actuator_state
from lhd_mujoco.machine.scene import Pose, build_scene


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
