"""Triangles of MuJoCo geoms in the world frame: what a ray caster or a viewer of the tunnel
needs (the importer's quality figures, the rerun recording)."""

from __future__ import annotations

import mujoco
import numpy as np


def world_triangles(
    model: mujoco.MjModel, data: mujoco.MjData, geoms: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """World vertices (V, 3) [m] and triangles (T, 3) of the mesh, height-field and box geoms
    ``geoms`` (others are skipped), as ``data`` places them."""
    verts, faces, n = [], [], 0
    for g in geoms:
        pos, mat = data.geom_xpos[g], data.geom_xmat[g].reshape(3, 3)
        gtype = model.geom_type[g]
        if gtype == mujoco.mjtGeom.mjGEOM_MESH:
            m = model.geom_dataid[g]
            v0, nv = model.mesh_vertadr[m], model.mesh_vertnum[m]
            f0, nf = model.mesh_faceadr[m], model.mesh_facenum[m]
            local = model.mesh_vert[v0 : v0 + nv].astype(np.float64)
            tri = model.mesh_face[f0 : f0 + nf].astype(np.int64)
        elif gtype == mujoco.mjtGeom.mjGEOM_HFIELD:
            h = model.geom_dataid[g]
            nrow, ncol = model.hfield_nrow[h], model.hfield_ncol[h]
            sx, sy, sz, _ = model.hfield_size[h]
            a = model.hfield_adr[h]
            elev = model.hfield_data[a : a + nrow * ncol].reshape(nrow, ncol).astype(np.float64)
            xs = np.linspace(-sx, sx, ncol)
            ys = np.linspace(-sy, sy, nrow)
            gx, gy = np.meshgrid(xs, ys)
            local = np.column_stack([gx.ravel(), gy.ravel(), elev.ravel() * sz])
            r, c = np.mgrid[0 : nrow - 1, 0 : ncol - 1]
            i00 = (r * ncol + c).ravel()
            i01, i10, i11 = i00 + 1, i00 + ncol, i00 + ncol + 1
            tri = np.concatenate(
                [np.column_stack([i00, i01, i11]), np.column_stack([i00, i11, i10])]
            )
        elif gtype == mujoco.mjtGeom.mjGEOM_BOX:
            local, tri = _box(model.geom_size[g])
        else:
            continue
        verts.append(local @ mat.T + pos)
        faces.append(tri + n)
        n += len(local)
    if not faces:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    return np.concatenate(verts), np.concatenate(faces)


def _box(half: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * half
    faces = np.array(
        [
            [0, 1, 3],
            [0, 3, 2],
            [4, 6, 7],
            [4, 7, 5],
            [0, 4, 5],
            [0, 5, 1],
            [2, 3, 7],
            [2, 7, 6],
            [0, 2, 6],
            [0, 6, 4],
            [1, 5, 7],
            [1, 7, 3],
        ]
    )
    return corners.astype(np.float64), faces.astype(np.int64)
