"""The route graph: extraction from a footprint, shortest routes, points along routes, files."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from lhd_mujoco.tunnel.errors import TunnelImportError
from lhd_mujoco.tunnel.grid import Raster
from lhd_mujoco.tunnel.topology import Edge, Node, RouteGraph, build_graph, extract_skeleton, thin


def _line(a, b, n=21):
    t = np.linspace(0.0, 1.0, n)[:, None]
    return np.asarray(a, float) * (1 - t) + np.asarray(b, float) * t


@pytest.fixture()
def tee() -> RouteGraph:
    """A T: start (0,0) -> junction (30,0) -> east end (45,0); branch south to (30,-20)."""
    nodes = [
        Node(0, (0.0, 0.0, 0.0), "end", 5.0, capped=True),
        Node(1, (30.0, 0.0, -0.3), "junction", 8.0),
        Node(2, (45.0, 0.0, -0.45), "end", 5.0),
        Node(3, (30.0, -20.0, -1.0), "end", 4.5),
    ]
    edges = [
        Edge(0, 0, 1, _line((0, 0, 0), (30, 0, -0.3), 61), np.full(61, 5.0)),
        Edge(1, 1, 2, _line((30, 0, -0.3), (45, 0, -0.45), 31), np.full(31, 5.0)),
        Edge(2, 1, 3, _line((30, 0, -0.3), (30, -20, -1.0), 41), np.linspace(5.0, 4.5, 41)),
    ]
    return RouteGraph(nodes, edges)


def test_queries(tee):
    assert tee.junctions() == [1]
    assert sorted(tee.ends()) == [0, 2, 3]
    assert tee.nearest_node([29.0, 1.0]) == 1
    assert tee.nearest_node([29.0, 1.0], kind="end") == 2
    assert tee.nearest_node([31.0, -19.0], kind="end") == 3
    assert tee.degree(1) == 3


def test_path_turns_right_at_the_junction(tee):
    route = tee.path(0, 3)
    assert route.nodes == [0, 1, 3]
    assert route.length == pytest.approx(50.0, abs=1e-6)
    assert route.node_distances == pytest.approx([0.0, 30.0, 50.0])
    p, heading = route.point_at(10.0)
    np.testing.assert_allclose(p, [10.0, 0.0, -0.1], atol=1e-9)
    assert heading == pytest.approx(0.0, abs=1e-9)
    p, heading = route.point_at(40.0)
    np.testing.assert_allclose(p[:2], [30.0, -10.0], atol=1e-9)
    assert heading == pytest.approx(-math.pi / 2, abs=1e-9)
    # negative distances count back from the goal
    np.testing.assert_allclose(route.point_at(-4.0)[0][:2], [30.0, -16.0], atol=1e-9)
    assert route.project([12.3, 0.7]) == pytest.approx(12.3)
    assert route.project([31.0, -5.0]) == pytest.approx(35.0)
    assert route.width_at(50.0) == pytest.approx(4.5)
    assert route.width_at(5.0) == pytest.approx(5.0)


def test_path_reversed_and_through(tee):
    back = tee.path(3, 0)
    assert back.nodes == [3, 1, 0]
    np.testing.assert_allclose(back.point_at(0.0)[0], [30.0, -20.0, -1.0])
    via = tee.route_through([0, 2, 3])
    assert via.nodes == [0, 1, 2, 1, 3]
    assert via.length == pytest.approx(30 + 15 + 15 + 20)


def test_errors(tee):
    with pytest.raises(KeyError):
        tee.path(0, 9)
    lonely = RouteGraph(
        [*tee.nodes.values(), Node(9, (99.0, 0.0, 0.0), "end", 5.0)], tee.edges.values()
    )
    with pytest.raises(ValueError, match="not connected"):
        lonely.path(0, 9)


def test_save_load_round_trip(tee, tmp_path):
    path = tmp_path / "route.json"
    tee.save(path)
    back = RouteGraph.load(path)
    assert back.to_dict() == tee.to_dict()
    assert back.nodes[0].capped and not back.nodes[2].capped
    np.testing.assert_allclose(back.edges[2].polyline, tee.edges[2].polyline, atol=1e-4)
    data = json.loads(path.read_text())
    assert data["format"] == "lhd_mujoco.route_graph"
    assert {"id", "a", "b", "polyline", "length", "widths"} <= set(data["edges"][0])
    assert {"id", "xyz", "kind", "width"} <= set(data["nodes"][0])


def test_load_rejects_other_files(tmp_path):
    bad = tmp_path / "route.json"
    bad.write_text('{"format": "something else"}')
    with pytest.raises(TunnelImportError, match="not a route graph"):
        RouteGraph.load(bad)
    bad.write_text("{not json")
    with pytest.raises(TunnelImportError, match="not valid JSON"):
        RouteGraph.load(bad)


def test_thin_gives_one_pixel_skeleton():
    img = np.zeros((40, 80), bool)
    img[15:26, 5:75] = True  # an 11-pixel-wide bar
    skel = thin(img)
    cols = skel[:, 20:60]
    assert (cols.sum(axis=0) == 1).all()  # one pixel across
    assert abs(np.argmax(cols, axis=0).mean() - 20) <= 1  # on the middle row


def test_skeleton_of_a_cross_with_a_niche():
    """A cross junction of 5 m drifts plus a 2 m niche: one junction, four ends, no niche."""
    r = Raster((0.0, 0.0), 0.2, (300, 400))
    x, y = r.centres()
    gx, gy = np.meshgrid(x, y)
    main = (np.abs(gy - 30.0) < 2.5) & (gx > 2) & (gx < 78)
    branch = (np.abs(gx - 40.0) < 2.5) & (gy > 5) & (gy < 55)
    niche = (gx > 15) & (gx < 19) & (gy > 32) & (gy < 34.5)
    fp = main | branch | niche
    sk = extract_skeleton(fp, r, 0.6, 4.0, 3.0, 2.5, 0.5)
    g = build_graph(
        sk, lambda xy: np.zeros(len(xy)), lambda p, t: np.full(len(p), 5.0), lambda xy, d: False
    )
    assert len(g.junctions()) == 1
    assert len(g.ends()) == 4
    j = g.nodes[g.junctions()[0]]
    assert math.hypot(j.xyz[0] - 40.0, j.xyz[1] - 30.0) < 1.0
    ends = sorted((round(n.xyz[0]), round(n.xyz[1])) for n in g.nodes.values() if n.kind == "end")
    assert ends[0][0] < 8 and ends[-1][0] > 72  # main drift ends
    assert sum(e.length for e in g.edges.values()) == pytest.approx(70 + 45, abs=6)


def test_drivable_path_rounds_the_junction(tee):
    route = tee.path(0, 3)
    xy = route.drivable_xy(radius=7.0, spacing=0.25)
    assert (
        np.linalg.norm(xy[0] - [0.0, 0.0]) < 1e-6 and np.linalg.norm(xy[-1] - [30.0, -20.0]) < 1e-6
    )
    step = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    assert step.max() < 0.3
    # the corner is cut by an arc of 7 m: its middle lies 7 (sqrt 2 - 1) m inside the corner
    mid = xy[np.argmin(np.linalg.norm(xy - [30.0 - 2.05, -2.05], axis=1))]
    assert np.linalg.norm(mid - [30.0, 0.0]) == pytest.approx(7.0 * (math.sqrt(2) - 1), abs=0.1)
    heading = np.arctan2(np.diff(xy[:, 1]), np.diff(xy[:, 0]))
    turn_rate = np.abs(np.diff(np.unwrap(heading))) / step[1:]
    assert turn_rate.max() < 1 / 7.0 + 0.05  # never tighter than the radius


def test_an_overshoot_past_a_corner_is_an_end_a_bay_as_deep_is_not():
    """An L of 5 m drifts (north, then east at y = 30) whose north drift goes on 3.5 m past
    the corner, and a bay as deep beside the east drift's straight stretch. The overshoot
    carries the north drift on (its depth counts from the corner's junction): an end; the
    bay is measured from the wall of the drift beside it, shallower than
    ``min_branch_length`` (4 m): no end."""
    r = Raster((0.0, 0.0), 0.2, (300, 400))
    x, y = r.centres()
    gx, gy = np.meshgrid(x, y)
    north = (np.abs(gx - 40.0) < 2.5) & (gy > 5) & (gy < 36.0)
    east = (np.abs(gy - 30.0) < 2.5) & (gx > 40) & (gx < 78)
    bay = (np.abs(gx - 60.0) < 2.5) & (gy > 30) & (gy < 36.0)
    sk = extract_skeleton(north | east | bay, r, 0.6, 4.0, 3.0, 2.5, 0.5)
    g = build_graph(
        sk, lambda xy: np.zeros(len(xy)), lambda p, t: np.full(len(p), 5.0), lambda xy, d: False
    )
    (j,) = g.junctions()
    assert math.hypot(g.nodes[j].xyz[0] - 40.0, g.nodes[j].xyz[1] - 30.0) < 1.0
    ends = sorted((round(n.xyz[0]), round(n.xyz[1])) for n in g.nodes.values() if n.kind == "end")
    assert len(ends) == 3
    assert [(ex, ey) for ex, ey in ends if abs(ex - 40) <= 1 and ey > 31]  # the overshoot
    assert not [e for e in ends if abs(e[0] - 60) < 3]  # not the bay
