"""Finding the floor and flattening it into a drivable surface that follows ramps.

The floor is the lowest dense layer of points. A coarse per-cell low percentile is made robust
with a median filter (debris sticks up, ponding and ghosts drop down, roof-only cells are far
above), refitted on the cells that agree, filled and smoothed, so the surface follows a drift's
grade and cross-fall without the bumps. From it the plan-view *footprint* is found: the cells
with floor below and roof above that no wall or tall obstacle occupies at machine height. Low
clutter inside the footprint (debris, ponding, ruts: everything under ``max_debris_height``) is
replaced by points on the smooth floor, as the paper flattened its floor by hand.
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
from scipy import ndimage

from lhd_mujoco.tunnel.errors import TunnelImportError
from lhd_mujoco.tunnel.grid import Raster, disk, fill_nearest, fill_small_holes, remove_small
from lhd_mujoco.tunnel.params import UP_AXES, FloorParams
from lhd_mujoco.tunnel.pointcloud import clusters

#: The roof test (``FloorParams.roof_drop``): a level surface with at least this many points
#: below it nearby is a roof (walls reach down to the floor with hundreds; strays below the
#: floor are a few points).
ROOF_TEST_POINTS = 20
#: Most plausible floor-to-roof height of a drift [m]; more means wrong units.
MAX_TUNNEL_HEIGHT = 40.0


@dataclasses.dataclass
class FloorModel:
    """The drivable floor and the open space's plan view."""

    raster: Raster
    height: np.ndarray
    """(ny, nx) floor height [m] at each cell centre, smooth, defined everywhere."""
    footprint: np.ndarray
    """(ny, nx) bool: free floor at machine height (walls and tall obstacles excluded)."""
    domain: np.ndarray
    """(ny, nx) bool: columns with scanned floor below and roof above (the open space lies
    inside these columns; the scan's open ends are capped where they stop)."""
    top: float
    """Highest point of the open space above the floor considered [m]."""
    clear_height: float
    """Median floor-to-roof height over the footprint [m]."""
    clutter: np.ndarray
    """(N,) bool per input point: small things standing free at machine height (removed)."""
    roof: np.ndarray
    """(ny, nx) height of the roof above the floor [m] over each cell (the open space's top)."""
    walls: np.ndarray
    """(ny, nx) bool: cells with walls or obstacles at machine height."""

    def height_at(self, xy: np.ndarray) -> np.ndarray:
        """Floor height [m] at plan points ``xy`` (N, 2+) (bilinear)."""
        return self.raster.sample(self.height, np.asarray(xy, dtype=np.float64).reshape(-1, 2))

    def in_footprint(self, xy: np.ndarray) -> np.ndarray:
        """Whether each plan point lies on the footprint."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        iy, ix = self.raster.index(xy)
        return self.raster.inside(xy) & self.footprint[iy, ix]

    @property
    def area(self) -> float:
        """Footprint area [m^2]."""
        return float(self.footprint.sum() * self.raster.cell**2)


def _cell_percentile(raster: Raster, pts: np.ndarray, q: float) -> np.ndarray:
    """Per-cell ``q`` quantile (0..1) of z (NaN in empty cells)."""
    if len(pts) == 0:
        return np.full(raster.shape, np.nan)
    iy, ix = raster.index(pts)
    key = iy * raster.shape[1] + ix
    order = np.lexsort((pts[:, 2], key))
    key_s, z_s = key[order], pts[order, 2]
    starts = np.flatnonzero(np.r_[True, key_s[1:] != key_s[:-1]])
    counts = np.diff(np.r_[starts, len(key_s)])
    pick = starts + np.floor(q * (counts - 1)).astype(int)
    out = np.full(raster.size, np.nan)
    out[key_s[starts]] = z_s[pick]
    return out.reshape(raster.shape)


def _points_below(
    raster: Raster, points: np.ndarray, z_ref: np.ndarray, reach: float, slab: float = 0.5
) -> np.ndarray:
    """(ny, nx) per cell of ``raster``: how many ``points`` lie within ``reach`` [m] of the
    cell in plan (a square) and below its ``z_ref`` [m] (by ``slab`` [m] height slices, the
    slice holding ``z_ref`` not counted; 0 where ``z_ref`` is NaN)."""
    iy, ix = raster.index(points[:, :2])
    z0 = float(points[:, 2].min())
    k = ((points[:, 2] - z0) / slab).astype(np.int64)
    hist = np.zeros((int(k.max()) + 1, *raster.shape), dtype=np.float32)
    np.add.at(hist, (k, iy, ix), 1.0)
    size = 2 * round(reach / raster.cell) + 1
    hist = ndimage.uniform_filter(hist, size=(1, size, size), mode="constant") * size * size
    cum = np.cumsum(hist, axis=0)  # points at or below each slice
    ok = np.isfinite(z_ref)
    out = np.zeros(raster.shape)
    r, c = np.nonzero(ok)
    kk = np.floor((z_ref[r, c] - z0) / slab).astype(np.int64) - 1
    inside = kk >= 0
    kk = np.minimum(kk, len(cum) - 1)
    out[r[inside], c[inside]] = np.rint(cum[kk[inside], r[inside], c[inside]])
    return out


def _closing(mask: np.ndarray, radius_cells: float) -> np.ndarray:
    """Binary closing by a disk that treats the raster's border as open (no erosion there)."""
    r = int(np.ceil(radius_cells)) + 1
    big = ndimage.binary_closing(np.pad(mask, r), disk(radius_cells), border_value=0)
    return big[r:-r, r:-r]


def _nan_median_filter(values: np.ndarray, size: int) -> np.ndarray:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN windows give NaN: wanted
        return ndimage.generic_filter(values, np.nanmedian, size=size, mode="constant", cval=np.nan)


#: Height slices of the wall band for the coverage test [m].
COVERAGE_SLICE = 0.2


def _solid_columns(
    raster: Raster, xy: np.ndarray, h: np.ndarray, params: FloorParams
) -> np.ndarray:
    """(ny, nx) bool: cells whose band points (with the 8 neighbours') fill at least
    ``wall_coverage`` of the wall band's height slices from the band's foot up to their
    highest point (see ``FloorParams.wall_coverage``)."""
    lo, hi = params.wall_band
    n = max(1, round((hi - lo) / COVERAGE_SLICE))
    if params.wall_coverage <= 0.0 or not len(h):
        return np.ones(raster.shape, dtype=bool)
    ok = raster.inside(xy)
    iy, ix = raster.index(xy[ok])
    k = np.clip(((h[ok] - lo) / (hi - lo) * n).astype(np.int64), 0, n - 1)
    occupied = np.zeros((*raster.shape, n), dtype=bool)
    occupied[iy, ix, k] = True
    occupied = ndimage.maximum_filter(occupied, size=(3, 3, 1))
    # from the band's foot up to the column's highest point: a low solid block fills its
    # own height, a sparse trace does not
    top = n - np.argmax(occupied[:, :, ::-1], axis=2)
    return occupied.sum(axis=2) >= params.wall_coverage * top


def _floating(
    raster: Raster, xy: np.ndarray, h: np.ndarray, level: np.ndarray, params: FloorParams
) -> np.ndarray:
    """(N,) bool per point: in a plan cell whose points above the floor and below the wall
    band's top all lie between ``float_gap`` above the band's foot and ``float_gap`` below
    its top (see ``FloorParams.float_gap``)."""
    lo, hi = params.wall_band
    gap = params.float_gap
    if gap <= 0.0 or not len(h):
        return np.zeros(len(h), dtype=bool)
    ok = raster.inside(xy) & (h > 0.25) & (h < hi)  # the roof above a gap does not count
    iy, ix = raster.index(xy[ok])
    key = iy * raster.shape[1] + ix
    low = np.full(raster.size, np.inf)
    high = np.full(raster.size, -np.inf)
    np.minimum.at(low, key, h[ok])
    np.maximum.at(high, key, h[ok])
    # a level surface there is the top of something standing (a block, a machine), no trace
    tops = np.bincount(key, weights=level[ok], minlength=raster.size)
    tops = tops > 0.5 * np.bincount(key, minlength=raster.size)
    floats = np.isfinite(low) & (low >= lo + gap) & (high <= hi - gap) & ~tops
    floats = floats.reshape(raster.shape)
    # small pieces, or pieces no taller than a person: a large overhang reaching higher (a
    # parked machine's body over its wheels) stays
    label, n = ndimage.label(floats, structure=np.ones((3, 3)))
    area = np.bincount(label.ravel(), minlength=n + 1) * raster.cell**2
    top = ndimage.maximum(high.reshape(raster.shape), label, index=np.arange(n + 1))
    person = (area <= params.float_max_area) | (top <= params.person_height)
    floats = (floats & person[label]).ravel()
    out = np.zeros(len(h), dtype=bool)
    out[np.flatnonzero(ok)] = floats[key]
    return out


def _people(
    raster: Raster,
    xy: np.ndarray,
    h: np.ndarray,
    label: np.ndarray,
    traces: np.ndarray,
    interior: np.ndarray,
    params: FloorParams,
) -> np.ndarray:
    """(N,) bool per point of the clusters ``label`` (the points above the floor): clusters
    standing free in the ``interior`` no taller than ``person_height`` and no larger than
    ``person_area`` in plan whose points mostly lie within 1 m of the ``traces`` already
    removed (see ``FloorParams.person_height``)."""
    if params.person_height <= 0.0 or not traces.any() or not len(h):
        return np.zeros(len(h), dtype=bool)
    trail = ndimage.binary_dilation(raster.count(xy[traces]) > 0, disk(1.0 / raster.cell))
    ok = raster.inside(xy)
    iy, ix = raster.index(np.where(ok[:, None], xy, raster.origin))
    n = int(label.max()) + 1
    count = np.bincount(label, minlength=n)
    free = np.bincount(label, weights=ok & interior[iy, ix], minlength=n) == count
    on_trail = np.bincount(label, weights=ok & trail[iy, ix], minlength=n) >= 0.5 * count
    top = np.zeros(n)
    np.maximum.at(top, label, np.where(h < params.min_roof_height, h, 0.0))
    cells = np.unique(label.astype(np.int64) * raster.size + iy * raster.shape[1] + ix)
    area = np.bincount(cells // raster.size, minlength=n) * raster.cell**2
    person = free & on_trail & (top <= params.person_height) & (area <= params.person_area)
    return person[label] & (h < params.min_roof_height)


def estimate_floor(
    points: np.ndarray, normals: np.ndarray, params: FloorParams, path: str = "scan"
) -> FloorModel:
    """Find the floor, the open space's plan view and its drivable footprint. ``normals``
    (unoriented) pick the level surfaces the floor is estimated from.

    Raises :class:`TunnelImportError` when the cloud has no floor with a roof above it (not a
    tunnel) or a floor-to-roof height no drift has (wrong units).
    """
    lo, hi = points.min(axis=0), points.max(axis=0)
    coarse = Raster.covering(lo, hi, params.estimate_cell, pad=1.0)
    level = np.abs(normals[:, 2]) > 0.85  # floor, roof, tops: not walls
    z_low = _cell_percentile(coarse, points[level], 0.1)
    if params.roof_drop > 0:
        # a roof over a stretch whose floor was not scanned is the lowest level surface of its
        # cells: the walls beside it reach down below it (a floor's walls rise above it)
        below = _points_below(coarse, points, z_low - params.roof_drop, params.roof_reach)
        z_low[below >= ROOF_TEST_POINTS] = np.nan
    win = max(3, round(params.median_window / params.estimate_cell) | 1)
    first = _nan_median_filter(z_low, win)
    agree = np.isfinite(z_low) & (z_low > first - 0.3) & (z_low < first + 0.15)
    if agree.sum() < 4:
        raise TunnelImportError(path, "no floor found: not a tunnel scan")
    kept = np.where(agree, z_low, np.nan)
    second = _nan_median_filter(kept, win)
    valid = np.isfinite(second)
    smooth = fill_nearest(np.where(valid, second, 0.0), valid)
    smooth = ndimage.gaussian_filter(smooth, params.smooth / params.estimate_cell, mode="nearest")

    raster = Raster.covering(lo, hi, params.cell, pad=1.0)
    cx, cy = raster.centres()
    gx, gy = np.meshgrid(cx, cy)
    height = coarse.sample(smooth, np.column_stack([gx.ravel(), gy.ravel()])).reshape(raster.shape)

    h = points[:, 2] - raster.sample(height, points)
    xy = points[:, :2]
    cells_per_m = 1.0 / params.cell
    floor_sup = raster.count(xy[(h > -0.2) & (h < 0.3)]) > 0
    roof_sup = raster.count(xy[h > params.min_roof_height]) > 0
    # scan shadows (floor behind parked equipment, the handheld scanner's blind zone where a
    # walk started, a sparse map's gaps) are bridged up to the walls, which bound both the
    # floor and the roof; holes up to max_hole_area are filled (larger ones are pillars
    # between drifts)
    wall_sup = raster.count(xy[(h > params.wall_band[0]) & (h < params.wall_band[1])]) > 0
    bridge = max(params.shadow_bridge, 1.0) * cells_per_m
    holes = int(params.max_hole_area / params.cell**2)
    roof_c = fill_small_holes(_closing(roof_sup | wall_sup, bridge), holes)
    seen = floor_sup | wall_sup
    if params.shadow_reach > 0:
        near = ndimage.distance_transform_edt(~floor_sup) <= params.shadow_reach * cells_per_m
        seen |= roof_sup & near
    floor_c = fill_small_holes(_closing(seen, bridge), holes)
    domain = fill_small_holes(roof_c & floor_c, holes)

    # clutter: small clusters standing free inside the open space at machine height (the
    # scanner's operator seen at every scan, dust, people), then specks too small to matter
    iy, ix = raster.index(xy)
    interior = ndimage.binary_erosion(domain, disk(0.6 * cells_per_m), border_value=0)
    above = np.flatnonzero(h > 0.25)  # clusters standing on the floor come apart from it
    label, sizes = clusters(points[above], params.clutter_voxel, connectivity=6)
    clutter = np.zeros(len(points), dtype=bool)
    clutter[above] = sizes[label] < params.clutter_points
    clutter &= interior[iy, ix] & (h < params.min_roof_height)
    if clutter.mean() > 0.3:
        raise TunnelImportError(
            path,
            f"{100 * clutter.mean():.0f}% of the points are scattered in the open space: "
            "not a scan of a tunnel's walls",
        )
    clutter[above] |= _people(raster, xy[above], h[above], label, clutter[above], interior, params)
    clutter |= _floating(raster, xy, h, level, params) & domain[iy, ix]
    band = (h > params.wall_band[0]) & (h < params.wall_band[1]) & ~clutter
    walls_all = raster.count(xy[band]) > 0
    solid = _solid_columns(raster, xy[band], h[band], params) & walls_all
    walls = remove_small(
        solid, int(params.min_obstacle_area / params.cell**2) + 1, structure=np.ones((3, 3))
    )
    # the traces that are no surface (people, the operator, dust) in the interior; wall points
    # a cell off a solid column stay (a wall's surface straddles cells)
    near_wall = ndimage.binary_dilation(walls, np.ones((3, 3), dtype=bool))
    clutter |= band & interior[iy, ix] & ~near_wall[iy, ix]
    free = domain & ~ndimage.binary_dilation(walls, disk(1.0))
    free = ndimage.binary_opening(free, disk(0.3 * cells_per_m))
    min_cells = int(params.min_area / params.cell**2)
    free = remove_small(free, min_cells)
    free = fill_small_holes(free, int(0.5 / params.cell**2))
    if free.sum() == 0:
        raise TunnelImportError(
            path,
            "no floor with a roof above it found: the cloud does not look like a tunnel scan "
            f"(needs at least {params.min_area:g} m^2 of floor under a roof higher than "
            f"{params.min_roof_height:g} m)",
        )

    # floor-to-roof height over the footprint: a units check
    top_h = np.full(raster.size, -np.inf)
    np.maximum.at(top_h, iy * raster.shape[1] + ix, np.where(clutter, -np.inf, h))
    top_h = top_h.reshape(raster.shape)[free]
    top_h = top_h[np.isfinite(top_h)]
    clear = float(np.median(top_h)) if len(top_h) else 0.0
    if clear > MAX_TUNNEL_HEIGHT:
        raise TunnelImportError(
            path,
            f"implausible floor-to-roof height {clear:.4g} m for a tunnel (are the coordinates "
            "millimetres? use --units mm)",
        )
    top = float(min(np.percentile(top_h, 99.5) + 0.5, 40.0)) if len(top_h) else 6.0
    # the roof over each column: the open space ends there (holes in the roof bridged)
    roof = np.full(raster.size, -np.inf)
    np.maximum.at(roof, iy * raster.shape[1] + ix, np.where(clutter, -np.inf, h))
    roof = ndimage.maximum_filter(roof.reshape(raster.shape), footprint=disk(0.3 * cells_per_m))
    roof = fill_nearest(roof, np.isfinite(roof) & (roof > params.min_roof_height))
    roof = np.minimum(roof + 0.3, top)
    return FloorModel(raster, height, free, domain, top, clear, clutter, roof, walls)


def standing_clutter(
    points: np.ndarray, floor: FloorModel, params: FloorParams, limit: int = 50
) -> list[dict[str, object]]:
    """Things standing on the drifts' floor that the flattening leaves (taller than
    ``max_debris_height``: parked equipment, a refuge chamber, a barrier, stacked material):
    the machine-height obstacles at least ``edge_margin`` + 0.5 m inside the open columns'
    edge, away from the walls, that do not reach the roof (rock corners). One dict each,
    largest first (at most ``limit``): ``xyz`` (plan centre, floor height there) [m],
    ``height`` above the floor [m], ``area_m2``."""
    r = floor.raster
    inner = ndimage.binary_erosion(
        floor.domain, disk((params.edge_margin + 0.5) / r.cell), border_value=0
    )
    label, n = ndimage.label(floor.walls & inner, structure=np.ones((3, 3)))
    if n == 0:
        return []
    area = np.bincount(label.ravel(), minlength=n + 1) * r.cell**2
    h = points[:, 2] - floor.height_at(points[:, :2])
    iy, ix = r.index(points)
    lab = np.where(r.inside(points), label[iy, ix], 0)
    # height: from the floor up through the points without a gap of 0.5 m (the roof above
    # does not count)
    standing = np.flatnonzero((lab > 0) & (h > params.wall_band[0]) & ~floor.clutter)
    order = standing[np.lexsort((h[standing], lab[standing]))]
    top = np.zeros(n + 1)
    for run in np.split(order, np.flatnonzero(np.diff(lab[order])) + 1):
        if not len(run):
            continue
        hs = h[run]
        gap = np.flatnonzero(np.diff(hs) > 0.5)
        top[lab[run[0]]] = hs[gap[0]] if len(gap) else hs[-1]
    out = []
    ys, xs = np.nonzero(label)
    cx = np.bincount(label[ys, xs], weights=r.xy(ys, xs)[:, 0], minlength=n + 1)
    cy = np.bincount(label[ys, xs], weights=r.xy(ys, xs)[:, 1], minlength=n + 1)
    cells = np.bincount(label[ys, xs], minlength=n + 1)
    roof = np.bincount(label[ys, xs], weights=floor.roof[ys, xs], minlength=n + 1)
    roof /= np.maximum(cells, 1)
    for k in np.argsort(-area[1:]) + 1:
        if area[k] < params.min_obstacle_area or top[k] <= params.max_debris_height:
            continue
        if top[k] > 0.85 * roof[k]:
            continue  # rock up to the roof: a wall's corner or a pillar, not clutter
        xy = np.array([cx[k] / cells[k], cy[k] / cells[k]])
        z = float(floor.height_at(xy[None, :])[0])
        out.append(
            {
                "xyz": [round(float(xy[0]), 2), round(float(xy[1]), 2), round(z, 2)],
                "height": round(float(top[k]), 2),
                "area_m2": round(float(area[k]), 2),
            }
        )
        if len(out) >= limit:
            break
    return out


def transients(
    points: np.ndarray, floor: FloorModel, limit: int = 20, gap: float = 1.0
) -> dict[str, object]:
    """What the importer removed as traces in the open space (``FloorModel.clutter``: the
    scanner's operator and people walking through a handheld map, dust): the point count and
    the stretches they lie in (plan components of the removed points' cells, joined across
    ``gap`` [m]), largest first (at most ``limit``): ``xy`` (plan centre) [m], ``extent``
    (plan size x, y) [m], ``top`` (highest point above the floor) [m], ``points``."""
    pts = points[floor.clutter]
    out: dict[str, object] = {"points": len(pts), "stretches": []}
    if not len(pts):
        return out
    r = floor.raster
    cells = r.count(pts[:, :2]) > 0
    joined = ndimage.binary_dilation(cells, disk(0.5 * gap / r.cell))
    label, n = ndimage.label(joined, structure=np.ones((3, 3)))
    iy, ix = r.index(pts)
    lab = label[iy, ix]
    h = pts[:, 2] - floor.height_at(pts[:, :2])
    counts = np.bincount(lab, minlength=n + 1)
    stretches = []
    for k in np.argsort(-counts[1:])[:limit] + 1:
        sel = lab == k
        lo, hi = pts[sel, :2].min(axis=0), pts[sel, :2].max(axis=0)
        stretches.append(
            {
                "xy": [round(float(v), 2) for v in (lo + hi) / 2],
                "extent": [round(float(v), 2) for v in hi - lo],
                "top": round(float(h[sel].max()), 2),
                "points": int(counts[k]),
            }
        )
    out["stretches"] = stretches
    return out


def up_axis_hint(
    points: np.ndarray, normals: np.ndarray, params: FloorParams, up_axis: str = "z"
) -> str:
    """Why a cloud with ``up_axis`` up did not look like a tunnel, for the user: which
    other axis of the scan would give a floor under a roof (the scan's x, y, z), or that
    none does. ``points`` and ``normals`` are in the world frame the import used."""
    # world columns of the scan's own axes: scan axis a is world column UP_AXES[up].index(a)
    order = UP_AXES[up_axis]
    scan_cols = {a: order.index("xyz".index(a)) for a in "xyz"}
    spans = np.percentile(points, 99, axis=0) - np.percentile(points, 1, axis=0)
    found = []
    for axis in "xyz":
        if axis == up_axis:
            continue
        up = scan_cols[axis]
        rest = [c for c in range(3) if c != up]
        cols = [*rest, up]
        try:
            fm = estimate_floor(points[:, cols], normals[:, cols], params)
        except TunnelImportError:
            continue
        found.append((fm.area, axis, fm.clear_height))
    span = ", ".join(f"{a} {spans[scan_cols[a]]:.1f} m" for a in "xyz")
    head = f"with the scan's {up_axis} axis up no floor lies under a roof (the scan spans {span})"
    if not found:
        return (
            f"{head}, and neither does it with another axis up: the cloud is no tunnel scan "
            "the importer can read (a drift needs a floor with a roof above it)"
        )
    found.sort(reverse=True)
    options = " or ".join(
        f"its {a} axis up ({area:.0f} m^2 of floor, {h:.1f} m to the roof): --up {a}"
        for area, a, h in found
    )
    return f"{head}; it looks like a tunnel with {options} (load.up_axis)"


def flatten(
    points: np.ndarray, floor: FloorModel, params: FloorParams
) -> tuple[np.ndarray, dict[str, int]]:
    """Replace low clutter on the footprint by a clean floor.

    Points lower than ``max_debris_height`` over the footprint (kept ``edge_margin`` from the
    walls) and points under the floor anywhere in the open space's columns are removed; the
    footprint is re-sampled on the smooth floor, four points a cell. Returns the points and
    the counts of what changed.
    """
    raster = floor.raster
    h = points[:, 2] - floor.height_at(points[:, :2])
    iy, ix = raster.index(points)
    inner = ndimage.binary_erosion(
        floor.footprint, disk(params.edge_margin / raster.cell), border_value=0
    )
    low_clutter = inner[iy, ix] & (h < params.max_debris_height)
    below = floor.domain[iy, ix] & (h < -0.15)
    drop = low_clutter | below | floor.clutter
    sub_y, sub_x = np.nonzero(inner)
    corner = np.column_stack(
        [raster.origin[0] + sub_x * raster.cell, raster.origin[1] + sub_y * raster.cell]
    )
    offsets = np.array([[0.25, 0.25], [0.75, 0.25], [0.25, 0.75], [0.75, 0.75]]) * raster.cell
    lattice = (corner[:, None, :] + offsets[None, :, :]).reshape(-1, 2)
    new = np.column_stack([lattice, floor.height_at(lattice)])
    counts = {
        "removed_low_clutter": int(low_clutter.sum()),
        "removed_below_floor": int((below & ~low_clutter).sum()),
        "removed_free_standing_clutter": int((floor.clutter & ~below & ~low_clutter).sum()),
        "floor_points_added": len(new),
    }
    return np.concatenate([points[~drop], new]), counts
