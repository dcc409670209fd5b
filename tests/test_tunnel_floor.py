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
    the wall, the older tests (small clusters, small obstacles) keep much of it (the
    floating and person tests, below, off too)."""
    pts, trail, _ = _scene()
    params = dataclasses.replace(FloorParams(), wall_coverage=0.0, float_gap=0.0, person_height=0.0)
    fm = _floor(pts, params)
    band = trail & (pts[:, 2] > params.wall_band[0])
    assert fm.clutter[band].mean() < 0.7


def _blob(rng, centre, n, z0, z1, radius=0.15) -> np.ndarray:
    xy = np.asarray(centre) + rng.normal(scale=radius, size=(n, 2))
    return np.column_stack([xy, rng.uniform(z0, z1, n)])


def _ring(rng, centre, radius=1.0) -> np.ndarray:
    """A handheld scanner's operator turning on the spot: his body swept round a half
    circle, 0.3-1.9 m high (500 points: a surface as dense as the rock's)."""
    a = rng.uniform(0.0, np.pi, 500)
    r = radius + rng.normal(scale=0.03, size=500)
    return np.column_stack(
        [centre[0] + r * np.cos(a), centre[1] + r * np.sin(a), rng.uniform(0.3, 1.9, 500)]
    )


def _people_scene() -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """A 30 x 5 m drift: an operator's trail (sparse blobs every metre, x 2-10, at y -1, 0,
    +1), his dense turning ring at its end (x 10) and a blob floating at chest height
    0.3 m off the right wall (x 6); off the trail the same ring (x 25) and a 2.3 m high
    0.8 x 0.8 m post (x 19)."""
    rng = np.random.default_rng(2)
    parts = {
        "tube": tube_points(length=30.0),
        "trail": np.concatenate(
            [_blob(rng, (x, y), 15, 1.0, 1.8) for x in range(2, 11) for y in (-1.0, 0.0, 1.0)]
        ),
        "ring": _ring(rng, (10.0, 0.0)),
        "floating": _blob(rng, (6.0, -2.2), 200, 1.0, 1.8, radius=0.08),
        "far_ring": _ring(rng, (25.0, 0.0)),
    }
    g = np.arange(-0.4, 0.4001, 0.1)
    zs = np.arange(0.0, 2.3, 0.1)
    sides = [(u, v, z) for z in zs for u in g for v in (-0.4, 0.4)]  # along x, across y
    parts["post"] = np.array(
        [(19.0 + u, v, z) for u, v, z in sides] + [(19.0 + v, u, z) for u, v, z in sides]
    )
    pts = np.concatenate(list(parts.values()))
    kind = np.repeat(np.arange(len(parts)), [len(p) for p in parts.values()])
    return pts, {name: kind == i for i, name in enumerate(parts)}


def test_the_operator_where_he_stood_and_beside_the_wall_goes() -> None:
    """A dense blob on the trail (where the operator turned) and one floating at chest
    height beside the wall are traces, however many points; the same blob off the trail
    and a post taller than a person stay (and are reported)."""
    pts, part = _people_scene()
    params = FloorParams()
    fm = _floor(pts, params)
    band = (pts[:, 2] > params.wall_band[0]) & (pts[:, 2] < params.wall_band[1])
    for name in ("trail", "ring", "floating"):
        assert fm.clutter[part[name] & band].mean() > 0.95, name
    for name in ("far_ring", "post"):
        assert fm.clutter[part[name]].mean() < 0.05, name
    standing = F.standing_clutter(pts, fm, params)
    assert sorted(round(c["xyz"][0]) for c in standing) == [19, 25]
    assert F.transients(pts, fm)["points"] >= (part["trail"] | part["ring"]).sum() * 0.9


def test_without_the_person_and_floating_tests_the_operator_stays() -> None:
    pts, part = _people_scene()
    params = dataclasses.replace(FloorParams(), person_height=0.0, float_gap=0.0)
    fm = _floor(pts, params)
    assert fm.clutter[part["ring"]].mean() < 0.5
    assert fm.clutter[part["floating"]].mean() < 0.5


def test_a_roof_over_an_unscanned_floor_is_no_floor() -> None:
    """A 30 m drift whose floor was scanned only up to x = 20 (a sparse map's drift end: the
    scanner saw the roof and the walls beyond, not the floor at a grazing angle), and a patch
    of six stray points 1.6 m under the floor at x = 10. The floor is carried on at its own height
    under the roof to the scan's end, and the strays do not pull it down; without the roof
    test the floor climbs to the roof there."""
    tube = tube_points(length=30.0)
    floorless = (tube[:, 0] > 20.0) & (tube[:, 2] < 0.05)
    sx, sy = np.meshgrid([9.9, 10.05, 10.2], [0.0, 0.15])
    strays = np.column_stack([sx.ravel(), sy.ravel(), np.full(sx.size, -1.6)])
    pts = np.concatenate([tube[~floorless], strays])
    fm = _floor(pts, FloorParams())
    line = np.column_stack([np.arange(1.0, 29.0, 0.5), np.zeros(56)])
    assert np.abs(fm.height_at(line)).max() < 0.1
    iy, ix = fm.raster.index(np.array([[24.0, 0.0], [27.0, 1.0]]))
    assert fm.domain[iy, ix].all()
    assert fm.in_footprint(np.array([[26.0, 0.0]])).all()
    old = _floor(pts, dataclasses.replace(FloorParams(), roof_drop=0.0, shadow_reach=0.0))
    assert old.height_at(np.array([[27.0, 0.0]]))[0] > 3.0
