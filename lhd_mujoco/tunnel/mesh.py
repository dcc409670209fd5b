"""Surface reconstruction: the scanned surface around the open space, as one closed mesh.

1. **Open space.** A voxel grid; voxels holding points, grown by ``close_gaps``, are barriers.
   The open space is flood-filled from seeds at machine height over the drivable footprint,
   inside the columns that have floor below and roof above. Where the scan stops in mid-drift
   (an open end) the columns stop too, so the open space is capped there.
2. **Normals into the open space.** Each point's normal is flipped to point to the side where
   the (smoothed) open space lies.
3. **Signed distance.** Near the points, a blend of the signed distances to the tangent planes
   of the nearest oriented points (robust to scanner noise, sub-voxel accurate); farther away,
   the open-space mask's sign. Positive in the open space.
4. **Isosurface** of the zero level with open3d (flying edges), oriented with normals into the
   open space; pieces that do not bound the open space are dropped; quadric decimation
   (open3d) bounds the triangle count.

The result is closed (watertight) by construction: the field is negative on the grid border.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy import ndimage
from scipy.spatial import cKDTree

from lhd_mujoco.tunnel.errors import TunnelImportError
from lhd_mujoco.tunnel.floor import FloorModel
from lhd_mujoco.tunnel.params import SurfaceParams


@dataclasses.dataclass
class Volume:
    """The voxel grid of the open space. Arrays are indexed ``[ix, iy, iz]``; voxel
    ``(i, j, k)`` has its centre at ``origin + (i, j, k) * voxel``, or, when ``base`` is
    given, at ``(origin_x + i * voxel, origin_y + j * voxel, base(i, j) + k * voxel)``: the
    columns follow the floor (a ramp climbing 45 m needs no grid 45 m high)."""

    origin: np.ndarray
    """(3,) centre of voxel (0, 0, 0) [m] (its z unused when ``base`` is given)."""
    voxel: float
    void: np.ndarray
    """bool: the open space."""
    sdf: np.ndarray
    """float32: signed distance-like value [m], positive in the open space."""
    base: np.ndarray | None = None
    """(nx, ny) world z [m] of each column's first voxel centre (smooth: a bilinear
    interpolation between columns), or None for a regular grid."""

    def to_index(self, p: np.ndarray) -> np.ndarray:
        """Fractional voxel coordinates of points ``p`` (N, 3)."""
        p = np.asarray(p, dtype=np.float64).reshape(-1, 3)
        if self.base is None:
            return (p - self.origin) / self.voxel
        i = (p[:, 0] - self.origin[0]) / self.voxel
        j = (p[:, 1] - self.origin[1]) / self.voxel
        b = ndimage.map_coordinates(self.base, [i, j], order=1, mode="nearest")
        return np.column_stack([i, j, (p[:, 2] - b) / self.voxel])

    def to_world(self, ijk: np.ndarray) -> np.ndarray:
        """World points [m] (N, 3) of fractional voxel coordinates ``ijk`` (N, 3)."""
        ijk = np.asarray(ijk, dtype=np.float64).reshape(-1, 3)
        if self.base is None:
            return self.origin + ijk * self.voxel
        b = ndimage.map_coordinates(self.base, [ijk[:, 0], ijk[:, 1]], order=1, mode="nearest")
        return np.column_stack(
            [
                self.origin[0] + ijk[:, 0] * self.voxel,
                self.origin[1] + ijk[:, 1] * self.voxel,
                b + ijk[:, 2] * self.voxel,
            ]
        )

    def centres(self, flat: np.ndarray) -> np.ndarray:
        """World centres [m] (N, 3) of the voxels with flat indices ``flat``."""
        i, j, k = np.unravel_index(flat, self.void.shape)
        if self.base is None:
            return self.origin + np.column_stack([i, j, k]) * self.voxel
        return np.column_stack(
            [
                self.origin[0] + i * self.voxel,
                self.origin[1] + j * self.voxel,
                self.base[i, j] + k * self.voxel,
            ]
        )

    def sample_void(self, p: np.ndarray, smooth: np.ndarray | None = None) -> np.ndarray:
        """Open-space indicator (0..1, trilinear) at points ``p`` (N, 3)."""
        field = self.void.astype(np.float32) if smooth is None else smooth
        return ndimage.map_coordinates(
            field, self.to_index(p).T, order=1, mode="constant", cval=0.0
        )

    def rock_depth(self, p: np.ndarray, direction: np.ndarray, limit: float) -> np.ndarray:
        """How far [m] one can go from each point along ``direction`` (unit, N x 3) before
        meeting open space again, up to ``limit`` (rock behind thin objects is thin)."""
        steps = np.arange(self.voxel, limit + 1e-9, self.voxel / 2)
        depth = np.full(len(p), limit)
        alive = np.ones(len(p), dtype=bool)
        for s in steps:
            idx = np.flatnonzero(alive)
            if not len(idx):
                break
            q = p[idx] + direction[idx] * s
            v = self.sample_void(q)
            hit = v > 0.5
            depth[idx[hit]] = max(s - self.voxel, 0.0)
            alive[idx[hit]] = False
        return depth


@dataclasses.dataclass
class Surface:
    """A closed triangle mesh around the open space, normals pointing into it."""

    vertices: np.ndarray
    """(V, 3) float64 [m]."""
    triangles: np.ndarray
    """(T, 3) int64, counter-clockwise seen from the open space."""
    normals: np.ndarray
    """(V, 3) unit vertex normals into the open space."""

    @property
    def area(self) -> float:
        """Surface area [m^2]."""
        a, b, c = (self.vertices[self.triangles[:, i]] for i in range(3))
        return float(0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1).sum())

    def triangle_normals(self) -> np.ndarray:
        """(T, 3) unit triangle normals into the open space."""
        a, b, c = (self.vertices[self.triangles[:, i]] for i in range(3))
        n = np.cross(b - a, c - a)
        return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)

    def centroids(self) -> np.ndarray:
        """(T, 3) triangle centroids [m]."""
        return self.vertices[self.triangles].mean(axis=1)


def build_volume(
    points: np.ndarray,
    normals: np.ndarray,
    floor: FloorModel,
    params: SurfaceParams,
    path: str = "scan",
) -> tuple[Volume, np.ndarray]:
    """The open-space volume and signed distance field. ``normals`` are re-oriented into the
    open space; returns the volume and the oriented normals."""
    v = params.voxel
    dom_y, dom_x = np.nonzero(floor.domain)
    dom_xy = floor.raster.xy(dom_y, dom_x)
    lo_xy = dom_xy.min(axis=0) - 1.5
    hi_xy = dom_xy.max(axis=0) + 1.5
    top = min(floor.top, params.max_height)
    below = 1.0  # the grid starts this far below the floor in every column
    origin = np.array([*(np.floor(lo_xy / v) * v + v / 2), 0.0])
    nx, ny = (int(n) for n in np.ceil((hi_xy - origin[:2]) / v).astype(int) + 1)
    nz = int(np.ceil((below + top + 1.0) / v)) + 1
    shape = (nx, ny, nz)
    if np.prod(shape) > 400_000_000:
        raise TunnelImportError(
            path, f"open-space grid of {shape} voxels is too large; raise surface.voxel"
        )

    # columns: floor height and open-space domain; the grid follows the floor
    gx = origin[0] + np.arange(nx) * v
    gy = origin[1] + np.arange(ny) * v
    cx, cy = np.meshgrid(gx, gy, indexing="ij")
    col = np.column_stack([cx.ravel(), cy.ravel()])
    f_col = floor.height_at(col).reshape(nx, ny)
    iy, ix = floor.raster.index(col)
    inside = floor.raster.inside(col)
    dom_col = (floor.domain[iy, ix] & inside).reshape(nx, ny)
    foot_col = (floor.footprint[iy, ix] & inside).reshape(nx, ny)
    roof_col = np.minimum(floor.roof[iy, ix], params.max_height).reshape(nx, ny)
    del cx, cy, col, iy, ix, inside
    vol = Volume(origin, v, np.zeros(shape, dtype=bool), np.zeros(0, np.float32), f_col - below)
    # height above the floor of each voxel: the same in every column
    h = (np.arange(nz) * v - below)[None, None, :]

    occ = np.zeros(shape, dtype=bool)
    ijk = np.floor(vol.to_index(points) + 0.5).astype(np.int64)
    ok = ((ijk >= 0) & (ijk < np.array(shape))).all(axis=1)
    occ[tuple(ijk[ok].T)] = True
    r = round(params.close_gaps / v)
    barrier = (
        ndimage.binary_dilation(occ, ndimage.generate_binary_structure(3, 1), iterations=r)
        if r
        else occ
    )
    domain = dom_col[:, :, None] & (h > -0.3) & (h < roof_col[:, :, None])
    free = domain & ~barrier
    seeds = foot_col[:, :, None] & (h > 1.0) & (h < 2.0) & free
    if not seeds.any():
        raise TunnelImportError(path, "no open space found above the floor: not a tunnel scan")
    cross = ndimage.generate_binary_structure(3, 1)
    label, _ = ndimage.label(free, cross)
    keep = np.unique(label[seeds])
    void = np.isin(label, keep[keep > 0])
    # pockets reached only through a narrow gap in a wall (a sparse corner, a hole smaller than
    # the barrier closes) are not open space: open the mask, keep what the seeds reach, and
    # give the opened cells back only next to that
    opened = ndimage.binary_opening(void, cross, iterations=2)
    label, _ = ndimage.label(opened, cross)
    keep = np.unique(label[seeds & opened])
    core = np.isin(label, keep[keep > 0])
    void &= ndimage.binary_dilation(core, cross, iterations=2)

    # normals into the open space
    smooth_void = ndimage.gaussian_filter(void.astype(np.float32), 1.0)
    vol.void = void
    del label, opened, core, free, domain, seeds
    d = 2.5 * v  # beyond the barrier around the points
    ahead = vol.sample_void(points + d * normals, smooth_void)
    behind = vol.sample_void(points - d * normals, smooth_void)
    normals = np.where((behind > ahead)[:, None], -normals, normals)
    confidence = np.clip(np.abs(ahead - behind) / 0.2, 0.0, 1.0)

    # signed distance: tangent-plane blend near the points, the mask's sign elsewhere
    band_vox = max(int(np.ceil(params.band / v)), 1)
    near = ndimage.binary_dilation(
        occ, ndimage.generate_binary_structure(3, 1), iterations=band_vox
    )
    sdf = np.where(void, np.float32(params.band), np.float32(-params.band))
    del smooth_void
    idx = np.flatnonzero(near)
    del near
    tree = cKDTree(points)
    k = min(params.neighbors, len(points))
    flat = sdf.reshape(-1)
    pts32, nrm32 = points.astype(np.float32), normals.astype(np.float32)
    for lo in range(0, len(idx), 200_000):  # in chunks: bounded memory on large maps
        part = idx[lo : lo + 200_000]
        centres = vol.centres(part)
        dist, nb = tree.query(centres, k=k, distance_upper_bound=params.band, workers=-1)
        if k == 1:
            dist, nb = dist[:, None], nb[:, None]
        valid = np.isfinite(dist)
        nb_safe = np.where(valid, nb, 0)
        w = np.where(valid, np.exp(-((dist / params.kernel) ** 2)), 0.0) * confidence[nb_safe]
        rel = centres.astype(np.float32)[:, None, :] - pts32[nb_safe]
        plane = np.einsum("qkj,qkj->qk", rel, nrm32[nb_safe])
        wsum = w.sum(axis=1)
        has = wsum > 1e-6
        val = np.where(has, (w * plane).sum(axis=1) / np.maximum(wsum, 1e-12), 0.0)
        val = np.clip(val, -params.band, params.band)
        flat[part[has]] = val[has]
    sdf = ndimage.gaussian_filter(sdf, 0.5)
    vol.sdf = sdf
    return vol, normals


def smoothed_field(vol: Volume, fill: float, inset: float) -> np.ndarray:
    """The field of the surface the tunnel is built on (seen by the radar, wrapped by the
    collision hulls): the lower of a Gaussian blur of width ``fill`` [m], which fills dents
    and creases narrower than about that and smooths scanner noise, and the raw surface moved
    ``inset`` [m] into the rock, so the result never lies more than ``inset`` behind the raw
    reconstruction: bumps, corners and objects stay, only things thinner than about
    ``2 * inset`` (cables, thin pipes) are lost."""
    if fill <= 0:
        return vol.sdf
    return np.minimum(ndimage.gaussian_filter(vol.sdf, fill / vol.voxel), vol.sdf + inset)


def extract_surface(
    vol: Volume,
    params: SurfaceParams,
    field: np.ndarray | None = None,
    max_triangles: int | None = None,
    path: str = "scan",
) -> Surface:
    """The closed zero isosurface of ``field`` (default ``vol.sdf``) with open3d's flying
    edges, normals into the open space, pieces that do not bound the open space removed,
    decimated to ``max_triangles`` (default ``params.max_triangles``)."""
    import open3d as o3d

    sdf = vol.sdf if field is None else field
    field = np.pad(sdf, 1, mode="constant", constant_values=-1.0)
    tmesh = o3d.t.geometry.TriangleMesh.create_isosurfaces(
        o3d.core.Tensor(np.ascontiguousarray(field.transpose(2, 1, 0))), [0.0]
    )
    verts = tmesh.vertex.positions.numpy().astype(np.float64)
    tris = tmesh.triangle.indices.numpy().astype(np.int64)
    if len(tris) == 0:
        raise TunnelImportError(path, "no surface could be reconstructed around the open space")
    verts = vol.to_world(verts - 1.0)
    mesh = o3d.geometry.TriangleMesh(
        o3d.utility.Vector3dVector(verts), o3d.utility.Vector3iVector(tris.astype(np.int32))
    )
    mesh.remove_duplicated_vertices()
    mesh.remove_degenerate_triangles()
    mesh.remove_unreferenced_vertices()

    # orientation: normals must point up the field (into the open space)
    surf = _surface(mesh)
    probe = surf.centroids() + 0.5 * vol.voxel * surf.triangle_normals()
    up = ndimage.map_coordinates(sdf, vol.to_index(probe).T, order=1, mode="nearest")
    if np.median(up) < 0:
        mesh.triangles = o3d.utility.Vector3iVector(np.asarray(mesh.triangles)[:, ::-1].copy())

    # keep the pieces that bound the open space (drop blobs around points inside the rock)
    label, _, _ = (np.asarray(a) for a in mesh.cluster_connected_triangles())
    surf = _surface(mesh)
    probe = surf.centroids() + 3.0 * vol.voxel * surf.triangle_normals()
    open_side = vol.sample_void(probe)
    share = np.bincount(label, weights=open_side) / np.maximum(np.bincount(label), 1)
    drop = share[label] < 0.5
    if drop.all():
        raise TunnelImportError(path, "no surface bounds the open space")
    mesh.remove_triangles_by_mask(drop)
    mesh.remove_unreferenced_vertices()

    limit = params.max_triangles if max_triangles is None else max_triangles
    if len(mesh.triangles) > limit:
        mesh = mesh.simplify_quadric_decimation(limit)
        mesh.remove_degenerate_triangles()
        mesh.remove_unreferenced_vertices()
    return _surface(mesh)


def _surface(mesh: object) -> Surface:
    import open3d as o3d

    assert isinstance(mesh, o3d.geometry.TriangleMesh)
    mesh.compute_vertex_normals()
    v = np.asarray(mesh.vertices).copy()
    t = np.asarray(mesh.triangles).astype(np.int64)
    n = np.asarray(mesh.vertex_normals).copy()
    return Surface(v, t, n)
