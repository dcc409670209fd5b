"""Writing an imported tunnel as MJCF: ``tunnel.xml`` with its mesh and height-field files.

Layout of ``meshes/<id>/``::

    tunnel.xml       <mujoco model="tunnel-<id>">: only tunnel content, every geom on the world
    visual.obj       the scanned surface (radar_0, group 1, the radar's rays hit it)
    hulls/wall_*.obj convex collision hulls of the rock (wall_<n>, invisible to rays)
    floor.bin        the drivable floor as a MuJoCo height field (floor_0)
    route.json       the route graph (lhd_mujoco.tunnel.topology)
    manifest.json    source hash, parameters, versions, figures, step times

Names, classes, contact bits and geom groups are those of :mod:`lhd_mujoco.names`.
File paths are relative to the tunnel.xml folder (``meshdir="."``), so the file loads from any
working directory and can be attached into another spec.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from lhd_mujoco import names as C
from lhd_mujoco.tunnel.decompose import Hull
from lhd_mujoco.tunnel.floor import FloorModel
from lhd_mujoco.tunnel.mesh import Surface
from lhd_mujoco.tunnel.params import MjcfParams

VISUAL_FILE = "visual.obj"
FLOOR_FILE = "floor.bin"
HULL_DIR = "hulls"


@dataclasses.dataclass(frozen=True)
class HeightField:
    """The floor height field as written: MuJoCo ``size`` and placement."""

    nrow: int
    ncol: int
    centre: tuple[float, float, float]
    """Geom position [m]: the middle of the field, at its lowest elevation."""
    size: tuple[float, float, float, float]
    """MuJoCo hfield size: x half-extent, y half-extent, elevation range, base [m]."""
    cell: float

    def to_dict(self) -> dict[str, object]:
        return dataclasses.asdict(self)


def height_field(floor: FloorModel, params: MjcfParams) -> tuple[HeightField, np.ndarray]:
    """Sample the smooth floor on a regular grid over the open space (+1 m)."""
    dy, dx = np.nonzero(floor.domain)
    xy = floor.raster.xy(dy, dx)
    lo, hi = xy.min(axis=0) - 1.0, xy.max(axis=0) + 1.0
    cell = params.hfield_cell
    ncol = int(np.ceil((hi[0] - lo[0]) / cell)) + 1
    nrow = int(np.ceil((hi[1] - lo[1]) / cell)) + 1
    gx = lo[0] + np.arange(ncol) * cell
    gy = lo[1] + np.arange(nrow) * cell
    mx, my = np.meshgrid(gx, gy)  # rows = y, like MuJoCo
    z = floor.height_at(np.column_stack([mx.ravel(), my.ravel()])).reshape(nrow, ncol)
    zmin, zmax = float(z.min()), float(z.max())
    rng = max(zmax - zmin, 0.01)
    hf = HeightField(
        nrow,
        ncol,
        (float((gx[0] + gx[-1]) / 2), float((gy[0] + gy[-1]) / 2), zmin),
        (float((gx[-1] - gx[0]) / 2), float((gy[-1] - gy[0]) / 2), rng, params.hfield_base),
        cell,
    )
    return hf, ((z - zmin) / rng).astype(np.float32)


def write_obj(
    path: Path,
    vertices: np.ndarray,
    faces: np.ndarray,
    normals: np.ndarray | None = None,
    comment: str = "",
) -> None:
    """A Wavefront OBJ (1-based faces; ``normals`` per vertex, optional)."""
    lines = [f"# {comment}"] if comment else []
    lines += [f"v {x:.5f} {y:.5f} {z:.5f}" for x, y, z in vertices]
    if normals is not None:
        lines += [f"vn {x:.4f} {y:.4f} {z:.4f}" for x, y, z in normals]
        lines += [f"f {a}//{a} {b}//{b} {c}//{c}" for a, b, c in faces + 1]
    else:
        lines += [f"f {a} {b} {c}" for a, b, c in faces + 1]
    path.write_text("\n".join(lines) + "\n")


def write_tunnel(
    out_dir: Path,
    tunnel_id: str,
    radar: Surface,
    hulls: list[Hull],
    floor: FloorModel,
    params: MjcfParams,
) -> dict[str, object]:
    """Write ``tunnel.xml`` and its files into ``out_dir``. Returns what was written."""
    out_dir = Path(out_dir)
    (out_dir / HULL_DIR).mkdir(parents=True, exist_ok=True)
    write_obj(
        out_dir / VISUAL_FILE,
        radar.vertices,
        radar.triangles,
        radar.normals,
        f"scanned surface of tunnel {tunnel_id}",
    )
    hull_files = []
    digits = max(4, len(str(len(hulls) - 1)))
    for i, h in enumerate(hulls):
        name = f"{HULL_DIR}/{C.TUNNEL_WALL_PREFIX}{i:0{digits}d}.obj"
        write_obj(out_dir / name, h.vertices, h.faces)
        hull_files.append(name)
    hf, data = height_field(floor, params)
    with (out_dir / FLOOR_FILE).open("wb") as f:
        f.write(np.array([hf.nrow, hf.ncol], dtype="<i4").tobytes())
        f.write(data.astype("<f4").tobytes())

    wf = " ".join(f"{v:g}" for v in params.wall_friction)
    ff = " ".join(f"{v:g}" for v in params.floor_friction)
    rgba = " ".join(f"{v:g}" for v in params.rock_rgba)
    hf_size = " ".join(f"{v:.6g}" for v in hf.size)
    bits = f'contype="{C.TUNNEL_CONTYPE}" conaffinity="{C.TUNNEL_CONAFFINITY}"'
    lines = [
        f"<mujoco model={quoteattr('tunnel-' + tunnel_id)}>",
        "  <!-- imported by lhd_mujoco.tunnel (see manifest.json): rock hulls wall_* and the",
        "       floor height field floor_0 collide and are invisible to rays; radar_0 is the",
        "       scanned surface the radar sees. World frame: metres, z up. -->",
        '  <compiler meshdir="." angle="radian"/>',
        "  <default>",
        f'    <default class="{C.TUNNEL_WALL_CLASS}">',
        f'      <geom type="mesh" {bits} group="{C.TUNNEL_COLLISION_GROUP}" '
        f'rgba="0.8 0.4 0.2 0" friction="{wf}"/>',
        "    </default>",
        f'    <default class="{C.TUNNEL_FLOOR_CLASS}">',
        f'      <geom type="hfield" {bits} group="{C.TUNNEL_COLLISION_GROUP}" '
        f'rgba="0.4 0.4 0.4 0" friction="{ff}"/>',
        "    </default>",
        f'    <default class="{C.TUNNEL_RADAR_CLASS}">',
        f'      <geom type="mesh" contype="0" conaffinity="0" group="{C.RADAR_GEOM_GROUP}" '
        f'rgba="{rgba}"/>',
        "    </default>",
        "  </default>",
        "  <asset>",
        f'    <hfield name="floor" file="{FLOOR_FILE}" size="{hf_size}"/>',
        f'    <mesh name="{C.TUNNEL_RADAR_PREFIX}0" file="{VISUAL_FILE}" inertia="shell"/>',
    ]
    lines += [
        f'    <mesh name="{C.TUNNEL_WALL_PREFIX}{i}" file="{name}"/>'
        for i, name in enumerate(hull_files)
    ]
    cx, cy, cz = hf.centre
    lines += [
        "  </asset>",
        "  <worldbody>",
        f'    <geom name="{C.TUNNEL_FLOOR_PREFIX}0" class="{C.TUNNEL_FLOOR_CLASS}" hfield="floor" '
        f'pos="{cx:.5f} {cy:.5f} {cz:.5f}"/>',
        f'    <geom name="{C.TUNNEL_RADAR_PREFIX}0" class="{C.TUNNEL_RADAR_CLASS}" '
        f'mesh="{C.TUNNEL_RADAR_PREFIX}0"/>',
    ]
    lines += [
        f'    <geom name="{C.TUNNEL_WALL_PREFIX}{i}" class="{C.TUNNEL_WALL_CLASS}" '
        f'mesh="{C.TUNNEL_WALL_PREFIX}{i}"/>'
        for i in range(len(hulls))
    ]
    lines += ["  </worldbody>", "</mujoco>", ""]
    (out_dir / "tunnel.xml").write_text("\n".join(lines))
    return {
        "tunnel_xml": "tunnel.xml",
        "visual": VISUAL_FILE,
        "floor": FLOOR_FILE,
        "hulls": len(hull_files),
        "height_field": hf.to_dict(),
        "visual_triangles": len(radar.triangles),
    }
