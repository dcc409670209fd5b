"""The fast model (tiles: only the wall hulls near the machine, ``SimCfg.tiles``) drives the
same route as the full model: the same trajectory within tolerance, the same crash steps, and
determinism (same seed, same trajectory)."""

from __future__ import annotations

import numpy as np
import pytest

from lhd_mujoco.envs.tunnel_env import LhdTunnelEnv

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


@pytest.fixture(scope="module")
def envs() -> dict[bool, LhdTunnelEnv]:
    return {
        tiles: LhdTunnelEnv(
            scenario="intersection",
            follower_action=True,
            terminate_on_crash=False,
            sim={"tiles": tiles, "tile_size": 8.0},
        )
        for tiles in (False, True)
    }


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
