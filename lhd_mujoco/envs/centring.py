"""The route as the machine is told it: kept to the middle of the room at the machine's height.

The route graph's centre lines are the medial axis of the drift's floor (``tunnel.topology``).
A real drift's walls are not vertical: they lean in, and knobs, bolt plates and pipes stand
out of them above the floor, so the floor's middle can lie a metre from the middle of the room
the machine's body passes through. :func:`centre_route` moves a scenario's route sideways to
the middle of the room left at every height of ``RouteCentreCfg.heights`` (rays to either side
against the tunnel's scanned surface, ``visual.obj``), each side counted up to
``RouteCentreCfg.room`` so that an opening does not pull the route into it; the move is
smoothed along the route and fades in over ``RouteCentreCfg.ends`` from the start and to the
goal, which stay where the scenario puts them. Used where ``EnvCfg.route_centre.enabled``:
the scripted route agent steers by this route, ``tcb_route_track`` reports its bearing, and
progress is measured along it.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
from scipy import ndimage

from lhd_mujoco.config import RouteCentreCfg
from lhd_mujoco.envs.scenario import Scenario
from lhd_mujoco.tunnel.mjcf import VISUAL_FILE
from lhd_mujoco.tunnel.pipeline import room_to_sides
from lhd_mujoco.util.polyline import Polyline

#: Spacing of the centred route's points [m].
SPACING = 0.25

_SCENES: dict[tuple[Path, int], object] = {}


def surface_scene(folder: Path):
    """An open3d ray-casting scene of the imported tunnel's scanned surface (cached until the
    file changes). ValueError naming the file when it is missing or has no triangles."""
    import open3d as o3d

    path = Path(folder).resolve() / VISUAL_FILE
    if not path.is_file():
        raise ValueError(f"{path}: no scanned surface to centre the route against")
    key = (path, path.stat().st_mtime_ns)
    if key not in _SCENES:
        mesh = o3d.io.read_triangle_mesh(str(path))
        if not mesh.has_triangles():
            raise ValueError(f"{path}: no triangles to centre the route against")
        scene = o3d.t.geometry.RaycastingScene()
        scene.add_triangles(o3d.t.geometry.TriangleMesh.from_legacy(mesh))
        _SCENES[key] = scene
    return _SCENES[key]


def centre_route(scenario: Scenario, cfg: RouteCentreCfg) -> Scenario:
    """``scenario`` with its route moved to the middle of the room (see the module docstring);
    the scenario itself when its tunnel is not an imported folder (the procedural box
    tunnels are built centred) or it has no route or floor."""
    tunnel = scenario.tunnel
    if scenario.route is None or scenario.floor is None or not isinstance(tunnel, str | Path):
        return scenario
    route = scenario.route
    s = np.append(np.arange(0.0, route.length, SPACING), route.length)
    xy = np.array([route.position(v) for v in s])
    if len(xy) < 3:
        return scenario
    tangent = np.gradient(xy, axis=0)
    tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-12)
    lateral = np.column_stack([-tangent[:, 1], tangent[:, 0]])
    floor_z = np.array([scenario.floor(p) for p in xy])
    left, right = room_to_sides(
        surface_scene(Path(tunnel).parent), xy, floor_z, lateral, cfg.heights
    )
    left, right = left.astype(np.float64), right.astype(np.float64)
    move = 0.5 * (np.minimum(left, cfg.room) - np.minimum(right, cfg.room))
    if cfg.smooth > 0:
        move = ndimage.gaussian_filter1d(move, cfg.smooth / SPACING, mode="nearest")
    fade = np.clip(np.minimum(s, s[-1] - s) / max(cfg.ends, 1e-9), 0.0, 1.0)
    centred = Polyline(xy + (move * fade)[:, None] * lateral)
    return dataclasses.replace(scenario, route=centred, _turns=None)
