"""Drive the LHD headless along a route through a tunnel and report what was measured.

This is the simulator's end-to-end check: real physics (wheels, hinge, actuators) along a
scripted route, the radar at the control rate, crash detection, and the Table 1 figures measured
on the way. ``lhd sim`` runs it; the result is printed and the path saved as a PNG.
"""

from __future__ import annotations

import dataclasses
import math
import time

import mujoco
import numpy as np

from lhd_mujoco.config import LhdCfg, RadarCfg, SimCfg
from lhd_mujoco.control.pursuit import PurePursuit
from lhd_mujoco.machine.drive import Drive, DriveCommand
from lhd_mujoco.machine.lhd import LhdHandles, reset_actuator_state, zbar_loop_violation
from lhd_mujoco.machine.radar import Radar
from lhd_mujoco.machine.scene import ContactClassifier, Pose, TunnelSource, build_scene
from lhd_mujoco.util.polyline import Polyline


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
    route = Polyline(route_xy)
    start, ahead = route.position(0.0), route.position(1.0)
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
