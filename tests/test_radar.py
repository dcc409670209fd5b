"""The radar fans: closed-form distances to planar walls, box semantics, and the equivalence of
the per-physics-step rangefinder sensors with the control-rate ray cast."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from lhd_mujoco import names as C
from lhd_mujoco.config import RadarCfg, SimCfg
from lhd_mujoco.machine.drive import Drive, DriveCommand
from lhd_mujoco.machine.radar import Radar, fan_tangents
from lhd_mujoco.machine.scene import Pose, build_scene
from lhd_mujoco.tunnel.procedural import straight_drift, t_junction
from tests.conftest import fresh

WITH_SENSORS = SimCfg(radar_sensors=True)


def test_side_rays_hit_a_planar_wall_at_the_closed_form_distance() -> None:
    tunnel = straight_drift(width=5.0)
    m = build_scene(tunnel, Pose(20.0, 0.4, 0.0))
    d = fresh(m)
    radar = Radar(m, RadarCfg())
    reading = radar.cast(m, d)
    y = d.camera(C.RADAR_LEFT).xpos[1]
    t = fan_tangents(RadarCfg().side_rays, RadarCfg().side_half_angle)
    assert reading.dist[C.RADAR_LEFT] == pytest.approx((2.5 - y) * np.sqrt(1 + t**2), abs=1e-4)
    assert reading.dist[C.RADAR_RIGHT] == pytest.approx((2.5 + y) * np.sqrt(1 + t**2), abs=1e-4)
    assert reading.d_left == pytest.approx(2.5 - y, abs=1e-4)
    assert reading.d_right == pytest.approx(2.5 + y, abs=1e-4)
    assert reading.left_detected and reading.right_detected and not reading.front_detected
    assert reading.straight_pattern


def test_front_box_detects_the_end_wall_only_within_range() -> None:
    cfg = RadarCfg()
    tunnel = straight_drift(length=40.0)
    seen = {}
    for x in (25.0, 31.0):
        m = build_scene(tunnel, Pose(x, 0.0, 0.0))
        d = fresh(m)
        reading = Radar(m, cfg).cast(m, d)
        seen[x] = (reading, d.camera(C.RADAR_FRONT).xpos[0])
    far, x_far = seen[25.0]
    near, x_near = seen[31.0]
    assert 40.0 - x_far > cfg.front_range and not far.front_detected
    assert far.d_front == pytest.approx(cfg.front_range)
    assert 40.0 - x_near < cfg.front_range and near.front_detected
    assert near.d_front == pytest.approx(40.0 - x_near, abs=1e-6)
    assert not near.straight_pattern


def test_hit_points_lie_on_the_walls_in_the_front_frames_plane() -> None:
    """Every ray's hit as a point in the front frame's plane (x forward, y left, from the
    hinge): the side fans' on the walls 2.5 m either side of a machine 0.4 m left of the
    centre line, turned 10 deg left; the front fan's on the end wall (its outer rays on a
    side wall), also beyond its detection box."""
    tunnel = straight_drift(length=40.0, width=5.0)
    yaw = math.radians(10.0)
    m = build_scene(tunnel, Pose(33.0, 0.4, yaw))
    d = fresh(m)
    reading = Radar(m, RadarCfg()).cast(m, d)
    hinge = d.body(C.FRONT_FRAME).xpos[:2]
    rot = d.body(C.FRONT_FRAME).xmat.reshape(3, 3)[:2, :2]  # the frame is level here
    assert math.atan2(rot[1, 0], rot[0, 0]) == pytest.approx(yaw, abs=0.02)
    world = {k: hinge + p @ rot.T for k, p in reading.points.items()}
    assert world[C.RADAR_LEFT][:, 1] == pytest.approx(2.5, abs=1e-3)
    assert world[C.RADAR_RIGHT][:, 1] == pytest.approx(-2.5, abs=1e-3)
    front = world[C.RADAR_FRONT]
    hit = np.isfinite(front[:, 0])
    on_end = np.isclose(front[hit, 0], 40.0, atol=1e-3)
    on_side = np.isclose(np.abs(front[hit, 1]), 2.5, atol=1e-3)
    assert on_end.sum() >= 5 and np.all(on_end | on_side)
    assert np.isnan(reading.dist[C.RADAR_FRONT]).sum() > np.isnan(front[:, 0]).sum()
    origin = hinge + reading.origins[C.RADAR_FRONT] @ rot.T
    assert origin == pytest.approx(d.camera(C.RADAR_FRONT).xpos[:2], abs=1e-4)


def test_front_layers_see_a_thing_at_bucket_height_that_one_fan_passes_under() -> None:
    """A block 0.4-0.8 m above the front radar, 4 m ahead of it on the centre line (what a
    handheld scan leaves at bucket height): one fan reads the box depth; with layers up to
    0.9 m above the radar the front box detects the block's face at its closed-form
    distance, and the layers change nothing where the walls are vertical."""
    import dataclasses

    from lhd_mujoco.tunnel.procedural import Box

    plain = straight_drift(length=40.0, width=5.0)
    m = build_scene(plain, Pose(15.0, 0.0, 0.0))
    d = fresh(m)
    radar_xyz = d.camera(C.RADAR_FRONT).xpos.copy()
    face = radar_xyz[0] + 4.0
    block = Box((face + 0.2, 0.0, radar_xyz[2] + 0.6), (0.2, 0.25, 0.2))
    tunnel = dataclasses.replace(plain, walls=(*plain.walls, block))
    layered = RadarCfg(front_layers=(0.2, 0.45, 0.9))
    m = build_scene(tunnel, Pose(15.0, 0.0, 0.0))
    d = fresh(m)
    one = Radar(m, RadarCfg()).cast(m, d)
    many = Radar(m, layered).cast(m, d)
    assert not one.front_detected and one.d_front == pytest.approx(RadarCfg().front_range)
    assert many.front_detected and many.d_front == pytest.approx(4.0, abs=1e-4)
    # the side fans (and their distances to the vertical walls) are the same
    assert many.d_left == pytest.approx(one.d_left, abs=1e-9)
    m = build_scene(plain, Pose(15.0, 0.4, 0.1))
    d = fresh(m)
    a, b = Radar(m, RadarCfg()).cast(m, d), Radar(m, layered).cast(m, d)
    np.testing.assert_allclose(a.all_rays(), b.all_rays(), atol=1e-9, equal_nan=True)


def test_front_layers_are_refused_by_the_sensor_path() -> None:
    m = build_scene(None, Pose(0.0, 0.0, 0.0), sim=WITH_SENSORS)
    d = fresh(m)
    with pytest.raises(RuntimeError, match="front_layers"):
        Radar(m, RadarCfg(front_layers=(0.3,))).read_sensors(d)


def test_side_box_sees_an_opening_as_nothing() -> None:
    tunnel = t_junction(stem=40.0, arm=25.0, width=5.0)
    jx, jy = tunnel.junction
    cfg = RadarCfg(side_half_angle=25.0)  # a fan that fits inside the 5 m wide crossing drift
    m = build_scene(tunnel, Pose(jx - 3.0, jy, 0.0), radar=cfg)
    d = fresh(m)
    reading = Radar(m, cfg).cast(m, d)
    assert not reading.left_detected and not reading.right_detected
    assert reading.d_left == pytest.approx(cfg.side_range)
    assert not reading.straight_pattern


def test_radar_never_sees_the_machine_itself_while_driving() -> None:
    """With the bucket carried (the driving pose) no ray hits the machine at any articulation,
    and the front radar stays clear in every held bucket pose. (With the boom raised for
    dumping, the raised lift arms cross the side fans, as they would a real roof-mounted
    sensor; the control-rate cast only ever sees the tunnel.)"""
    m = build_scene(None, Pose(0.0, 0.0, 0.0), sim=WITH_SENSORS)
    d = fresh(m)
    radar = Radar(m, RadarCfg())
    drive = Drive(m)
    seen = []
    for gamma in (-38, -20, 0, 20, 38):
        drive.run(m, d, DriveCommand(articulation=math.radians(gamma), bucket="carry"), 4.0)
        mujoco.mj_forward(m, d)  # sensors are now of the current state
        r = radar.read_sensors(d)
        seen += [(gamma, "carry", n) for n in C.RADARS if np.isfinite(r.dist[n]).any()]
    for gamma, pose in [(38, "raise"), (-38, "dump"), (0, "dump"), (-38, "raise")]:
        drive.run(m, d, DriveCommand(articulation=math.radians(gamma), bucket=pose), 15.0)
        mujoco.mj_forward(m, d)
        r = radar.read_sensors(d)
        if np.isfinite(r.dist[C.RADAR_FRONT]).any():
            seen.append((gamma, pose, C.RADAR_FRONT))
    assert seen == []


def test_sensors_and_control_rate_cast_agree() -> None:
    tunnel = t_junction()
    rng = np.random.default_rng(3)
    compared = 0
    for x, y in [(9.0, 0.3), (30.0, -0.5), (38.0, 0.0), (42.0, -8.0)]:
        yaw = 0.0 if x < 40 else -math.pi / 2
        m = build_scene(tunnel, Pose(x, y, yaw + rng.uniform(-0.2, 0.2)), sim=WITH_SENSORS)
        d = fresh(m)
        Drive(m).run(m, d, DriveCommand(articulation=rng.uniform(-0.5, 0.5)), 1.0)
        mujoco.mj_forward(m, d)
        radar = Radar(m, RadarCfg())
        a, b = radar.read_sensors(d), radar.cast(m, d)
        np.testing.assert_allclose(a.all_rays(), b.all_rays(), atol=1e-9, equal_nan=True)
        assert (a.front_detected, a.left_detected, a.right_detected) == (
            b.front_detected,
            b.left_detected,
            b.right_detected,
        )
        compared += int(np.isfinite(b.all_rays()).sum())
    assert compared > 30  # the comparison covered real hits, not only misses


def test_radar_config_sets_the_fans() -> None:
    cfg = RadarCfg(front_rays=5, side_rays=13, side_range=6.0, front_range=8.0)
    m = build_scene(straight_drift(), Pose(20.0, 0.0, 0.0), radar=cfg, sim=WITH_SENSORS)
    assert tuple(m.cam_resolution[m.camera(C.RADAR_LEFT).id]) == (13, 1)
    assert m.sensor(C.RADAR_FRONT).dim[0] == 5
    radar = Radar(m, cfg)
    assert radar.n_rays == 5 + 13 + 13
    d = fresh(m)
    assert radar.cast(m, d).d_front == pytest.approx(8.0)
    with pytest.raises(ValueError, match="does not match"):
        Radar(m, RadarCfg())


def test_radar_noise_perturbs_the_hits_only_as_its_generator_draws() -> None:
    """``RadarCfg.noise``: Gaussian noise of that standard deviation on every hit's distance
    (the side fans and the forward-looking rays against the drift's walls), none on the rays
    that see nothing (the front fan down a long drift), the same for the same generator
    state; without a generator or with noise 0, the exact distances."""
    m = build_scene(straight_drift(length=60.0, width=5.0), Pose(20.0, 0.4, 0.0))
    d = fresh(m)
    exact_cfg = RadarCfg(lookahead_range=6.0)
    exact = Radar(m, exact_cfg).cast(m, d)
    noisy = Radar(m, RadarCfg(lookahead_range=6.0, noise=0.05))
    assert noisy.cast(m, d).dist[C.RADAR_LEFT] == pytest.approx(exact.dist[C.RADAR_LEFT])
    quiet = Radar(m, exact_cfg).cast(m, d, np.random.default_rng(0))
    assert quiet.dist[C.RADAR_LEFT] == pytest.approx(exact.dist[C.RADAR_LEFT])
    a = noisy.cast(m, d, np.random.default_rng(7))
    b = noisy.cast(m, d, np.random.default_rng(7))
    for name in (C.RADAR_LEFT, C.RADAR_RIGHT):
        np.testing.assert_array_equal(a.dist[name], b.dist[name])
    assert a.lookahead == b.lookahead and a.lookahead != exact.lookahead
    assert np.isnan(exact.dist[C.RADAR_FRONT]).all() and np.isnan(a.dist[C.RADAR_FRONT]).all()
    rng = np.random.default_rng(1)
    errors = np.concatenate(
        [
            noisy.cast(m, d, rng).dist[name] - exact.dist[name]
            for _ in range(60)
            for name in (C.RADAR_LEFT, C.RADAR_RIGHT)
        ]
    )
    assert np.isfinite(errors).all()
    assert abs(errors.mean()) < 0.01 and errors.std() == pytest.approx(0.05, rel=0.1)
