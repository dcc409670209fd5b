"""The tunnel's height-field floor of a compiled scene, as a grid of vertex heights."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

from lhd_mujoco import names as C


@dataclasses.dataclass(frozen=True)
class FloorField:
    """The one height-field floor of a scene's tunnel: vertex ``(row, col)`` stands at
    ``origin + (col * spacing[0], row * spacing[1])`` [m] in the plan, ``z[row, col]`` [m]
    high (world frame)."""

    geom: int
    origin: tuple[float, float]
    spacing: tuple[float, float]
    shape: tuple[int, int]
    z: np.ndarray

    @classmethod
    def of(cls, model: mujoco.MjModel) -> FloorField | None:
        """The scene's floor height field; None where the tunnel has none, several, or one
        turned about its vertical axis (not read here)."""
        floors = [
            g
            for g in range(model.ngeom)
            if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_HFIELD
            and model.body_weldid[model.geom_bodyid[g]] == 0  # static (the floor body)
            and C.TUNNEL_FLOOR_PREFIX in model.geom(g).name
        ]
        if len(floors) != 1:
            return None
        g = floors[0]
        body = model.geom_bodyid[g]  # the world body or a static one at the origin
        if not np.allclose(model.geom_quat[g], [1.0, 0.0, 0.0, 0.0]) or not (
            np.allclose(model.body_pos[body], 0.0)
            and np.allclose(model.body_quat[body], [1.0, 0.0, 0.0, 0.0])
        ):
            return None
        h = int(model.geom_dataid[g])
        nrow, ncol = int(model.hfield_nrow[h]), int(model.hfield_ncol[h])
        sx, sy, sz, _ = model.hfield_size[h]
        x0, y0, z0 = model.geom_pos[g]
        adr = int(model.hfield_adr[h])
        z = z0 + sz * model.hfield_data[adr : adr + nrow * ncol].reshape(nrow, ncol)
        return cls(
            geom=g,
            origin=(float(x0 - sx), float(y0 - sy)),
            spacing=(float(2 * sx / (ncol - 1)), float(2 * sy / (nrow - 1))),
            shape=(nrow, ncol),
            z=z.astype(float),
        )
