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


_XBODY = mujoco.mjtObj.mjOBJ_XBODY


def _chain_reach(model: mujoco.MjModel, geom: int, root: int) -> float:
    """The farthest [m] geom ``geom``'s frame origin can lie from body ``root``'s origin,
    whatever the angles of the hinge and ball joints between them (each moves a point by at
    most twice its anchor's distance from its body's origin); inf through any other joint."""
    reach, body = float(np.linalg.norm(model.geom_pos[geom])), int(model.geom_bodyid[geom])
    turning = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_BALL))
    while body != root:
        first = int(model.body_jntadr[body])
        for j in range(first, first + int(model.body_jntnum[body])):
            if int(model.jnt_type[j]) not in turning:
                return math.inf
            reach += 2.0 * float(np.linalg.norm(model.jnt_pos[j]))
        reach += float(np.linalg.norm(model.body_pos[body]))
        body = int(model.body_parentid[body])
    return reach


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
        centre, self.half = aabb[:, :3].copy(), aabb[:, 3:].copy()
        #: from a geom's frame origin to the farthest corner of its box [m]
        self.reach = np.linalg.norm(np.abs(centre) + self.half, axis=1)
        # its box's lowest point along a normal n lies (R^T n) . centre - |R^T n| . half from
        # its origin (R: the geom's axes); None where every box is centred on its origin
        self.centre = centre if np.any(centre != 0.0) else None
        # the table has a border ring: vertex (row, col) of the field is its (row+1, col+1)
        origin = np.array(field.origin) - np.array(field.spacing)
        per_cell = 1.0 / np.array(field.spacing)
        self.high = np.array(field.shape[::-1]) + 1  # the table's last (col, row)
        # a world position (x, y, z, -1) times to_cell, truncated: the (col, row) of the
        # table's vertex nearest it (clipped to the table: its border ring beyond the field)
        self.to_cell = np.zeros((4, 2))
        self.to_cell[0, 0], self.to_cell[1, 1] = per_cell
        self.to_cell[3] = origin * per_cell - 0.5
        self.stride = np.array([1, field.shape[1] + 2], dtype=np.intp)  # (col, row) -> flat
        # the same for the root, in Python numbers (scalar code)
        (self._x0, self._y0), (self._cx, self._cy) = origin.tolist(), per_cell.tolist()
        self._high = self.high.tolist()
        # no geom's origin lies farther than this [m] from the root's: with the root's vertex
        # at least this far inside the table, no geom's needs clipping
        within = max(_chain_reach(model, g, rear.id) for g in ids) + math.hypot(*field.spacing)
        self._inner = [math.ceil(within * self._cx), math.ceil(within * self._cy)]
        bodies, self.body_of = np.unique(model.geom_bodyid[self.ids], return_inverse=True)
        self.bodies = bodies  # each geom's body is bodies[body_of[geom]]
        self.root = int(root)
        # the farthest a point within a geom's reach lies from its body's origin [m], as
        # (geom, body): the geom's where it is on the body (times the bodies' turns)
        arm = np.linalg.norm(model.geom_pos[self.ids], axis=1) + self.reach
        self.arm = (self.body_of[:, None] == np.arange(len(bodies))) * arm[:, None]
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
        self._written = (id(model), self.culled.tobytes())  # the bits as last set
        self._velocity = np.zeros((len(bodies), 3))  # each body's origin's
        # per geom, rows x, y, z (and -1: the position's, for the table's lookup), columns
        # its position, its body's velocity, its box's axes and the velocity again: the
        # normal times it gives their dot products
        self._frame = np.zeros((len(self.ids), 4, 6))
        self._frame[:, 3, 0] = -1.0
        self._weights = np.ones((len(self.ids), 6))
        self._weights[:, 2:5] = -self.half
        self._span = math.nan  # the span the weights are for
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
            self._set(model, np.zeros(len(ids), dtype=bool))
            return
        x, y = data.qpos[self.root_qpos : self.root_qpos + 2].tolist()
        (cols, rows), (col_in, row_in) = self._high, self._inner
        col = min(max(round((x - self._x0) * self._cx), 0), cols)
        row = min(max(round((y - self._y0) * self._cy), 0), rows)
        if self.table.plane[row, col, 2] > self.level:  # a level floor there: not worth it
            self._set(model, np.zeros(len(ids), dtype=bool))
            return
        span = horizon + self.timestep
        # small arrays: the fewest numpy calls. The table's vertex nearest each geom's frame
        # origin (its border ring, whose offset is inf, for anything beyond the field)
        frame = self._frame
        frame[:, :3, 0] = data.geom_xpos.take(ids, axis=0)
        at = (frame[:, :, 0] @ self.to_cell).astype(np.intp)
        if not (col_in <= col <= cols - col_in and row_in <= row <= rows - row_in):
            np.minimum(np.maximum(at, 0, out=at), self.high, out=at)
        plane = self.planes.take(at @ self.stride, axis=0)
        # how fast a point within the geom's reach comes towards the floor: at most its body
        # origin's velocity along the normal, plus the body's turn times the point's distance
        # from that origin (the velocities at the update: MuJoCo's of each body's subtree
        # centre of mass, moved to the body's origin, as mj_objectVelocity does)
        cx, cy, cz = data.subtree_com[self.root].tolist()
        turn, linear = [], []
        for (wx, wy, wz, lx, ly, lz), (px, py, pz) in zip(
            data.cvel.take(self.bodies, axis=0).tolist(),
            data.xpos.take(self.bodies, axis=0).tolist(),
            strict=True,
        ):  # a few bodies: scalar code
            rx, ry, rz = px - cx, py - cy, pz - cz
            linear.append((lx + wy * rz - wz * ry, ly + wz * rx - wx * rz, lz + wx * ry - wy * rx))
            turn.append(span * math.sqrt(wx * wx + wy * wy + wz * wz))
        vel = self._velocity
        vel[:] = linear
        # the normal against each geom's position, its body's velocity (twice) and its box's
        # axes: n . p, n . v, R^T n and n . v
        frame[:, :3, 1::4] = vel.take(self.body_of, axis=0)[:, :, None]
        frame[:, :3, 2:5] = data.geom_xmat.take(ids, axis=0).reshape(-1, 3, 3)
        dots = np.matmul(plane[:, None, :3], frame[:, :3])[:, 0]
        # the gap from the box's lowest point to the raised plane, less the most the box can
        # come towards it in the span: min(n . v, 0) = (n . v - |n . v|) / 2
        shift = None if self.centre is None else (dots[:, 2:5] * self.centre).sum(axis=1)
        np.abs(dots[:, 1:5], out=dots[:, 1:5])
        if span != self._span:  # each geom's weights of (n . p, |n . v|, |R^T n|, n . v)
            self._weights[:, 1], self._weights[:, 5] = -0.5 * span, 0.5 * span
            self._span = span
        dots *= self._weights
        gap = dots.sum(axis=1)
        gap -= plane[:, 3]  # inf beyond the field
        gap -= self.arm @ turn
        if shift is not None:
            gap += shift
        self._set(model, gap > self.fall(span))

    def _set(self, model: mujoco.MjModel, culled: np.ndarray) -> None:
        """Take the floor bit of the ``culled`` geoms away and give the others theirs (where
        they are not so already: the model's as last set, a model compiled since with every
        bit on)."""
        self.culled = culled
        key = (id(model), culled.tobytes())
        if key != self._written:
            model.geom_conaffinity[self.ids] = np.where(culled, self.off, self.on)
            self._written = key

    @staticmethod
    def fall(span: float) -> float:
        """The most [m] a geom falls in ``span`` [s] from rest, with the margin."""
        return 0.5 * MAX_ACCEL * span * span + MARGIN
