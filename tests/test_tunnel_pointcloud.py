"""Reading scans in every format, and every way a scan can be bad."""

from __future__ import annotations

import numpy as np
import pytest
from tunnel_fixtures import tube_points, write_las, write_pcd, write_xyz

from lhd_mujoco.tunnel import pointcloud
from lhd_mujoco.tunnel.errors import TunnelImportError
from lhd_mujoco.tunnel.params import CleanParams, LoadParams
from lhd_mujoco.tunnel.synth import write_ply


@pytest.fixture(scope="module")
def tube() -> np.ndarray:
    return tube_points()


def _same_cloud(a: np.ndarray, b: np.ndarray, tol: float) -> None:
    assert a.shape == b.shape
    np.testing.assert_allclose(np.sort(a, axis=0), np.sort(b, axis=0), atol=tol)


def test_reads_ply_with_intensity(tmp_path, tube):
    inten = np.linspace(0, 255, len(tube), dtype=np.float32)
    path = tmp_path / "scan.ply"
    write_ply(path, tube.astype(np.float32), inten, "test")
    scan = pointcloud.read_scan(path)
    assert scan.format == "ply"
    _same_cloud(scan.points, tube, 1e-5)
    assert scan.intensity is not None
    np.testing.assert_allclose(scan.intensity, inten)


@pytest.mark.parametrize("binary", [True, False])
def test_reads_pcd(tmp_path, tube, binary):
    path = write_pcd(tmp_path / "scan.pcd", tube, binary=binary)
    scan = pointcloud.read_scan(path)
    assert scan.format == "pcd"
    _same_cloud(scan.points, tube, 1e-4)


def test_reads_xyz_and_pts_with_count_header(tmp_path, tube):
    xyz = pointcloud.read_scan(write_xyz(tmp_path / "scan.xyz", tube))
    _same_cloud(xyz.points, tube, 1e-4)
    inten = np.arange(len(tube)) % 200
    pts = pointcloud.read_scan(
        write_xyz(tmp_path / "scan.pts", tube, inten, header=f"{len(tube)}\n")
    )
    _same_cloud(pts.points, tube, 1e-4)
    np.testing.assert_allclose(pts.intensity, inten)


def test_reads_comma_separated_txt(tmp_path, tube):
    path = tmp_path / "scan.txt"
    path.write_text("# x,y,z\n" + "\n".join(f"{x:.4f},{y:.4f},{z:.4f}" for x, y, z in tube))
    _same_cloud(pointcloud.read_scan(path).points, tube, 1e-3)


@pytest.mark.parametrize("suffix", [".las", ".laz"])
def test_reads_las_and_laz(tmp_path, tube, suffix):
    inten = (np.arange(len(tube)) % 1000).astype(np.float32)
    scan = pointcloud.read_scan(write_las(tmp_path / f"scan{suffix}", tube, inten))
    assert scan.format == "las"
    _same_cloud(scan.points, tube, 2e-3)  # LAS stores millimetre integers
    np.testing.assert_allclose(np.sort(scan.intensity), np.sort(inten))


def test_millimetres_with_units(tmp_path, tube):
    path = write_pcd(tmp_path / "mm.pcd", tube * 1000.0)
    with pytest.raises(TunnelImportError, match="millimetres"):
        pointcloud.read_scan(path)  # read as metres: kilometres of tunnel
    scan = pointcloud.read_scan(path, LoadParams(units="mm"))
    _same_cloud(scan.points, tube, 1e-3)


def test_far_coordinates_are_recentred_and_recorded(tmp_path, tube):
    utm = tube + np.array([500000.0, 4100000.0, 1200.0])
    scan = pointcloud.read_scan(write_xyz(tmp_path / "utm.xyz", utm))
    assert np.abs(scan.points).max() < 100.0
    np.testing.assert_allclose(scan.points - scan.offset, utm, atol=1e-4)


@pytest.mark.parametrize(
    ("name", "content", "problem"),
    [
        ("empty.ply", b"", "file is empty"),
        ("scan.obj", b"v 0 0 0\n", "unsupported format '.obj'"),
        ("noext", b"1 2 3\n", "unsupported format"),
        ("bad.ply", b"this is not a ply file\n" * 5, "not a PLY file"),
        ("bad.pcd", b"# garbage\n" * 300, "no complete header"),
        ("bad.las", b"LASF but not really" * 10, "not a readable LAS/LAZ file"),
        ("bad.xyz", b"1 2 3\n4 5 six\n", "line 2 is not numbers"),
        ("ragged.xyz", b"1 2 3\n4 5 6 7\n", "line 2 has 4 columns"),
        ("two.xyz", b"1 2\n3 4\n", "at least 3 columns"),
    ],
)
def test_bad_files_name_file_and_problem(tmp_path, name, content, problem):
    path = tmp_path / name
    path.write_bytes(content)
    with pytest.raises(TunnelImportError, match=problem) as err:
        pointcloud.read_scan(path)
    assert err.value.path == path
    assert str(err.value).startswith(f"{path}: ")
    assert "\n" not in str(err.value)


def test_missing_file_and_directory(tmp_path):
    with pytest.raises(TunnelImportError, match="no such file"):
        pointcloud.read_scan(tmp_path / "nope.ply")
    with pytest.raises(TunnelImportError, match="is a directory"):
        pointcloud.read_scan(tmp_path)


def test_truncated_pcd(tmp_path, tube):
    path = write_pcd(tmp_path / "cut.pcd", tube, binary=False)
    text = path.read_text().splitlines()
    path.write_text("\n".join(text[: len(text) // 2]) + "\n")
    with pytest.raises(TunnelImportError, match="header promises"):
        pointcloud.read_scan(path)


def test_non_finite_values(tmp_path, tube):
    few = tube.copy()
    few[:10] = np.nan  # a handful: dropped and counted
    scan = pointcloud.read_scan(write_xyz(tmp_path / "few.xyz", few))
    assert scan.n_nonfinite == 10
    assert len(scan.points) == len(tube) - 10
    many = tube.copy()
    many[: len(tube) // 2, 1] = np.inf
    with pytest.raises(TunnelImportError, match="non-finite coordinates"):
        pointcloud.read_scan(write_xyz(tmp_path / "many.xyz", many))


def test_too_few_points(tmp_path, tube):
    with pytest.raises(TunnelImportError, match="only 500 points"):
        pointcloud.read_scan(write_xyz(tmp_path / "few.xyz", tube[:500]))


def test_tiny_extent(tmp_path, tube):
    with pytest.raises(TunnelImportError, match="too small"):
        pointcloud.read_scan(write_xyz(tmp_path / "km.xyz", tube / 1000.0))


def test_clean_removes_strays_and_isolated_points(tube):
    rng = np.random.default_rng(1)
    strays = rng.normal(size=(40, 3)) * 0.5 + np.array([10.0, 80.0, 2.0])  # far SLAM cluster
    lone = np.array([[10.0, 0.0, 2.2], [5.0, 1.0, 1.9]])  # lone points in the open space
    pts = np.concatenate([tube, strays, lone])
    keep, report = pointcloud.clean(pts, CleanParams())
    assert not keep[len(tube) : len(tube) + 40].any()
    assert not keep[-2:].any()
    assert keep[: len(tube)].mean() > 0.995  # the drift itself stays
    assert report.n_stray >= 40
    assert report.n_out == int(keep.sum())


def test_downsample_is_deterministic_and_averages(tube):
    a = pointcloud.downsample(tube, 0.3)[0]
    b = pointcloud.downsample(tube[::-1].copy(), 0.3)[0]
    np.testing.assert_allclose(a, b, atol=1e-9)  # order of the input does not matter
    cells = np.unique(np.floor(tube / 0.3), axis=0)
    assert len(a) == len(cells)
