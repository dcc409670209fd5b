"""The route graph: drivable centre lines, junctions, dead ends and widths.

``route.json`` beside each tunnel holds it; :meth:`RouteGraph.load` reads it. A scenario names
its start, mid and goal points by node or by distance along a route::

    graph = RouteGraph.load("meshes/intersection/route.json")
    start = graph.nearest_node([8.0, 0.0])            # a node near a plan point
    goal = graph.nearest_node([40.0, -22.0], kind="end")
    route = graph.path(start, goal)                    # shortest by length
    xyz, heading = route.point_at(6.0)                 # 6 m along the route from the start
    xyz, heading = route.point_at(-4.0)                # 4 m before the goal
    junction_s = route.node_distances[1]               # where the route crosses its junction

Coordinates are the tunnel's world frame (metres, z up); ``xyz`` are floor-level points on the
centre line, ``heading`` the direction of travel in the plan (atan2, radians).

The graph is extracted from the drivable footprint: opened (so notches do not branch), thinned
to a one-cell skeleton, traced into edges between junctions and ends, pruned of side openings
shallower than ``min_branch_length`` (refuge bays, niches), junctions closer than
``merge_junctions`` merged, centre lines smoothed and resampled, and widths measured wall to wall
at ``width_height`` above the floor.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import networkx as nx
import numpy as np
from scipy import ndimage

from lhd_mujoco.tunnel.errors import TunnelImportError
from lhd_mujoco.tunnel.grid import Raster, disk, fill_small_holes, remove_small
from lhd_mujoco.util.polyline import Polyline

ROUTE_FORMAT = "lhd_mujoco.route_graph"
ROUTE_VERSION = 1


# --- the graph -------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Node:
    """A junction or a dead end."""

    id: int
    xyz: tuple[float, float, float]
    """Floor-level point on the centre line [m]."""
    kind: str
    """``"junction"`` (three or more edges) or ``"end"`` (one edge)."""
    width: float
    """Junction: diameter of the largest circle that fits the open floor there; end: the
    drift's width at the end [m]."""
    capped: bool = False
    """End only: the scan stopped here in mid-drift and the importer capped the tunnel."""


@dataclasses.dataclass(frozen=True)
class Edge:
    """A drift between two nodes."""

    id: int
    a: int
    b: int
    polyline: np.ndarray
    """(N, 3) floor-level centre-line points from node ``a`` to node ``b`` [m]."""
    widths: np.ndarray
    """(N,) wall-to-wall width at each polyline point [m]."""

    @property
    def length(self) -> float:
        """Length of the centre line [m]."""
        return float(np.linalg.norm(np.diff(self.polyline, axis=0), axis=1).sum())


class Route(Polyline):
    """A path through the graph: one floor-level polyline (N, 3) with its distances, nodes and
    widths (one per point)."""

    def __init__(
        self,
        polyline: np.ndarray,
        widths: np.ndarray,
        nodes: Sequence[int],
        node_distances: Sequence[float],
    ) -> None:
        super().__init__(polyline)
        self.polyline = self.points
        self.widths = np.asarray(widths, dtype=np.float64)
        self.nodes = list(nodes)
        self.node_distances = [float(d) for d in node_distances]

    def _clamp(self, s: float) -> float:
        if s < 0:
            s += self.length  # negative: measured back from the end
        return float(np.clip(s, 0.0, self.length))

    def point_at(self, s: float) -> tuple[np.ndarray, float]:
        """Floor-level centre-line point (3,) [m] and heading [rad] at distance ``s`` [m]
        along the route (negative ``s`` counts back from the end; clamped to the route)."""
        s = self._clamp(s)
        return self.position(s), self.heading_at(s)

    def width_at(self, s: float) -> float:
        """Wall-to-wall width [m] at distance ``s`` [m]."""
        return float(np.interp(self._clamp(s), self._s, self.widths))

    def drivable_xy(self, radius: float = 7.0, spacing: float = 0.25) -> np.ndarray:
        """The route as a plan path (N, 2) [m] a loader can follow: at each junction the
        centre lines' corner is replaced by a circular arc of ``radius`` [m] tangent to both
        drifts (smaller where the drifts are too short), points every ``spacing`` [m]."""
        s = self.sample(spacing)
        xy = np.array([self.point_at(float(v))[0][:2] for v in s])
        for sj in self.node_distances[1:-1]:
            h0, h1 = self.heading_at(sj - 3.0), self.heading_at(sj + 3.0)
            turn = (h1 - h0 + math.pi) % (2 * math.pi) - math.pi
            if abs(turn) < math.radians(10):
                continue
            half = math.tan(abs(turn) / 2)
            d = min(radius * half, sj - 0.5, self.length - sj - 0.5)
            r = d / half
            a = self.point_at(sj - d)[0][:2]
            centre = a + np.array([-math.sin(h0), math.cos(h0)]) * math.copysign(r, turn)
            start = math.atan2(a[1] - centre[1], a[0] - centre[0])
            n = max(int(abs(turn) * r / spacing), 2)
            ang = start + np.linspace(0.0, turn, n)
            arc = centre + r * np.column_stack([np.cos(ang), np.sin(ang)])
            before, after = s < sj - d, s > sj + d
            xy = np.vstack([xy[before], arc, xy[after]])
            s = np.concatenate([s[before], np.linspace(sj - d, sj + d, n), s[after]])
        return xy


class RouteGraph:
    """Drifts (edges) between junctions and dead ends (nodes)."""

    def __init__(self, nodes: Sequence[Node], edges: Sequence[Edge]) -> None:
        self.nodes: dict[int, Node] = {n.id: n for n in nodes}
        self.edges: dict[int, Edge] = {e.id: e for e in edges}
        self._g = nx.MultiGraph()
        self._g.add_nodes_from(self.nodes)
        for e in self.edges.values():
            self._g.add_edge(e.a, e.b, key=e.id, length=e.length)

    # -- queries ---------------------------------------------------------------------------

    def junctions(self) -> list[int]:
        """Ids of the junction nodes."""
        return [n.id for n in self.nodes.values() if n.kind == "junction"]

    def ends(self) -> list[int]:
        """Ids of the dead-end nodes."""
        return [n.id for n in self.nodes.values() if n.kind == "end"]

    def nearest_node(self, xy: Sequence[float], kind: str | None = None) -> int:
        """Id of the node nearest (in the plan) to ``xy``, of ``kind`` if given."""
        cands = [n for n in self.nodes.values() if kind is None or n.kind == kind]
        if not cands:
            raise ValueError(f"the route graph has no {kind or ''} node".replace("  ", " "))
        q = np.asarray(xy, dtype=np.float64)[:2]
        return min(cands, key=lambda n: float(np.hypot(*(np.asarray(n.xyz[:2]) - q)))).id

    def degree(self, node: int) -> int:
        """Number of edges at a node."""
        return int(self._g.degree(node))

    def path(self, a: int, b: int) -> Route:
        """The shortest route (by length) from node ``a`` to node ``b``."""
        if a not in self.nodes or b not in self.nodes:
            raise KeyError(f"no node {a if a not in self.nodes else b} in the route graph")
        try:
            seq = nx.shortest_path(self._g, a, b, weight="length")
        except nx.NetworkXNoPath:
            raise ValueError(f"nodes {a} and {b} are not connected") from None
        if len(seq) == 1:
            p = np.asarray(self.nodes[a].xyz, dtype=np.float64)[None, :]
            return Route(np.vstack([p, p]), np.full(2, self.nodes[a].width), [a], [0.0])
        pts, widths, dists = [], [], [0.0]
        for u, v in itertools.pairwise(seq):
            key = min(self._g[u][v], key=lambda k: self._g[u][v][k]["length"])
            e = self.edges[key]
            poly, w = (e.polyline, e.widths) if e.a == u else (e.polyline[::-1], e.widths[::-1])
            if pts:
                poly, w = poly[1:], w[1:]
            pts.append(poly)
            widths.append(w)
        polyline = np.concatenate(pts)
        route = Route(polyline, np.concatenate(widths), seq, [0.0])
        acc = 0.0
        for u, v in itertools.pairwise(seq):
            key = min(self._g[u][v], key=lambda k: self._g[u][v][k]["length"])
            acc += _plan_length(self.edges[key].polyline)
            dists.append(acc)
        route.node_distances = [float(d) for d in dists]
        return route

    def route_through(self, nodes: Sequence[int]) -> Route:
        """The route visiting ``nodes`` in order (shortest between consecutive ones)."""
        parts = [self.path(a, b) for a, b in itertools.pairwise(nodes)]
        if not parts:
            raise ValueError("a route needs at least two nodes")
        pts = [parts[0].polyline] + [p.polyline[1:] for p in parts[1:]]
        ws = [parts[0].widths] + [p.widths[1:] for p in parts[1:]]
        seq, dist, acc = [parts[0].nodes[0]], [0.0], 0.0
        for p in parts:
            seq += p.nodes[1:]
            dist += [acc + d for d in p.node_distances[1:]]
            acc += p.length
        return Route(np.concatenate(pts), np.concatenate(ws), seq, dist)

    # -- files -----------------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        return {
            "format": ROUTE_FORMAT,
            "version": ROUTE_VERSION,
            "frame": "tunnel world frame: metres, z up; points are floor level on the centre line",
            "nodes": [
                {
                    "id": n.id,
                    "xyz": [round(float(c), 4) for c in n.xyz],
                    "kind": n.kind,
                    "width": round(float(n.width), 4),
                    "capped": bool(n.capped),
                }
                for n in sorted(self.nodes.values(), key=lambda n: n.id)
            ],
            "edges": [
                {
                    "id": e.id,
                    "a": e.a,
                    "b": e.b,
                    "length": round(e.length, 4),
                    "polyline": np.round(e.polyline, 4).tolist(),
                    "widths": np.round(e.widths, 4).tolist(),
                }
                for e in sorted(self.edges.values(), key=lambda e: e.id)
            ],
        }

    def save(self, path: str | Path) -> None:
        """Write ``route.json``."""
        Path(path).write_text(json.dumps(self.to_dict(), indent=1) + "\n")

    @classmethod
    def from_dict(cls, data: dict[str, Any], where: str = "route graph") -> RouteGraph:
        if data.get("format") != ROUTE_FORMAT:
            raise TunnelImportError(where, f"not a route graph (format {data.get('format')!r})")
        if data.get("version") != ROUTE_VERSION:
            raise TunnelImportError(where, f"route graph version {data.get('version')} unsupported")
        try:
            nodes = [
                Node(
                    int(n["id"]),
                    tuple(float(c) for c in n["xyz"]),
                    str(n["kind"]),
                    float(n["width"]),
                    bool(n.get("capped", False)),
                )
                for n in data["nodes"]
            ]
            edges = [
                Edge(
                    int(e["id"]),
                    int(e["a"]),
                    int(e["b"]),
                    np.asarray(e["polyline"], dtype=np.float64).reshape(-1, 3),
                    np.asarray(e["widths"], dtype=np.float64),
                )
                for e in data["edges"]
            ]
        except (KeyError, TypeError, ValueError) as err:
            raise TunnelImportError(where, f"malformed route graph ({err})") from None
        return cls(nodes, edges)

    @classmethod
    def load(cls, path: str | Path) -> RouteGraph:
        """Read ``route.json``."""
        path = Path(path)
        try:
            data = json.loads(path.read_text())
        except FileNotFoundError:
            raise TunnelImportError(path, "no such file") from None
        except json.JSONDecodeError as e:
            raise TunnelImportError(path, f"not valid JSON ({e})") from None
        return cls.from_dict(data, str(path))

    def summary(self) -> str:
        """One line: node and edge counts, total length."""
        total = sum(e.length for e in self.edges.values())
        return (
            f"{len(self.junctions())} junction(s), {len(self.ends())} end(s), "
            f"{len(self.edges)} drift(s), {total:.1f} m of centre line"
        )


def _plan_length(poly: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(poly[:, :2], axis=0), axis=1).sum())


# --- extraction ------------------------------------------------------------------------------


def thin(mask: np.ndarray) -> np.ndarray:
    """Zhang-Suen thinning of a boolean image to a one-pixel-wide 8-connected skeleton."""
    img = np.pad(mask.astype(np.uint8), 1)
    changed = True
    while changed:
        changed = False
        for step in (0, 1):
            p = img
            p2, p3, p4 = p[:-2, 1:-1], p[:-2, 2:], p[1:-1, 2:]
            p5, p6, p7 = p[2:, 2:], p[2:, 1:-1], p[2:, :-2]
            p8, p9 = p[1:-1, :-2], p[:-2, :-2]
            nb = [p2, p3, p4, p5, p6, p7, p8, p9]
            b = sum(x.astype(np.int32) for x in nb)
            seq = [*nb, p2]
            a = sum(((seq[i] == 0) & (seq[i + 1] == 1)).astype(np.int32) for i in range(8))
            if step == 0:
                c1, c2 = p2 * p4 * p6, p4 * p6 * p8
            else:
                c1, c2 = p2 * p4 * p8, p2 * p6 * p8
            rm = (p[1:-1, 1:-1] == 1) & (b >= 2) & (b <= 6) & (a == 1) & (c1 == 0) & (c2 == 0)
            if rm.any():
                changed = True
                img = img.copy()
                img[1:-1, 1:-1][rm] = 0
    return img[1:-1, 1:-1].astype(bool)


_OFFS = [(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)]


def _neighbours(skel: np.ndarray) -> dict[tuple[int, int], list[tuple[int, int]]]:
    ys, xs = np.nonzero(skel)
    on = set(zip(ys.tolist(), xs.tolist(), strict=True))
    return {(y, x): [(y + dy, x + dx) for dy, dx in _OFFS if (y + dy, x + dx) in on] for y, x in on}


@dataclasses.dataclass
class _RawEdge:
    a: int
    b: int
    pixels: list[tuple[int, int]]


def _trace(skel: np.ndarray) -> tuple[dict[int, tuple[float, float]], list[_RawEdge]]:
    """Nodes (pixel clusters of degree != 2, as (row, col) centres) and pixel-chain edges."""
    nbr = _neighbours(skel)
    special = {p for p, n in nbr.items() if len(n) != 2}
    # junction pixels that touch form one node
    node_of: dict[tuple[int, int], int] = {}
    nodes: dict[int, tuple[float, float]] = {}
    for p in sorted(special):
        if p in node_of:
            continue
        nid = len(nodes)
        stack, members = [p], []
        node_of[p] = nid
        while stack:
            q = stack.pop()
            members.append(q)
            for r in nbr[q]:
                if r in special and r not in node_of:
                    node_of[r] = nid
                    stack.append(r)
        nodes[nid] = (
            float(np.mean([m[0] for m in members])),
            float(np.mean([m[1] for m in members])),
        )
    edges: list[_RawEdge] = []
    seen: set[tuple[tuple[int, int], tuple[int, int]]] = set()
    for p in sorted(special):
        for q in nbr[p]:
            if q in special:
                if node_of[q] != node_of[p] and (p, q) not in seen:
                    seen.add((p, q))
                    seen.add((q, p))
                    edges.append(_RawEdge(node_of[p], node_of[q], [p, q]))
                continue
            if (p, q) in seen:
                continue
            chain, prev, cur = [p, q], p, q
            while cur not in special:
                nxt = [r for r in nbr[cur] if r != prev and r not in chain[-3:]]
                if not nxt:
                    break
                prev, cur = cur, nxt[0]
                chain.append(cur)
            seen.add((p, q))
            if cur in special:
                seen.add((cur, chain[-2]))
                edges.append(_RawEdge(node_of[p], node_of[cur], chain))
    # loops without any special pixel are ignored (a ring drift around a pillar with no exit)
    return nodes, edges


@dataclasses.dataclass
class Skeleton:
    """The centre-line graph in raster terms, before widths are measured."""

    raster: Raster
    dist: np.ndarray
    """(ny, nx) distance [m] from each open cell to the nearest wall."""
    nodes: dict[int, np.ndarray]
    """Node id -> plan point (2,) [m]."""
    edges: list[tuple[int, int, np.ndarray]]
    """(a, b, plan polyline (N, 2) [m])."""
    all_lines: list[np.ndarray]
    """Every centre line traced, before pruning and before islands were dropped (plan
    polylines (N, 2) [m]): they orient the collision patches everywhere."""


def extract_skeleton(
    footprint: np.ndarray,
    raster: Raster,
    opening: float,
    min_branch_length: float,
    merge_junctions: float,
    smooth: float,
    spacing: float,
    path: str = "scan",
    end_clearance: float = 0.0,
) -> Skeleton:
    """Centre lines of the footprint as a graph (plan coordinates)."""
    cell = raster.cell
    free = ndimage.binary_opening(footprint, disk(opening / cell))
    free = remove_small(free, int(5.0 / cell**2))
    free = fill_small_holes(free, int(2.0 / cell**2))
    if not free.any():
        raise TunnelImportError(path, "the drivable floor is too narrow for any route")
    dist = ndimage.distance_transform_edt(free) * cell
    skel = thin(free)
    nodes_rc, raw = _trace(skel)
    g = nx.MultiGraph()
    for nid, rc in nodes_rc.items():
        g.add_node(nid, rc=np.array(rc))
    for i, e in enumerate(raw):
        g.add_edge(e.a, e.b, key=i, pix=np.array(e.pixels, dtype=np.float64))
    all_lines = [
        _smooth_resample(raster.xy(p[:, 0], p[:, 1]), smooth, spacing)
        for p in (np.array(e.pixels, dtype=np.float64) for e in raw)
        if len(p) >= 3
    ]
    if g.number_of_edges() == 0:
        raise TunnelImportError(path, "no centre line found in the drivable floor")

    def pix_len(pix: np.ndarray) -> float:
        return float(np.linalg.norm(np.diff(pix, axis=0), axis=1).sum() * cell)

    def dist_at(rc: np.ndarray) -> float:
        r, c = round(rc[0]), round(rc[1])
        r = min(max(r, 0), dist.shape[0] - 1)
        c = min(max(c, 0), dist.shape[1] - 1)
        return float(dist[r, c])

    # prune side openings too shallow to be drifts, then merge close junctions, until stable
    # (pixel clusters where the chain only kinks are no junctions: merged away first, so a
    # side drift is judged by its whole depth from the drift it leaves)
    for _ in range(50):
        changed = _merge_degree_two(g)
        for u, v, k, d in list(g.edges(keys=True, data=True)):
            if not g.has_edge(u, v, k) or u == v:
                continue
            du, dv = g.degree(u), g.degree(v)
            if (du == 1) == (dv == 1) or max(du, dv) < 3:
                continue  # not a spur (an isolated drift keeps both ends)
            end, junc = (u, v) if du == 1 else (v, u)
            # how far the end lies beyond the walls of the drift(s) it leaves (at a corner the
            # junction's inscribed circle is wider than those drifts)
            beside = min(dist_at(g.nodes[junc]["rc"]), _half_width(g, junc, k, dist, cell))
            if _at_corner(g, junc, end, k, cell):
                beside = 0.0  # it carries a drift on past a corner: no drift runs beside it
            depth = pix_len(d["pix"]) + dist_at(g.nodes[end]["rc"]) - beside
            if depth < min_branch_length:
                g.remove_edge(u, v, k)
                g.remove_node(end)
                changed = True
        for u, v, k, d in list(g.edges(keys=True, data=True)):
            if not g.has_edge(u, v, k) or u == v:
                continue
            if g.degree(u) > 2 and g.degree(v) > 2 and pix_len(d["pix"]) < merge_junctions:
                _contract(g, u, v, k)
                changed = True
                break
        changed |= _merge_degree_two(g)
        g.remove_edges_from([(u, v, k) for u, v, k in g.edges(keys=True) if u == v])
        if not changed:
            break
    g.remove_nodes_from([n for n in list(g.nodes) if g.degree(n) == 0])
    # one network: the connected part with the most centre line (islands cannot be reached)
    parts = list(nx.connected_components(g))
    if len(parts) > 1:
        size = [sum(pix_len(d["pix"]) for _, _, d in g.subgraph(p).edges(data=True)) for p in parts]
        keep = parts[int(np.argmax(size))]
        g.remove_nodes_from([n for n in list(g.nodes) if n not in keep])
    if g.number_of_edges() == 0:
        raise TunnelImportError(path, "no centre line found in the drivable floor")

    nodes = {
        n: raster.xy(np.array([g.nodes[n]["rc"][0]]), np.array([g.nodes[n]["rc"][1]]))[0]
        for n in g.nodes
    }
    raw_xy = []
    for u, v, _k, d in g.edges(keys=True, data=True):
        pix = d["pix"]
        xy = raster.xy(pix[:, 0], pix[:, 1])
        # chains are traced from u or v: orient from u to v
        if np.linalg.norm(xy[0] - nodes[u]) > np.linalg.norm(xy[-1] - nodes[u]):
            xy = xy[::-1]
        raw_xy.append((u, v, np.vstack([nodes[u], xy, nodes[v]])))
    if end_clearance > 0:
        # a thinned wide drift ends about its half width short of its face: carry each end on
        # along its drift until the face (or the scan's end) is ``end_clearance`` ahead
        for i, (u, v, xy) in enumerate(raw_xy):
            if u == v:
                continue
            for end in (u, v):
                if g.degree(end) != 1:
                    continue
                line = xy if end == v else xy[::-1]
                ext = _extend_end(line, free, dist, raster, end_clearance)
                if ext is None:
                    continue
                nodes[end] = ext[-1]
                line = np.vstack([line, ext])
                xy = line if end == v else line[::-1]
            raw_xy[i] = (u, v, xy)
    edges = [(u, v, _smooth_resample(xy, smooth, spacing)) for u, v, xy in raw_xy]
    return Skeleton(raster, dist, nodes, edges, all_lines)


def _extend_end(
    line: np.ndarray, free: np.ndarray, dist: np.ndarray, raster: Raster, clearance: float
) -> np.ndarray | None:
    """Points (K, 2) carrying the plan polyline ``line`` on beyond its last point, straight
    along its last 3 m, while the free cell ahead is at least ``clearance`` [m] from the
    footprint's edge; None when it cannot go on."""
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(line, axis=0), axis=1))])
    if s[-1] < 1e-6:
        return None
    back = line[int(np.searchsorted(s, max(s[-1] - 3.0, 0.0)))]
    d = line[-1] - back
    if np.linalg.norm(d) < 1e-6:
        return None
    d = d / np.linalg.norm(d)
    out = []
    step = raster.cell
    for k in range(1, int(50.0 / step)):
        q = line[-1] + d * k * step
        if not raster.inside(q[None, :])[0]:
            break
        iy, ix = raster.index(q[None, :])
        if not free[iy[0], ix[0]] or dist[iy[0], ix[0]] < clearance:
            break
        out.append(q)
    return np.array(out) if out else None


def route_mask(domain: np.ndarray, cell: float, min_width: float) -> np.ndarray:
    """The plan area the route graph follows: the tunnel's open columns (floor below, roof
    above; clutter standing in a drift and scan shadows do not cut it) where a vehicle
    ``min_width`` [m] wide fits between the walls (a morphological opening)."""
    return ndimage.binary_opening(domain, disk(0.5 * min_width / cell))


def _half_width(g: nx.MultiGraph, junc: int, skip: int, dist: np.ndarray, cell: float) -> float:
    """Median half width [m] of the drifts at junction ``junc`` other than edge ``skip``,
    2-10 m from it (inf when there is none)."""
    rc = g.nodes[junc]["rc"]
    vals = []
    for _, _, k, d in g.edges(junc, keys=True, data=True):
        if k == skip:
            continue
        pix = d["pix"]
        far = np.linalg.norm(pix - rc, axis=1) * cell
        sel = pix[(far > 2.0) & (far < 10.0)].round().astype(int)
        vals.append(dist[sel[:, 0], sel[:, 1]])
    vals = np.concatenate(vals) if vals else np.zeros(0)
    return float(np.median(vals)) if len(vals) else float("inf")


#: Two drifts meeting at a junction at an angle under this [deg] are a corner (an L), not one
#: drift passing by (straight through, 180): measured over :data:`BEND_BASELINE`.
BEND_ANGLE = 120.0
#: How far along each drift [m] its direction at a junction is measured (a thinned corner
#: is rounded off over several metres, and its junction moves into the rounding).
BEND_BASELINE = 8.0


def _at_corner(g: nx.MultiGraph, junc: int, end: int, spur: int, cell: float) -> bool:
    """Whether the two drifts at junction ``junc`` other than the dead end ``spur`` (to node
    ``end``) meet at a corner sharper than :data:`BEND_ANGLE`. The dead end then carries one
    of them on past the corner (an overshoot: a cross drift driven on beyond the point where
    another drift turns off, where a loader drives straight on to reverse into the turn), and
    no drift runs beside it whose walls its depth could be counted from: it counts from the
    junction. (The mine map's west cross drift goes on 5.6 m past the upper drift's corner
    that way; the bays beside straight drifts are measured from those drifts' walls.)"""
    rc = g.nodes[junc]["rc"]
    arms = []
    for _, w, k, d in g.edges(junc, keys=True, data=True):
        if (w, k) == (end, spur) or w == junc:
            continue
        pix = d["pix"]
        far = np.linalg.norm(pix - rc, axis=1) * cell
        v = pix[int(np.argmin(np.abs(far - BEND_BASELINE)))] - rc
        n = float(np.linalg.norm(v))
        if n < 1e-9:
            return False
        arms.append(v / n)
    if len(arms) != 2:
        return False
    return float(arms[0] @ arms[1]) > math.cos(math.radians(BEND_ANGLE))


def _contract(g: nx.MultiGraph, u: int, v: int, k: int) -> None:
    """Merge junction ``v`` into ``u`` (the edge between them disappears) at their midpoint."""
    g.nodes[u]["rc"] = 0.5 * (g.nodes[u]["rc"] + g.nodes[v]["rc"])
    g.remove_edge(u, v, k)
    for _, w, kk, d in list(g.edges(v, keys=True, data=True)):
        g.add_edge(u, u if w == v else w, pix=d["pix"])
        g.remove_edge(v, w, kk)
    g.remove_node(v)


def _merge_degree_two(g: nx.MultiGraph) -> bool:
    changed = False
    for n in list(g.nodes):
        if n not in g or g.degree(n) != 2:
            continue
        inc = list(g.edges(n, keys=True, data=True))
        if len(inc) != 2 or any(w == n for _, w, _, _ in inc):
            continue
        (_, a, ka, da), (_, b, kb, db) = inc
        pa, pb = da["pix"], db["pix"]
        rc = g.nodes[n]["rc"]
        # orient pa to end at n, pb to start at n
        if np.linalg.norm(pa[0] - rc) < np.linalg.norm(pa[-1] - rc):
            pa = pa[::-1]
        if np.linalg.norm(pb[-1] - rc) < np.linalg.norm(pb[0] - rc):
            pb = pb[::-1]
        g.remove_edge(n, a, ka)
        g.remove_edge(n, b, kb)
        g.remove_node(n)
        g.add_edge(a, b, pix=np.vstack([pa, pb]))
        changed = True
    return changed


#: Smoothing window [m] of the centre lines away from their nodes: a drift's axis, not the
#: plan shape's medial axis (which bends into every refuge bay beside the drift and would
#: swing a loader's rear frame into the wall).
DRIFT_SMOOTH = 8.0


def _smooth_resample(xy: np.ndarray, smooth: float, spacing: float) -> np.ndarray:
    """Smooth a plan polyline (ends fixed) and resample it every ``spacing`` [m]: over
    ``smooth`` [m] near its ends (junction corners and dead ends keep their place), blending
    into ``DRIFT_SMOOTH`` [m] more than that from either end."""
    seg = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    keep = np.r_[True, seg > 1e-9]
    xy = xy[keep]
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(xy, axis=0), axis=1))])
    if s[-1] < 1e-6:
        return np.vstack([xy[0], xy[-1]])
    step = min(0.1, s[-1] / 4)
    t = np.arange(0.0, s[-1] + 1e-9, step)
    t[-1] = s[-1]
    dense = np.column_stack([np.interp(t, s, xy[:, i]) for i in (0, 1)])
    near = _gauss_fixed_ends(dense, smooth / step / 2.0)
    long = max(smooth, DRIFT_SMOOTH)
    if long > smooth and t[-1] > 2 * long:
        far = _gauss_fixed_ends(dense, long / step / 2.0)
        w = np.clip((np.minimum(t, t[-1] - t) - smooth) / long, 0.0, 1.0)[:, None]
        dense = (1.0 - w) * near + w * far
    else:
        dense = near
    s2 = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(dense, axis=0), axis=1))])
    n = max(math.ceil(s2[-1] / spacing), 1)
    t2 = np.linspace(0.0, s2[-1], n + 1)
    return np.column_stack([np.interp(t2, s2, dense[:, i]) for i in (0, 1)])


def _gauss_fixed_ends(dense: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian smoothing (``sigma`` in samples) of a dense polyline, its ends fixed."""
    if not (sigma > 0.5 and len(dense) > 4):
        return dense
    pad = int(min(3 * sigma, len(dense) - 1))
    # reflect about the fixed ends so they stay put and the tangent is kept
    head = 2 * dense[0] - dense[1 : pad + 1][::-1]
    tail = 2 * dense[-1] - dense[-pad - 1 : -1][::-1]
    ext = np.vstack([head, dense, tail])
    sm = ndimage.gaussian_filter1d(ext, sigma, axis=0, mode="nearest")[pad : pad + len(dense)]
    sm[0], sm[-1] = dense[0], dense[-1]
    return sm


def build_graph(
    skeleton: Skeleton,
    floor_height: Any,
    measure_width: Any,
    is_capped: Any,
) -> RouteGraph:
    """The route graph from a skeleton: floor heights from ``floor_height(xy) -> z``, widths
    from ``measure_width(xyz, tangent_xy) -> widths`` and open ends from ``is_capped(xy,
    direction_xy) -> bool``. Ids are given in a stable order (by x, then y)."""
    order = sorted(
        skeleton.nodes,
        key=lambda n: (round(skeleton.nodes[n][0], 1), round(skeleton.nodes[n][1], 1)),
    )
    new_id = {old: i for i, old in enumerate(order)}
    degree: dict[int, int] = dict.fromkeys(skeleton.nodes, 0)
    for a, b, _ in skeleton.edges:
        degree[a] += 1
        degree[b] += 1
    edges = []
    ordered = sorted(
        skeleton.edges,
        key=lambda e: (min(new_id[e[0]], new_id[e[1]]), max(new_id[e[0]], new_id[e[1]]), len(e[2])),
    )
    end_info: dict[int, tuple[float, np.ndarray]] = {}
    for i, (a, b, xy) in enumerate(ordered):
        if new_id[a] > new_id[b]:
            a, b, xy = b, a, xy[::-1]
        z = floor_height(xy)
        poly = np.column_stack([xy, z])
        tangent = np.gradient(xy, axis=0)
        widths = measure_width(poly, tangent)
        edges.append(Edge(i, new_id[a], new_id[b], poly, widths))
        if degree[a] == 1:
            end_info[a] = (float(widths[0]), xy[0] - xy[min(2, len(xy) - 1)])
        if degree[b] == 1:
            end_info[b] = (float(widths[-1]), xy[-1] - xy[max(len(xy) - 3, 0)])
    nodes = []
    for old in order:
        xy = skeleton.nodes[old]
        z = float(floor_height(xy[None, :])[0])
        if degree[old] == 1:
            w, direction = end_info[old]
            nodes.append(
                Node(
                    new_id[old],
                    (float(xy[0]), float(xy[1]), z),
                    "end",
                    w,
                    bool(is_capped(xy, direction)),
                )
            )
        else:
            r = skeleton.raster
            iy, ix = r.index(xy[None, :])
            width = 2.0 * float(skeleton.dist[iy[0], ix[0]])
            nodes.append(Node(new_id[old], (float(xy[0]), float(xy[1]), z), "junction", width))
    return RouteGraph(nodes, edges)
