"""A scan whose up axis is not z: the rejection says which axis looks vertical, and the
``--up`` option (``load.up_axis``) imports it."""

from __future__ import annotations

import argparse
import json

import numpy as np
import pytest
from tunnel_fixtures import tube_points, write_pcd

from lhd_mujoco.cli.tunnel import add_commands
from lhd_mujoco.tunnel.errors import TunnelImportError
from lhd_mujoco.tunnel.params import ImportParams, LoadParams, load_params


def run(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="lhd")
    add_commands(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return int(args.func(args))


def _y_up_scan(tmp_path):
    """A drift 8 m wide and 4.5 m high along +x, written with the world's z as the file's y
    (file columns: world y, world z, world x)."""
    pts = tube_points(length=30.0, width=8.0, height=4.5)
    return write_pcd(tmp_path / "y_up.pcd", pts[:, [1, 2, 0]])


def test_rejection_names_the_axis_that_looks_vertical(tmp_path):
    scan = _y_up_scan(tmp_path)
    from lhd_mujoco.tunnel.pipeline import import_tunnel

    with pytest.raises(TunnelImportError) as err:
        import_tunnel(scan, tmp_path / "meshes" / "y_up", progress=False)
    text = str(err.value)
    assert "with the scan's z axis up no floor lies under a roof" in text
    assert "--up y" in text
    # the wider floor (8 m, the true one) is named first
    if "--up x" in text:
        assert text.index("--up y") < text.index("--up x")
    assert not (tmp_path / "meshes" / "y_up").exists()


def test_up_axis_option_imports_it(tmp_path, capsys):
    scan = _y_up_scan(tmp_path)
    out = tmp_path / "meshes" / "y_up"
    code = run(["tunnel", "import", str(scan), "-o", str(out), "--up", "y", "-q"])
    assert code in (0, 1), capsys.readouterr().err
    m = json.loads((out / "manifest.json").read_text())
    assert m["params"]["load"]["up_axis"] == "y" and m["frame"]["up_axis"] == "y"
    assert m["route_graph"]["ends"] == 2 and m["route_graph"]["junctions"] == 0
    g = json.loads((out / "route.json").read_text())
    xyz = np.array([n["xyz"] for n in g["nodes"]])
    # the drift runs along the world's x (the file's z), its floor at world z = 0
    assert np.ptp(xyz[:, 0]) > 20.0 and np.ptp(xyz[:, 1]) < 1.0
    assert np.abs(xyz[:, 2]).max() < 0.2


def test_up_axis_parameter_is_checked():
    with pytest.raises(TunnelImportError, match="up_axis"):
        ImportParams(load=LoadParams(up_axis="w")).check()
    assert load_params(overrides={"load": {"up_axis": "x"}}).load.up_axis == "x"
