"""Helpers for the tunnel import tests: small clouds in every format, imported scenes."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")


def tube_points(
    length: float = 20.0,
    width: float = 5.0,
    height: float = 4.5,
    spacing: float = 0.15,
    seed: int = 0,
) -> np.ndarray:
    """Points [m] on the inside of a box drift along +x (floor, walls, flat roof), open ends."""
    rng = np.random.default_rng(seed)
    xs = np.arange(0.0, length, spacing)
    ys = np.arange(-width / 2, width / 2, spacing)
    zs = np.arange(0.0, height, spacing)
    fx, fy = np.meshgrid(xs, ys)
    floor = np.column_stack([fx.ravel(), fy.ravel(), np.zeros(fx.size)])
    roof = floor + np.array([0.0, 0.0, height])
    wx, wz = np.meshgrid(xs, zs)
    left = np.column_stack([wx.ravel(), np.full(wx.size, width / 2), wz.ravel()])
    right = left * np.array([1.0, -1.0, 1.0])
    pts = np.concatenate([floor, roof, left, right])
    return pts + rng.normal(scale=0.01, size=pts.shape)


def write_xyz(
    path: Path, pts: np.ndarray, intensity: np.ndarray | None = None, header: str = ""
) -> Path:
    cols = pts if intensity is None else np.column_stack([pts, intensity])
    with path.open("w") as f:
        if header:
            f.write(header)
        np.savetxt(f, cols, fmt="%.5f")
    return path


def write_pcd(path: Path, pts: np.ndarray, binary: bool = True) -> Path:
    import open3d as o3d

    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
    assert o3d.io.write_point_cloud(str(path), cloud, write_ascii=not binary)
    return path


def write_las(path: Path, pts: np.ndarray, intensity: np.ndarray) -> Path:
    import laspy

    header = laspy.LasHeader(point_format=3, version="1.2")
    header.scales = np.array([0.001, 0.001, 0.001])
    header.offsets = pts.min(axis=0)
    las = laspy.LasData(header)
    las.x, las.y, las.z = pts[:, 0], pts[:, 1], pts[:, 2]
    las.intensity = intensity.astype(np.uint16)
    las.write(str(path))
    return path


def main_drift_follower(sim: dict):
    """The real drift's ``jinchuan_main_drift`` with the follower that drives it end to end:
    the 3-t class, ``centre`` steering, 33 front rays in four layers; ``sim`` settings."""
    from lhd_mujoco.envs.tunnel_env import LhdTunnelEnv
    from lhd_mujoco.machine.presets import machine as preset

    return LhdTunnelEnv(
        scenario="jinchuan_main_drift",
        lhd=preset("lhd_3t"),
        follower_action=True,
        follower={"steering": "centre"},
        radar={"front_rays": 33, "front_layers": (0.2, 0.45, 0.9)},
        sim=sim,
    )
