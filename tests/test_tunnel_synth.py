"""Synthetic scans: deterministic bytes, the paper's scenes, the handheld scanner's faults."""

from __future__ import annotations

import numpy as np
import pytest

from lhd_mujoco.tunnel import synth
from lhd_mujoco.tunnel.pointcloud import read_scan


@pytest.fixture(scope="module")
def straight(tmp_path_factory):
    path = tmp_path_factory.mktemp("synth") / "straight.ply"
    synth.synthesize("straight", path)
    return path


def test_same_name_same_bytes(straight, tmp_path):
    again = synth.synthesize("straight", tmp_path / "again.ply")
    assert again.read_bytes() == straight.read_bytes()
    assert synth.is_current(straight, "straight")
    assert not synth.is_current(straight, "network")


def test_straight_is_a_scanned_drift(straight):
    scan = read_scan(straight)
    p = scan.points
    layout = synth.LAYOUTS["straight"]
    inside = (np.abs(p[:, 1]) < 3.0) & (p[:, 2] > -2) & (p[:, 2] < 6)
    drift = p[inside]
    # open ends: the scan stops where the walk did, mid-drift
    assert drift[:, 0].min() == pytest.approx(0.0, abs=0.1)
    assert drift[:, 0].max() == pytest.approx(60.0, abs=0.1)
    # ~4.8 m wall to wall at mid-height, ~4.8 m floor to crown
    mid = drift[
        (drift[:, 2] - layout.floor(drift[:, 0], drift[:, 1]) > 1.0)
        & (drift[:, 2] - layout.floor(drift[:, 0], drift[:, 1]) < 2.0)
    ]
    width = np.percentile(mid[:, 1], 99) - np.percentile(mid[:, 1], 1)
    assert 4.6 < width < 5.1
    crown = drift[np.abs(drift[:, 1]) < 0.3]
    h = crown[:, 2] - layout.floor(crown[:, 0], crown[:, 1])
    assert np.percentile(h, 99) == pytest.approx(4.8, abs=0.15)
    # handheld density: about 10-15 cm between neighbours on the walls
    from scipy.spatial import cKDTree

    d, _ = cKDTree(drift).query(drift[:5000], k=2)
    assert 0.06 < np.median(d[:, 1]) < 0.16
    # SLAM strays far from the drift
    assert (np.abs(p[:, 1]) > 15).sum() >= 20
    assert scan.intensity is not None and np.isfinite(scan.intensity).all()


def test_debris_and_ponding_on_the_floor(straight):
    p = read_scan(straight).points
    layout = synth.LAYOUTS["straight"]
    h = p[:, 2] - layout.floor(p[:, 0], p[:, 1])
    central = np.abs(p[:, 1]) < 2.0
    assert ((h > 0.15) & (h < 0.6) & central).sum() > 50  # debris mounds
    assert ((h < -0.5) & central).sum() > 0  # ghosts mirrored under ponds


def test_layouts_describe_the_paper_routes():
    assert synth.SCENE_NAMES == ("straight", "intersection", "network")
    inter = synth.LAYOUTS["intersection"]
    assert inter.turns == ("right",)
    (jx, jy), (gx, gy) = inter.junctions[0], inter.goal
    assert gx == pytest.approx(jx) and gy < jy  # heading +x, the goal lies to the right
    net = synth.LAYOUTS["network"]
    assert len(net.junctions) == 2 and net.turns == ("right", "left")
    for layout in synth.LAYOUTS.values():
        for d in layout.drifts:
            assert 4.5 <= d.width <= 5.5 and 4.5 <= d.height <= 5.0


def test_unknown_scene():
    with pytest.raises(KeyError, match="unknown synthetic scene"):
        synth.generate("spiral")
