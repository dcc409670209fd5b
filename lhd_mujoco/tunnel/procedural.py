"""Procedural box tunnels: a straight drift and a T-junction, for tests and benchmarks.

They follow the same conventions as imported tunnels (``lhd_mujoco.names``): collision
boxes ``wall_*`` and ``floor_*`` invisible to rays, and visible non-colliding copies ``radar_*`` in
the radar geom group. Coordinates: metres, z up, floor at z = 0; drifts run along +x from x = 0.
"""

from __future__ import annotations

import dataclasses
import math
from xml.sax.saxutils import quoteattr

import mujoco
import numpy as np

from lhd_mujoco import names as C

WALL_THICKNESS = 0.5  # [m]


@dataclasses.dataclass(frozen=True)
class Box:
    """An oriented box: centre [m], half sizes [m], yaw about z [rad]."""

    center: tuple[float, float, float]
    half: tuple[float, float, float]
    yaw: float = 0.0


@dataclasses.dataclass(frozen=True)
class ProceduralTunnel:
    """A box tunnel and the facts a test needs about it."""

    name: str
    width: float
    height: float
    walls: tuple[Box, ...]
    floor: Box
    start: tuple[float, float, float]
    """A start pose (x, y, yaw) on the centre line [m, m, rad]."""
    junction: tuple[float, float] | None = None
    """Centre of the intersection (x, y) [m], if any."""

    def to_xml(self) -> str:
        """The tunnel as standalone MJCF text."""
        lines = [
            f"<mujoco model={quoteattr('tunnel-' + self.name)}>",
            "  <default>",
            f'    <default class="{C.TUNNEL_WALL_CLASS}">',
            f'      <geom type="box" contype="{C.TUNNEL_CONTYPE}" '
            f'conaffinity="{C.TUNNEL_CONAFFINITY}" group="{C.TUNNEL_COLLISION_GROUP}" '
            'rgba="0 0 0 0" friction="0.7 0.005 0.0001"/>',
            "    </default>",
            f'    <default class="{C.TUNNEL_FLOOR_CLASS}">',
            f'      <geom type="box" contype="{C.TUNNEL_CONTYPE}" '
            f'conaffinity="{C.TUNNEL_CONAFFINITY}" group="{C.TUNNEL_COLLISION_GROUP}" '
            'rgba="0 0 0 0" friction="0.9 0.005 0.0001"/>',
            "    </default>",
            f'    <default class="{C.TUNNEL_RADAR_CLASS}">',
            f'      <geom type="box" contype="0" conaffinity="0" group="{C.RADAR_GEOM_GROUP}" '
            'rgba="0.55 0.52 0.48 1"/>',
            "    </default>",
            "  </default>",
            "  <worldbody>",
        ]
        lines.append(_geom(f"{C.TUNNEL_FLOOR_PREFIX}0", C.TUNNEL_FLOOR_CLASS, self.floor))
        lines.append(_geom(f"{C.TUNNEL_RADAR_PREFIX}floor", C.TUNNEL_RADAR_CLASS, self.floor))
        for i, box in enumerate(self.walls):
            lines.append(_geom(f"{C.TUNNEL_WALL_PREFIX}{i}", C.TUNNEL_WALL_CLASS, box))
            lines.append(_geom(f"{C.TUNNEL_RADAR_PREFIX}{i}", C.TUNNEL_RADAR_CLASS, box))
        lines += ["  </worldbody>", "</mujoco>", ""]
        return "\n".join(lines)

    def spec(self) -> mujoco.MjSpec:
        """The tunnel as an MjSpec, ready for :func:`lhd_mujoco.machine.scene.build_scene`."""
        return mujoco.MjSpec.from_string(self.to_xml())


def _geom(name: str, cls: str, box: Box) -> str:
    cx, cy, cz = box.center
    hx, hy, hz = box.half
    qw, qz = math.cos(box.yaw / 2), math.sin(box.yaw / 2)
    return (
        f'    <geom name="{name}" class="{cls}" pos="{cx:.4f} {cy:.4f} {cz:.4f}" '
        f'size="{hx:.4f} {hy:.4f} {hz:.4f}" quat="{qw:.6f} 0 0 {qz:.6f}"/>'
    )


def _wall_x(x0: float, x1: float, y: float, height: float) -> Box:
    """A wall along x from x0 to x1 whose inner face is at y (outward: away from y = 0)."""
    t = WALL_THICKNESS / 2
    cy = y + (t if y > 0 else -t)
    return Box(((x0 + x1) / 2, cy, height / 2), (abs(x1 - x0) / 2 + t, t, height / 2))


def _wall_y(y0: float, y1: float, x: float, height: float, outward: float) -> Box:
    """A wall along y from y0 to y1 whose inner face is at x, thick towards ``outward`` (+-1)."""
    t = WALL_THICKNESS / 2
    return Box((x + outward * t, (y0 + y1) / 2, height / 2), (t, abs(y1 - y0) / 2 + t, height / 2))


def _roof(x0: float, x1: float, y0: float, y1: float, height: float) -> Box:
    t = WALL_THICKNESS / 2
    return Box(((x0 + x1) / 2, (y0 + y1) / 2, height + t), ((x1 - x0) / 2, (y1 - y0) / 2, t))


def straight_drift(
    length: float = 60.0, width: float = 5.0, height: float = 4.5
) -> ProceduralTunnel:
    """A straight drift from x = 0 to ``length`` [m], ``width`` wide, capped at both ends."""
    hw = width / 2
    walls = (
        _wall_x(0.0, length, hw, height),
        _wall_x(0.0, length, -hw, height),
        _wall_y(-hw, hw, 0.0, height, -1.0),
        _wall_y(-hw, hw, length, height, +1.0),
        _roof(0.0, length, -hw, hw, height),
    )
    floor = Box((length / 2, 0.0, -0.25), (length / 2 + 1.0, hw + 1.0, 0.25))
    return ProceduralTunnel("straight", width, height, walls, floor, start=(7.0, 0.0, 0.0))


def t_junction(
    stem: float = 40.0,
    arm: float = 25.0,
    width: float = 5.0,
    height: float = 4.5,
    chamfer: float = 3.5,
    cross_width: float = 6.5,
) -> ProceduralTunnel:
    """A stem drift along +x from x = 0 that ends in a crossing drift running along y.

    The crossing drift spans y in [-arm, arm] at x in [stem, stem + cross_width]; the inner
    corners are cut at 45 degrees by ``chamfer`` [m]. A 10.8 m loader turning at full lock sweeps
    its bucket corner round a 7.7 m radius, so the crossing drift is wider than the stem, as mine
    intersections are.
    """
    hw, t = width / 2, WALL_THICKNESS / 2
    x_far = stem + cross_width
    walls: list[Box] = [
        _wall_x(0.0, stem - chamfer, hw, height),
        _wall_x(0.0, stem - chamfer, -hw, height),
        _wall_y(-hw, hw, 0.0, height, -1.0),
        _wall_y(-arm, arm, x_far, height, +1.0),
        _wall_y(hw + chamfer, arm, stem, height, -1.0),
        _wall_y(-arm, -hw - chamfer, stem, height, -1.0),
        _wall_x(stem, x_far, arm, height),
        _wall_x(stem, x_far, -arm, height),
        _roof(0.0, stem, -hw, hw, height),
        _roof(stem, x_far, -arm, arm, height),
    ]
    diag = chamfer * math.sqrt(2.0)
    for sy in (1.0, -1.0):
        # the chamfer's inner face runs from (stem - chamfer, sy*hw) to (stem, sy*(hw + chamfer))
        cx, cy = stem - chamfer / 2, sy * (hw + chamfer / 2)
        nx, ny = 1.0 / math.sqrt(2.0), -sy / math.sqrt(2.0)  # unit normal into the open space
        walls.append(
            Box(
                (cx - nx * t, cy - ny * t, height / 2),
                (diag / 2 + t, t, height / 2),
                yaw=sy * math.pi / 4,
            )
        )
    floor = Box(((x_far) / 2, 0.0, -0.25), (x_far / 2 + 1.0, arm + 1.0, 0.25))
    return ProceduralTunnel(
        "t_junction",
        width,
        height,
        tuple(walls),
        floor,
        start=(7.0, 0.0, 0.0),
        junction=(stem + cross_width / 2, 0.0),
    )


def _face(a: tuple[float, float], b: tuple[float, float], height: float) -> Box:
    """A wall whose inner face runs from a to b, the rock on the right of a -> b."""
    t = WALL_THICKNESS / 2
    (ax, ay), (bx, by) = a, b
    length = math.hypot(bx - ax, by - ay)
    ux, uy = (bx - ax) / length, (by - ay) / length
    rx, ry = uy, -ux  # right-hand normal: into the rock
    cx, cy = (ax + bx) / 2 + rx * t, (ay + by) / 2 + ry * t
    return Box((cx, cy, height / 2), (length / 2 + t, t, height / 2), yaw=math.atan2(uy, ux))


def crossing(
    length: float = 56.0,
    junction_x: float = 40.0,
    left: float = 13.5,
    right: float = 26.0,
    width: float = 5.0,
    height: float = 4.5,
    chamfer: float = 10.0,
) -> ProceduralTunnel:
    """A drift along +x from x = 0 to ``length`` crossed at ``junction_x`` by a drift running
    ``left`` metres to +y and ``right`` metres to -y, corners cut by ``chamfer`` [m]: the layout of
    the synthetic intersection scan, in boxes."""
    hw, c, j = width / 2, chamfer, junction_x
    # the open space's outline, counter-clockwise, so the rock is on the right of each face
    outline = [
        (0.0, -hw),
        (j - hw - c, -hw),
        (j - hw, -hw - c),
        (j - hw, -right),
        (j + hw, -right),
        (j + hw, -hw - c),
        (j + hw + c, -hw),
        (length, -hw),
        (length, hw),
        (j + hw + c, hw),
        (j + hw, hw + c),
        (j + hw, left),
        (j - hw, left),
        (j - hw, hw + c),
        (j - hw - c, hw),
        (0.0, hw),
    ]
    # walk it clockwise (reverse) so each face's rock lies on its right
    ring = outline[::-1]
    walls = [_face(ring[i], ring[(i + 1) % len(ring)], height) for i in range(len(ring))]
    walls += [
        _roof(0.0, length, -hw, hw, height),
        _roof(j - hw - c, j + hw + c, -right, left, height),
    ]
    floor = Box(
        (length / 2, (left - right) / 2, -0.25), (length / 2 + 1.0, (left + right) / 2 + 1.0, 0.25)
    )
    return ProceduralTunnel(
        "crossing", width, height, tuple(walls), floor, start=(7.0, 0.0, 0.0), junction=(j, 0.0)
    )


def route_xy(tunnel: ProceduralTunnel, turn_radius: float = 6.0, step: float = 0.25) -> np.ndarray:
    """A drivable centre-line route (N, 2) [m]: down the drift, and for a T-junction a right
    turn of ``turn_radius`` into the crossing drift, ending 5 m before its end wall (the bucket
    reaches 3.4 m ahead of the front axle)."""
    x0 = tunnel.start[0] + 1.8
    if tunnel.junction is None:
        end = tunnel.floor.center[0] * 2 - 5.0
        xs = np.arange(x0, end, step)
        return np.c_[xs, np.zeros_like(xs)]
    jx, jy = tunnel.junction
    arm = tunnel.floor.half[1] - 1.0
    if tunnel.name == "crossing":  # the right branch ends at the floor's -y edge
        arm = tunnel.floor.half[1] - tunnel.floor.center[1] - 1.0
    straight = np.arange(x0, jx - turn_radius, step)
    angles = np.linspace(math.pi / 2, 0.0, max(8, int(turn_radius * math.pi / 2 / step)))
    cx, cy = jx - turn_radius, jy - turn_radius
    arc = np.c_[cx + turn_radius * np.cos(angles), cy + turn_radius * np.sin(angles)]
    down = np.arange(cy - step, -arm + 5.0, -step)
    return np.vstack(
        [np.c_[straight, np.zeros_like(straight)], arc, np.c_[np.full_like(down, jx), down]]
    )
