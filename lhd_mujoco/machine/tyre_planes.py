"""Tyre contact through one plane per tyre where the floor under it is a plane
(``SimCfg.tyre_planes``).

MuJoCo collides a convex geom with a height field prism by prism: a tyre on the 0.4 m floor
grid is tested against 20-30 prisms every step, most of a step's collision cost in an
imported tunnel (real drift, 14-t class: a step's narrow phase 53 -> 22-26 us without them).
A plane is one closed-form test. So each tyre has a plane of its own on a mocap body (a
``floor_`` geom: touching it is driving, as the height field is), and before every stretch of
simulation (the environment's crash-check chunk, 0.1 s) :meth:`TyrePlanes.update` looks up
the plane of the vertex nearest to where the tyre's contact point will be half-way through
the stretch, from a table made once per floor (:class:`PlaneTable`). Where that plane is
within ``SimCfg.tyre_plane_tolerance`` of every vertex the contact point can reach, and no
vertex within the tyre's reach rises into the tyre's underside, the tyre collides with its
plane and not with the height field; anywhere else (a bump, a step, a hole's edge, the edge
of the height field, a machine faster than the table allows) with the height field as
before. The height field is linear between its vertices, so where the tyre touches, the two
floors differ by at most the tolerance.

The scene's default is the height field for every tyre: only code that calls ``update``
before it steps (the environment) switches a tyre to its plane, so a plane is never stale.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from lhd_mujoco import names as C
from lhd_mujoco.machine.hfield import FloorField

#: How far the contact point may move while the grade under the tyre changes, between two
#: updates [m] (a grade change of 10 % moves it by 0.09 m under the 14-t class's tyre).
SLOPE_SLACK = 0.05


def tyre_plane_bit(i: int) -> int:
    """The contact bit of tyre ``i``'s plane (its ``contype``; the tyre's ``conaffinity``
    holds it while the tyre drives on its plane)."""
    return C.TYRE_PLANE_CONTYPE << i


def add_tyre_planes(spec: mujoco.MjSpec, tspec: mujoco.MjSpec) -> None:
    """Add one mocap body with a plane geom per tyre to a tunnel spec ``tspec`` (before it is
    attached to the scene ``spec``; the geoms are ``floor_`` geoms, invisible, far below
    the tunnel until first placed). The tyres of ``spec`` get their plane's bit as well: MuJoCo
    filters pairs of bodies by the union of their geoms' bits as compiled, and
    :meth:`TyrePlanes.update` switches the geoms' bits."""
    for i, name in enumerate(C.TYRE_GEOMS):
        spec.geom(name).conaffinity |= tyre_plane_bit(i)
        body = tspec.worldbody.add_body(name=f"{C.TYRE_PLANE_PREFIX}{i}", mocap=True)
        body.pos = [0.0, 0.0, -1.0e4]  # below the tunnel until first placed
        plane = body.add_geom(
            name=f"{C.TUNNEL_FLOOR_PREFIX}{C.TYRE_PLANE_PREFIX}{i}",
            type=mujoco.mjtGeom.mjGEOM_PLANE,
            size=[0.0, 0.0, 0.05],
            rgba=[0.0, 0.0, 0.0, 0.0],
            group=C.TUNNEL_COLLISION_GROUP,
        )
        plane.contype, plane.conaffinity = tyre_plane_bit(i), 0


class PlaneTable:
    """For every vertex of a height field, the plane a tyre of ``radius`` [m] may drive on
    there in place of the height field, if any.

    The tyre's contact point is looked up at its nearest vertex and may be ``slack`` [m]
    from it until the next update. The plane is the least-squares plane of the vertices of
    every triangle that can hold the contact point (``contact``: within ``slack`` plus a cell
    diagonal); it stands in for the height field (``flat``) where those vertices lie within
    ``tolerance`` [m] of it, and where no vertex within the tyre's reach rises above it by
    more than the tolerance plus the height of the tyre's underside above its lowest point
    there (a sphere of ``radius`` about the contact point, the lowest a tyre can reach;
    measured from the nearest the contact point and each vertex's triangles can be).
    ``height`` is the plane's height at the vertex [m], ``quat`` the rotation taking +z to
    its normal, ``slope`` its gradient (dz/dx, dz/dy). Vertices whose square leaves the
    height field are not flat."""

    ROWS = 32  # rows of windows at a time (memory)

    def __init__(
        self,
        z: np.ndarray,
        spacing: tuple[float, float],
        radius: float,
        slack: float,
        tolerance: float,
    ) -> None:
        nrow, ncol = z.shape
        dx, dy = spacing
        diagonal = math.hypot(dx, dy)
        half = math.ceil((radius + slack + diagonal) / min(dx, dy))
        k = 2 * half + 1
        ox, oy = np.meshgrid((np.arange(k) - half) * dx, (np.arange(k) - half) * dy)
        rho = np.hypot(ox, oy)
        contact = rho <= slack + diagonal
        q = np.clip(rho - slack - diagonal, 0.0, None)
        allow = tolerance + np.where(
            q < radius, radius - np.sqrt(np.clip(radius**2 - q**2, 0.0, None)), np.inf
        )
        wc = contact.astype(float)
        kx, ky = wc * ox, wc * oy
        self.height = np.full((nrow, ncol), np.nan)
        self.slope = np.zeros((nrow, ncol, 2))
        self.quat = np.zeros((nrow, ncol, 4))
        self.flat = np.zeros((nrow, ncol), dtype=bool)
        if nrow < k or ncol < k:
            return
        win = np.lib.stride_tricks.sliding_window_view(z, (k, k))
        for r0 in range(0, win.shape[0], self.ROWS):
            w = win[r0 : r0 + self.ROWS]  # (rows, cols, k along y, k along x)
            # the contact vertices are symmetric about the centre: the fit's terms decouple
            a = np.tensordot(w, wc, axes=2) / wc.sum()
            b = np.tensordot(w, kx, axes=2) / (kx * ox).sum()
            c = np.tensordot(w, ky, axes=2) / (ky * oy).sum()
            res = w - (a[..., None, None] + b[..., None, None] * ox + c[..., None, None] * oy)
            ok = (res <= allow).all(axis=(2, 3)) & (res[..., contact] >= -tolerance).all(-1)
            rows = slice(r0 + half, r0 + half + len(w))
            cols = slice(half, ncol - half)
            self.height[rows, cols] = a
            self.slope[rows, cols] = np.stack([b, c], -1)
            self.flat[rows, cols] = ok
            # the rotation taking +z to the normal (-b, -c, 1) / |.|: about (c, -b, 0)
            grade = np.hypot(b, c)
            angle = 0.5 * np.arctan(grade)
            sin = np.divide(np.sin(angle), grade, out=np.zeros_like(grade), where=grade > 0)
            self.quat[rows, cols] = np.stack([np.cos(angle), c * sin, -b * sin, 0 * sin], -1)


class TyrePlanes:
    """The tyre planes of one compiled scene (see the module docstring). ``active`` is False
    where the scene has none (no height-field floor, or the setting off): ``update`` is then
    a no-op and the tyres collide with whatever floor there is.

    ``travel`` [m]: the farthest the machine moves between two updates; an update that
    finds the machine faster than that leaves every tyre on the height field. ``table``: a
    :class:`PlaneTable` of another scene with the same floor (tiles), to share."""

    def __init__(
        self,
        model: mujoco.MjModel,
        tolerance: float,
        travel: float,
        table: PlaneTable | None = None,
    ) -> None:
        self.tolerance, self.travel = float(tolerance), float(travel)
        self.active = False
        #: per tyre, whether its last update put it on its plane
        self.on_plane = np.zeros(len(C.TYRE_GEOMS), dtype=bool)
        self.table: PlaneTable | None = None
        named = {model.body(b).name: b for b in range(model.nbody)}
        ends = [f"{C.TYRE_PLANE_PREFIX}{i}" for i in range(len(C.TYRE_GEOMS))]
        bodies = [next((b for n, b in named.items() if n.endswith(e)), -1) for e in ends]
        field = FloorField.of(model)
        if field is None or min(bodies) < 0:
            return  # no height field the tyres could leave (or a turned one: they stay on it)
        self.spacing, self.origin, self.shape = field.spacing, field.origin, field.shape
        self.tyres = [model.geom(n).id for n in C.TYRE_GEOMS]
        self.mocap = [int(model.body_mocapid[b]) for b in bodies]
        self.radius = float(model.geom_size[self.tyres, :2].max())
        if table is None:
            # looked up where the contact point will be half-way to the next update, it is
            # within half the travel of there, and that within half a cell diagonal of the
            # vertex; SLOPE_SLACK for the contact point's move as the grade changes
            slack = 0.5 * self.travel + 0.5 * float(np.hypot(*self.spacing)) + SLOPE_SLACK
            table = PlaneTable(field.z, self.spacing, self.radius, slack, tolerance)
        self.table = table
        self.base = [int(model.geom_conaffinity[g]) & ~C.FLOOR_CONTYPE for g in self.tyres]
        self.bits = [tyre_plane_bit(i) for i in range(len(self.tyres))]
        root = model.body(C.REAR_FRAME)
        self.root_qvel = int(model.jnt_dofadr[root.jntadr[0]])
        self.active = True

    def update(self, model: mujoco.MjModel, data: mujoco.MjData, horizon: float) -> None:
        """Put each tyre on its plane for the next ``horizon`` [s] of simulation, or on the
        height field where the floor it can reach is not flat to the tolerance (``data``
        must be placed: after ``mj_kinematics`` or a step)."""
        if not self.active:
            return
        t, (x0, y0), (dx, dy), (nrow, ncol) = self.table, self.origin, self.spacing, self.shape
        vx, vy = data.qvel[self.root_qvel : self.root_qvel + 2].tolist()
        slow = math.hypot(vx, vy) * horizon <= self.travel
        r, ahead = self.radius, 0.5 * horizon
        mocap_pos, mocap_quat = data.mocap_pos, data.mocap_quat
        conaffinity = model.geom_conaffinity
        centres = data.geom_xpos[self.tyres, :2].tolist()
        for k, (tyre, (x, y)) in enumerate(zip(self.tyres, centres, strict=True)):
            col, row = round((x - x0) / dx), round((y - y0) / dy)  # scalar code: 4 tyres
            on = slow and 0 <= col < ncol and 0 <= row < nrow
            if on:  # the contact point: below the centre along the floor's normal, half-way
                b, c = t.slope[row, col].tolist()
                n = r / math.sqrt(1.0 + b * b + c * c)
                col = round((x + n * b + ahead * vx - x0) / dx)
                row = round((y + n * c + ahead * vy - y0) / dy)
                on = 0 <= col < ncol and 0 <= row < nrow and bool(t.flat[row, col])
            if on:
                m = self.mocap[k]
                mocap_pos[m] = (x0 + col * dx, y0 + row * dy, t.height[row, col])
                mocap_quat[m] = t.quat[row, col]
                conaffinity[tyre] = self.base[k] | self.bits[k]
            else:
                conaffinity[tyre] = self.base[k] | C.FLOOR_CONTYPE
            self.on_plane[k] = on
