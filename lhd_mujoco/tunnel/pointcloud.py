"""Reading, validating and cleaning a scan: PLY, PCD, XYZ/PTS/TXT and LAS/LAZ point clouds.

Every problem with the input raises :class:`TunnelImportError` naming the file: a missing or
empty file, an unsupported or unreadable format, non-finite coordinates, too few points,
implausible extents (such as millimetres read as metres). open3d's own readers never raise (a
bad file gives an empty cloud), so each format is checked here before and after reading.

All coordinates returned are float64 metres in the tunnel's world frame (z up).
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np
from scipy import sparse
from scipy.sparse import csgraph
from scipy.spatial import cKDTree

from lhd_mujoco.tunnel.errors import TunnelImportError
from lhd_mujoco.tunnel.params import UNIT_SCALES, UP_AXES, CleanParams, LoadParams

#: File suffixes read, and the reader of each.
FORMATS: dict[str, str] = {
    ".ply": "ply",
    ".pcd": "pcd",
    ".xyz": "text",
    ".pts": "text",
    ".txt": "text",
    ".las": "las",
    ".laz": "las",
}


@dataclasses.dataclass
class Scan:
    """A scan as read: finite points in metres in the world frame."""

    path: Path
    points: np.ndarray
    """(N, 3) float64 [m]: ``scale * file coordinates + offset``."""
    intensity: np.ndarray | None
    """(N,) float32 intensity when the file has one."""
    format: str
    n_read: int
    """Points in the file."""
    n_nonfinite: int
    """Points dropped because a coordinate was NaN or infinite."""
    scale: float
    """File units to metres."""
    offset: np.ndarray
    """(3,) [m] added after scaling (non-zero only for far-from-origin scans)."""


def read_scan(path: str | Path, params: LoadParams | None = None) -> Scan:
    """Read and validate a scan file.

    Raises :class:`TunnelImportError` on any problem with the file or its contents.
    """
    params = params or LoadParams()
    path = Path(path)
    if not path.exists():
        raise TunnelImportError(path, "no such file")
    if path.is_dir():
        raise TunnelImportError(path, "is a directory, not a scan file")
    suffix = path.suffix.lower()
    if suffix not in FORMATS:
        supported = ", ".join(sorted(FORMATS))
        raise TunnelImportError(
            path, f"unsupported format {suffix or '(no suffix)'!r} (supported: {supported})"
        )
    if path.stat().st_size == 0:
        raise TunnelImportError(path, "file is empty")
    if params.units not in UNIT_SCALES:
        raise TunnelImportError(path, f"unknown units {params.units!r}")
    kind = FORMATS[suffix]
    reader = {"ply": _read_ply, "pcd": _read_pcd, "text": _read_text, "las": _read_las}[kind]
    xyz, intensity = reader(path)
    xyz = np.asarray(xyz, dtype=np.float64).reshape(-1, 3)
    n_read = len(xyz)
    if n_read == 0:
        raise TunnelImportError(path, "contains no points")

    finite = np.isfinite(xyz).all(axis=1)
    n_bad = int(n_read - finite.sum())
    if n_bad:
        share = n_bad / n_read
        if share > params.max_nonfinite_fraction or n_bad == n_read:
            raise TunnelImportError(
                path,
                f"{n_bad} of {n_read} points ({100 * share:.1f}%) have non-finite coordinates "
                f"(NaN or infinite; at most {100 * params.max_nonfinite_fraction:g}% are dropped)",
            )
        xyz = xyz[finite]
        if intensity is not None:
            intensity = intensity[finite]
    if len(xyz) < params.min_points:
        raise TunnelImportError(
            path, f"only {len(xyz)} points; a tunnel scan needs at least {params.min_points}"
        )

    scale = UNIT_SCALES[params.units]
    if params.up_axis not in UP_AXES:
        raise TunnelImportError(path, f"unknown up axis {params.up_axis!r} (use x, y or z)")
    xyz = xyz[:, list(UP_AXES[params.up_axis])] * scale
    _check_extent(path, xyz, params)
    offset = np.zeros(3)
    if np.abs(xyz).max() > params.recenter_beyond:
        lo, hi = np.percentile(xyz, [1, 99], axis=0)
        offset = -np.round((lo + hi) / 2.0)
        offset[2] = -np.round(lo[2])
        xyz = xyz + offset
    if intensity is not None:
        intensity = np.asarray(intensity, dtype=np.float32).reshape(-1)
        if len(intensity) != len(xyz) or not np.isfinite(intensity).all():
            intensity = None
    return Scan(path, xyz, intensity, kind, n_read, n_bad, scale, offset)


def _check_extent(path: Path, xyz: np.ndarray, params: LoadParams) -> None:
    lo, hi = np.percentile(xyz, [0.1, 99.9], axis=0)
    ext = hi - lo
    text = " x ".join(f"{e:.4g}" for e in ext) + " m"
    hint = " (are the coordinates millimetres? use --units mm)" if params.units == "m" else ""
    if ext.max() > params.max_extent:
        raise TunnelImportError(
            path,
            f"implausible extent {text} for a tunnel scan (more than {params.max_extent:g} m)"
            + hint,
        )
    if ext[2] > params.max_vertical_extent:
        raise TunnelImportError(
            path,
            f"implausible extent {text} for a tunnel scan (more than "
            f"{params.max_vertical_extent:g} m high)" + hint,
        )
    if max(ext[0], ext[1]) < params.min_extent or ext[2] < 0.5:
        raise TunnelImportError(
            path,
            f"implausible extent {text} for a tunnel scan (too small: wrong --units?)",
        )


# --- readers: each returns (xyz (N,3), intensity (N,) or None) ------------------------------


def _header_lines(path: Path, terminator: re.Pattern[str], limit: int = 200) -> list[str]:
    lines: list[str] = []
    with path.open("rb") as f:
        for _ in range(limit):
            raw = f.readline()
            if not raw:
                break
            line = raw.decode("latin-1").strip()
            lines.append(line)
            if terminator.match(line):
                return lines
    raise TunnelImportError(path, "no complete header found: not a valid file of this format")


def _read_pcd(path: Path) -> tuple[np.ndarray, np.ndarray | None]:
    lines = _header_lines(path, re.compile(r"^DATA\s", re.IGNORECASE))
    fields: list[str] = []
    sizes: list[int] = []
    counts: list[int] = []
    points = -1
    data = ""
    for line in lines:
        key, _, rest = line.partition(" ")
        key = key.upper()
        if key == "FIELDS":
            fields = rest.split()
        elif key in ("SIZE", "COUNT"):
            try:
                (sizes if key == "SIZE" else counts).extend(int(v) for v in rest.split())
            except ValueError:
                raise TunnelImportError(path, f"bad PCD header line {line!r}") from None
        elif key == "POINTS":
            try:
                points = int(rest.split()[0])
            except (ValueError, IndexError):
                raise TunnelImportError(path, f"bad PCD header line {line!r}") from None
        elif key == "DATA":
            data = rest.strip().lower()
    if not {"x", "y", "z"} <= set(fields):
        raise TunnelImportError(path, f"PCD file has no x y z fields (fields: {' '.join(fields)})")
    if data not in ("ascii", "binary", "binary_compressed"):
        raise TunnelImportError(path, f"unsupported PCD DATA type {data!r}")
    if points == 0:
        raise TunnelImportError(path, "contains no points (POINTS 0)")
    # open3d pads a truncated file with zeros: check the data's length first
    header_bytes = sum(len(line) + 1 for line in lines)
    body = path.stat().st_size - header_bytes
    if data == "binary" and sizes:
        record = sum(sz * (counts[i] if i < len(counts) else 1) for i, sz in enumerate(sizes))
        if body < record * points:
            raise TunnelImportError(
                path, f"header promises {points} points but the file holds {body // record}"
            )
    elif data == "ascii":
        with path.open("rb") as f:
            f.seek(header_bytes)
            rows = sum(1 for row in f if row.strip())
        if rows < points:
            raise TunnelImportError(
                path, f"header promises {points} points but the file holds {rows} (truncated?)"
            )
    return _read_open3d(path, expected=points)


def _read_ply(path: Path) -> tuple[np.ndarray, np.ndarray | None]:
    with path.open("rb") as f:
        if f.readline().strip() != b"ply":
            raise TunnelImportError(path, "not a PLY file (no 'ply' magic line)")
    lines = _header_lines(path, re.compile(r"^end_header$"))
    vertices = -1
    props: list[str] = []
    element = ""
    for line in lines:
        parts = line.split()
        if parts[:1] == ["element"] and len(parts) >= 3:
            element = parts[1]
            if element == "vertex":
                try:
                    vertices = int(parts[2])
                except ValueError:
                    raise TunnelImportError(path, f"bad PLY header line {line!r}") from None
        elif parts[:1] == ["property"] and element == "vertex":
            props.append(parts[-1])
    if vertices < 0 or not {"x", "y", "z"} <= set(props):
        raise TunnelImportError(path, "PLY file has no vertex element with x, y, z")
    if vertices == 0:
        raise TunnelImportError(path, "contains no points (0 vertices)")
    return _read_open3d(path, expected=vertices)


def _read_open3d(path: Path, expected: int) -> tuple[np.ndarray, np.ndarray | None]:
    import open3d as o3d

    cloud = o3d.t.io.read_point_cloud(str(path))
    if "positions" not in cloud.point or len(cloud.point.positions) == 0:
        raise TunnelImportError(path, "could not be parsed (corrupt or truncated file)")
    xyz = cloud.point.positions.numpy().astype(np.float64)
    if len(xyz) != expected:
        raise TunnelImportError(
            path, f"header promises {expected} points but {len(xyz)} were read (truncated?)"
        )
    intensity = None
    for name in ("intensity", "scalar_intensity", "scalar_Intensity", "reflectance"):
        if name in cloud.point:
            intensity = cloud.point[name].numpy().reshape(-1).astype(np.float32)
            break
    return xyz, intensity


def _read_text(path: Path) -> tuple[np.ndarray, np.ndarray | None]:
    """XYZ / PTS / TXT: one point a line, ``x y z [intensity ...]``, separated by spaces,
    tabs, commas or semicolons; ``#``/``//`` comments; PTS's leading point count is skipped."""
    try:
        text = path.read_text(encoding="utf-8", errors="strict")
    except UnicodeDecodeError:
        raise TunnelImportError(path, "not a text point file (binary content)") from None
    rows = [
        (i + 1, _SEPARATORS.sub(" ", ln).strip())
        for i, ln in enumerate(text.splitlines())
        if ln.strip() and not ln.lstrip().startswith(("#", "//", "%"))
    ]
    if rows and rows[0][1].isdigit():
        rows = rows[1:]  # PTS header: the number of points
    if not rows:
        raise TunnelImportError(path, "contains no points")
    ncol = len(rows[0][1].split())
    if ncol < 3:
        raise TunnelImportError(
            path, f"line {rows[0][0]}: expected at least 3 columns (x y z), found {ncol}"
        )
    try:
        values = np.array(" ".join(r for _, r in rows).split(), dtype=np.float64)
    except ValueError:
        lineno, row = next((n, r) for n, r in rows if not _parses(r))
        raise TunnelImportError(path, f"line {lineno} is not numbers: {row[:60]!r}") from None
    if values.size != ncol * len(rows):
        lineno, row = next((n, r) for n, r in rows if len(r.split()) != ncol)
        raise TunnelImportError(
            path, f"line {lineno} has {len(row.split())} columns where the first has {ncol}"
        )
    table = values.reshape(-1, ncol)
    intensity = table[:, 3].astype(np.float32) if ncol >= 4 else None
    return table[:, :3], intensity


_SEPARATORS = re.compile(r"[,;\t]")


def _parses(row: str) -> bool:
    try:
        [float(v) for v in row.split()]
    except ValueError:
        return False
    return True


def _read_las(path: Path) -> tuple[np.ndarray, np.ndarray | None]:
    import laspy

    try:
        las = laspy.read(str(path))
    except Exception as e:  # laspy raises several types for bad files
        raise TunnelImportError(path, f"not a readable LAS/LAZ file ({e})") from None
    xyz = np.column_stack([np.asarray(las.x), np.asarray(las.y), np.asarray(las.z)])
    intensity = None
    if "intensity" in las.point_format.dimension_names:
        intensity = np.asarray(las.intensity, dtype=np.float32)
    return xyz, intensity


# --- cleaning ------------------------------------------------------------------------------


@dataclasses.dataclass
class CleanReport:
    """How many points each cleaning stage removed."""

    n_in: int
    n_stray: int
    """In clusters too small to be part of the drift (far SLAM strays, dust, ghosts)."""
    n_outlier: int
    """Local outliers (isolated points)."""
    n_out: int

    def to_dict(self) -> dict[str, int]:
        return dataclasses.asdict(self)


def clean(points: np.ndarray, params: CleanParams) -> tuple[np.ndarray, CleanReport]:
    """Drop stray clusters and statistical outliers. Returns the kept mask and a report."""
    n = len(points)
    label, sizes = clusters(points, params.cluster_voxel)
    main = sizes[label] >= params.min_cluster_fraction * sizes.max()
    idx = np.flatnonzero(main)
    inlier = _local_inliers(points[idx], params.outlier_neighbors, params.outlier_ratio)
    keep = np.zeros(n, dtype=bool)
    keep[idx[inlier]] = True
    report = CleanReport(
        n_in=n,
        n_stray=int(n - main.sum()),
        n_outlier=int((~inlier).sum()),
        n_out=int(keep.sum()),
    )
    return keep, report


def _cell_keys(cells: np.ndarray) -> np.ndarray:
    c = np.clip(cells, -(2**20) + 1, 2**20 - 2) + 2**20
    return (c[:, 0] << 42) | (c[:, 1] << 21) | c[:, 2]


def clusters(
    points: np.ndarray, cell: float, connectivity: int = 26
) -> tuple[np.ndarray, np.ndarray]:
    """Connected clusters of points: occupied cells of ``cell`` [m] that share a face
    (``connectivity=6``) or a face, edge or corner (26). Returns the cluster label of each
    point and the number of points of each cluster."""
    cells = np.floor(points / cell).astype(np.int64)
    keys = _cell_keys(cells)
    ukeys, inverse, counts = np.unique(keys, return_inverse=True, return_counts=True)
    ucells = np.empty((len(ukeys), 3), dtype=np.int64)
    ucells[inverse] = cells
    rows, cols = [], []
    for off in ((i, j, k) for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1)):
        if off <= (0, 0, 0) or (connectivity == 6 and sum(map(abs, off)) != 1):
            continue  # each pair once
        nk = _cell_keys(ucells + np.array(off))
        pos = np.minimum(np.searchsorted(ukeys, nk), len(ukeys) - 1)
        hit = ukeys[pos] == nk
        rows.append(np.flatnonzero(hit))
        cols.append(pos[hit])
    r, c = np.concatenate(rows), np.concatenate(cols)
    graph = sparse.coo_matrix((np.ones(len(r), dtype=np.int8), (r, c)), shape=(len(ukeys),) * 2)
    n_comp, label = csgraph.connected_components(graph, directed=False)
    sizes = np.bincount(label, weights=counts, minlength=n_comp)
    return label[inverse], sizes


def _local_inliers(points: np.ndarray, k: int, ratio: float) -> np.ndarray:
    """Points whose mean neighbour distance is within ``ratio`` times the median of their
    neighbours' mean neighbour distances."""
    if len(points) <= k + 1:
        return np.ones(len(points), dtype=bool)
    dist, nb = cKDTree(points).query(points, k=k + 1, workers=-1)
    mean = dist[:, 1:].mean(axis=1)
    local = np.median(mean[nb[:, 1:]], axis=1)
    return mean <= ratio * np.maximum(local, 1e-6)


def surface_variation(points: np.ndarray, sample: int = 2000, k: int = 16) -> float:
    """Median over a sample of points of the smallest share of their neighbourhood's variance
    (lambda_min / sum of lambda): about 0.01-0.04 for points on surfaces (a laser scan), about
    0.2 or more for points scattered in space."""
    rng = np.random.default_rng(0)
    idx = rng.choice(len(points), min(sample, len(points)), replace=False)
    _, nb = cKDTree(points).query(points[idx], k=min(k, len(points)), workers=-1)
    q = points[nb] - points[nb].mean(axis=1, keepdims=True)
    ev = np.linalg.eigvalsh(np.einsum("nki,nkj->nij", q, q))
    return float(np.median(ev[:, 0] / np.maximum(ev.sum(axis=1), 1e-12)))


def check_surfaces(path: Path | str, points: np.ndarray, limit: float) -> float:
    """Raise :class:`TunnelImportError` unless the points lie on surfaces (see
    :func:`surface_variation`); returns the figure."""
    value = surface_variation(points)
    if value > limit:
        raise TunnelImportError(
            path,
            f"the points do not lie on surfaces (local scatter {value:.2f}, a scan gives "
            f"under {limit:g}): not a laser scan of a tunnel",
        )
    return value


def downsample(points: np.ndarray, voxel: float, *extra: np.ndarray) -> tuple[np.ndarray, ...]:
    """One point per occupied ``voxel`` cell, the mean of its points (deterministic: sorted by
    cell). ``extra`` per-point arrays are averaged alike."""
    cells = np.floor(points / voxel).astype(np.int64)
    _, inverse, counts = np.unique(_cell_keys(cells), return_inverse=True, return_counts=True)
    out = []
    for arr in (points, *extra):
        a = np.asarray(arr, dtype=np.float64)
        a2 = a.reshape(len(a), -1)
        acc = np.column_stack(
            [
                np.bincount(inverse, weights=a2[:, j], minlength=len(counts))
                for j in range(a2.shape[1])
            ]
        )
        acc /= counts[:, None]
        out.append(acc.reshape((len(counts), *a.shape[1:])))
    return tuple(out)


def estimate_normals(points: np.ndarray, radius: float, max_nn: int) -> np.ndarray:
    """Unoriented unit normals (N, 3) from the local point distribution (open3d, PCA)."""
    import open3d as o3d

    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    cloud.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=radius, max_nn=max_nn))
    normals = np.asarray(cloud.normals).copy()
    bad = ~np.isfinite(normals).all(axis=1) | (np.linalg.norm(normals, axis=1) < 0.5)
    normals[bad] = (0.0, 0.0, 1.0)
    return normals
