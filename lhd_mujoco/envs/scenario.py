"""Scenarios: a tunnel with a start, a goal, an optional mid point and a step limit.

``configs/scenarios/<name>.toml`` holds each bundled scenario (the paper's three scenes). The
tunnel is ``synthetic:<name>`` (the bundled synthetic scan, imported through the same pipeline
as a real scan and cached in ``meshes/<name>/``), ``procedural:<name>`` (box tunnels for tests),
``scan:<file>`` (a real laser scan, relative to ``paths.SHARED_DATA_DIR`` or absolute, read in
place and imported on first use into ``meshes/<id>/``, cached), or the path of an imported tunnel
folder. ``via`` lists points the route passes in order (a route through several junctions).
Points name a route-graph node, the node nearest to a
point, a distance along a route between two nodes, or plain coordinates (see ``PointRef``).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from lhd_mujoco import paths
from lhd_mujoco.config import LhdCfg, PointRef, ScenarioCfg, from_dict, load_toml
from lhd_mujoco.machine.envelope import import_params
from lhd_mujoco.machine.scene import Pose, TunnelSource
from lhd_mujoco.tunnel import procedural
from lhd_mujoco.tunnel.errors import TunnelImportError
from lhd_mujoco.tunnel.pipeline import ensure_synthetic_tunnel, import_tunnel
from lhd_mujoco.tunnel.topology import RouteGraph
from lhd_mujoco.util.polyline import Polyline


def scenario_config(name_or_path: str) -> ScenarioCfg:
    """A bundled scenario by name (``configs/scenarios/<name>.toml``) or a TOML file path."""
    path = Path(name_or_path)
    if not path.suffix:
        path = paths.CONFIGS_DIR / "scenarios" / f"{name_or_path}.toml"
    if not path.is_file():
        known = sorted(p.stem for p in (paths.CONFIGS_DIR / "scenarios").glob("*.toml"))
        raise ValueError(f"{path}: no such scenario (bundled: {', '.join(known)})")
    return from_dict(ScenarioCfg, load_toml(path), where=str(path))


def route_configs(refs: list[str] | tuple[str, ...]) -> list[ScenarioCfg]:
    """Scenarios from bundled names, scenario TOMLs and folders of them (their ``*.toml``,
    in name order), in the order given."""
    out = []
    for ref in refs:
        path = Path(ref)
        if not path.is_absolute() and not path.exists():
            path = paths.REPO_DIR / ref
        if path.is_dir():
            files = sorted(path.glob("*.toml"))
            if not files:
                raise ValueError(f"{ref}: a folder without scenario files (*.toml)")
            out += [scenario_config(str(f)) for f in files]
        else:
            out.append(scenario_config(str(path) if path.is_file() else ref))
    return out


#: Floor grade between the axles above which a start is pitched with the floor [m/m].
PITCHED_START_GRADE = 0.02
#: How far before and after a junction the route's turn there is measured [m].
TURN_SPAN = 8.0


@dataclasses.dataclass
class Scenario:
    """A scenario resolved against its tunnel: world coordinates of everything."""

    cfg: ScenarioCfg
    tunnel: TunnelSource
    start: np.ndarray  # (3,) front-axle start point on the floor [m]
    start_yaw: float  # [rad]
    goal: np.ndarray  # (3,) [m]
    mid: np.ndarray | None  # (3,) [m]
    route: Polyline | None  # centre line start -> (mid ->) goal, if the tunnel has one
    route_nodes: np.ndarray  # (K, 2) route-graph nodes along the route (junctions, ends) [m]
    junctions: np.ndarray  # (J, 2) intersections of the tunnel [m]
    floor: Callable[[np.ndarray], float] | None = None
    """Floor height [m] under a plan point (imported tunnels: from the route graph)."""
    _turns: list[tuple[float, float]] | None = dataclasses.field(
        default=None, repr=False, compare=False
    )

    def junctions_along_route(self, within: float = 3.0) -> list[float]:
        """Distances along the route [m] of the intersections it passes (those within
        ``within`` [m] of it), in order."""
        if self.route is None:
            return []
        pts = self.route.points
        return sorted(
            self.route.project(j)
            for j in self.junctions
            if np.linalg.norm(np.asarray(j) - pts, axis=1).min() < within
        )

    def junction_turns(self, span: float = TURN_SPAN) -> list[tuple[float, float]]:
        """``(s, turn)`` of each intersection along the route (``junctions_along_route``):
        its distance along the route [m] and the route's turn there [deg, positive left], its
        heading ``span`` m after the junction against ``span`` m before."""
        if self._turns is None:
            out = []
            for s in self.junctions_along_route():
                before = self.route.heading_at(max(s - span, 0.0))
                after = self.route.heading_at(min(s + span, self.route.length))
                out.append((s, math.degrees(math.remainder(after - before, math.tau))))
            self._turns = out
        return self._turns

    def _start_slope(self, lhd: LhdCfg) -> float:
        """Floor rise from the rear axle to the front axle at the start [m] (0 below
        ``PITCHED_START_GRADE``: the synthetic scenes' starts stay exactly level, as measured)."""
        if self.floor is None:
            return 0.0
        base = lhd.front_axle_to_joint + lhd.rear_axle_to_joint
        c, s = math.cos(self.start_yaw), math.sin(self.start_yaw)
        rise = float(self.start[2]) - self.floor(self.start[:2] - base * np.array([c, s]))
        return rise if abs(rise) > PITCHED_START_GRADE * base else 0.0

    def start_pose(self, lhd: LhdCfg) -> Pose:
        """The machine's pose with its front axle on the start point (on a sloping floor the
        hinge stands at the floor height between the axles, see :meth:`start_pitch`)."""
        c, s = math.cos(self.start_yaw), math.sin(self.start_yaw)
        x = self.start[0] - lhd.front_axle_to_joint * c
        y = self.start[1] - lhd.front_axle_to_joint * s
        base = lhd.front_axle_to_joint + lhd.rear_axle_to_joint
        z = float(self.start[2]) - self._start_slope(lhd) * lhd.front_axle_to_joint / base
        return Pose(float(x), float(y), float(self.start_yaw), float(z))

    def start_pitch(self, lhd: LhdCfg) -> float:
        """The machine's pitch at the start [rad] (positive nose down, about its y axis): the
        floor's slope between the axles, so that on a ramp it stands on its tyres."""
        base = lhd.front_axle_to_joint + lhd.rear_axle_to_joint
        return -math.atan2(self._start_slope(lhd), base)


# --- tunnels without a route graph: the procedural box tunnels ------------------------------
def _procedural(name: str) -> procedural.ProceduralTunnel:
    makers = {
        "straight": procedural.straight_drift,
        "t_junction": procedural.t_junction,
        "crossing": procedural.crossing,
    }
    if name not in makers:
        raise ValueError(f"procedural:{name}: unknown procedural tunnel (known: {sorted(makers)})")
    return makers[name]()


def _xy_point(ref: PointRef, what: str) -> np.ndarray:
    if ref.xy is None:
        raise ValueError(f"{what}: this tunnel has no route graph; give the point as xy = [x, y]")
    return np.array([ref.xy[0], ref.xy[1], 0.0])


def _resolve_procedural(cfg: ScenarioCfg, name: str) -> Scenario:
    tunnel = _procedural(name)
    start = _xy_point(cfg.start, "start")
    goal = _xy_point(cfg.goal, "goal")
    mid = _xy_point(cfg.mid, "mid") if cfg.mid is not None else None
    line = procedural.route_xy(tunnel)
    route = Polyline(line[int(np.argmin(np.linalg.norm(line - start[:2], axis=1))) :])
    yaw = math.radians(cfg.start.yaw) if cfg.start.yaw is not None else _heading(route, 0.0)
    junctions = np.array([tunnel.junction]) if tunnel.junction else np.zeros((0, 2))
    nodes = np.vstack([junctions, route.points[-1:]]) if len(junctions) else route.points[-1:]
    return Scenario(cfg, tunnel, start, yaw, goal, mid, route, nodes, junctions)


def _heading(route: Polyline, s: float, baseline: float = 4.0) -> float:
    """Direction of the route at ``s`` over ``baseline`` metres (scanned centre lines wiggle)."""
    a, b = route.position(s), route.position(s + baseline)
    return math.atan2(b[1] - a[1], b[0] - a[0])


# --- imported tunnels with a route graph -----------------------------------------------------
def _on_edge(graph, xy) -> tuple[int, int, float]:
    """The edge nearest to plan point ``xy``: (edge id, polyline index, distance [m])."""
    q = np.asarray(xy, dtype=float)[:2]
    best = (-1, 0, math.inf)
    for e in graph.edges.values():
        d = np.linalg.norm(e.polyline[:, :2] - q, axis=1)
        i = int(np.argmin(d))
        if d[i] < best[2]:
            best = (e.id, i, float(d[i]))
    return best


def _floor_z(graph, xy) -> float:
    """Floor height under ``xy`` [m], from the nearest centre-line point."""
    eid, i, _ = _on_edge(graph, xy)
    return float(graph.edges[eid].polyline[i, 2])


def _node_xyz(graph, node: int) -> np.ndarray:
    return np.asarray(graph.nodes[node].xyz, dtype=float)


def _route_between(graph, p: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, list[int]]:
    """The shortest centre-line path (N, 3) from ``p`` to ``q`` and the nodes it passes."""
    ep, ip, _ = _on_edge(graph, p)
    eq, iq, _ = _on_edge(graph, q)
    e1, e2 = graph.edges[ep], graph.edges[eq]
    if ep == eq:
        poly = e1.polyline[ip : iq + 1] if ip <= iq else e1.polyline[iq : ip + 1][::-1]
        return np.vstack([p, poly, q]), []

    def head(edge, i, node):  # from the point at index i along the edge to ``node``
        return edge.polyline[: i + 1][::-1] if node == edge.a else edge.polyline[i:]

    best = None
    for u in {e1.a, e1.b}:
        for v in {e2.a, e2.b}:
            try:
                mid = graph.path(u, v)
            except ValueError:
                continue
            first, last = head(e1, ip, u), head(e2, iq, v)[::-1]
            pts = np.vstack([p, first, mid.polyline, last, q])
            length = float(np.linalg.norm(np.diff(pts[:, :2], axis=0), axis=1).sum())
            if best is None or length < best[0]:
                best = (length, pts, list(mid.nodes))
    if best is None:
        raise ValueError("the start and the goal are not connected in the route graph")
    return best[1], best[2]


def _resolve_graph_point(graph, ref: PointRef, what: str) -> np.ndarray:
    if ref.xy is not None:
        return np.array([ref.xy[0], ref.xy[1], _floor_z(graph, ref.xy)])
    if ref.near is not None:
        return _node_xyz(graph, graph.nearest_node(ref.near))
    if ref.node is not None:
        if ref.node not in graph.nodes:
            raise ValueError(f"{what}: the route graph has no node {ref.node}")
        return _node_xyz(graph, ref.node)
    a, b = ref.along
    route = graph.path(a, b)
    s = ref.s if ref.s >= 0 else route.length + ref.s
    if not 0.0 <= s <= route.length:
        raise ValueError(f"{what}: s = {ref.s} is outside the {route.length:.1f} m route {a}->{b}")
    xyz, _ = route.point_at(s)
    return np.asarray(xyz, dtype=float)


def _resolve_imported(cfg: ScenarioCfg, folder: Path) -> Scenario:
    graph = RouteGraph.load(folder / "route.json")
    start = _resolve_graph_point(graph, cfg.start, "start")
    goal = _resolve_graph_point(graph, cfg.goal, "goal")
    mid = _resolve_graph_point(graph, cfg.mid, "mid") if cfg.mid is not None else None
    passes = [_resolve_graph_point(graph, p, f"via[{i}]") for i, p in enumerate(cfg.via)]
    via = [start, *([mid] if mid is not None else []), *passes, goal]
    pieces, node_ids = [], []
    for a, b in itertools.pairwise(via):
        poly, nodes = _route_between(graph, a, b)
        pieces.append(poly[:, :2])
        node_ids += nodes
    route = Polyline(np.vstack(pieces))
    yaw = math.radians(cfg.start.yaw) if cfg.start.yaw is not None else _heading(route, 0.0)
    node_xy = [_node_xyz(graph, n)[:2] for n in node_ids] + [goal[:2]]
    junctions = np.array([_node_xyz(graph, n)[:2] for n in graph.junctions()]).reshape(-1, 2)
    return Scenario(
        cfg,
        folder / "tunnel.xml",
        start,
        yaw,
        goal,
        mid,
        route,
        np.array(node_xy).reshape(-1, 2),
        junctions,
        floor=lambda xy: _floor_z(graph, xy),
    )


def scan_path(name: str) -> Path:
    """The scan file a ``scan:<name>`` tunnel names (relative to ``paths.SHARED_DATA_DIR``)."""
    path = Path(name)
    return path if path.is_absolute() else paths.SHARED_DATA_DIR / path


def scan_tunnel_dir(name: str) -> Path:
    """Where a ``scan:<name>`` tunnel is imported: ``paths.MESHES_DIR/<id>``, the id the scan's
    folder (``jinchuan_drift_0421/x.pcd`` -> ``jinchuan_drift_0421``), or its stem for a scan
    lying directly in the shared folder or given by an absolute path outside it."""
    path = scan_path(name)
    try:
        rel = path.relative_to(paths.SHARED_DATA_DIR)
    except ValueError:
        rel = None
    ident = rel.parts[0] if rel is not None and len(rel.parts) > 1 else path.stem
    return paths.MESHES_DIR / ident


def ensure_scan_tunnel(name: str, progress: bool = False) -> Path:
    """Import (or reuse the cached import of) the scan a ``scan:<name>`` tunnel names."""
    path = scan_path(name)
    if not path.is_file():
        raise ValueError(f"scan:{name}: no such scan file ({path})")
    try:
        res = import_tunnel(path, scan_tunnel_dir(name), import_params(), progress=progress)
    except TunnelImportError as e:
        raise ValueError(f"scan:{name}: {e}") from None
    return Path(res.out_dir)


def resolve_scenario(cfg: ScenarioCfg) -> Scenario:
    """Build (or reuse) the scenario's tunnel and resolve its points to world coordinates."""
    kind, _, name = cfg.tunnel.partition(":")
    if kind == "procedural" and name:
        if cfg.via:
            raise ValueError(f"{cfg.tunnel}: via points need a tunnel with a route graph")
        return _resolve_procedural(cfg, name)
    if kind == "scan" and name:
        return _resolve_imported(cfg, ensure_scan_tunnel(name))
    if kind == "synthetic" and name:
        return _resolve_imported(cfg, Path(ensure_synthetic_tunnel(name, import_params()).out_dir))
    folder = Path(cfg.tunnel)
    if not folder.is_absolute():
        folder = paths.REPO_DIR / folder
    if not (folder / "tunnel.xml").is_file():
        raise ValueError(f"{cfg.tunnel}: not an imported tunnel folder (no tunnel.xml)")
    return _resolve_imported(cfg, folder)
