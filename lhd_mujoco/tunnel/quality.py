"""Quality figures of an imported tunnel, computed on the written MJCF with MuJoCo itself.

* **Fidelity.** From stations along every centre line, a horizontal fan at several heights and
  an upward fan across the drift; each ray is cast against the collision geometry (walls and
  floor) and against the scanned surface (the radar mesh). The figure is |d_collision -
  d_scanned| per ray: median and 95th percentile.
* **Leaks.** From the same stations, rays in all directions: a ray leaks when it gets more
  than ``leak_tolerance`` deep into scanned rock without meeting collision geometry (a ray
  grazing a corner or crossing a thin thing is judged at the next wall). The open ends of
  the scan must be capped: a ray out of each dead end along the drift must hit.
* **Clearance.** Each machine class passed in (a :class:`VehicleEnvelope`: the tunnel package
  knows no machine of its own) placed along the centre line of every drift wide enough for it
  (axles on the line, articulated to follow curves, pitched with the floor) as the two boxes of
  its frames' outline must touch no wall; per class, where it fits and where it does not, and
  the smallest wall clearance.

Contact bits and names are those of :mod:`lhd_mujoco.names`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from lhd_mujoco import names as C
from lhd_mujoco.tunnel.params import QualityParams, VehicleEnvelope
from lhd_mujoco.tunnel.topology import Route, RouteGraph
from lhd_mujoco.util.mjgeom import world_triangles

#: Ray origins closer than this to the scanned surface [m] (or inside something standing in
#: the drift) are skipped: the figures are measured from the open space.
STATION_CLEARANCE = 0.3


def _geom_ids(model: mujoco.MjModel, prefix: str) -> np.ndarray:
    out = []
    for g in range(model.ngeom):
        name = model.geom(g).name
        base = name.rsplit("/", 1)[-1]
        if base.startswith(prefix):
            out.append(g)
    return np.array(out, dtype=np.int64)


#: The last ray caster built: ((path, mtime, size), caster).
_CASTER: list[Any] = [None]


class RayCaster:
    """Casts rays against a tunnel's collision geometry and against its scanned surface.

    The geometry is the compiled MJCF's (MuJoCo reads the files): every collision geom
    (``wall_*`` hulls, the ``floor_*`` height field) and every radar geom, in world
    coordinates, as MuJoCo places them. The rays themselves are cast by open3d against a
    bounding-volume hierarchy of those triangles (MuJoCo's ``mj_multiRay`` tests every geom
    for every ray: minutes on a mine map of tens of thousands of hulls)."""

    def __new__(cls, tunnel_xml: str | Path) -> RayCaster:
        # the fidelity, leak and clearance figures of one import share one caster
        path = Path(tunnel_xml).resolve()
        key = (str(path), path.stat().st_mtime_ns, path.stat().st_size)
        if _CASTER[0] is not None and _CASTER[0][0] == key:
            return _CASTER[0][1]
        caster = super().__new__(cls)
        _CASTER[0] = (key, caster)
        return caster

    def __init__(self, tunnel_xml: str | Path) -> None:
        import open3d as o3d

        if getattr(self, "_scenes", None) is not None:
            return  # cached (see __new__)
        self.model = mujoco.MjModel.from_xml_path(str(tunnel_xml))
        self.data = mujoco.MjData(self.model)
        mujoco.mj_kinematics(self.model, self.data)
        walls = _geom_ids(self.model, C.TUNNEL_WALL_PREFIX)
        floors = _geom_ids(self.model, C.TUNNEL_FLOOR_PREFIX)
        self.collision = np.concatenate([walls, floors])
        radar = np.flatnonzero(self.model.geom_group == C.RADAR_GEOM_GROUP)
        self._scenes = {}
        for key, geoms in (("scan", radar), ("collision", self.collision)):
            v, f = world_triangles(self.model, self.data, geoms)
            scene = o3d.t.geometry.RaycastingScene()
            if len(f):
                scene.add_triangles(
                    o3d.core.Tensor(v.astype(np.float32)), o3d.core.Tensor(f.astype(np.uint32))
                )
            self._scenes[key] = scene
        del self.data  # the model stays (small next to its meshes' triangles in the scenes)

    def cast(
        self,
        origin: np.ndarray,
        dirs: np.ndarray,
        scan: bool,
        cutoff: float = 100.0,
        normals: np.ndarray | None = None,
    ) -> np.ndarray:
        """Distances [m] along unit ``dirs`` (K, 3) from ``origin`` (3,), NaN where nothing.
        ``normals`` (K, 3), if given, receives the surface normals at the hits."""
        import open3d as o3d

        dirs = np.asarray(dirs, dtype=np.float64).reshape(-1, 3)
        rays = np.hstack([np.broadcast_to(np.asarray(origin, np.float64), dirs.shape), dirs])
        ans = self._scenes["scan" if scan else "collision"].cast_rays(
            o3d.core.Tensor(rays.astype(np.float32))
        )
        t = ans["t_hit"].numpy().astype(np.float64)
        if normals is not None:
            normals.reshape(-1, 3)[:] = ans["primitive_normals"].numpy()
        return np.where(np.isfinite(t) & (t <= cutoff), t, np.nan)


def stations(graph: RouteGraph, spacing: float) -> list[tuple[np.ndarray, np.ndarray, int]]:
    """(floor point (3,), plan tangent (2,), edge id) every ``spacing`` [m] along each edge."""
    out = []
    for e in graph.edges.values():
        r = Route(e.polyline, e.widths, [e.a, e.b], [0.0, 0.0])
        for s in r.sample(spacing):
            p, heading = r.point_at(float(s))
            out.append((p, np.array([math.cos(heading), math.sin(heading)]), e.id))
    return out


def _fan(tangent: np.ndarray, n: int) -> np.ndarray:
    a = np.linspace(0.0, 2 * math.pi, n, endpoint=False) + math.atan2(tangent[1], tangent[0])
    return np.column_stack([np.cos(a), np.sin(a), np.zeros(n)])


def _up_fan(tangent: np.ndarray, n: int) -> np.ndarray:
    lat = np.array([-tangent[1], tangent[0], 0.0])
    a = np.linspace(math.radians(15), math.radians(165), n)
    return np.cos(a)[:, None] * lat[None, :] + np.sin(a)[:, None] * np.array([0.0, 0.0, 1.0])


def _sphere(n: int) -> np.ndarray:
    i = np.arange(n) + 0.5
    z = 1 - 2 * i / n
    r = np.sqrt(1 - z * z)
    phi = math.pi * (3 - math.sqrt(5)) * i
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


def fidelity_and_leaks(
    tunnel_xml: str | Path, graph: RouteGraph, params: QualityParams
) -> dict[str, Any]:
    """The fidelity and leak figures (see the module docstring)."""
    caster = RayCaster(tunnel_xml)
    rock = _RockDepth(tunnel_xml)
    errors: list[np.ndarray] = []
    worst_fid: list[tuple[float, list[float], list[float], float, float]] = []
    n_leak = n_escape = n_rays_leak = n_skipped = 0
    worst: list[dict[str, Any]] = []
    sphere = _sphere(64)
    for p, tangent, eid in stations(graph, params.station_spacing):
        # the centre line follows the tunnel, and may pass clutter standing in a drift
        # (parked equipment): rays start only from points in the scanned open space
        origins = [p + np.array([0.0, 0.0, h]) for h in (*params.fan_heights, 1.5)]
        open_ = rock.in_open_space(np.array(origins), STATION_CLEARANCE)
        n_skipped += int((~open_).sum())
        for h, ok_here in zip(params.fan_heights, open_[:-1], strict=True):
            if not ok_here:
                continue
            o = p + np.array([0.0, 0.0, h])
            dirs = _fan(tangent, params.fan_rays)
            if h == params.fan_heights[len(params.fan_heights) // 2]:
                dirs = np.vstack([dirs, _up_fan(tangent, params.up_rays)])
            ds, dc = caster.cast(o, dirs, True), caster.cast(o, dirs, False)
            ok = np.isfinite(ds) & np.isfinite(dc)
            err_here = np.abs(dc[ok] - ds[ok])
            errors.append(err_here)
            if len(err_here):
                k = int(np.argmax(err_here))
                j = np.flatnonzero(ok)[k]
                worst_fid.append(
                    (
                        float(err_here[k]),
                        np.round(o, 2).tolist(),
                        np.round(dirs[j], 3).tolist(),
                        float(ds[j]),
                        float(dc[j]),
                    )
                )
                worst_fid = sorted(worst_fid, reverse=True)[:5]
        if not open_[-1]:
            continue
        o = p + np.array([0.0, 0.0, 1.5])
        ds, dc = caster.cast(o, sphere, True), caster.cast(o, sphere, False)
        n_rays_leak += len(sphere)
        escape = ~np.isfinite(ds)
        leak = np.zeros(len(sphere), dtype=bool)
        for k in np.flatnonzero(~escape & ~(dc <= ds + params.leak_tolerance)):
            leak[k] = rock.leaks(o, sphere[k], dc[k], params.leak_tolerance)
        n_escape += int(escape.sum())
        n_leak += int(leak.sum())
        for k in np.flatnonzero(leak | escape)[: max(0, 5 - len(worst))]:
            worst.append(
                {
                    "edge": eid,
                    "origin": np.round(o, 2).tolist(),
                    "direction": np.round(sphere[k], 3).tolist(),
                    "scanned": None if escape[k] else round(float(ds[k]), 3),
                    "collision": None if not np.isfinite(dc[k]) else round(float(dc[k]), 3),
                }
            )
    err = np.concatenate(errors) if errors else np.zeros(0)
    # the ends: a ray out along the drift from each dead end must meet the rock
    ends = graph.ends()
    capped = 0
    end_rows = []
    for nid in ends:
        node = graph.nodes[nid]
        e = next(e for e in graph.edges.values() if nid in (e.a, e.b))
        poly = e.polyline if e.b == nid else e.polyline[::-1]
        d = poly[-1, :2] - poly[max(len(poly) - 5, 0), :2]
        d = d / max(np.linalg.norm(d), 1e-9)
        o = np.asarray(node.xyz) + np.array([0.0, 0.0, 1.5])
        dirs = np.array([[d[0], d[1], 0.0]])
        ds, dc = caster.cast(o, dirs, True)[0], caster.cast(o, dirs, False)[0]
        ok = bool(np.isfinite(dc) and (not np.isfinite(ds) or dc <= ds + params.leak_tolerance))
        capped += ok
        end_rows.append(
            {
                "node": nid,
                "capped_by_importer": node.capped,
                "closed": ok,
                "scanned": None if not np.isfinite(ds) else round(float(ds), 3),
                "collision": None if not np.isfinite(dc) else round(float(dc), 3),
            }
        )
    med = float(np.median(err)) if len(err) else float("nan")
    p95 = float(np.percentile(err, 95)) if len(err) else float("nan")
    return {
        "fidelity": {
            "rays": len(err),
            "origins_skipped": n_skipped,
            "median": round(med, 4),
            "p95": round(p95, 4),
            "max": round(float(err.max()), 4) if len(err) else None,
            "limit_median": params.fidelity_median,
            "limit_p95": params.fidelity_p95,
            "pass": bool(
                len(err) > 0 and med <= params.fidelity_median and p95 <= params.fidelity_p95
            ),
            "worst": [
                {
                    "error": round(e, 3),
                    "origin": o,
                    "direction": d,
                    "scanned": round(a, 3),
                    "collision": round(b, 3),
                }
                for e, o, d, a, b in worst_fid
            ],
        },
        "leaks": {
            "rays": n_rays_leak,
            "leaking": n_leak,
            "escaping_scanned_surface": n_escape,
            "tolerance": params.leak_tolerance,
            "ends": len(ends),
            "ends_closed": int(capped),
            "end_detail": end_rows,
            "examples": worst,
            "pass": bool(n_leak == 0 and n_escape == 0 and capped == len(ends)),
        },
    }


class _RockDepth:
    """Depth [m] of points inside the scanned rock, and where a ray is inside it (open3d on
    the scanned surface, which is closed)."""

    def __init__(self, tunnel_xml: str | Path) -> None:
        # the radar geom's triangles as the compiled model places them (visual.obj)
        self.scene = RayCaster(tunnel_xml)._scenes["scan"]

    def in_open_space(self, pts: np.ndarray, clearance: float) -> np.ndarray:
        """Whether each point (N, 3) lies in the open space (inside the closed scanned
        surface, not inside something standing in it) at least ``clearance`` [m] from it."""
        import open3d as o3d

        q = o3d.core.Tensor(np.asarray(pts, dtype=np.float32))
        inside = self.scene.compute_occupancy(q, nsamples=3).numpy() > 0.5
        return inside & (self.scene.compute_distance(q).numpy() >= clearance)

    def leaks(self, o: np.ndarray, d: np.ndarray, dc: float, tol: float) -> bool:
        """Whether the ray from ``o`` (in the open space) along ``d`` gets deeper than ``tol``
        into scanned rock before it meets collision at ``dc`` (NaN: never). Grazing a corner
        or crossing something thin is no leak; the next wall decides."""
        import open3d as o3d

        ray = o3d.core.Tensor(np.hstack([o, d])[None].astype(np.float32))
        hits = np.sort(self.scene.list_intersections(ray)["t_hit"].numpy())
        stop = dc if np.isfinite(dc) else np.inf
        for t_in, t_out in zip(
            hits[0::2], np.append(hits[1::2], np.inf)[: len(hits[0::2])], strict=True
        ):
            if t_in >= stop:
                return False
            end = min(t_out, stop, t_in + 50.0)
            t = np.arange(t_in, end, 0.02)
            if len(t) == 0:
                continue
            pts = (o[None, :] + t[:, None] * d[None, :]).astype(np.float32)
            depth = self.scene.compute_distance(o3d.core.Tensor(pts)).numpy()
            if depth.max() > tol:
                return True
        return not np.isfinite(dc)


# --- clearance -------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Placement:
    """The machine on a route: hinge point and the frames' yaw and pitch [rad]."""

    hinge: np.ndarray
    yaw_rear: float
    yaw_front: float
    pitch: float

    @property
    def articulation(self) -> float:
        return float((self.yaw_front - self.yaw_rear + math.pi) % (2 * math.pi) - math.pi)


def place(route: Route, s: float, floor_z: Any, vehicle: VehicleEnvelope) -> Placement:
    """Hinge at ``s`` [m] on the route, both axles on the centre line (how an articulated
    machine tracks a path), pitched with the floor. ``floor_z(xy) -> z``."""
    hinge = route.point_at(s)[0]
    rear = route.point_at(s - vehicle.axle_rear)[0]
    front = route.point_at(s + vehicle.axle_front)[0]
    zh, zr = (float(v) for v in floor_z(np.array([hinge[:2], rear[:2]])))
    hinge = np.array([hinge[0], hinge[1], zh])
    yaw_r = math.atan2(hinge[1] - rear[1], hinge[0] - rear[0])
    yaw_f = math.atan2(front[1] - hinge[1], front[0] - hinge[0])
    run = max(math.hypot(hinge[0] - rear[0], hinge[1] - rear[1]), 1e-6)
    pitch = -math.atan2(zh - zr, run)
    return Placement(hinge, yaw_r, yaw_f, pitch)


def _quat(yaw: float, pitch: float) -> np.ndarray:
    qy = np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
    qp = np.array([math.cos(pitch / 2), 0.0, math.sin(pitch / 2), 0.0])
    out = np.zeros(4)
    mujoco.mju_mulQuat(out, qy, qp)
    return out


class _Outlines:
    """Every machine class's outline (one box per frame, on mocap bodies) in one scene with the
    tunnel, compiled once, moved kinematically between placements; the classes not being
    checked wait far below the tunnel."""

    PARK = (0.0, 0.0, -1.0e4)
    ROLES = ("outline_rear", "outline_front")

    def __init__(
        self, tunnel_xml: str | Path, vehicles: Sequence[VehicleEnvelope], margin: float
    ) -> None:
        spec = mujoco.MjSpec()
        frame = spec.worldbody.add_frame()
        spec.attach(mujoco.MjSpec.from_file(str(tunnel_xml)), frame=frame, prefix="tunnel/")
        for k, vehicle in enumerate(vehicles):
            lo = vehicle.ground_clearance
            for role, x0, x1 in zip(
                self.ROLES, (-vehicle.rear, 0.0), (0.0, vehicle.front), strict=True
            ):
                body = spec.worldbody.add_body(name=f"{role}_{k}", mocap=True, pos=self.PARK)
                g = body.add_geom(name=f"{role}_{k}", type=mujoco.mjtGeom.mjGEOM_BOX)
                g.size = [(x1 - x0) / 2, vehicle.width / 2, (vehicle.height - lo) / 2]
                g.pos = [(x0 + x1) / 2, 0.0, lo + (vehicle.height - lo) / 2]
                g.contype, g.conaffinity = C.LHD_CONTYPE, C.LHD_CONAFFINITY
                g.margin = margin
        self.model = spec.compile()
        m = self.model
        self.mocap = [
            [int(m.body_mocapid[m.body(f"{r}_{k}").id]) for r in self.ROLES]
            for k in range(len(vehicles))
        ]
        self.is_outline = np.zeros(m.ngeom, bool)
        self.role: dict[int, str] = {}
        for k in range(len(vehicles)):
            for r in self.ROLES:
                g = m.geom(f"{r}_{k}").id
                self.is_outline[g] = True
                self.role[g] = r
        self.margin = margin
        self.data = mujoco.MjData(m)
        self.active: int | None = None

    def clearance(self, k: int, pl: Placement) -> tuple[float, str]:
        """Smallest distance [m] from class ``k``'s outline to the tunnel (negative: touching),
        capped at the margin, and the geoms nearest."""
        m, d = self.model, self.data
        if self.active != k:
            if self.active is not None:
                for mocap in self.mocap[self.active]:
                    d.mocap_pos[mocap] = self.PARK
            self.active = k
        for mocap, yaw in zip(self.mocap[k], (pl.yaw_rear, pl.yaw_front), strict=True):
            d.mocap_pos[mocap] = pl.hinge
            d.mocap_quat[mocap] = _quat(yaw, pl.pitch)
        mujoco.mj_fwdPosition(m, d)
        best, name = self.margin, ""
        for i in range(d.ncon):
            g1, g2 = (int(g) for g in d.contact.geom[i])
            if self.is_outline[g2]:
                g1, g2 = g2, g1
            if self.is_outline[g1] and d.contact.dist[i] < best:
                best = float(d.contact.dist[i])
                name = f"{self.role[g1]} / {m.geom(g2).name}"
        return best, name


#: Heights above the floor [m] at which the room beside the centre line is measured.
_ROOM_HEIGHTS = (0.3, 0.8, 1.5, 2.2)


def _side_room(caster: RayCaster, route: Route) -> np.ndarray:
    """Room [m] from the centre line to the scanned surface on the nearer side, over the
    machine's height, at each polyline point of ``route``."""
    out = np.full(len(route.polyline), np.inf)
    s = route.s
    for i, p in enumerate(route.polyline):
        h = route.heading_at(float(s[i]))
        lat = np.array([-math.sin(h), math.cos(h), 0.0])
        dirs = np.array([lat, -lat])
        for z in _ROOM_HEIGHTS:
            d = caster.cast(p + np.array([0.0, 0.0, z]), dirs, True)
            out[i] = min(out[i], float(np.nanmin(np.where(np.isfinite(d), d, np.inf))))
    return out


def clearance(
    tunnel_xml: str | Path, graph: RouteGraph, floor_z: Any, params: QualityParams
) -> dict[str, Any]:
    """The clearance figure of every machine class in ``params.vehicles``: where it fits and
    where it does not, and whether the collision geometry leaves it free where it fits. A
    placement is checked where the scanned surface leaves the machine's half width plus the
    margin on both sides of the centre line along its whole length and height."""
    if not params.vehicles:
        return {"pass": True, "vehicles": {}, "note": "no machine class given: not checked"}
    caster = RayCaster(tunnel_xml)
    routes = [Route(e.polyline, e.widths, [e.a, e.b], [0.0, 0.0]) for e in graph.edges.values()]
    sides = [_side_room(caster, r) for r in routes]
    outlines = _Outlines(tunnel_xml, params.vehicles, params.clearance_margin)
    per: dict[str, Any] = {}
    for k, vehicle in enumerate(params.vehicles):
        per[vehicle.name] = _clearance_of(
            outlines, k, graph, routes, sides, floor_z, params, vehicle
        )
    first = per[params.vehicles[0].name]
    return {
        # the first class's figures at the top level (what a summary shows)
        **{k: first[k] for k in ("placements", "touching", "min_clearance", "examples")},
        "vehicles": per,
        "pass": bool(
            all(v["touching"] == 0 for v in per.values())
            and any(v["placements"] > 0 for v in per.values())
        ),
    }


def _clearance_of(
    outlines: _Outlines,
    k: int,
    graph: RouteGraph,
    routes: list[Route],
    sides: list[np.ndarray],
    floor_z: Any,
    params: QualityParams,
    vehicle: VehicleEnvelope,
) -> dict[str, Any]:
    body = np.linspace(-vehicle.rear, vehicle.front, 23)
    room = vehicle.width / 2 + params.clearance_margin
    max_artic = math.radians(vehicle.max_articulation)
    rows, placements, touching, worst = [], 0, 0, params.clearance_margin
    fits_m = misses_m = 0.0
    examples: list[dict[str, Any]] = []
    for e, route, side in zip(graph.edges.values(), routes, sides, strict=True):
        lo, hi = vehicle.rear, route.length - vehicle.front
        row: dict[str, Any] = {
            "edge": e.id,
            "length": round(route.length, 2),
            "min_width": round(float(np.min(e.widths)), 3),
        }
        if hi < lo:
            row["checked"] = False
            row["reason"] = "shorter than the machine"
            rows.append(row)
            continue
        s_all = np.arange(lo, hi + 1e-9, params.clearance_spacing)
        fits = [s for s in s_all if np.interp(s + body, route.s, side).min() >= room]
        row["placements"] = len(fits)
        row["skipped_narrow"] = len(s_all) - len(fits)
        narrow = [s for s in s_all if s not in fits]
        if narrow:
            row["narrow_at"] = [
                np.round(route.point_at(float(s))[0][:2], 1).tolist() for s in narrow[:3]
            ]
        fits_m += len(fits) * params.clearance_spacing
        misses_m += len(narrow) * params.clearance_spacing
        n_touch, e_min = 0, params.clearance_margin
        for s in fits:
            pl = place(route, float(s), floor_z, vehicle)
            if abs(pl.articulation) > max_artic:
                row["skipped_sharp"] = row.get("skipped_sharp", 0) + 1
                continue
            c, wall = outlines.clearance(k, pl)
            placements += 1
            e_min = min(e_min, c)
            if c < 0:
                n_touch += 1
                if len(examples) < 5:
                    examples.append(
                        {
                            "edge": e.id,
                            "s": round(float(s), 2),
                            "hinge": np.round(pl.hinge, 2).tolist(),
                            "geoms": wall,
                            "depth": round(-c, 3),
                        }
                    )
        row["checked"] = bool(fits)
        row["touching"] = n_touch
        row["min_clearance"] = round(e_min, 3)
        touching += n_touch
        worst = min(worst, e_min)
        rows.append(row)
    return {
        "vehicle": dataclasses.asdict(vehicle),
        "width_needed": round(vehicle.width + 2 * params.clearance_margin, 3),
        "fits_m": round(fits_m, 1),
        "too_narrow_m": round(misses_m, 1),
        "placements": placements,
        "touching": touching,
        "min_clearance": round(worst, 3),
        "clearance_cap": params.clearance_margin,
        "drifts": rows,
        "examples": examples,
    }
