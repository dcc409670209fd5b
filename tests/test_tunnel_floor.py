"""The floor step's view of the open space: an operator's sparse trail is removed as traces,
a solid obstacle standing on the floor stays and is reported (a box drift with both)."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import open3d as o3d
from tunnel_fixtures import tube_points

from lhd_mujoco.tunnel import floor as F
from lhd_mujoco.tunnel.params import FloorParams

BOX = ((12.0, 13.6), (-2.0, -1.0), 1.2)  # x range, y range, height [m]: a low solid block


def _scene() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(points, trail mask, box mask): a 30 x 5 m drift; a trail of small blobs 0.3-1.8 m
    high wandering 8 m along it, joined by a thin stripe at 1.6 m (as a handheld map's
    operator leaves); a 1.6 x 1.0 x 1.2 m block standing free, its surface sampled every
    0.1 m."""
    rng = np.random.default_rng(1)
    tube = tube_points(length=30.0)
    centres = np.column_stack([np.arange(3.0, 11.5, 1.0), rng.uniform(-1.0, 1.0, size=9)])
    blobs = [
        np.column_stack([c + rng.normal(scale=0.05, size=(30, 2)), rng.uniform(0.3, 1.8, 30)])
        for c in centres
    ]
    # the scanner's own height, seen all along: a stripe that joins the blobs to each other
    # and to the left wall (one cluster with the rock, one plan component with the wall)
    line = np.concatenate([[[3.0, 2.5]], centres])
    stripe = np.concatenate(
        [a + np.linspace(0.0, 1.0, 40)[:, None] * (b - a) for a, b in itertools.pairwise(line)]
    )
    trail = np.concatenate([*blobs, np.column_stack([stripe, np.full(len(stripe), 1.6)])])
    (x0, x1), (y0, y1), top = BOX
    g = np.arange(0.0, 1.0001, 0.1)
    faces = []
    for u in g:
        for v in g:
            x, y, z = x0 + u * (x1 - x0), y0 + v * (y1 - y0), v * top
            faces += [[x, y0, z], [x, y1, z], [x0, y, u * top], [x1, y, u * top], [x, y, top]]
    box = np.array(faces)
    pts = np.concatenate([tube, trail, box])
    kind = np.repeat([0, 1, 2], [len(tube), len(trail), len(box)])
    return pts, kind == 1, kind == 2


def _floor(pts: np.ndarray, params: FloorParams) -> F.FloorModel:
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
    cloud.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=0.5, max_nn=30))
    return F.estimate_floor(pts, np.asarray(cloud.normals), params)


def test_the_trail_goes_the_block_stays() -> None:
    pts, trail, box = _scene()
    params = FloorParams()
    fm = _floor(pts, params)
    band = trail & (pts[:, 2] > params.wall_band[0])  # lower points: flattened as debris
    assert fm.clutter[band].mean() > 0.95
    assert fm.clutter[box].mean() < 0.05
    standing = F.standing_clutter(pts, fm, params)
    block = [c for c in standing if abs(c["xyz"][0] - 12.8) < 1.0 and abs(c["xyz"][1] + 1.5) < 1.0]
    assert len(block) == 1 and abs(block[0]["height"] - BOX[2]) < 0.25
    assert all(not (3.0 < c["xyz"][0] < 11.0) for c in standing)  # nothing left of the trail
    removed = F.transients(pts, fm)
    assert removed["points"] >= trail.sum() * 0.95
    first = removed["stretches"][0]  # the trail, as one stretch
    assert first["extent"][0] > 6.0 and 1.5 < first["top"] < 2.0


def test_without_the_coverage_test_the_trail_stays_as_rock() -> None:
    """The trail joins the wall: as one cluster with the rock and one plan component with
    the wall, the older tests (small clusters, small obstacles) keep much of it."""
    pts, trail, _ = _scene()
    params = dataclasses.replace(FloorParams(), wall_coverage=0.0)
    fm = _floor(pts, params)
    band = trail & (pts[:, 2] > params.wall_band[0])
    assert fm.clutter[band].mean() < 0.7
