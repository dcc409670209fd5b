"""Deterministic synthetic scans of the paper's three scenes, as handheld-LiDAR point clouds.

* ``straight`` - a straight drift (the paper's Fig. 6).
* ``intersection`` - a drift with a cross junction where the route turns right (Figs. 7, 10).
* ``network`` - a longer network with two intersections, the second a sharper turn (Fig. 11).

Each scene is an implicit rock surface (drifts of arched profile joined with rounded junction
corners, shotcrete folds) scanned by ray casting from a walking operator's handheld scanner:
range noise, density that varies along the walk and with range, water ponding (specular
drop-outs and mirror ghosts below the floor), debris on the floor, dust in the air, a few SLAM
strays far away, and open ends where the scan stops in mid-drift. The same name always gives the
same bytes (on one platform and numpy version): every random draw comes from a seeded generator.

World frame: metres, z up; the first drift runs along +x from x = 0. :data:`LAYOUTS` holds the
geometry (centre lines, widths, the start, junctions and goal of each scene's route).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

#: Bump when the generated clouds change: cached scans of another version are regenerated.
SYNTH_VERSION = 4

Floor = Callable[[np.ndarray, np.ndarray], np.ndarray]
#: Half width [m] of an open end's cut across its drift (so it cuts its own drift only).
CUT_HALF_WIDTH = 6.0


@dataclasses.dataclass(frozen=True)
class Drift:
    """One drift: a centre line in plan, a width and an arched profile."""

    name: str
    centre: tuple[tuple[float, float], ...]
    """Plan-view centre line (x, y) [m]. A drift ends in a rounded face at a polyline end
    unless the scan is cut off before it (an open end)."""
    width: float = 5.0
    """Wall to wall [m] below the spring line."""
    height: float = 4.8
    """Floor to crown [m]."""
    wall_height: float = 3.1
    """Floor to spring line [m]: vertical walls below, an elliptic arch above."""
    fillet: float | None = None
    """Radius [m] of the rounded corners where this drift meets the ones before it (default:
    the layout's ``fillet``)."""


@dataclasses.dataclass(frozen=True)
class Layout:
    """A synthetic scene: drifts, where the scan stops, the operator's walk, and the route a
    scenario drives (for the documentation and the tests)."""

    name: str
    drifts: tuple[Drift, ...]
    floor: Floor
    """True floor height z(x, y) [m] before debris and ponding."""
    cuts: tuple[tuple[tuple[float, float], tuple[float, float]], ...]
    """Open ends: (point, outward direction) in plan; nothing beyond is scanned within
    :data:`CUT_HALF_WIDTH` of the point across the cut."""
    walks: tuple[tuple[tuple[float, float], ...], ...]
    """The operator's walks (plan polylines) [m]."""
    fillet: float
    """Radius [m] of the smooth union that rounds the junction corners."""
    start: tuple[float, float]
    """Where a scenario's machine starts (its articulation joint) [m]."""
    junctions: tuple[tuple[float, float], ...]
    """Junction centres along the route, in driving order [m]."""
    goal: tuple[float, float]
    """Where the route ends [m]."""
    turns: tuple[str, ...]
    """The turn the route takes at each junction ("right", "left")."""
    seed: int
    n_debris: int = 6
    n_ponds: int = 4

    @property
    def route(self) -> tuple[tuple[float, float], ...]:
        """Start, junctions, goal: the plan-view route a scenario drives."""
        return (self.start, *self.junctions, self.goal)


def _flat_grade(gx: float, gy: float) -> Floor:
    def f(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return gx * x + gy * y

    return f


def _network_floor(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    # level main drift, a 4 % decline south from the first junction, then level again
    return -0.003 * x + 0.04 * np.clip(y, -45.0, 0.0)


_H30 = (math.cos(math.radians(30.0)), math.sin(math.radians(30.0)))

LAYOUTS: dict[str, Layout] = {
    "straight": Layout(
        name="straight",
        drifts=(Drift("main", ((-15.0, 0.0), (75.0, 0.0)), width=4.8),),
        floor=_flat_grade(-0.015, 0.0),
        cuts=(((0.0, 0.0), (-1.0, 0.0)), ((60.0, 0.0), (1.0, 0.0))),
        walks=(((1.0, 0.0), (59.0, 0.0)),),
        fillet=0.0,
        start=(8.0, 0.0),
        junctions=(),
        goal=(54.0, 0.0),
        turns=(),
        seed=11,
    ),
    "intersection": Layout(
        name="intersection",
        drifts=(
            Drift("main", ((-15.0, 0.0), (75.0, 0.0)), width=5.0),
            Drift("left", ((40.0, 0.0), (40.0, 13.5)), width=4.8),
            # the route's branch: its corners cut back 10 m, as mine intersections are splayed
            # for the machines that turn there (a 10.8 m loader at full lock sweeps its bucket
            # corner round 7.7 m): the loader turning right at 6 km/h clears them
            Drift("right", ((40.0, 0.0), (40.0, -26.0)), width=5.0, fillet=10.0),
        ),
        floor=_flat_grade(-0.004, 0.01),
        cuts=(((0.0, 0.0), (-1.0, 0.0)), ((56.0, 0.0), (1.0, 0.0))),
        walks=(
            ((1.0, 0.0), (55.0, 0.0)),
            ((40.0, 0.0), (40.0, 12.0)),
            ((40.0, 0.0), (40.0, -24.0)),
        ),
        fillet=4.0,
        start=(8.0, 0.0),
        junctions=((40.0, 0.0),),
        goal=(40.0, -22.0),
        turns=("right",),
        seed=23,
    ),
    "network": Layout(
        name="network",
        drifts=(
            Drift("main", ((-15.0, 0.0), (75.0, 0.0)), width=5.0),
            Drift("stub", ((40.0, 0.0), (40.0, 11.0)), width=4.8),
            Drift("decline", ((40.0, 0.0), (40.0, -80.0)), width=5.0, fillet=10.0),
            Drift("west", ((40.0, -45.0), (28.0, -45.0)), width=4.8),
            Drift(
                "goal",
                ((40.0, -45.0), (40.0 + 27.0 * _H30[0], -45.0 + 27.0 * _H30[1])),
                width=5.0,
                fillet=10.0,
            ),
        ),
        floor=_network_floor,
        cuts=(((0.0, 0.0), (-1.0, 0.0)), ((56.0, 0.0), (1.0, 0.0)), ((40.0, -60.0), (0.0, -1.0))),
        walks=(
            ((1.0, 0.0), (55.0, 0.0)),
            ((40.0, 0.0), (40.0, 9.5)),
            ((40.0, 0.0), (40.0, -59.0)),
            ((40.0, -45.0), (30.0, -45.0)),
            ((40.0, -45.0), (40.0 + 25.0 * _H30[0], -45.0 + 25.0 * _H30[1])),
        ),
        fillet=4.0,
        start=(8.0, 0.0),
        junctions=((40.0, 0.0), (40.0, -45.0)),
        goal=(40.0 + 22.0 * _H30[0], -45.0 + 22.0 * _H30[1]),
        turns=("right", "left"),
        seed=37,
        n_debris=10,
        n_ponds=6,
    ),
}

SCENE_NAMES = tuple(LAYOUTS)


# --- the implicit scene ----------------------------------------------------------------------


def _polyline_distance(x: np.ndarray, y: np.ndarray, pts: np.ndarray) -> np.ndarray:
    best = np.full(x.shape, np.inf)
    for (ax, ay), (bx, by) in itertools.pairwise(pts):
        dx, dy = bx - ax, by - ay
        t = np.clip(((x - ax) * dx + (y - ay) * dy) / (dx * dx + dy * dy), 0.0, 1.0)
        best = np.minimum(best, np.hypot(x - ax - t * dx, y - ay - t * dy))
    return best


def _smin(a: np.ndarray, b: np.ndarray, k: float) -> np.ndarray:
    if k <= 0:
        return np.minimum(a, b)
    h = np.clip(0.5 + 0.5 * (b - a) / k, 0.0, 1.0)
    return b * (1.0 - h) + a * h - k * h * (1.0 - h)


class _Scene:
    """The rock as an implicit function: negative in the open space, positive in rock."""

    def __init__(self, layout: Layout, rng: np.random.Generator) -> None:
        self.layout = layout
        self.centres = [np.asarray(d.centre, dtype=np.float64) for d in layout.drifts]
        # shotcrete folds: a few smooth waves of random direction (amplitude ~5 cm)
        n_waves = 8
        dirs = rng.normal(size=(n_waves, 3))
        dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
        lam = rng.uniform(0.7, 3.0, n_waves)
        self.fold_k = dirs * (2 * np.pi / lam)[:, None]
        self.fold_phase = rng.uniform(0, 2 * np.pi, n_waves)
        self.fold_amp = rng.uniform(0.012, 0.025, n_waves)
        # debris mounds and ponds on the floor, along the walked centre lines
        walk_pts = np.concatenate([_resample(np.asarray(w), 0.5) for w in layout.walks])
        pick = rng.choice(len(walk_pts), layout.n_debris, replace=False)
        lateral = rng.uniform(-2.0, 2.0, layout.n_debris)
        jitter = rng.normal(size=(layout.n_debris, 2))
        jitter /= np.linalg.norm(jitter, axis=1, keepdims=True)
        self.debris = np.column_stack(
            [
                walk_pts[pick] + jitter * lateral[:, None],
                rng.uniform(0.15, 0.5, layout.n_debris),  # height [m]
                rng.uniform(0.35, 1.0, layout.n_debris),  # radius [m]
            ]
        )
        pick = rng.choice(len(walk_pts), layout.n_ponds, replace=False)
        self.ponds = np.column_stack(
            [
                walk_pts[pick] + rng.uniform(-1.2, 1.2, (layout.n_ponds, 2)),
                rng.uniform(0.8, 2.2, layout.n_ponds),  # semi-axis x [m]
                rng.uniform(0.5, 1.4, layout.n_ponds),  # semi-axis y [m]
            ]
        )

    def walls(self, p: np.ndarray) -> np.ndarray:
        """Signed distance-like value of walls and roof (negative inside the drifts)."""
        x, y, z = p[:, 0], p[:, 1], p[:, 2]
        w = z - self.layout.floor(x, y)
        out = None
        for drift, centre in zip(self.layout.drifts, self.centres, strict=True):
            rho = _polyline_distance(x, y, centre)
            hw, rise = drift.width / 2, drift.height - drift.wall_height
            dz = np.maximum(w - drift.wall_height, 0.0)
            q = np.sqrt((rho / hw) ** 2 + (dz / rise) ** 2)
            grad = np.sqrt((rho / hw**2) ** 2 + (dz / rise**2) ** 2) / np.maximum(q, 1e-9)
            d = np.where(dz > 0, (q - 1.0) / np.maximum(grad, 1e-9), rho - hw)
            k = self.layout.fillet if drift.fillet is None else drift.fillet
            out = d if out is None else _smin(out, d, k)
        folds = np.sin(p @ self.fold_k.T + self.fold_phase) @ self.fold_amp
        return out + folds

    def floor_scan(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Scanned floor height (debris on top, water in ponds) and the pond mask."""
        f = self.layout.floor(x, y) + 0.012 * np.sin(1.3 * x + 0.4) * np.cos(1.1 * y + 1.0)
        for dx, dy, h, r in self.debris:
            d2 = ((x - dx) ** 2 + (y - dy) ** 2) / r**2
            f = f + h * np.exp(-2.0 * d2) * (1.0 + 0.25 * np.sin(9.0 * x) * np.sin(7.0 * y))
        pond = np.zeros(x.shape, dtype=bool)
        for px, py, ax, ay in self.ponds:
            pond |= ((x - px) / ax) ** 2 + ((y - py) / ay) ** 2 < 1.0
        f = np.where(pond, self.layout.floor(x, y) - 0.03, f)
        return f, pond

    def rock(self, p: np.ndarray) -> np.ndarray:
        f, _ = self.floor_scan(p[:, 0], p[:, 1])
        return np.maximum(self.walls(p), f - p[:, 2])


def _resample(poly: np.ndarray, step: float) -> np.ndarray:
    seg = np.linalg.norm(np.diff(poly, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    t = np.arange(0.0, s[-1] + 1e-9, step)
    return np.column_stack([np.interp(t, s, poly[:, i]) for i in range(poly.shape[1])])


def _trace(scene: _Scene, origin: np.ndarray, dirs: np.ndarray, max_range: float) -> np.ndarray:
    """Distance along each ray to the rock (NaN when nothing within ``max_range``)."""
    t = np.full(len(dirs), 0.05)
    active = np.arange(len(dirs))
    hit = np.full(len(dirs), np.nan)
    prev = np.zeros(len(dirs))
    for _ in range(200):
        if not len(active):
            break
        p = origin[active] + dirs[active] * t[active, None]
        g = scene.rock(p)
        inside = g >= 0
        done = np.flatnonzero(inside)
        if len(done):
            idx = active[done]
            lo, hi = prev[idx], t[idx]
            for _b in range(8):  # bisect to ~1 mm
                mid = 0.5 * (lo + hi)
                gm = scene.rock(origin[idx] + dirs[idx] * mid[:, None])
                hi = np.where(gm >= 0, mid, hi)
                lo = np.where(gm >= 0, lo, mid)
            hit[idx] = hi
        keep = ~inside
        active = active[keep]
        g = g[keep]
        prev[active] = t[active]
        t[active] += np.maximum(-0.5 * g, 0.02)
        far = t[active] > max_range
        active = active[~far]
    return hit


# --- the scan --------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class SynthCloud:
    """A generated scan."""

    points: np.ndarray
    """(N, 3) float32 [m]."""
    intensity: np.ndarray
    """(N,) float32."""
    layout: Layout


def generate(name: str, density: float = 1.0) -> SynthCloud:
    """Generate the scene ``name`` (one of :data:`SCENE_NAMES`). ``density`` scales the number
    of rays (1.0: ~10-15 cm point spacing near the walk)."""
    if name not in LAYOUTS:
        raise KeyError(f"unknown synthetic scene {name!r} (known: {', '.join(SCENE_NAMES)})")
    layout = LAYOUTS[name]
    rng = np.random.default_rng(layout.seed)
    scene = _Scene(layout, rng)

    # the walk: scanner positions every 0.35 m with sway, ~1.6 m above the floor
    stations = []
    for walk in layout.walks:
        pts = _resample(np.asarray(walk, dtype=np.float64), 0.35)
        tangent = np.gradient(pts, axis=0)
        tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-9)
        normal = np.column_stack([-tangent[:, 1], tangent[:, 0]])
        s = np.arange(len(pts)) * 0.35
        sway = 0.3 * np.sin(s / 3.1 + rng.uniform(0, 6.3)) + 0.08 * rng.normal(size=len(pts))
        xy = pts + normal * sway[:, None]
        z = layout.floor(xy[:, 0], xy[:, 1]) + 1.6 + 0.05 * rng.normal(size=len(pts))
        stations.append(np.column_stack([xy, z]))
    origins_all = np.concatenate(stations)
    s_all = np.arange(len(origins_all)) * 0.35
    # density varies along the walk (operator pace, scanner rotation): 0.5x .. 1.5x
    rays_per = (
        density * 900 * (1.0 + 0.5 * np.sin(s_all / 13.0 + 1.0) * np.sin(s_all / 5.3))
    ).astype(int)
    origin = np.repeat(origins_all, rays_per, axis=0)
    dirs = rng.normal(size=(len(origin), 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)

    dist = _trace(scene, origin, dirs, max_range=30.0)
    ok = np.isfinite(dist)
    origin, dirs, dist = origin[ok], dirs[ok], dist[ok]
    pts = origin + dirs * dist[:, None]

    # ponding: water gives few returns (specular), and some mirror ghosts below the floor
    _, pond = scene.floor_scan(pts[:, 0], pts[:, 1])
    on_water = pond & (pts[:, 2] < layout.floor(pts[:, 0], pts[:, 1]) + 0.05)
    u = rng.uniform(size=len(pts))
    ghost = on_water & (u < 0.02)
    drop = on_water & (u >= 0.02) & (u < 0.8)
    extra = rng.uniform(2.5, 4.5, len(pts))
    pts = np.where(ghost[:, None], pts + dirs * extra[:, None], pts)
    # range noise (~2.5 cm) and a little isotropic noise
    pts = pts + dirs * (0.025 * rng.normal(size=len(pts)))[:, None]
    pts = pts + 0.006 * rng.normal(size=pts.shape)
    # dust in the air: a few returns from mid-air
    dust = rng.uniform(size=len(pts)) < 0.0006
    pts = np.where(dust[:, None], origin + dirs * rng.uniform(0.8, 3.0, (len(pts), 1)), pts)
    keep = ~drop
    for (cx, cy), (nx, ny) in layout.cuts:  # open ends: the scan stops here
        beyond = (pts[:, 0] - cx) * nx + (pts[:, 1] - cy) * ny > 0.0
        aside = np.abs((pts[:, 0] - cx) * -ny + (pts[:, 1] - cy) * nx)
        keep &= ~(beyond & (aside < CUT_HALF_WIDTH))
    incidence = np.abs(np.sum(dirs * _unit(pts - origin), axis=1))
    intensity = 40 + 150 * incidence * np.exp(-dist / 40.0) + 8 * rng.normal(size=len(pts))
    intensity = np.where(on_water, intensity * 0.3, intensity)
    pts, intensity = pts[keep], intensity[keep]

    # the SLAM map keeps one point per ~12 cm cell (the first by scan order)
    cells = np.floor(pts / 0.12).astype(np.int64)
    _, first = np.unique(cells, axis=0, return_index=True)
    first.sort()
    pts, intensity = pts[first], intensity[first]

    # a few SLAM strays far from the drift
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    strays = []
    for _ in range(4):
        centre = np.array(
            [rng.uniform(lo[0], hi[0]), hi[1] + rng.uniform(20, 60), rng.uniform(-5, 15)]
        )
        strays.append(centre + rng.normal(scale=0.8, size=(int(rng.integers(5, 40)), 3)))
    stray = np.concatenate(strays)
    pts = np.concatenate([pts, stray])
    intensity = np.concatenate([intensity, rng.uniform(5, 30, len(stray))])
    return SynthCloud(pts.astype(np.float32), np.clip(intensity, 0, 255).astype(np.float32), layout)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=1, keepdims=True), 1e-12)


def header_tag(name: str) -> str:
    """The PLY comment that identifies a generated scan and its generator version."""
    return f"lhd_mujoco synthetic scan {name} v{SYNTH_VERSION}"


def write_ply(path: str | Path, points: np.ndarray, intensity: np.ndarray, comment: str) -> None:
    """Binary little-endian PLY with float x, y, z, intensity (byte-for-byte deterministic)."""
    path = Path(path)
    n = len(points)
    header = (
        "ply\nformat binary_little_endian 1.0\n"
        f"comment {comment}\n"
        f"element vertex {n}\n"
        "property float x\nproperty float y\nproperty float z\nproperty float intensity\n"
        "end_header\n"
    )
    rec = np.empty(n, dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("i", "<f4")])
    rec["x"], rec["y"], rec["z"] = points[:, 0], points[:, 1], points[:, 2]
    rec["i"] = intensity
    tmp = path.with_name(f".{path.name}.tmp")
    path.parent.mkdir(parents=True, exist_ok=True)
    with tmp.open("wb") as f:
        f.write(header.encode("ascii"))
        f.write(rec.tobytes())
    tmp.replace(path)


def is_current(path: str | Path, name: str) -> bool:
    """Whether ``path`` is a scan written by this generator version for ``name``."""
    path = Path(path)
    if not path.is_file():
        return False
    with path.open("rb") as f:
        head = f.read(512).decode("latin-1")
    return f"comment {header_tag(name)}\n" in head


def synthesize(name: str, path: str | Path) -> Path:
    """Generate scene ``name`` and write it to ``path`` (PLY). Returns the path."""
    cloud = generate(name)
    write_ply(path, cloud.points, cloud.intensity, header_tag(name))
    return Path(path)
