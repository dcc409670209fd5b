"""The machine's geoms above its tyres kept off the height-field floor while they cannot reach
it (``SimCfg.floor_cull``).

MuJoCo tests every geom whose contact bits allow it against a height-field floor every step,
prism by prism under the geom's bounding box, whether it touches or not. On the mine map the
machine's geoms that may touch the floor besides its tyres (the frames' floor pieces, the
hitches, the fenders, the cab, the boom and the bucket) cost 8-15 us of a 25-35 us step
(``mj_collision`` on 300 recorded states of a drive, 14-t and 3-t classes) without one
contact. So before every stretch of simulation (the environment's crash-check chunk, 0.1 s)
:meth:`FloorCull.update` takes such a geom's floor bit away wherever it cannot reach the floor
in the stretch: its lowest point along the floor's normal, lowered by the most it can move
towards the floor in that time, stays above the highest height-field vertex within its reach
(a least-squares plane of the vertices within the table's radius, and how far the highest of
them rises above it: :class:`ClearanceTable`, made once per floor). A contact the test rules
out cannot happen, so the contacts, and the trajectory, are the same to the bit as without
it; near the floor (a belly scraping, a grade change, the bucket lowered) the geom keeps its
bit. The test is tried only where the floor under the machine has a grade over
:data:`MIN_GRADE` (over a level floor MuJoCo's own tests are cheaper than it). The scene's
default is every bit on: only code that calls ``update`` before it steps (the environment)
takes any away.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from lhd_mujoco import names as C
from lhd_mujoco.machine.hfield import FloorField

#: Largest downward acceleration [m/s^2] a geom is allowed between two updates (twice
#: gravity: a fall, or the boom lowered, from the velocity it has at the update).
MAX_ACCEL = 2.0 * 9.81
#: Added to the most a geom can move towards the floor between two updates [m].
MARGIN = 0.02
#: Below this grade [rise / run] of the floor under the machine's root the cull is not tried
#: (every bit on): over a level floor MuJoCo's tests of a geom standing above it stop at the
#: prisms' heights, and cost less than the cull's own test (about 45 us a chunk); on a ramp
#: a box's bounding box covers prisms rising above its lowest point, each tested in full.
#: Measured (CPU-time RTF, 3-t class, cull on / off, best of 6 interleaved): tried from 5 %,
#: the real drift's 4-6 % grade 141 / 158; from 8 %, 166 / 165, and the mine map 167 / 140.
MIN_GRADE = 0.08


class ClearanceTable:
    """For every vertex of a height field, the least-squares plane of the vertices within
    ``radius`` [m] of it, raised by how far the highest of them stands above it: ``plane``
    (nrow, ncol, 4) holds its unit normal and offset (a point p, in the frame of
    ``origin``, the plan position of vertex (0, 0), lies ``n . p - offset``
    [m] above it, and no vertex within the radius does); the offset is inf where the disk
    leaves the field. It has a ring of such vertices around the field: field vertex
    (row, col) is its (row + 1, col + 1)."""

    ROWS = 32  # rows of windows at a time (memory)

    def __init__(
        self,
        z: np.ndarray,
        spacing: tuple[float, float],
        radius: float,
        origin: tuple[float, float] = (0.0, 0.0),
    ) -> None:
        nrow, ncol = z.shape
        dx, dy = spacing
        hx, hy = math.ceil(radius / dx), math.ceil(radius / dy)
        ox, oy = np.meshgrid(np.arange(-hx, hx + 1) * dx, np.arange(-hy, hy + 1) * dy)
        disk = np.hypot(ox, oy) <= radius + 1e-9
        w = disk.astype(float)
        kx, ky = w * ox, w * oy
        # a ring of vertices around the field (offset inf: nothing is ever clear of it)
        self.plane = np.zeros((nrow + 2, ncol + 2, 4))
        self.plane[..., 2] = 1.0
        self.plane[..., 3] = np.inf
        if nrow < 2 * hy + 1 or ncol < 2 * hx + 1:
            return
        win = np.lib.stride_tricks.sliding_window_view(z, ox.shape)
        gx = origin[0] + (np.arange(ncol - 2 * hx) + hx) * dx  # the vertices' plan position
        for r0 in range(0, win.shape[0], self.ROWS):
            part = win[r0 : r0 + self.ROWS]  # (rows, cols, window y, window x)
            # the disk is symmetric about its centre: the fit's terms decouple
            a = np.tensordot(part, w, axes=2) / w.sum()
            b = np.tensordot(part, kx, axes=2) / (kx * ox).sum()
            c = np.tensordot(part, ky, axes=2) / (ky * oy).sum()
            res = part - (a[..., None, None] + b[..., None, None] * ox + c[..., None, None] * oy)
            rise = res[..., disk].max(axis=-1)
            # z = a + b (x - xv) + c (y - yv) + rise at vertex (xv, yv): n = (-b, -c, 1) / s
            s = np.sqrt(1.0 + b * b + c * c)
            gy = origin[1] + (np.arange(r0, r0 + len(part)) + hy)[:, None] * dy
            offset = (a + rise - b * gx - c * gy) / s
            rows = slice(r0 + hy + 1, r0 + hy + 1 + len(part))
            cols = slice(hx + 1, ncol - hx + 1)
            self.plane[rows, cols] = np.stack([-b / s, -c / s, 1.0 / s, offset], -1)


class FloorCull:
    """The floor bits of one compiled scene's machine geoms other than the tyres (see the
    module docstring). ``active`` is False where the scene has no height-field floor: then
    ``update`` is a no-op (and where ``model`` is None: the setting off).

    ``travel`` [m]: the farthest the machine moves in plan between two updates (beyond it,
    an update leaves every bit on). ``table``: a :class:`ClearanceTable` of another scene
    with the same floor (tiles), to share."""

    def __init__(
        self, model: mujoco.MjModel | None, travel: float, table: ClearanceTable | None = None
    ) -> None:
        self.active = False
        #: per geom, whether its last update took its floor bit away
        self.culled = np.zeros(0, dtype=bool)
        self.table: ClearanceTable | None = None
        field = FloorField.of(model) if model is not None else None
        if field is None:
            return
        rear = model.body(C.REAR_FRAME)
        root = model.body_rootid[rear.id]
        tyres = {model.geom(n).id for n in C.TYRE_GEOMS}
        ids = [
            g
            for g in range(model.ngeom)
            if model.body_rootid[model.geom_bodyid[g]] == root
            and model.geom_conaffinity[g] & C.FLOOR_CONTYPE
            and g not in tyres
        ]
        if not ids:
            return
        self.travel = float(travel)
        self.ids = np.array(ids)
        self.on = model.geom_conaffinity[self.ids].copy()
        self.off = self.on & ~C.FLOOR_CONTYPE
        aabb = model.geom_aabb[self.ids]  # centre and half sizes in the geom's frame
        self.centre, self.half = aabb[:, :3].copy(), aabb[:, 3:].copy()
        #: from a geom's frame origin to the farthest corner of its box [m]
        self.reach = np.linalg.norm(np.abs(aabb[:, :3]) + aabb[:, 3:], axis=1)
        self.offset = bool(np.any(self.centre != 0.0))
        # the table has a border ring: vertex (row, col) of the field is its (row+1, col+1)
        self.origin = np.array(field.origin) - np.array(field.spacing)
        self.per_cell = 1.0 / np.array(field.spacing)
        self.shift = self.origin * self.per_cell
        self.low, self.high = 0, np.array(field.shape[::-1]) + 1  # (cols, rows)
        self.stride = np.array([1.0, field.shape[1] + 2.0])  # (col, row) -> flat index
        bodies, self.body_of = np.unique(model.geom_bodyid[self.ids], return_inverse=True)
        self.body_list = bodies.tolist()  # each geom's body is body_list[body_of[geom]]
        # the farthest a point within a geom's reach lies from its body's origin [m]
        self.arm = np.linalg.norm(model.geom_pos[self.ids], axis=1) + self.reach
        self.timestep = float(model.opt.timestep)
        self.root_qvel = int(model.jnt_dofadr[rear.jntadr[0]])
        self.root_qpos = int(model.jnt_qposadr[rear.jntadr[0]])
        self.level = 1.0 / math.sqrt(1.0 + MIN_GRADE**2)  # the normal's z at that grade
        if table is None:
            # looked up at the vertex nearest the geom's frame origin: its box lies within its
            # reach of that origin, the origin within half a cell diagonal of the vertex
            radius = float(self.reach.max()) + self.travel + 0.5 * math.hypot(*field.spacing)
            table = ClearanceTable(field.z, field.spacing, radius, field.origin)
        self.table = table
        self.planes = table.plane.reshape(-1, 4)
        self.culled = np.zeros(len(self.ids), dtype=bool)
        self._velocity = np.zeros((len(self.body_list), 6))  # each body's (turn, linear)
        self._frame = np.zeros((len(self.ids), 3, 5))  # position, velocity, axes: columns
        self.active = True

    def update(self, model: mujoco.MjModel, data: mujoco.MjData, horizon: float) -> None:
        """Set each geom's floor bit for the next ``horizon`` [s] of simulation (``data`` must
        be placed and its velocities computed: after ``mj_forward`` or a step, whose
        positions lag one step behind its state, which the test allows for)."""
        if not self.active:
            return
        ids = self.ids
        vx, vy = data.qvel[self.root_qvel : self.root_qvel + 2].tolist()
        if math.hypot(vx, vy) * horizon > self.travel:
            self.culled[:] = False
            model.geom_conaffinity[ids] = self.on
            return
        x, y = data.qpos[self.root_qpos : self.root_qpos + 2].tolist()
        col = min(max(round((x - self.origin[0]) * self.per_cell[0]), 0), self.high[0])
        row = min(max(round((y - self.origin[1]) * self.per_cell[1]), 0), self.high[1])
        if self.table.plane[row, col, 2] > self.level:  # a level floor there: not worth it
            if self.culled.any():
                self.culled[:] = False
                model.geom_conaffinity[ids] = self.on
            return
        span = horizon + self.timestep
        pos = data.geom_xpos[ids]
        # the table's vertex nearest each geom's frame origin (its border ring, whose offset is
        # inf, for anything beyond the field)
        at = pos[:, :2] * self.per_cell
        at -= self.shift
        np.rint(at, out=at)
        np.maximum(at, self.low, out=at)
        np.minimum(at, self.high, out=at)
        plane = self.planes[(at @ self.stride).astype(np.intp)]
        normal = plane[:, :3]
        # how fast a point within the geom's reach comes towards the floor: at most its body
        # origin's velocity along the normal, plus the body's turn times the point's distance
        # from that origin (the velocities at the update)
        vel = self._velocity
        for k, b in enumerate(self.body_list):  # a few bodies: one MuJoCo call each
            mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_XBODY, b, vel[k], 0)
        vel = vel[self.body_of]
        # the normal against each geom's position, its body's velocity and its box's axes
        frame = self._frame
        frame[:, :, 0] = pos
        frame[:, :, 1] = vel[:, 3:]
        frame[:, :, 2:] = data.geom_xmat[ids].reshape(-1, 3, 3)
        dots = np.matmul(normal[:, None, :], frame)[:, 0]
        axes = dots[:, 2:]
        # the geom's box: its lowest point along the normal, above the raised plane
        gap = dots[:, 0] - plane[:, 3] - (np.abs(axes) * self.half).sum(axis=1)
        if self.offset:
            gap += (axes * self.centre).sum(axis=1)
        turn = np.sqrt((vel[:, :3] * vel[:, :3]).sum(axis=1))
        speed = np.maximum(-dots[:, 1], 0.0)
        speed += turn * self.arm
        self.culled = gap > speed * span + self.fall(span)
        model.geom_conaffinity[ids] = np.where(self.culled, self.off, self.on)

    @staticmethod
    def fall(span: float) -> float:
        """The most [m] a geom falls in ``span`` [s] from rest, with the margin."""
        return 0.5 * MAX_ACCEL * span * span + MARGIN
