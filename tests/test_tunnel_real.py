"""The real scan (a handheld-LiDAR map of a Jinchuan drift, read in place from ../shared/data):
it imports into a drivable tunnel that meets the quality thresholds."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lhd_mujoco import paths
from lhd_mujoco.tunnel.topology import RouteGraph

pytestmark = pytest.mark.skipif(
    not paths.JINCHUAN_SCAN.is_file(), reason=f"real scan not present: {paths.JINCHUAN_SCAN}"
)


def test_reads_the_whole_map(jinchuan):
    m = jinchuan.manifest
    assert m["source"]["points"] == 176758 and m["source"]["format"] == "pcd"
    assert m["cleaning"]["n_stray"] > 0  # the SLAM strays far outside are gone
    assert m["frame"]["offset"] == [0.0, 0.0, 0.0]


def test_quality(jinchuan):
    q = jinchuan.manifest["quality"]
    assert q["fidelity"]["median"] <= 0.10
    assert q["fidelity"]["p95"] <= 0.30
    assert q["leaks"]["leaking"] == 0 and q["leaks"]["escaping_scanned_surface"] == 0
    assert q["leaks"]["ends_closed"] == q["leaks"]["ends"]
    assert q["clearance"]["placements"] > 0 and q["clearance"]["touching"] == 0
    assert jinchuan.quality_passed


def test_route_graph_has_the_main_drift_and_its_junction(jinchuan):
    g = RouteGraph.load(jinchuan.route_json)
    assert len(g.junctions()) >= 1
    # the main drift runs about east-south-east from its west end to its east end (several
    # edges: side drifts leave it), about 5 m wide
    main = g.path(
        g.nearest_node([-10.5, 2.0], kind="end"), g.nearest_node([71.5, -13.0], kind="end")
    )
    assert main.length > 75.0
    d = main.polyline[-1] - main.polyline[0]
    bearing = math.degrees(math.atan2(d[1], d[0])) % 180
    assert 160 < bearing < 180 or bearing < 5
    assert np.median(main.widths) == pytest.approx(5.0, abs=1.0)
    # floor-level centre line: within a few cm of the floor height field the tunnel carries
    zs = np.concatenate([e.polyline[:, 2] for e in g.edges.values()])
    assert -6.0 < zs.min() and zs.max() < 1.0
