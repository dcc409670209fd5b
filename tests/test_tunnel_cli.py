"""``lhd tunnel ...``: exit codes, one-line errors naming the file, nothing left behind."""

from __future__ import annotations

import argparse

import numpy as np
import pytest
from tunnel_fixtures import tube_points, write_pcd, write_xyz

from lhd_mujoco.cli.tunnel import add_commands
from lhd_mujoco.machine.envelope import import_params
from lhd_mujoco.tunnel.pipeline import ensure_synthetic_tunnel


def run(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="lhd")
    add_commands(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return int(args.func(args))


def _one_error_line(capsys, command: str, path, problem: str) -> None:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith(f"lhd tunnel {command}: error: {path}: ")
    assert problem in err[0]


@pytest.mark.parametrize(
    ("name", "content", "problem"),
    [
        ("missing.ply", None, "no such file"),
        ("empty.pcd", b"", "file is empty"),
        ("scan.e57", b"\x00\x01", "unsupported format '.e57'"),
        ("nan.xyz", b"nan nan nan\n" * 3000, "non-finite coordinates"),
        ("few.xyz", b"1 2 3\n4 5 6\n7 8 9\n", "only 3 points"),
    ],
)
def test_import_bad_input(tmp_path, capsys, name, content, problem):
    scan = tmp_path / name
    if content is not None:
        scan.write_bytes(content)
    out = tmp_path / "meshes" / "t"
    assert run(["tunnel", "import", str(scan), "-o", str(out), "-q"]) == 2
    _one_error_line(capsys, "import", scan, problem)
    assert not out.exists()
    assert not (tmp_path / "meshes").exists() or not any((tmp_path / "meshes").iterdir())


def test_import_millimetres_read_as_metres(tmp_path, capsys):
    scan = write_pcd(tmp_path / "mm.pcd", tube_points() * 1000.0)
    out = tmp_path / "meshes" / "mm"
    assert run(["tunnel", "import", str(scan), "-o", str(out), "-q"]) == 2
    _one_error_line(capsys, "import", scan, "--units mm")
    assert not out.exists()


def test_import_not_a_tunnel(tmp_path, capsys):
    rng = np.random.default_rng(0)
    blob = rng.uniform([0, 0, 0], [30, 30, 10], size=(20000, 3))  # a box of noise
    scan = write_xyz(tmp_path / "noise.xyz", blob)
    out = tmp_path / "meshes" / "noise"
    assert run(["tunnel", "import", str(scan), "-o", str(out), "-q"]) == 2
    _one_error_line(capsys, "import", scan, "tunnel")
    assert not out.exists()
    assert not any((tmp_path / "meshes").iterdir())  # no temporary folder either


def test_import_in_millimetres(tmp_path, capsys):
    """A box drift scanned in millimetres, imported with --units mm."""
    scan = write_pcd(tmp_path / "box_mm.pcd", tube_points(length=30.0) * 1000.0)
    out = tmp_path / "meshes" / "box"
    code = run(["tunnel", "import", str(scan), "-o", str(out), "--units", "mm", "-q"])
    text = capsys.readouterr().out
    assert code in (0, 1)  # written; 1 would mean a figure failed (printed)
    assert (out / "tunnel.xml").is_file() and (out / "manifest.json").is_file()
    assert "fidelity: median" in text and "leaks:" in text
    import json

    m = json.loads((out / "manifest.json").read_text())
    assert m["frame"]["scale"] == 0.001 and m["params"]["load"]["units"] == "mm"
    assert m["route_graph"]["ends"] == 2 and m["route_graph"]["junctions"] == 0
    assert 28.0 < m["route_graph"]["length_m"] + 5.0 < 32.0
    # the same call again is served from the cache
    assert run(["tunnel", "import", str(scan), "-o", str(out), "--units", "mm", "-q"]) == code
    assert "(cached)" in capsys.readouterr().out


def test_bad_parameter(tmp_path, capsys):
    scan = write_xyz(tmp_path / "t.xyz", tube_points())
    assert run(["tunnel", "import", str(scan), "--set", "decompose.nope=1", "-q"]) == 2
    assert "unknown key" in capsys.readouterr().err


def test_synth(tmp_path, capsys):
    assert run(["tunnel", "synth", "spiral"]) == 2
    _one_error_line(capsys, "synth", "spiral", "unknown scene")


def test_info_and_render(tmp_path, capsys):
    result = ensure_synthetic_tunnel("intersection", import_params())
    assert run(["tunnel", "info", str(result.out_dir)]) == 0
    assert "fidelity: median" in capsys.readouterr().out
    assert run(["tunnel", "render", str(result.out_dir), "-o", str(tmp_path)]) == 0
    for png in ("top.png", "perspective.png", "inside.png"):
        data = (tmp_path / png).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
    assert run(["tunnel", "info", str(tmp_path)]) == 2
    _one_error_line(capsys, "info", tmp_path / "manifest.json", "no such file")


def test_parallel_imports_build_once(tmp_path):
    """Two processes importing the same scan into the same folder at once (parallel training
    runs that need one tunnel): one builds it, the other waits and is served the result."""
    import os
    import subprocess
    import sys

    scan = write_xyz(tmp_path / "t.xyz", tube_points(length=20.0))
    out = tmp_path / "meshes" / "t"
    cmd = [
        sys.executable,
        "-m",
        "lhd_mujoco.cli.main",
        "tunnel",
        "import",
        str(scan),
        "-o",
        str(out),
    ]
    env = {**os.environ, "LHD_CACHE_DIR": str(tmp_path / "cache")}
    procs = [
        subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
        for _ in range(2)
    ]
    outputs = [p.communicate(timeout=300) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], outputs
    assert sorted("(cached)" in o for o, _ in outputs) == [False, True]
    assert sorted(p.name for p in out.parent.iterdir()) == ["t"]  # no temporary folder left


def test_import_checks_the_named_machine_classes(tmp_path, capsys):
    """``--machine`` picks the classes whose clearance is checked, the first heading the
    summary; an unknown class is one line and exit 2, before anything is read."""
    import json

    scan = write_xyz(tmp_path / "box.xyz", tube_points(length=30.0))
    out = tmp_path / "meshes" / "box"
    argv = ["tunnel", "import", str(scan), "-o", str(out), "-q", "--machine", "lhd_3t"]
    assert run([*argv, "--machine", "lhd_18t"]) in (0, 1)
    clearance = json.loads((out / "manifest.json").read_text())["quality"]["clearance"]
    assert list(clearance["vehicles"]) == ["lhd_3t", "lhd_18t"]
    text = capsys.readouterr().out
    assert text.index("clearance (lhd_3t") < text.index("clearance (lhd_18t")
    assert run(["tunnel", "import", str(scan), "-o", str(tmp_path / "x"), "--machine", "big"]) == 2
    assert "unknown machine 'big'" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()
