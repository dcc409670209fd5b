"""The tunnel import, end to end: a scan file in, ``meshes/<id>/`` out.

Steps (each timed, with its peak memory, in the manifest): load -> clean (strays, outliers,
downsample, normals) -> floor (find, flatten, footprint) -> surface (open space, signed
distance, isosurface) -> topology (route graph) -> decompose (convex rock hulls) -> mjcf ->
quality. The output is written into a temporary folder beside the target and renamed into
place at the end, so a failed import leaves no partial ``meshes/<id>/``. The same scan bytes,
parameters and package version reuse the existing output (the cache key is in the manifest).
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import os
import re
import shutil
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from lhd_mujoco import __version__, paths
from lhd_mujoco.tunnel import decompose as _decompose
from lhd_mujoco.tunnel import floor as _floor
from lhd_mujoco.tunnel import mesh as _mesh
from lhd_mujoco.tunnel import mjcf as _mjcf
from lhd_mujoco.tunnel import pointcloud as _pc
from lhd_mujoco.tunnel import quality as _quality
from lhd_mujoco.tunnel import synth as _synth
from lhd_mujoco.tunnel import topology as _topology
from lhd_mujoco.tunnel.errors import TunnelImportError
from lhd_mujoco.tunnel.params import ImportParams

MANIFEST_FORMAT = "lhd_mujoco.tunnel_manifest"
MANIFEST_VERSION = 1
#: Bump when the import's output for the same input and parameters changes.
PIPELINE_VERSION = 7


@dataclasses.dataclass
class ImportResult:
    """Where an imported tunnel is and what its manifest says."""

    out_dir: Path
    tunnel_xml: Path
    route_json: Path
    manifest: dict[str, Any]
    cached: bool

    @property
    def graph(self) -> _topology.RouteGraph:
        """The route graph (read from ``route.json``)."""
        return _topology.RouteGraph.load(self.route_json)

    @property
    def quality_passed(self) -> bool:
        """Whether fidelity, leaks and clearance all met their thresholds."""
        q = self.manifest.get("quality", {})
        return all(q.get(k, {}).get("pass", False) for k in ("fidelity", "leaks", "clearance"))


# --- step timing and memory ------------------------------------------------------------------


class _Steps:
    """Times each step and samples the peak resident memory (this process and children)."""

    def __init__(self, progress: bool, label: str) -> None:
        self.rows: list[dict[str, Any]] = []
        self.progress = progress
        self.label = label

    @staticmethod
    def _rss() -> int:
        import psutil

        p = psutil.Process()
        total = p.memory_info().rss
        for c in p.children(recursive=True):
            with contextlib.suppress(psutil.Error):
                total += c.memory_info().rss
        return total

    @contextlib.contextmanager
    def step(self, name: str) -> Iterator[dict[str, Any]]:
        info: dict[str, Any] = {}
        peak = [self._rss()]
        stop = threading.Event()

        def sample() -> None:
            while not stop.wait(0.02):
                peak[0] = max(peak[0], self._rss())

        thread = threading.Thread(target=sample, daemon=True)
        thread.start()
        t0 = time.perf_counter()
        try:
            yield info
        finally:
            dt = time.perf_counter() - t0
            stop.set()
            thread.join()
            peak[0] = max(peak[0], self._rss())
            row = {"step": name, "seconds": round(dt, 3), "peak_rss_mb": round(peak[0] / 2**20, 1)}
            row.update(info)
            self.rows.append(row)
            if self.progress:
                extra = "".join(f", {k} {v}" for k, v in info.items())
                print(
                    f"[{self.label}] {name}: {dt:.2f} s, peak {row['peak_rss_mb']:.0f} MB{extra}",
                    file=sys.stderr,
                    flush=True,
                )


# --- helpers ---------------------------------------------------------------------------------


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _versions() -> dict[str, str]:
    import importlib.metadata as md

    out = {"lhd_mujoco": __version__, "python": sys.version.split()[0]}
    for pkg in ("mujoco", "open3d", "coacd", "numpy", "scipy", "networkx"):
        try:
            out[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            out[pkg] = "missing"
    return out


def tunnel_id_for(scan: str | Path) -> str:
    """A tunnel id from a scan's file name: its stem, with unsafe characters replaced."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", Path(scan).stem).strip("._") or "tunnel"


def cache_key(source_sha256: str, params: ImportParams) -> str:
    """The key under which an import is reused: scan bytes, parameters, package version."""
    text = f"{source_sha256}|{params.digest()}|{__version__}|pipeline-v{PIPELINE_VERSION}"
    return hashlib.sha256(text.encode()).hexdigest()


def _cached(out_dir: Path, key: str) -> dict[str, Any] | None:
    manifest = out_dir / "manifest.json"
    if not manifest.is_file():
        return None
    try:
        data = json.loads(manifest.read_text())
    except (OSError, json.JSONDecodeError):
        return None
    if data.get("cache_key") != key:
        return None
    files = data.get("files", {}).get("all", [])
    if not files or not all((out_dir / f).is_file() for f in files):
        return None
    return data


def _result(out_dir: Path, manifest: dict[str, Any], cached: bool) -> ImportResult:
    return ImportResult(out_dir, out_dir / "tunnel.xml", out_dir / "route.json", manifest, cached)


# --- the import ------------------------------------------------------------------------------


def import_tunnel(
    scan_path: str | Path,
    out_dir: str | Path | None = None,
    params: ImportParams | None = None,
    progress: bool = True,
    force: bool = False,
    strict: bool = False,
) -> ImportResult:
    """Import a scan into ``out_dir`` (default ``meshes/<scan stem>/``).

    Raises :class:`TunnelImportError` for bad input (and, if ``strict``, for quality figures
    past their thresholds); nothing is left behind then. With the same scan bytes, parameters
    and package version an existing output is reused (``cached``) unless ``force``.
    ``progress`` prints one line per step (time, peak memory) to stderr.
    """
    scan = Path(scan_path)
    params = (params or ImportParams()).check()
    out = Path(out_dir) if out_dir is not None else paths.MESHES_DIR / tunnel_id_for(scan)
    tunnel_id = tunnel_id_for(out)
    if not scan.is_file():
        _pc.read_scan(scan, params.load)  # raises the right error (missing, directory)
    source_sha = _sha256(scan)
    key = cache_key(source_sha, params)
    with _exclusive(out):  # parallel runs that need the same tunnel build it once
        if not force:
            hit = _cached(out, key)
            if hit is not None and not (strict and not _result(out, hit, True).quality_passed):
                if progress:
                    print(f"[tunnel {tunnel_id}] up to date (cached): {out}", file=sys.stderr)
                return _result(out, hit, cached=True)

        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = out.parent / f".{out.name}.tmp-{os.getpid()}-{time.time_ns() % 10**9}"
        try:
            tmp.mkdir()
            manifest = _run(scan, tmp, tunnel_id, params, progress, source_sha, key)
            if strict:
                q = manifest["quality"]
                failed = [k for k in ("fidelity", "leaks", "clearance") if not q[k]["pass"]]
                if failed:
                    raise TunnelImportError(
                        scan, f"quality below its thresholds: {', '.join(failed)}"
                    )
            _install(tmp, out)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        return _result(out, manifest, cached=False)


@contextlib.contextmanager
def _exclusive(target: Path) -> Iterator[None]:
    """Hold an inter-process lock on ``target`` (a file under ``paths.CACHE_DIR/locks``, so
    nothing appears beside the output); a no-op where ``fcntl`` is missing."""
    try:
        import fcntl
    except ImportError:  # not POSIX
        yield
        return
    locks = paths.CACHE_DIR / "locks"
    locks.mkdir(parents=True, exist_ok=True)
    name = hashlib.sha1(str(target.resolve()).encode()).hexdigest()[:16]
    with open(locks / f"{name}.lock", "a") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def _install(tmp: Path, out: Path) -> None:
    """Move the finished ``tmp`` folder to ``out`` (replacing an older import)."""
    old = None
    if out.exists():
        old = out.parent / f".{out.name}.old-{os.getpid()}-{time.time_ns() % 10**9}"
        out.rename(old)
    try:
        tmp.rename(out)
    except OSError:
        if old is not None and not out.exists():
            old.rename(out)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def _run(
    scan: Path,
    out: Path,
    tunnel_id: str,
    params: ImportParams,
    progress: bool,
    source_sha: str,
    key: str,
) -> dict[str, Any]:
    steps = _Steps(progress, f"tunnel {tunnel_id}")
    t_start = time.perf_counter()
    path = str(scan)

    with steps.step("load") as info:
        sc = _pc.read_scan(scan, params.load)
        info["points"] = len(sc.points)
    with steps.step("clean") as info:
        keep, clean_report = _pc.clean(sc.points, params.clean)
        (pts,) = _pc.downsample(sc.points[keep], params.clean.voxel)
        scatter = _pc.check_surfaces(scan, pts, params.clean.max_surface_variation)
        info["scatter"] = round(scatter, 3)
        normals = _pc.estimate_normals(pts, params.clean.normal_radius, params.clean.normal_max_nn)
        info["points"] = len(pts)
    with steps.step("floor") as info:
        try:
            floor = _floor.estimate_floor(pts, normals, params.floor, path)
        except TunnelImportError as err:
            if "--units" in err.problem:
                raise
            hint = _floor.up_axis_hint(pts, normals, params.floor, params.load.up_axis)
            raise TunnelImportError(err.path, f"{err.problem}; {hint}") from None
        flat, flat_counts = _floor.flatten(pts, floor, params.floor)
        flat_normals = _pc.estimate_normals(
            flat, params.clean.normal_radius, params.clean.normal_max_nn
        )
        info["footprint_m2"] = round(floor.area, 1)
        clutter = _floor.standing_clutter(pts, floor, params.floor)
        traces = _floor.transients(pts, floor)
        info["clutter_left"] = len(clutter)
    with steps.step("surface") as info:
        volume, flat_normals = _mesh.build_volume(flat, flat_normals, floor, params.surface, path)
        field = _mesh.smoothed_field(volume, params.surface.fill, params.surface.inset)
        radar = _mesh.extract_surface(volume, params.surface, field=field, path=path)
        info["triangles"] = len(radar.triangles)
    with steps.step("topology") as info:
        tp = params.topology
        skeleton = _topology.extract_skeleton(
            _topology.route_mask(floor.domain, floor.raster.cell, tp.min_width),
            floor.raster,
            tp.opening,
            tp.min_branch_length,
            tp.merge_junctions,
            tp.smooth,
            tp.spacing,
            path,
            end_clearance=tp.end_clearance,
        )
        widths = _WidthGauge(radar, tp.width_height)
        graph = _topology.build_graph(
            skeleton, floor.height_at, widths, lambda xy, d: _is_capped(floor, xy, d)
        )
        info["nodes"] = len(graph.nodes)
    with steps.step("decompose") as info:
        dec = _decompose.decompose(
            radar,
            floor,
            volume,
            skeleton.all_lines,
            params.decompose,
            route_lines=[e.polyline for e in graph.edges.values()],
            progress=progress,
        )
        info["hulls"] = len(dec.hulls)
        info["cached"] = dec.cached
    with steps.step("mjcf"):
        written = _mjcf.write_tunnel(out, tunnel_id, radar, dec.hulls, floor, params.mjcf)
        graph.save(out / "route.json")
        graph = _topology.RouteGraph.load(out / "route.json")  # figures from the files as read
    with steps.step("quality") as info:
        figures = _quality.fidelity_and_leaks(out / "tunnel.xml", graph, params.quality)
        figures["clearance"] = _quality.clearance(
            out / "tunnel.xml", graph, floor.height_at, params.quality
        )
        _quality._CASTER[0] = None  # the shared ray caster's scenes are freed
        real = flat[: len(flat) - flat_counts["floor_points_added"]]  # not the new floor
        figures["surface_to_scan"] = _surface_to_scan(radar, real, floor)
        info["passed"] = all(figures[k]["pass"] for k in ("fidelity", "leaks", "clearance"))

    files = sorted(str(p.relative_to(out)) for p in out.rglob("*") if p.is_file())
    manifest: dict[str, Any] = {
        "format": MANIFEST_FORMAT,
        "version": MANIFEST_VERSION,
        "id": tunnel_id,
        "cache_key": key,
        "source": {
            "path": str(scan.resolve()),
            "sha256": source_sha,
            "bytes": scan.stat().st_size,
            "format": sc.format,
            "points": sc.n_read,
            "nonfinite_dropped": sc.n_nonfinite,
        },
        "frame": {
            "description": "world = scale * scan + offset; metres, z up (scan columns "
            "reordered so that the scan's up axis is z)",
            "units": params.load.units,
            "up_axis": params.load.up_axis,
            "scale": sc.scale,
            "offset": sc.offset.tolist(),
        },
        "params": params.to_dict(),
        "versions": _versions(),
        "files": {**written, "route": "route.json", "all": [*files, "manifest.json"]},
        "counts": {
            "points_read": sc.n_read,
            "points_clean": int(keep.sum()),
            "points_downsampled": len(pts),
            "visual_triangles": len(radar.triangles),
            "hulls": len(dec.hulls),
            "hull_vertices": dec.vertex_count,
        },
        "cleaning": {**clean_report.to_dict(), **flat_counts},
        "floor": {
            "footprint_m2": round(floor.area, 2),
            "clear_height_m": round(floor.clear_height, 3),
            "clutter": clutter,
            "clutter_note": "things standing on the drifts' floor taller than "
            "floor.max_debris_height that the flattening leaves (obstacles): plan centre and "
            "floor height (xyz, m), height above the floor (m), plan area (m^2), largest first",
            "transients": traces,
            "transients_note": "traces removed from the open space (floor.wall_coverage, "
            "floor.clutter_points): the scanner's operator and people walking through a "
            "handheld map, dust; the stretches they lie in: plan centre and size (m), highest "
            "point above the floor (m), points",
            "height_range_m": [
                round(float(floor.height[floor.domain].min()), 3),
                round(float(floor.height[floor.domain].max()), 3),
            ],
        },
        "decomposition": {
            "method": dec.method,
            "max_intrusion_m": None
            if not np.isfinite(dec.max_intrusion)
            else round(dec.max_intrusion, 4),
            "coacd_kept": None if dec.coacd_kept is None else round(dec.coacd_kept, 3),
            "cached": dec.cached,
        },
        "route_graph": {
            "junctions": len(graph.junctions()),
            "ends": len(graph.ends()),
            "edges": len(graph.edges),
            "length_m": round(sum(e.length for e in graph.edges.values()), 2),
        },
        "quality": figures,
        "steps": steps.rows,
        "total_seconds": round(time.perf_counter() - t_start, 3),
    }
    text = json.dumps(manifest, indent=1) + "\n"
    (out / "manifest.json").write_text(text)
    return json.loads(text)  # as a reader sees it (lists, not tuples)


class _WidthGauge:
    """Wall-to-wall width at a height above the floor, by rays against the scanned surface."""

    def __init__(self, surface: _mesh.Surface, height: float) -> None:
        import open3d as o3d

        self.scene = o3d.t.geometry.RaycastingScene()
        self.scene.add_triangles(
            o3d.core.Tensor(surface.vertices.astype(np.float32)),
            o3d.core.Tensor(surface.triangles.astype(np.uint32)),
        )
        self.height = height

    def __call__(self, poly: np.ndarray, tangent: np.ndarray) -> np.ndarray:
        t = tangent / np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-12)
        lateral = np.column_stack([-t[:, 1], t[:, 0]])
        left, right = room_to_sides(self.scene, poly[:, :2], poly[:, 2], lateral, (self.height,))
        return (left + right).astype(np.float64)


#: Where a sideways ray meets nothing (a hole in the scan): this much room [m].
NO_WALL = 50.0


def room_to_sides(
    scene, xy: np.ndarray, floor_z: np.ndarray, lateral: np.ndarray, heights: tuple[float, ...]
) -> tuple[np.ndarray, np.ndarray]:
    """The least room [m] to the left and to the right of each plan point ``xy`` (N, 2) along
    the unit ``lateral`` (N, 2, pointing left), over ``heights`` above ``floor_z`` (N,):
    rays against the open3d ray-casting ``scene``, ``NO_WALL`` where one meets nothing."""
    import open3d as o3d

    n = len(xy)
    lat = np.column_stack([lateral, np.zeros(n)])
    left = np.full(n, np.inf, dtype=np.float32)  # the rays' precision
    right = np.full(n, np.inf, dtype=np.float32)
    for h in heights:
        o = np.column_stack([xy, floor_z + h])
        rays = np.vstack([np.hstack([o, lat]), np.hstack([o, -lat])]).astype(np.float32)
        hit = scene.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy()
        hit = np.where(np.isfinite(hit), hit, NO_WALL)
        left, right = np.minimum(left, hit[:n]), np.minimum(right, hit[n:])
    return left, right


def _is_capped(floor: _floor.FloorModel, xy: np.ndarray, direction: np.ndarray) -> bool:
    """Whether the drift beyond a dead end stops without a wall (the scan ended there)."""
    d = direction / max(float(np.linalg.norm(direction)), 1e-9)
    r = floor.raster
    for s in np.arange(0.0, 8.0, r.cell):
        q = (xy + d * s)[None, :]
        if not r.inside(q)[0]:
            return True
        iy, ix = r.index(q)
        if floor.walls[iy[0], ix[0]]:
            return False
        if not floor.domain[iy[0], ix[0]]:
            return True
    return True


def _surface_to_scan(
    radar: _mesh.Surface, points: np.ndarray, floor: _floor.FloorModel
) -> dict[str, Any]:
    """Distance [m] from the scan points the surface was built from (cleaned, clutter and
    low debris removed, the new floor points not counted) to the surface mesh."""
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(
        o3d.core.Tensor(radar.vertices.astype(np.float32)),
        o3d.core.Tensor(radar.triangles.astype(np.uint32)),
    )
    iy, ix = floor.raster.index(points)
    inside = floor.raster.inside(points) & floor.domain[iy, ix]
    d = scene.compute_distance(o3d.core.Tensor(points[inside].astype(np.float32))).numpy()
    return {
        "points": len(d),
        "median": round(float(np.median(d)), 4),
        "p95": round(float(np.percentile(d, 95)), 4),
    }


# --- synthetic tunnels -----------------------------------------------------------------------


def ensure_synthetic_tunnel(
    name: str, params: ImportParams | None = None, progress: bool = False
) -> ImportResult:
    """The synthetic scene ``name`` (straight, intersection, network) imported into
    ``meshes/<name>/``: the scan is generated into ``paths.SCANS_DIR`` when missing or from
    another generator version, then imported through :func:`import_tunnel` (cached)."""
    if name not in _synth.LAYOUTS:
        raise TunnelImportError(
            name, f"unknown synthetic scene (known: {', '.join(_synth.SCENE_NAMES)})"
        )
    scan = paths.SCANS_DIR / f"{name}.ply"
    with _exclusive(scan):
        if not _synth.is_current(scan, name):
            _synth.synthesize(name, scan)
    return import_tunnel(scan, paths.MESHES_DIR / name, params=params, progress=progress)
