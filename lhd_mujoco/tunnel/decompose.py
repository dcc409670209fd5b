"""Convex collision hulls of the rock around the open space.

The collision solid is the rock, not the open space: a shell of ``thickness`` behind the scanned
wall (thinner behind thin objects such as a duct, so it never closes the open space on their far
side). The closed surface is cut into patches; each patch becomes one convex hull of its
vertices and their copies swept into the rock (and, at the wall foot, down below the floor). A
hull stands proud of the wall into the open space only where the patch is concave; a patch whose
hull does so by more than ``tolerance`` is halved (recursively) until every hull is within it.

Two guarantees follow from the construction and are checked again by :mod:`quality`:

* **No leaks.** Every wall triangle lies inside its patch's hull, adjacent patches share their
  border vertices, the wall feet reach into the floor, and the surface is closed (the scan's
  open ends are capped), so the hulls and the floor enclose the open space.
* **Fidelity.** A hull enters the open space by at most ``tolerance`` [m].

``method = "coacd"`` instead runs CoACD (Wei et al. 2022) on each patch's closed rock slab, in a
process pool, and keeps its hulls for a patch where they stand proud of the wall by no more than
the tolerance (elsewhere the patch gets the shell hulls). It is far slower (seconds per slab)
and its hulls are only approximately covering; the quality figures tell how it did.

Results are cached by content hash under :data:`CACHE_DIR`.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import hashlib
import os
from typing import Any

import numpy as np
from scipy.spatial import ConvexHull, QhullError, cKDTree

from lhd_mujoco import paths
from lhd_mujoco.tunnel.floor import FloorModel
from lhd_mujoco.tunnel.mesh import Surface, Volume
from lhd_mujoco.tunnel.params import DecomposeParams

#: Decomposition cache (one ``.npz`` per surface + parameters); override with LHD_CACHE_DIR.
CACHE_DIR = paths.CACHE_DIR / "tunnel"
#: Bump when the hulls produced for the same input change.
DECOMPOSE_VERSION = 6


@dataclasses.dataclass
class Hull:
    """One convex hull: its vertices [m] and outward triangles (indices into them)."""

    vertices: np.ndarray
    faces: np.ndarray


@dataclasses.dataclass
class Decomposition:
    """The hulls and how they were made."""

    hulls: list[Hull]
    floor_triangles: np.ndarray
    """(T,) bool: surface triangles that are floor (the height field replaces them)."""
    max_intrusion: float
    """Largest measured stand-off of a hull into the open space [m]."""
    method: str
    cached: bool = False
    coacd_kept: float | None = None
    """coacd method: the fraction of the patches given to CoACD whose CoACD hulls were kept."""

    @property
    def vertex_count(self) -> int:
        return int(sum(len(h.vertices) for h in self.hulls))


def classify_floor(surface: Surface, floor: FloorModel, params: DecomposeParams) -> np.ndarray:
    """Triangles of the drivable floor: low above the floor and facing up."""
    c = surface.centroids()
    h = c[:, 2] - floor.height_at(c[:, :2])
    return (h < params.floor_band) & (surface.triangle_normals()[:, 2] > 0.7)


def decompose(
    surface: Surface,
    floor: FloorModel,
    volume: Volume,
    centre_lines: list[np.ndarray],
    params: DecomposeParams,
    route_lines: list[np.ndarray] | None = None,
    progress: bool = False,
) -> Decomposition:
    """Convex hulls of the rock behind ``surface`` (cached by content hash).

    ``centre_lines`` (plan polylines (N, 2) [m] of the drifts) orient the patches: ``patch``
    long along the drift and ``patch_angle`` around its axis, the shape that fits an arched
    wall with few hulls. Hulls follow the surface within +-``tolerance`` / 2 up to ``near``
    [m] from ``route_lines`` (the drivable centre lines) and within +-``far_tolerance`` / 2
    farther away, where the machine never comes.
    """
    is_floor = classify_floor(surface, floor, params)
    route_lines = list(route_lines or [])
    key = _cache_key(surface, floor, is_floor, centre_lines + route_lines, params)
    cached = _load_cache(key)
    if cached is not None:
        hulls, intrusion, kept = cached
        return Decomposition(hulls, is_floor, intrusion, params.method, True, kept)

    shell = _Shell(surface, floor, volume, is_floor, params, route_lines)
    patches = shell.patches(centre_lines)
    kept = None
    if params.method == "coacd":
        hulls, intrusion, kept = _coacd_hulls(shell, patches, params, progress)
    else:
        hulls, intrusion = _shell_hulls(shell, patches, params, progress)
    _save_cache(key, hulls, intrusion, kept)
    return Decomposition(hulls, is_floor, intrusion, params.method, coacd_kept=kept)


_WORKER: _Shell | None = None


def _init_worker(shell: _Shell) -> None:
    global _WORKER
    _WORKER = shell


def _leaf_hulls(tri: np.ndarray) -> list[tuple[np.ndarray, np.ndarray, float]]:
    assert _WORKER is not None
    out = []
    leaves = _WORKER.split(tri, 0)
    if _WORKER.p.merge:
        leaves = _WORKER.merge(leaves)
    for _, data in leaves:
        ch = _convex_hull(data[2])
        hull = _as_hull(ch, data[2])
        out.append((hull.vertices, hull.faces, _intrusion(ch, data[0], data[1])))
    return out


def _shell_hulls(
    shell: _Shell, patches: list[np.ndarray], params: DecomposeParams, progress: bool
) -> tuple[list[Hull], float]:
    workers = params.workers or os.cpu_count() or 1
    if workers > 1 and len(patches) > 200:
        import multiprocessing

        # fork: children only run numpy/qhull (fork-safe); spawn would re-import __main__
        method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
        ctx = multiprocessing.get_context(method)
        chunk = max(1, len(patches) // (16 * workers))
        with concurrent.futures.ProcessPoolExecutor(
            workers, mp_context=ctx, initializer=_init_worker, initargs=(shell,)
        ) as pool:
            results = list(
                _progress(
                    pool.map(_leaf_hulls, patches, chunksize=chunk),
                    progress,
                    "hulls",
                    total=len(patches),
                )
            )
    else:
        _init_worker(shell)
        results = [_leaf_hulls(t) for t in _progress(patches, progress, "hulls")]
    hulls, intrusion = [], 0.0
    for leaves in results:
        for v, f, err in leaves:
            hulls.append(Hull(v, f))
            intrusion = max(intrusion, err)
    return hulls, intrusion


def _progress(items: Any, enabled: bool, desc: str, total: int | None = None) -> Any:
    if not enabled:
        return items
    from tqdm import tqdm

    return tqdm(items, desc=desc, unit="patch", leave=False, total=total)


class _Shell:
    """The rock shell behind the wall part of a surface, and its patches."""

    def __init__(
        self,
        surface: Surface,
        floor: FloorModel,
        volume: Volume,
        is_floor: np.ndarray,
        params: DecomposeParams,
        route_lines: list[np.ndarray] | None = None,
    ) -> None:
        self.s, self.p = surface, params
        self.wall = np.flatnonzero(~is_floor)
        v, n = surface.vertices, surface.normals
        # how deep the rock goes behind each vertex (thin behind thin objects)
        depth = volume.rock_depth(v - 0.05 * n, -n, params.thickness)
        # tolerance: fine where the machine drives, coarse far from every route
        tri_c = surface.centroids()
        self.tol_tri = np.full(len(tri_c), params.tolerance)
        if route_lines and params.far_tolerance > params.tolerance:
            pts = np.concatenate([_resample_plan(np.asarray(r)[:, :2], 0.5) for r in route_lines])
            dist, _ = cKDTree(pts).query(tri_c[:, :2], workers=-1)
            self.tol_tri[dist > params.near] = params.far_tolerance
        self.tol_vertex = np.full(len(v), np.inf)
        np.minimum.at(self.tol_vertex, surface.triangles.ravel(), np.repeat(self.tol_tri, 3))
        self.tol_vertex[~np.isfinite(self.tol_vertex)] = params.tolerance
        self.outer = v - n * np.maximum(depth, self.tol_vertex / 2 + 0.05)[:, None]
        # wall-foot vertices: on a wall triangle and on a floor triangle
        on_floor = np.zeros(len(v), dtype=bool)
        on_floor[surface.triangles[is_floor].ravel()] = True
        on_wall = np.zeros(len(v), dtype=bool)
        on_wall[surface.triangles[~is_floor].ravel()] = True
        self.foot = on_floor & on_wall
        self.foot_point = v.copy()
        self.foot_point[:, 2] = floor.height_at(v[:, :2]) - params.floor_overlap
        self.centroid = surface.centroids()
        self.tri_normal = surface.triangle_normals()
        self.floor = floor
        self.tree = cKDTree(v)

    def patches(self, centre_lines: list[np.ndarray]) -> list[np.ndarray]:
        """Wall triangles in patches: ``patch`` [m] along the nearest drift by
        ``patch_angle`` around its axis (2 m above its floor); each patch's connected parts
        apart. Triangles far from every centre line fall in cubic cells of ``patch``."""
        c = self.centroid[self.wall]
        key = np.floor(c / self.p.patch).astype(np.int64)  # fallback: cubic cells
        far = np.ones(len(c), dtype=bool)
        if centre_lines:
            samples, edge_id, s_along, tangent = [], [], [], []
            for i, line in enumerate(centre_lines):
                dense = _resample_plan(np.asarray(line, dtype=np.float64)[:, :2], 0.25)
                t = np.gradient(dense, axis=0)
                t /= np.maximum(np.linalg.norm(t, axis=1, keepdims=True), 1e-12)
                seg = np.linalg.norm(np.diff(dense, axis=0), axis=1)
                samples.append(dense)
                edge_id.append(np.full(len(dense), i))
                s_along.append(np.concatenate([[0.0], np.cumsum(seg)]))
                tangent.append(t)
            pts, eid = np.concatenate(samples), np.concatenate(edge_id)
            sa, tan = np.concatenate(s_along), np.concatenate(tangent)
            dist, nn = cKDTree(pts).query(c[:, :2], workers=-1)
            lateral = np.column_stack([-tan[nn, 1], tan[nn, 0]])
            u = np.einsum("ij,ij->i", c[:, :2] - pts[nn], lateral)
            w = c[:, 2] - (self.floor.height_at(pts[nn]) + 2.0)
            theta = np.degrees(np.arctan2(w, u)) + 180.0
            far = dist > 12.0
            aligned = np.column_stack(
                [eid[nn], np.floor(sa[nn] / self.p.patch), np.floor(theta / self.p.patch_angle)]
            ).astype(np.int64)
            key = np.where(far[:, None], key, aligned)
        key = np.column_stack([far.astype(np.int64), key])
        order = np.lexsort(key.T[::-1])
        key_s = key[order]
        starts = np.flatnonzero(np.r_[True, (key_s[1:] != key_s[:-1]).any(axis=1)])
        out: list[np.ndarray] = []
        for g in np.split(self.wall[order], starts[1:]):
            out.extend(self._components(np.sort(g)))
        return out

    def _components(self, tri: np.ndarray) -> list[np.ndarray]:
        """``tri`` split into its vertex-connected parts."""
        if len(tri) == 1:
            return [tri]
        t = self.s.triangles[tri]
        _, inv = np.unique(t.ravel(), return_inverse=True)
        lab = _component_labels(inv.reshape(-1, 3))
        roots = np.unique(lab)
        return [tri[lab == r] for r in roots] if len(roots) > 1 else [tri]

    def points(self, tri: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Inner points (vertices, edge midpoints, centroids), their normals, hull points."""
        t = self.s.triangles[tri]
        verts = np.unique(t.ravel())
        v = self.s.vertices
        foot = verts[self.foot[verts]]
        inner = v[verts] - self.s.normals[verts] * (self.tol_vertex[verts] * self.p.behind)[:, None]
        pts = np.concatenate([inner, self.outer[verts], self.foot_point[foot]])
        # probes: this patch's surface, and every other surface point the hull could reach
        # (a hull must not stand proud of the floor or a neighbour either)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        centre, radius = (lo + hi) / 2, float(np.linalg.norm(hi - lo) / 2)
        near = np.asarray(self.tree.query_ball_point(centre, radius), dtype=np.int64)
        near = near[((v[near] >= lo) & (v[near] <= hi)).all(axis=1)]
        probe = np.concatenate([v[verts], v[t].mean(axis=1), v[near]])
        pn = np.concatenate([self.s.normals[verts], self.tri_normal[tri], self.s.normals[near]])
        return probe, pn, pts

    def merge(self, leaves: list[tuple]) -> list[tuple]:
        """Neighbouring leaves of one patch joined where their joint hull still keeps to the
        tolerance (halving in the middle cuts more than a patch's one concave spot needs):
        greedy, the pair whose hull stands proud least first."""
        tris = [t for t, _ in leaves]
        datas = [d for _, d in leaves]
        verts = [set(np.unique(self.s.triangles[t]).tolist()) for t in tris]
        tried: dict[tuple[int, int], tuple | None] = {}  # joint hulls, None: too proud
        ids = list(range(len(tris)))
        next_id = len(tris)
        while len(tris) > 1:
            best = None
            for i in range(len(tris)):
                for j in range(i + 1, len(tris)):
                    key = (ids[i], ids[j])
                    if key not in tried:
                        if verts[i].isdisjoint(verts[j]):
                            tried[key] = None
                            continue
                        tri = np.concatenate([tris[i], tris[j]])
                        data = self.points(tri)
                        err = _intrusion(_convex_hull(data[2]), data[0], data[1])
                        ok = err <= self.tol_tri[tri].min() / 2
                        tried[key] = (err, tri, data) if ok else None
                    got = tried[key]
                    if got is not None and (best is None or got[0] < best[0]):
                        best = (got[0], i, j, got[1], got[2])
            if best is None:
                break
            _, i, j, tri, data = best
            tris[i], datas[i], verts[i], ids[i] = tri, data, verts[i] | verts[j], next_id
            next_id += 1
            del tris[j], datas[j], verts[j], ids[j]
        return list(zip(tris, datas, strict=True))

    def split(
        self, tri: np.ndarray, depth: int, data: tuple | None = None, err: float | None = None
    ) -> list[tuple]:
        """Leaf patches of ``tri`` within tolerance, as (triangles, (probe, normals, hull
        points)). A patch beyond tolerance is halved across its major axis (without
        ``merge``: across the one of its two major axes whose halves come out best).
        ``err``: the patch's intrusion when already known."""
        data = data or self.points(tri)
        if len(tri) <= 2 or depth >= self.p.max_depth:
            return [(tri, data)]
        if err is None:
            err = _intrusion(_convex_hull(data[2]), data[0], data[1])
        if err <= self.tol_tri[tri].min() / 2:
            return [(tri, data)]
        c = self.centroid[tri]
        d = c - c.mean(axis=0)
        _, vec = np.linalg.eigh(d.T @ d)
        best = None
        # with merging after, the first axis will do (what it cuts too much is joined again)
        axes = (vec[:, -1],) if self.p.merge else (vec[:, -1], vec[:, -2])
        for axis in axes:
            proj = d @ axis
            half = proj <= np.median(proj)
            if half.all() or not half.any():
                continue
            parts = [p for part in (tri[half], tri[~half]) for p in self._components(part)]
            datas = [self.points(p) for p in parts]
            errs = [_intrusion(_convex_hull(x[2]), x[0], x[1]) for x in datas]
            if best is None or max(errs) < best[0]:
                best = (max(errs), parts, datas, errs)
        if best is None:
            half = np.arange(len(tri)) < len(tri) // 2
            parts = [tri[half], tri[~half]]
            best = (0.0, parts, [self.points(p) for p in parts], [None, None])
        out = []
        for part, pdata, perr in zip(best[1], best[2], best[3], strict=True):
            out.extend(self.split(part, depth + 1, pdata, perr))
        return out


def _component_labels(inv: np.ndarray) -> np.ndarray:
    """Connected-component label (the smallest member's index) of each triangle of ``inv``
    (T, 3) vertex indices 0..V-1; triangles sharing a vertex are connected. Min-label
    propagation with pointer jumping (plain numpy: patches are small, and building a sparse
    graph for each cost more than the hulls)."""
    n = len(inv)
    flat = inv.ravel()
    nv = int(flat.max()) + 1
    lab = np.arange(n)
    while True:
        lv = np.full(nv, n)
        np.minimum.at(lv, flat, np.repeat(lab, 3))
        new = np.minimum(lab, lv[inv].min(axis=1))
        new = new[new]
        while True:  # jump to the root
            nxt = new[new]
            if (nxt == new).all():
                break
            new = nxt
        if (new == lab).all():
            return lab
        lab = new


def _resample_plan(xy: np.ndarray, step: float) -> np.ndarray:
    seg = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] <= 0:
        return xy[:1]
    t = np.linspace(0.0, s[-1], max(int(np.ceil(s[-1] / step)), 1) + 1)
    return np.column_stack([np.interp(t, s, xy[:, 0]), np.interp(t, s, xy[:, 1])])


def _convex_hull(pts: np.ndarray) -> ConvexHull:
    try:
        ch = ConvexHull(pts)
        if ch.volume > 1e-6:
            return ch
    except QhullError:
        pass
    # (nearly) flat: give it a centimetre of thickness across its thinnest direction
    d = pts - pts.mean(axis=0)
    _, vec = np.linalg.eigh(d.T @ d)
    thin = vec[:, 0] * 0.01
    return ConvexHull(np.concatenate([pts + thin, pts - thin]))


def _intrusion(ch: ConvexHull, probe: np.ndarray, normals: np.ndarray) -> float:
    """Largest distance from a surface point along its normal (into the open space) to where
    the ray leaves the hull: how far the hull stands proud of the wall."""
    a, b = ch.equations[:, :3], -ch.equations[:, 3]  # a . x <= b inside
    ad = normals @ a.T  # (P, F)
    slack = b[None, :] - probe @ a.T
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(ad > 1e-9, slack / ad, np.inf)
    exit_dist = t.min(axis=1)
    exit_dist = exit_dist[np.isfinite(exit_dist)]
    return float(max(exit_dist.max(initial=0.0), 0.0))


def _as_hull(ch: ConvexHull, pts: np.ndarray) -> Hull:
    pts = ch.points
    used = np.unique(ch.simplices)
    remap = np.full(len(pts), -1)
    remap[used] = np.arange(len(used))
    faces = remap[ch.simplices]
    # outward winding
    verts = pts[used]
    centre = verts.mean(axis=0)
    a, b, c = (verts[faces[:, i]] for i in range(3))
    flip = np.einsum("ij,ij->i", np.cross(b - a, c - a), a - centre) < 0
    faces[flip] = faces[flip][:, ::-1]
    return Hull(verts, faces.astype(np.int64))


# --- CoACD -----------------------------------------------------------------------------------


def _slab(shell: _Shell, tri: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A closed triangle mesh of a patch's rock slab: the wall, its copy in the rock, sides."""
    t = shell.s.triangles[tri]
    verts, inv = np.unique(t.ravel(), return_inverse=True)
    inv = inv.reshape(-1, 3)
    n = len(verts)
    inner = shell.s.vertices[verts]
    outer = shell.outer[verts].copy()
    foot = shell.foot[verts]
    outer[foot, 2] = np.minimum(outer[foot, 2], shell.foot_point[verts[foot], 2])
    faces = [inv[:, ::-1], inv + n]
    e = np.concatenate([inv[:, [0, 1]], inv[:, [1, 2]], inv[:, [2, 0]]])
    key = np.sort(e, axis=1)
    _, first, count = np.unique(key, axis=0, return_index=True, return_counts=True)
    for a, b in e[first[count == 1]]:
        faces.append(np.array([[a, b, b + n], [a, b + n, a + n]]))
    return np.concatenate([inner, outer]), np.concatenate(faces)


def _coacd_one(args: tuple) -> list[tuple[np.ndarray, np.ndarray]]:
    import coacd

    verts, faces, kw = args
    coacd.set_log_level("error")
    parts = coacd.run_coacd(coacd.Mesh(verts, faces), **kw)
    return [(np.asarray(v, dtype=np.float64), np.asarray(f, dtype=np.int64)) for v, f in parts]


def _coacd_hulls(
    shell: _Shell, patches: list[np.ndarray], params: DecomposeParams, progress: bool
) -> tuple[list[Hull], float, float]:
    """The hulls, their largest intrusion [m] and the fraction of CoACD patches kept."""
    kw = dict(
        threshold=params.coacd_threshold,
        max_convex_hull=params.coacd_max_hulls,
        preprocess_mode="off",
        resolution=params.coacd_resolution,
        mcts_iterations=params.coacd_mcts_iterations,
        mcts_nodes=params.coacd_mcts_nodes,
        mcts_max_depth=2,
        merge=True,
        decimate=False,
        seed=params.seed,
    )
    # small patches are convex enough as they are; CoACD gets the rest. Its hulls for a patch
    # are kept when none stands proud of the wall by more than the shell hulls may (the same
    # tolerance); otherwise, and where CoACD crashes a worker on a degenerate slab, that patch
    # gets the shell hulls.
    small = [tri for tri in patches if len(tri) < 8]
    large = [tri for tri in patches if len(tri) >= 8]
    _init_worker(shell)
    hulls, intrusion, kept = [], 0.0, 0
    for tri in small:
        for v, f, err in _leaf_hulls(tri):
            hulls.append(Hull(v, f))
            intrusion = max(intrusion, err)
    workers = params.workers or os.cpu_count() or 1
    chunk = max(1, len(large) // (8 * workers))
    groups = [large[i : i + chunk] for i in range(0, len(large), chunk)]
    with concurrent.futures.ProcessPoolExecutor(max_workers=workers) as pool:
        futures = [pool.submit(_coacd_group, [(*_slab(shell, t), kw) for t in g]) for g in groups]
        for group, fut in _progress(list(zip(groups, futures, strict=True)), progress, "coacd"):
            try:
                per_patch = fut.result()
            except concurrent.futures.process.BrokenProcessPool:
                per_patch = [[] for _ in group]
            for tri, parts in zip(group, per_patch, strict=True):
                patch_hulls, err, ok = _checked_coacd(shell, tri, parts)
                hulls += patch_hulls
                intrusion, kept = max(intrusion, err), kept + ok
    return hulls, intrusion, kept / max(len(large), 1)


def _checked_coacd(
    shell: _Shell, tri: np.ndarray, parts: list[tuple[np.ndarray, np.ndarray]]
) -> tuple[list[Hull], float, bool]:
    """CoACD's hulls of one patch if they keep to the tolerance, else the shell hulls; with
    their largest intrusion [m] and whether CoACD's were kept."""
    probe, normals, _ = shell.points(tri)
    hulls = [_convex_hull(v) for v, _ in parts if len(v) >= 4]
    err = max((_intrusion(ch, probe, normals) for ch in hulls), default=np.inf)
    if err <= shell.tol_tri[tri].min() / 2:
        return [_as_hull(ch, ch.points) for ch in hulls], err, True
    leaves = _leaf_hulls(tri)
    return [Hull(v, f) for v, f, _ in leaves], max(e for *_, e in leaves), False


def _coacd_group(jobs: list[tuple]) -> list[list[tuple[np.ndarray, np.ndarray]]]:
    return [_coacd_one(job) for job in jobs]


# --- cache -----------------------------------------------------------------------------------


def _cache_key(
    surface: Surface,
    floor: FloorModel,
    is_floor: np.ndarray,
    centre_lines: list[np.ndarray],
    params: DecomposeParams,
) -> str:
    h = hashlib.sha256()
    h.update(f"decompose-v{DECOMPOSE_VERSION}".encode())
    arrays = (
        surface.vertices,
        surface.triangles,
        surface.normals,
        is_floor,
        floor.height,
        *centre_lines,
    )
    for arr in arrays:
        h.update(np.ascontiguousarray(arr).tobytes())
    h.update(repr(dataclasses.asdict(params)).encode())
    return h.hexdigest()[:32]


def _load_cache(key: str) -> tuple[list[Hull], float, float | None] | None:
    path = CACHE_DIR / f"hulls-{key}.npz"
    if not path.is_file():
        return None
    try:
        with np.load(path) as z:
            nv, nf = z["nv"], z["nf"]
            verts = np.split(z["vertices"], np.cumsum(nv)[:-1])
            faces = np.split(z["faces"], np.cumsum(nf)[:-1])
            intrusion = float(z["intrusion"])
            kept = float(z["kept"]) if "kept" in z else None
    except (OSError, KeyError, ValueError):
        return None
    return [Hull(v, f) for v, f in zip(verts, faces, strict=True)], intrusion, kept


def _save_cache(key: str, hulls: list[Hull], intrusion: float, kept: float | None) -> None:
    try:
        CACHE_DIR.mkdir(parents=True, exist_ok=True)
        tmp = CACHE_DIR / f".hulls-{key}.{os.getpid()}.npz"
        np.savez(
            tmp,
            vertices=np.concatenate([h.vertices for h in hulls]),
            faces=np.concatenate([h.faces for h in hulls]),
            nv=np.array([len(h.vertices) for h in hulls]),
            nf=np.array([len(h.faces) for h in hulls]),
            intrusion=np.array(intrusion),
            **({} if kept is None else {"kept": np.array(kept)}),
        )
        tmp.replace(CACHE_DIR / f"hulls-{key}.npz")
    except OSError:
        pass  # a cache that cannot be written is no error
