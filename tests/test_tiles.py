"""Compiled tiles saved to disk (``lhd_mujoco.envs.tiles.TileDiskCache``): a loaded tile is
the model a compilation gives, array for array, at any pose of the machine; an environment
built on saved tiles compiles none and drives the same trajectory to the bit; the folder keeps
within its bound; damaged files are compiled again; a bad bound is refused."""

from __future__ import annotations

import dataclasses
import os

import mujoco
import numpy as np
import pytest

from lhd_mujoco import paths
from lhd_mujoco.config import LhdCfg, RadarCfg, SimCfg
from lhd_mujoco.envs import tiles as tiles_mod
from lhd_mujoco.envs.tiles import DISK_CACHE_ENV, TileDiskCache
from lhd_mujoco.envs.tunnel_env import LhdTunnelEnv
from lhd_mujoco.machine.scene import Pose, build_scene, move_machine, root_placement

SIM = SimCfg(tiles=True, tile_size=8.0)


def model_arrays(model: mujoco.MjModel) -> dict[str, np.ndarray]:
    """Every array of a model and its statistics (the fields a compilation fills)."""
    out = {}
    for name in dir(model):
        if name.startswith("_"):
            continue
        value = getattr(model, name, None)
        if isinstance(value, np.ndarray):
            out[name] = value.copy()
    for name in ("center", "extent", "meaninertia", "meanmass", "meansize"):
        out[f"stat.{name}"] = np.atleast_1d(getattr(model.stat, name)).copy()
    return out


def assert_same_model(a: mujoco.MjModel, b: mujoco.MjModel) -> None:
    xa, xb = model_arrays(a), model_arrays(b)
    assert xa.keys() == xb.keys()
    differ = [k for k in xa if not np.array_equal(xa[k], xb[k])]
    assert not differ, f"arrays differ: {differ}"


@pytest.fixture(scope="module")
def intersection():
    """The bundled synthetic intersection (an imported tunnel), its start pose and a tile's
    walls (the hulls near the start) and radar box."""
    env = LhdTunnelEnv(scenario="intersection", sim=dataclasses.asdict(SIM))
    tunnel, pose = env.scenario.tunnel, env.scenario.start_pose(LhdCfg())
    key = env.tiles.key((pose.x, pose.y))
    return tunnel, pose, env.tiles.walls(key), env.tiles.radar_box(key)


def test_a_tile_moved_to_another_pose_is_the_tile_compiled_there(intersection):
    tunnel, pose, walls, box = intersection
    lhd, radar = LhdCfg(), RadarCfg()
    other = Pose(pose.x + 6.5, pose.y - 1.25, pose.yaw + 2.1, pose.z + 0.4)
    there = build_scene(tunnel, other, lhd, radar, SIM, walls, box)
    moved = build_scene(tunnel, pose, lhd, radar, SIM, walls, box)
    assert not np.array_equal(moved.dof_invweight0, there.dof_invweight0)  # pose matters
    move_machine(moved, root_placement(other, lhd))
    assert_same_model(moved, there)


def test_a_saved_tile_loads_as_compiled_and_a_bound_keeps_the_folder(intersection, tmp_path):
    tunnel, pose, walls, box = intersection
    lhd, radar = LhdCfg(), RadarCfg()
    compiled = build_scene(tunnel, pose, lhd, radar, SIM, walls, box)
    cache = TileDiskCache.for_scene(tunnel, pose, lhd, radar, SIM, folder=tmp_path, limit_gb=1)
    assert cache.load(walls, box) is None
    cache.store(walls, box, compiled)
    loaded = cache.load(walls, box)
    assert loaded is not None and cache.loads == 1
    assert_same_model(loaded, compiled)
    # another machine class or radar is another tile; another pose is the same tile, moved
    for kw in ({"lhd": LhdCfg(preset="lhd_3t")}, {"radar": RadarCfg(noise=0.05)}):
        args = {"lhd": lhd, "radar": radar, **kw}
        other = TileDiskCache.for_scene(tunnel, pose, sim=SIM, folder=tmp_path, limit_gb=1, **args)
        assert other.fingerprint != cache.fingerprint and other.load(walls, box) is None
    far = dataclasses.replace(pose, x=pose.x + 3.0)
    moved = TileDiskCache.for_scene(tunnel, far, lhd, radar, SIM, folder=tmp_path, limit_gb=1)
    assert_same_model(moved.load(walls, box), build_scene(tunnel, far, lhd, radar, SIM, walls, box))
    # a damaged file is dropped and compiled again
    path = cache.path(walls, box)
    path.write_bytes(path.read_bytes()[:1000])
    assert cache.load(walls, box) is None and not path.exists()
    # a bound smaller than two tiles keeps the most recently used one
    size = len(compiled_bytes := _mjb(compiled, tmp_path))
    small = TileDiskCache(tmp_path / "small", cache.fingerprint, int(1.5 * size), cache.placement)
    small.store(walls, box, compiled)
    os.utime(small.path(walls, box), (1e9, 1e9))  # used long ago
    small.store(walls[:-1], box, compiled)
    left = list((tmp_path / "small").glob("*.mjb"))
    assert left == [small.path(walls[:-1], box)] and left[0].read_bytes() == compiled_bytes


def _mjb(model: mujoco.MjModel, folder) -> bytes:
    path = folder / "probe.mjb"
    mujoco.mj_saveModel(model, str(path), None)
    data = path.read_bytes()
    path.unlink()
    return data


def test_environments_on_saved_tiles_compile_none_and_drive_the_same(tmp_path, monkeypatch):
    """Two environments of the same tunnel and configs, one after the other: the second loads
    every tile the first compiled and drives the same trajectory to the bit. A third starts
    elsewhere in the tunnel (another pose, the same saved tiles) and drives like one built
    without saved tiles."""
    monkeypatch.setattr(paths, "CACHE_DIR", tmp_path)
    monkeypatch.setenv(DISK_CACHE_ENV, "4")

    def drive(env: LhdTunnelEnv) -> np.ndarray:
        env.reset(seed=2)
        out = []
        for _ in range(25):
            _, _, term, trunc, _ = env.step(env.follow_action)
            out.append(env.data.qpos.copy())
            if term or trunc:
                break
        return np.array(out)

    def make(scenario="intersection") -> LhdTunnelEnv:
        return LhdTunnelEnv(
            scenario=scenario,
            follower_action=True,
            terminate_on_crash=False,
            sim=dataclasses.asdict(SIM),
        )

    first = make()
    a = drive(first)
    assert first.tiles.compilations >= 2 and first.tiles.disk.stores == first.tiles.compilations
    second = make()
    b = drive(second)
    assert second.tiles.compilations == 0 and second.tiles.disk.loads >= 2
    np.testing.assert_array_equal(a, b)
    elsewhere = {
        "tunnel": "synthetic:intersection",
        "start": {"xy": [20.0, 0.0]},
        "goal": {"xy": [40.0, -12.0]},
    }
    monkeypatch.setenv(DISK_CACHE_ENV, "0")
    cold = make(scenario=elsewhere)
    assert cold.tiles.disk is None
    c = drive(cold)
    monkeypatch.setenv(DISK_CACHE_ENV, "4")
    warm = make(scenario=elsewhere)
    np.testing.assert_array_equal(drive(warm), c)
    assert warm.tiles.disk.loads >= 1
    # closing drops the compiled tiles (not only when the garbage collector gets to them)
    assert len(warm.tiles.compiled()) >= 2
    warm.close()
    assert warm.tiles.compiled() == []


def test_a_bad_bound_is_refused(intersection, monkeypatch):
    tunnel, pose, _, _ = intersection
    monkeypatch.setenv(DISK_CACHE_ENV, "lots")
    with pytest.raises(ValueError, match="LHD_TILE_CACHE_GB='lots'"):
        TileDiskCache.for_scene(tunnel, pose, LhdCfg(), RadarCfg(), SIM)
    assert tiles_mod.tunnel_fingerprint(None) is None
