"""The machine's motion obeys articulated-vehicle kinematics because of its wheels and hinge.

Closed forms: the steady front-axle path radius R_f = (L_f cos g + L_r) / sin g, and the paper's
Eq. 6 (Corke & Ridley): x_f' = v_f cos theta_f, y_f' = v_f sin theta_f,
theta_f' = (v_f sin g + L_r g') / (L_f cos g + L_r).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from lhd_mujoco.config import LhdCfg
from lhd_mujoco.machine.drive import Drive, DriveCommand
from lhd_mujoco.machine.lhd import LhdHandles
from tests.conftest import fresh


def circle_radius(points: np.ndarray) -> float:
    """Least-squares circle through 2-D points (Kasa fit) [m]."""
    x, y = points[:, 0], points[:, 1]
    a = np.c_[2 * x, 2 * y, np.ones_like(x)]
    cx, cy, c = np.linalg.lstsq(a, x**2 + y**2, rcond=None)[0]
    return float(np.sqrt(c + cx**2 + cy**2))


@pytest.mark.parametrize("gamma_deg", [10.0, 20.0, 30.0, 38.0])
def test_steady_turning_radius_matches_closed_form(flat_model, gamma_deg: float) -> None:
    m = flat_model
    d = fresh(m)
    drive, h, cfg = Drive(m), LhdHandles(m), LhdCfg()
    drive.run(m, d, DriveCommand(articulation=math.radians(gamma_deg)), 3.0)  # steer at rest
    drive.run(m, d, DriveCommand(speed=0.5), 4.0)  # pull away slowly and settle
    points, gammas = [], []
    for _ in range(120):  # 24 s at 0.5 m/s: at least 12 m of arc
        drive.run(m, d, DriveCommand(speed=0.5), 0.2)
        points.append(h.front_axle_xy(d))
        gammas.append(h.articulation(d))
    gamma = float(np.mean(gammas))
    assert math.degrees(gamma) == pytest.approx(gamma_deg, abs=0.5)
    measured = circle_radius(np.array(points))
    expected = cfg.turning_radius(gamma)
    assert measured == pytest.approx(expected, rel=0.05)


def test_drive_with_changing_articulation_follows_eq6(flat_model) -> None:
    m = flat_model
    d = fresh(m)
    drive, h, cfg = Drive(m), LhdHandles(m), LhdCfg()
    lf, lr = cfg.front_axle_to_joint, cfg.rear_axle_to_joint
    x, y = h.front_axle_xy(d)
    theta = h.front_heading(d)
    start = np.array([x, y])
    dt = m.opt.timestep
    # a slalom: articulation commands change every 2.5 s while driving at up to top speed
    schedule = [15.0, -25.0, 30.0, -10.0, 0.0, 20.0, -30.0, 5.0]
    travelled = 0.0
    k = 0
    while travelled < 20.0:
        cmd = DriveCommand(
            speed=cfg.max_speed, articulation=math.radians(schedule[k % len(schedule)])
        )
        k += 1
        for seg in drive.plan(d, cmd, 2.5):
            d.ctrl[:] = seg.ctrl
            for _ in range(seg.steps):
                v0, g0, gd0 = h.front_axle_speed(m, d), h.articulation(d), h.articulation_rate(d)
                mujoco.mj_step(m, d)
                v1, g1, gd1 = h.front_axle_speed(m, d), h.articulation(d), h.articulation_rate(d)
                # trapezoidal integration of Eq. 6 from the measured v_f, gamma and gamma'
                v, g, gd = (v0 + v1) / 2, (g0 + g1) / 2, (gd0 + gd1) / 2
                theta_mid = theta + 0.5 * dt * (v * math.sin(g) + lr * gd) / (lf * math.cos(g) + lr)
                x += dt * v * math.cos(theta_mid)
                y += dt * v * math.sin(theta_mid)
                theta += dt * (v * math.sin(g) + lr * gd) / (lf * math.cos(g) + lr)
                travelled += abs(v) * dt
                if travelled >= 20.0:
                    break
            if travelled >= 20.0:
                break
    final = h.front_axle_xy(d)
    assert np.linalg.norm(final - start) > 10.0  # it really went somewhere
    assert np.linalg.norm(final - np.array([x, y])) < 0.3
    assert abs(math.remainder(h.front_heading(d) - theta, math.tau)) < math.radians(3.0)


def _series(m, d, drive, h, cmd: DriveCommand, seconds: float, every: float = 0.05):
    t, v, g = [], [], []
    for _ in range(round(seconds / every)):
        drive.run(m, d, cmd, every)
        t.append(d.time)
        v.append(h.front_axle_speed(m, d))
        g.append(h.articulation(d))
    return np.array(t), np.array(v), np.array(g)


def test_table1_acceleration_braking_top_speed_and_articulation_rate(flat_model) -> None:
    m = flat_model
    d = fresh(m)
    drive, h, cfg = Drive(m), LhdHandles(m), LhdCfg()
    t, v, _ = _series(m, d, drive, h, DriveCommand(speed=cfg.max_speed), 4.0)
    accel = np.polyfit(t[(v > 0.3) & (v < 1.3)], v[(v > 0.3) & (v < 1.3)], 1)[0]
    top = v[-10:].mean()
    t, v, _ = _series(m, d, drive, h, DriveCommand(speed=0.0), 2.5)
    braking = -np.polyfit(t[(v > 0.3) & (v < 1.3)], v[(v > 0.3) & (v < 1.3)], 1)[0]
    assert abs(v[-5:]).max() < 0.02  # stopped
    t, _, g = _series(m, d, drive, h, DriveCommand(articulation=math.radians(38.0)), 3.0)
    mid = (g > math.radians(5.0)) & (g < math.radians(30.0))
    rate = math.degrees(np.polyfit(t[mid], g[mid], 1)[0])
    gmax = math.degrees(g[-1])
    assert accel == pytest.approx(1.0, rel=0.10)
    assert braking == pytest.approx(1.5, rel=0.10)
    assert top * 3.6 == pytest.approx(6.0, rel=0.10)
    assert rate == pytest.approx(20.0, rel=0.10)
    assert gmax == pytest.approx(38.0, rel=0.10)
    # and the drive never exceeds the limits, whatever it is asked
    wheel, gam = [], []
    for _ in range(120):
        drive.run(m, d, DriveCommand(speed=-10.0, articulation=-2.0), 0.05)
        wheel.append(h.wheel_speed(d))
        gam.append(h.articulation(d))
    assert min(wheel) > -cfg.max_speed * 1.02
    assert min(wheel) < -cfg.max_speed * 0.98
    assert math.degrees(min(gam)) > -38.0 * 1.01
