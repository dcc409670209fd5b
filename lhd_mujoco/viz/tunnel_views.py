"""PNG views of an imported tunnel with its route graph, for a person to check.

* ``top.png`` - plan view: the floor coloured by height, walls dark, the route graph (drifts,
  junctions, dead ends with their ids, capped ends hollow) and a scale in metres.
* ``perspective.png`` - MuJoCo render from above at an angle with the roof cut away (the
  scanned surface above 2.6 m hidden), the route graph drawn on the floor.
* ``inside.png`` - MuJoCo render from a dead end at the machine's eye height, looking down its
  drift: what the radar sees.

MuJoCo renders offscreen (``MUJOCO_GL=egl`` on a headless machine).
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from lhd_mujoco import names as C
from lhd_mujoco.tunnel.errors import TunnelImportError
from lhd_mujoco.tunnel.topology import RouteGraph

CUT_HEIGHT = 2.6  # [m] above the floor: the perspective view hides the scanned surface above


def _load_mesh(path: Path) -> tuple[np.ndarray, np.ndarray]:
    v, f = [], []
    with path.open() as fh:
        for line in fh:
            if line.startswith("v "):
                v.append(line.split()[1:4])
            elif line.startswith("f "):
                f.append([int(t.split("/")[0]) - 1 for t in line.split()[1:4]])
    return np.asarray(v, dtype=np.float64), np.asarray(f, dtype=np.int64)


def render(
    mesh_dir: str | Path, out_dir: str | Path | None = None, size: tuple[int, int] = (1600, 1000)
) -> list[Path]:
    """Write the views of the tunnel in ``mesh_dir`` into ``out_dir`` (default ``mesh_dir``).
    Returns the files written."""
    mesh_dir = Path(mesh_dir)
    out = Path(out_dir) if out_dir is not None else mesh_dir
    xml, visual, route = mesh_dir / "tunnel.xml", mesh_dir / "visual.obj", mesh_dir / "route.json"
    for f in (xml, visual, route):
        if not f.is_file():
            raise TunnelImportError(f, "no such file (not an imported tunnel folder?)")
    out.mkdir(parents=True, exist_ok=True)
    graph = RouteGraph.load(route)
    verts, faces = _load_mesh(visual)
    written = [_top(verts, faces, graph, out / "top.png", size, mesh_dir.name)]
    os.environ.setdefault("MUJOCO_GL", "egl")
    try:
        written += _mujoco_views(xml, verts, faces, graph, out, size)
    except TunnelImportError:
        if os.environ.get("LHD_RENDER_CHILD"):
            raise
        # MuJoCo picked its GL backend when first imported (here without a display): render
        # in a fresh process with the headless EGL backend instead
        import subprocess
        import sys

        env = {**os.environ, "MUJOCO_GL": "egl", "LHD_RENDER_CHILD": "1"}
        cmd = [sys.executable, "-m", "lhd_mujoco.viz.tunnel_views", str(mesh_dir), str(out)]
        child = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False)
        if child.returncode:
            raise TunnelImportError(xml, child.stderr.strip().splitlines()[-1]) from None
        written += [Path(line) for line in child.stdout.split() if line.endswith(".png")][1:]
    return written


def _top(
    verts: np.ndarray,
    faces: np.ndarray,
    graph: RouteGraph,
    path: Path,
    size: tuple[int, int],
    title: str,
) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tri = verts[faces]
    c = tri.mean(axis=1)
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    cell = 0.1
    lo, hi = c[:, :2].min(axis=0) - 1, c[:, :2].max(axis=0) + 1
    shape = (int((hi[1] - lo[1]) / cell) + 1, int((hi[0] - lo[0]) / cell) + 1)
    ix = ((c[:, 0] - lo[0]) / cell).astype(int)
    iy = ((c[:, 1] - lo[1]) / cell).astype(int)
    floor = np.full(shape, np.nan)
    up = n[:, 2] > 0.7  # facing up into the open space: floor
    order = np.argsort(-c[up, 2])  # the lowest surface wins
    floor[iy[up][order], ix[up][order]] = c[up, 2][order]
    wall = np.zeros(shape, dtype=bool)
    side = np.abs(n[:, 2]) < 0.5
    wall[iy[side], ix[side]] = True

    dpi = 100
    fig, ax = plt.subplots(figsize=(size[0] / dpi, size[1] / dpi), dpi=dpi)
    ext = (lo[0], lo[0] + shape[1] * cell, lo[1], lo[1] + shape[0] * cell)
    ax.imshow(np.where(wall, 0.0, np.nan), origin="lower", extent=ext, cmap="gray", vmin=0, vmax=1)
    finite = floor[np.isfinite(floor)]
    lo_z, hi_z = np.percentile(finite, [2, 98]) if len(finite) else (0.0, 1.0)
    im = ax.imshow(
        floor, origin="lower", extent=ext, cmap="viridis", vmin=lo_z, vmax=max(hi_z, lo_z + 0.1)
    )
    fig.colorbar(im, ax=ax, label="floor height [m]", shrink=0.7)
    for e in graph.edges.values():
        ax.plot(e.polyline[:, 0], e.polyline[:, 1], "-", color="orange", lw=2)
        mid = e.polyline[len(e.polyline) // 2]
        ax.text(mid[0], mid[1], f" e{e.id} {e.length:.0f} m", color="orange", fontsize=8)
    for node in graph.nodes.values():
        x, y, _ = node.xyz
        if node.kind == "junction":
            ax.plot(x, y, "s", color="red", ms=9)
        else:
            ax.plot(x, y, "o", ms=9, mec="white", mfc="none" if node.capped else "white")
        ax.text(x, y, f"  {node.id}", color="white", fontsize=10, weight="bold")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_facecolor("black")
    ax.set_title(f"{title}: {graph.summary()} (square: junction, hollow: capped open end)")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def _mujoco_views(
    xml: Path,
    verts: np.ndarray,
    faces: np.ndarray,
    graph: RouteGraph,
    out: Path,
    size: tuple[int, int],
) -> list[Path]:
    import mujoco

    w, h = size
    spec = mujoco.MjSpec.from_file(str(xml))
    spec.visual.global_.offwidth = max(w, 640)
    spec.visual.global_.offheight = max(h, 480)
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.headlight.diffuse = [0.55, 0.55, 0.55]
    spec.visual.map.zfar = 500.0
    lo, hi = verts.min(axis=0), verts.max(axis=0)
    centre = (lo + hi) / 2
    spec.worldbody.add_light(
        pos=[float(centre[0]), float(centre[1]), float(hi[2] + 30)],
        dir=[0.0, 0.0, -1.0],
        type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
        diffuse=[0.5, 0.5, 0.5],
    )
    # the roof cut away: a second copy of the scanned surface without what lies higher than
    # CUT_HEIGHT above the nearest centre line
    pts = np.concatenate([e.polyline for e in graph.edges.values()]) if graph.edges else verts[:1]
    from scipy.spatial import cKDTree

    nearest = cKDTree(pts[:, :2]).query(verts[faces].mean(axis=1)[:, :2])[1]
    keep = verts[faces].mean(axis=1)[:, 2] < pts[nearest, 2] + CUT_HEIGHT
    cut = spec.add_mesh(
        name="render_cut", uservert=verts.ravel().tolist(), userface=faces[keep].ravel().tolist()
    )
    cut.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL
    spec.worldbody.add_geom(
        name="render_cut",
        type=mujoco.mjtGeom.mjGEOM_MESH,
        meshname="render_cut",
        group=4,
        contype=0,
        conaffinity=0,
        rgba=[0.62, 0.58, 0.52, 1],
    )
    for e in graph.edges.values():
        p = e.polyline
        for a, b in zip(p[:-1:2], p[2::2], strict=False):
            spec.worldbody.add_geom(
                type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                fromto=[*(a + np.array([0, 0, 0.15])), *(b + np.array([0, 0, 0.15]))],
                size=[0.12, 0, 0],
                rgba=[1.0, 0.6, 0.0, 1],
                group=5,
                contype=0,
                conaffinity=0,
            )
    for node in graph.nodes.values():
        colour = [0.9, 0.1, 0.1, 1] if node.kind == "junction" else [0.1, 0.8, 0.2, 1]
        spec.worldbody.add_geom(
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            pos=[node.xyz[0], node.xyz[1], node.xyz[2] + 0.4],
            size=[0.45, 0, 0],
            rgba=colour,
            group=5,
            contype=0,
            conaffinity=0,
        )
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    written = []
    try:
        renderer = mujoco.Renderer(model, h, w)
    except Exception as e:  # no OpenGL context: say so, the top view is still written
        raise TunnelImportError(
            xml, f"cannot render offscreen ({e}); set MUJOCO_GL=egl or osmesa"
        ) from None
    from PIL import Image

    opt = mujoco.MjvOption()
    opt.geomgroup[:] = 0
    opt.geomgroup[4] = opt.geomgroup[5] = 1  # the cut surface and the route graph
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = centre
    extent = float(np.linalg.norm(hi[:2] - lo[:2]))
    cam.distance = 0.9 * extent
    cam.azimuth, cam.elevation = 235.0, -50.0
    renderer.update_scene(data, cam, scene_option=opt)
    path = out / "perspective.png"
    Image.fromarray(renderer.render()).save(path)
    written.append(path)

    ends = graph.ends()
    if ends:
        node = graph.nodes[ends[0]]
        e = next(e for e in graph.edges.values() if node.id in (e.a, e.b))
        poly = e.polyline if e.a == node.id else e.polyline[::-1]
        ahead = poly[min(len(poly) - 1, 12)] - poly[0]
        opt.geomgroup[:] = 0
        opt.geomgroup[C.RADAR_GEOM_GROUP] = opt.geomgroup[5] = 1
        cam.lookat[:] = poly[0] + np.array([0.0, 0.0, 1.6]) + 0.5 * ahead
        cam.distance = max(0.5 * float(np.linalg.norm(ahead[:2])), 1.0)
        cam.azimuth = math.degrees(math.atan2(ahead[1], ahead[0]))
        cam.elevation = -5.0
        renderer.update_scene(data, cam, scene_option=opt)
        path = out / "inside.png"
        Image.fromarray(renderer.render()).save(path)
        written.append(path)
    renderer.close()
    return written


if __name__ == "__main__":  # python -m lhd_mujoco.viz.tunnel_views MESH_DIR [OUT_DIR]
    import sys

    for png in render(sys.argv[1], sys.argv[2] if len(sys.argv) > 2 else None):
        print(png)
