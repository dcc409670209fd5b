"""Drive the LHD headless along a route through a tunnel and report what was measured.

This is the simulator's end-to-end check: real physics (wheels, hinge, actuators) along a
scripted route, the radar at the control rate, crash detection, and the Table 1 figures measured
on the way. ``lhd sim`` runs it; the result is printed and the path saved as a PNG.
"""

from __future__ import annotations

import dataclasses
import math
import time
from pathlib import Path

import mujoco
import numpy as np

from lhd_mujoco.config import LhdCfg, RadarCfg, SimCfg
from lhd_mujoco.control.pursuit import PolylinePath, PurePursuit
from lhd_mujoco.machine.drive import Drive, DriveCommand
from lhd_mujoco.machine.lhd import LhdHandles, reset_actuator_state, zbar_loop_violation
from lhd_mujoco.machine.radar import Radar
from lhd_mujoco.machine.scene import ContactClassifier, Pose, TunnelSource, build_scene


@dataclasses.dataclass
class DriveReport:
    """What one drive measured (units in the field names' docs)."""

    route_length: float  # [m]
    progress: float  # distance reached along the route [m]
    sim_time: float  # [s]
    wall_time: float  # [s]
    top_speed: float  # [m/s]
    max_acceleration: float  # [m/s^2], from the wheel speed
    max_deceleration: float  # [m/s^2]
    max_articulation: float  # [deg]
    max_articulation_rate: float  # [deg/s]
    min_side_distance: float  # smallest D_l or D_r seen by the radar [m]
    crash_steps: int  # control steps with a vehicle-tunnel contact other than tyres on floor
    straight_pattern_share: float  # share of control steps with the wall-following radar pattern
    max_loop_violation: float  # Z-bar loop closure error [m]
    warnings: int  # MuJoCo warnings raised
    path_xy: np.ndarray  # (N, 2) front axle positions [m]
    rear_xy: np.ndarray  # (N, 2) rear axle positions [m]

    @property
    def real_time_factor(self) -> float:
        return self.sim_time / max(self.wall_time, 1e-9)

    def lines(self) -> list[str]:
        return [
            f"route                    {self.progress:7.1f} of {self.route_length:.1f} m",
            f"simulated / wall time    {self.sim_time:7.1f} s / {self.wall_time:.2f} s "
            f"(real-time factor {self.real_time_factor:.0f})",
            f"top speed                {self.top_speed * 3.6:7.2f} km/h (limit 6)",
            f"max acceleration         {self.max_acceleration:7.2f} m/s^2 (limit 1.0)",
            f"max braking              {self.max_deceleration:7.2f} m/s^2 (limit 1.5)",
            f"max articulation         {self.max_articulation:7.1f} deg (limit 38)",
            f"max articulation rate    {self.max_articulation_rate:7.1f} deg/s (limit 20)",
            f"closest wall (radar)     {self.min_side_distance:7.2f} m from the centre line",
            f"wall-following pattern   {100 * self.straight_pattern_share:7.1f} % of steps",
            f"crash steps              {self.crash_steps:7d}",
            f"Z-bar loop violation     {1000 * self.max_loop_violation:7.3f} mm",
            f"MuJoCo warnings          {self.warnings:7d}",
        ]


def drive_route(
    tunnel: TunnelSource,
    route_xy: np.ndarray,
    speed: float = 1.6,
    control_dt: float = 0.1,
    max_time: float = 300.0,
    lhd: LhdCfg | None = None,
    radar_cfg: RadarCfg | None = None,
    z: float = 0.0,
) -> DriveReport:
    """Drive along ``route_xy`` (N, 2) [m] from its first point, at up to ``speed`` [m/s]."""
    lhd = lhd or LhdCfg()
    radar_cfg = radar_cfg or RadarCfg()
    route = PolylinePath(route_xy)
    start, ahead = route.point_at(0.0), route.point_at(1.0)
    yaw = math.atan2(ahead[1] - start[1], ahead[0] - start[0])
    hinge = start - lhd.front_axle_to_joint * np.array([math.cos(yaw), math.sin(yaw)])
    model = build_scene(
        tunnel, Pose(float(hinge[0]), float(hinge[1]), yaw, z), lhd, radar_cfg, SimCfg()
    )
    data = mujoco.MjData(model)
    reset_actuator_state(model, data)
    mujoco.mj_forward(model, data)
    drive, h = Drive(model, lhd), LhdHandles(model, lhd)
    radar, contacts = Radar(model, radar_cfg), ContactClassifier(model)
    pursuit = PurePursuit(route, lhd)

    front, rear, wheel, gam = [], [], [], []
    side_min, crash_steps, pattern, loop = math.inf, 0, 0, 0.0
    t0 = time.perf_counter()
    steps = 0
    while data.time < max_time:
        progress = pursuit.progress(h.front_axle_xy(data))
        remaining = route.length - progress
        if remaining < 0.5 and abs(h.wheel_speed(data)) < 0.02:
            break
        # slow down to stop at the end of the route within the braking limit
        v_target = min(speed, math.sqrt(max(0.0, 2 * 0.9 * lhd.deceleration * (remaining - 0.3))))
        gamma = pursuit.articulation(h.front_axle_xy(data), h.front_heading(data))
        drive.run(model, data, DriveCommand(speed=v_target, articulation=gamma), control_dt)
        steps += 1
        reading = radar.cast(model, data)
        side_min = min(side_min, reading.d_left, reading.d_right)
        pattern += reading.straight_pattern
        crash_steps += contacts.crashed(data)
        loop = max(loop, zbar_loop_violation(model, data))
        front.append(h.front_axle_xy(data))
        rear.append(data.site_xpos[h.rear_axle, :2].copy())
        wheel.append(h.wheel_speed(data))
        gam.append(h.articulation(data))
    wall = time.perf_counter() - t0
    wheel_a, gam_a = np.array(wheel), np.array(gam)
    accel = np.diff(wheel_a) / control_dt if len(wheel_a) > 1 else np.zeros(1)
    rate = np.degrees(np.diff(gam_a)) / control_dt if len(gam_a) > 1 else np.zeros(1)
    return DriveReport(
        route_length=route.length,
        progress=pursuit.progress(h.front_axle_xy(data)),
        sim_time=float(data.time),
        wall_time=wall,
        top_speed=float(np.abs(wheel_a).max(initial=0.0)),
        max_acceleration=float(accel.max(initial=0.0)),
        max_deceleration=float(-accel.min(initial=0.0)),
        max_articulation=float(np.degrees(np.abs(gam_a)).max(initial=0.0)),
        max_articulation_rate=float(np.abs(rate).max(initial=0.0)),
        min_side_distance=float(side_min),
        crash_steps=int(crash_steps),
        straight_pattern_share=pattern / max(steps, 1),
        max_loop_violation=loop,
        warnings=int(sum(data.warning[i].number for i in range(len(data.warning)))),
        path_xy=np.array(front),
        rear_xy=np.array(rear),
    )


def save_path_png(
    report: DriveReport, route_xy: np.ndarray, walls: list[np.ndarray], out: Path
) -> None:
    """Top view of the tunnel walls, the planned route and the driven axle paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 8))
    for poly in walls:
        ax.fill(poly[:, 0], poly[:, 1], color="0.55", lw=0)
    ax.plot(route_xy[:, 0], route_xy[:, 1], "k--", lw=1, label="route")
    ax.plot(
        report.path_xy[:, 0], report.path_xy[:, 1], color="tab:orange", lw=2, label="front axle"
    )
    ax.plot(report.rear_xy[:, 0], report.rear_xy[:, 1], color="tab:blue", lw=1.5, label="rear axle")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(
        f"LHD drive: {report.progress:.0f} m in {report.sim_time:.0f} s, "
        f"{report.crash_steps} crash steps"
    )
    ax.legend(loc="best")
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(".tmp.png")
    fig.savefig(tmp, dpi=120, bbox_inches="tight")
    plt.close(fig)
    tmp.replace(out)


def wall_footprints(model: mujoco.MjModel, data: mujoco.MjData) -> list[np.ndarray]:
    """xy outlines of the tunnel's wall boxes and hulls that reach below 2 m (the walls, not
    the roof), for top views."""
    from scipy.spatial import ConvexHull

    from lhd_mujoco import names as C
    from lhd_mujoco.machine.scene import tunnel_geom_name

    out = []
    for g in range(model.ngeom):
        if not tunnel_geom_name(model, g).startswith(C.TUNNEL_WALL_PREFIX):
            continue
        rot, pos = data.geom_xmat[g].reshape(3, 3), data.geom_xpos[g]
        if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX:
            hx, hy, hz = model.geom_size[g]
            corners = np.array(
                [[sx * hx, sy * hy, sz * hz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]
            )
        elif model.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH:
            mid = model.geom_dataid[g]
            a, n = model.mesh_vertadr[mid], model.mesh_vertnum[mid]
            corners = model.mesh_vert[a : a + n]
        else:
            continue
        world = corners @ rot.T + pos
        if world[:, 2].min() > 2.0:
            continue
        pts = world[:, :2]
        if len(pts) >= 3:
            try:
                hull = ConvexHull(pts)
            except Exception:  # degenerate (flat) footprints
                continue
            out.append(pts[hull.vertices])
    return out
