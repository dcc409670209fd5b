"""The route graph of a real scan is its whole drivable network: checked against points read
off the scans' plan views by eye (the drift's ``drift_ends.json`` beside the scan; the mine
map's ``tests/data/jinchuan_mine_map_ends.json``), not against what the importer prints.

The scans are third-party data read in place from ``../shared/data``; the tests skip without
them. The mine map (about 270 m of drift) imports in about a minute and a half: it is
marked slow."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from lhd_mujoco import paths
from lhd_mujoco.machine.envelope import import_params
from lhd_mujoco.tunnel.pipeline import import_tunnel
from lhd_mujoco.tunnel.topology import RouteGraph

DRIFT_ENDS = paths.JINCHUAN_SCAN.parent / "drift_ends.json"
MINE_MAP = paths.SHARED_DATA_DIR / "jinchuan_mine_map" / "21_all_25_all.pcd"
MINE_REF = Path(__file__).parent / "data" / "jinchuan_mine_map_ends.json"
#: A route-graph edge passes this close [m] to every reference point.
NEAR = 5.0


def _to_polylines(g: RouteGraph, xy) -> float:
    q = np.asarray(xy, dtype=np.float64)
    return min(float(np.hypot(*(e.polyline[:, :2] - q).T).min()) for e in g.edges.values())


def _to_node(g: RouteGraph, xy, kind: str) -> float:
    q = np.asarray(xy, dtype=np.float64)
    return min(
        float(np.hypot(*(np.asarray(n.xyz[:2]) - q))) for n in g.nodes.values() if n.kind == kind
    )


# --- the drift ---------------------------------------------------------------------------------

drift = pytest.mark.skipif(
    not paths.JINCHUAN_SCAN.is_file(), reason=f"real scan not present: {paths.JINCHUAN_SCAN}"
)


@drift
def test_drift_every_reference_point_is_on_the_route_graph(jinchuan):
    ref = json.loads(DRIFT_ENDS.read_text())["points"]
    g = jinchuan.graph
    far = {k: round(_to_polylines(g, p), 1) for k, p in ref.items()}
    assert all(d <= NEAR for d in far.values()), far


@drift
def test_drift_ends_and_junctions(jinchuan):
    ref = json.loads(DRIFT_ENDS.read_text())["points"]
    g = jinchuan.graph
    far = {k: round(_to_node(g, ref[k], "end"), 1) for k in ("west end", "south drift end")}
    far["east end"] = round(_to_node(g, ref["east end"], "end"), 1)
    assert all(d <= NEAR for d in far.values()), far
    # the side drifts' points lie in them, short of their faces: each drift ends beyond
    for k in ("north-west side drift", "north-east side drift"):
        x, y = ref[k]
        beyond = [n for n in g.nodes.values() if n.kind == "end" and n.xyz[1] > y - 1.5]
        assert any(np.hypot(n.xyz[0] - x, n.xyz[1] - y) < 8.0 for n in beyond), k
    assert len(g.ends()) == 5
    # the T-junction of the south drift and the two side drifts' mouths
    assert len(g.junctions()) == 3
    for xy in ([32.5, -6.0], [17.0, -1.5], [46.5, -7.0]):
        assert _to_node(g, xy, "junction") <= NEAR
    # one network: every end reaches every other
    a = g.ends()[0]
    for b in g.ends()[1:]:
        assert g.path(a, b).length > 10.0


@drift
def test_drift_clutter_left_standing_is_reported(jinchuan):
    """Read off the plan view: a parked machine near the west end (about x -8..-2, y 1.5..4,
    2.2 m high) and a fence across the south drift (about y -23.5, wall to wall, 0.6-1.35 m
    high rails). The handheld scanner's operator left a lattice of sparse traces 1.5-1.8 m
    high along the whole main and south drifts (a half circle where he turned at about
    (30.5, -19)): removed, and listed as transients, not as obstacles."""
    clutter = jinchuan.manifest["floor"]["clutter"]
    assert clutter and all({"xyz", "height", "area_m2"} <= set(c) for c in clutter)

    def near(xy, r):
        return [c for c in clutter if np.hypot(c["xyz"][0] - xy[0], c["xyz"][1] - xy[1]) < r]

    machine = near([-5.0, 2.7], 3.0)
    assert machine and 1.5 < max(c["height"] for c in machine) < 3.0
    assert near([30.5, -23.5], 1.5)
    assert not near([30.5, -19.0], 2.0)  # the operator's turn
    traces = jinchuan.manifest["floor"]["transients"]
    trail = traces["stretches"][0]  # the largest: along the main drift, junction 1 to 5
    assert traces["points"] > 3000 and trail["extent"][0] > 30.0 and trail["top"] < 2.6
    # on the floor there: at the height of the drift's centre line beside it
    line = np.concatenate([e.polyline for e in jinchuan.graph.edges.values()])
    xy = np.asarray(machine[0]["xyz"][:2])
    z = line[np.argmin(np.hypot(*(line[:, :2] - xy).T)), 2]
    assert abs(machine[0]["xyz"][2] - z) < 0.5


# --- the mine map ------------------------------------------------------------------------------

mine = pytest.mark.skipif(not MINE_MAP.is_file(), reason=f"mine map not present: {MINE_MAP}")


@pytest.fixture(scope="module")
def mine_map():
    return import_tunnel(
        MINE_MAP, paths.MESHES_DIR / "jinchuan_mine_map", import_params(), progress=False
    )


@pytest.mark.slow
@mine
def test_mine_map_every_drift_end_is_an_end_of_the_graph(mine_map):
    ref = json.loads(MINE_REF.read_text())
    g = mine_map.graph
    far = {k: round(_to_polylines(g, p), 1) for k, p in ref["ends"].items()}
    assert all(d <= NEAR for d in far.values()), far
    far = {k: round(_to_node(g, p, "end"), 1) for k, p in ref["ends"].items()}
    assert all(d <= NEAR for d in far.values()), far
    # and no more ends than drifts and bays: the bays beside the drifts may count as drifts
    # (``topology.min_branch_length``), nothing else does
    assert len(ref["ends"]) <= len(g.ends()) <= len(ref["ends"]) + len(ref["bays"])


@pytest.mark.slow
@mine
def test_mine_map_junctions_and_drifts_are_on_the_graph(mine_map):
    ref = json.loads(MINE_REF.read_text())
    g = mine_map.graph
    points = {**ref["junctions"], **ref["mid"]}
    far = {k: round(_to_polylines(g, p), 1) for k, p in points.items()}
    assert all(d <= NEAR for d in far.values()), far
    # every junction is a node
    far = {k: round(_to_node(g, p, "junction"), 1) for k, p in ref["junctions"].items()}
    assert all(d <= NEAR for d in far.values()), far
    # one network, and it climbs the ramp: the east end lies about 50 m above the west end
    west = g.nearest_node(ref["ends"]["west end"], kind="end")
    east = g.nearest_node(ref["ends"]["east end"], kind="end")
    route = g.path(west, east)
    assert route.length > 270.0
    assert 40.0 < g.nodes[east].xyz[2] - g.nodes[west].xyz[2] < 60.0
    # the two parallel drifts and their two cross drifts form a ring around a pillar
    assert len(g.edges) - len(g.nodes) + 1 >= 1


@pytest.mark.slow
@mine
def test_mine_map_quality(mine_map):
    q = mine_map.manifest["quality"]
    assert q["fidelity"]["median"] <= 0.10 and q["fidelity"]["p95"] <= 0.30
    assert q["leaks"]["leaking"] == 0 and q["leaks"]["escaping_scanned_surface"] == 0
    assert q["leaks"]["ends_closed"] == q["leaks"]["ends"]
