"""The drive interface: exact ramps within the Table 1 limits, and the paper's actions."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from lhd_mujoco.config import LhdCfg
from lhd_mujoco.machine.drive import Action, Drive, DriveCommand, _smooth_ramp, _speed_ramp
from lhd_mujoco.machine.lhd import BUCKET_POSES, LhdHandles
from tests.conftest import fresh

DT = 0.005


def test_speed_ramp_brakes_then_accelerates_through_zero() -> None:
    rates = _speed_ramp(1.0, -1.0, accel=1.0, decel=1.5, dt=DT, n=1000)
    v = 1.0 + np.cumsum(rates) * DT
    assert v[-1] == pytest.approx(-1.0, abs=1e-12)
    t_stop = np.argmax(v <= 0.0) * DT
    t_done = np.argmax(v <= -1.0 + 1e-12) * DT
    assert t_stop == pytest.approx(1.0 / 1.5, abs=DT)
    assert t_done == pytest.approx(1.0 / 1.5 + 1.0 / 1.0, abs=2 * DT)
    assert np.abs(rates).max() <= 1.5 + 1e-12


def test_speed_ramp_never_exceeds_its_rates() -> None:
    for v0, v1 in [(0.0, 1.6), (1.6, 0.2), (-1.2, 0.9), (0.4, 0.4), (-0.3, -1.5)]:
        rates = _speed_ramp(v0, v1, accel=1.0, decel=1.5, dt=DT, n=400)
        v = v0 + np.cumsum(rates) * DT
        assert v[-1] == pytest.approx(v1, abs=1e-12)
        speeding_up = np.abs(v) > np.abs(np.concatenate([[v0], v[:-1]])) + 1e-15
        assert np.all(np.abs(rates[speeding_up]) <= 1.0 + 1e-9)
        assert np.all(np.abs(rates) <= 1.5 + 1e-9)


def test_smooth_ramp_lands_exactly_and_limits_rate_changes() -> None:
    rates = _smooth_ramp(1.4, 2.2, r0=0.0, rate=0.1, rise=0.3, dt=DT, n=3000)
    a = 1.4 + np.cumsum(rates) * DT
    assert a[-1] == pytest.approx(2.2, abs=1e-12)
    assert np.abs(rates).max() <= 0.1 + 1e-12
    jumps = np.abs(np.diff(np.concatenate([[0.0], rates])))
    assert np.sort(jumps)[-3] <= 0.1 / 0.3 * DT + 1e-12  # smooth, but for the landing step
    # a short move in a short window makes partial progress without overshoot
    part = _smooth_ramp(0.0, 1.0, r0=0.0, rate=0.1, rise=0.3, dt=DT, n=200)
    assert 0.0 < part.sum() * DT < 0.1


def test_plan_lands_on_the_targets_in_few_segments(flat_model) -> None:
    m = flat_model
    d = fresh(m)
    drive = Drive(m)
    cmd = DriveCommand(speed=0.8, articulation=math.radians(12.0))
    segments = drive.plan(d, cmd, 1.0)
    assert sum(s.steps for s in segments) == round(1.0 / m.opt.timestep)
    assert len(segments) <= 4
    drive.run(m, d, cmd, 1.0)
    h = LhdHandles(m)
    assert h.speed_command(d) == pytest.approx(0.8, abs=1e-9)
    assert h.articulation_command(d) == pytest.approx(math.radians(12.0), abs=1e-9)


def test_commands_are_clipped_to_the_limits(flat_model) -> None:
    d = fresh(flat_model)
    drive, cfg = Drive(flat_model), LhdCfg()
    speed, gamma, bucket = drive.clip(DriveCommand(speed=9.0, articulation=-3.0, bucket="dump"), d)
    assert speed == pytest.approx(cfg.max_speed)
    assert gamma == pytest.approx(-math.radians(cfg.articulation_max))
    assert bucket == BUCKET_POSES["dump"]
    with pytest.raises(KeyError, match="unknown bucket pose"):
        drive.clip(DriveCommand(bucket="shovel"), d)


def test_paper_actions(flat_model) -> None:
    m = flat_model
    d = fresh(m)
    drive, h = Drive(m), LhdHandles(m)

    def act(a: Action) -> None:
        drive.run(m, d, drive.command_for(a, d, 1.0), 1.0)

    act(Action.FORWARD)
    assert h.speed_command(d) == pytest.approx(1.0)
    act(Action.FORWARD)
    assert h.speed_command(d) == pytest.approx(LhdCfg().max_speed)  # capped at 6 km/h
    act(Action.LEFT)  # a turn changes the articulation by 20 deg and keeps the speed
    assert math.degrees(h.articulation_command(d)) == pytest.approx(20.0)
    assert h.speed_command(d) == pytest.approx(LhdCfg().max_speed)
    act(Action.LEFT)
    assert math.degrees(h.articulation_command(d)) == pytest.approx(38.0)  # capped
    act(Action.RIGHT)
    assert math.degrees(h.articulation_command(d)) == pytest.approx(18.0)
    act(Action.BACKWARD)
    assert h.speed_command(d) == pytest.approx(LhdCfg().max_speed - 1.5)
    act(Action.DECREASE)  # TCB: steer while speeding up towards top speed at 1 m/s^2
    assert math.degrees(h.articulation_command(d)) == pytest.approx(-2.0)
    assert h.speed_command(d) == pytest.approx(LhdCfg().max_speed - 1.5 + 1.0)
    act(Action.INCREASE)
    assert math.degrees(h.articulation_command(d)) == pytest.approx(18.0)
    assert np.isfinite(d.qpos).all()
    assert not any(d.warning[i].number for i in range(len(d.warning)))
    mujoco.mj_forward(m, d)


@pytest.mark.parametrize("coupled", [True, False])
def test_a_wheel_in_the_air_does_not_take_the_drive(coupled: bool) -> None:
    """The limited-slip differentials: with the front right tyre off the ground (its contact
    switched off) the machine still drives at the commanded speed; with the couplings removed
    (open differentials, the drive's equal torque to every wheel) the free wheel spins up and
    the machine barely moves."""
    from lhd_mujoco import names as C
    from lhd_mujoco.machine.scene import Pose, build_scene

    m = build_scene(None, Pose(0.0, 0.0, 0.0))
    tyre = m.geom(C.TYRE_GEOMS[1]).id
    m.geom_contype[tyre] = m.geom_conaffinity[tyre] = 0
    if not coupled:
        for name in C.DIFFERENTIAL_TENDONS:
            m.tendon_damping[m.tendon(name).id] = 0.0
    d = fresh(m)
    h = LhdHandles(m, LhdCfg())
    Drive(m).run(m, d, DriveCommand(speed=1.5), 4.0)
    wheel = [float(d.qvel[m.jnt_dofadr[m.joint(n).id]]) for n in C.WHEEL_JOINTS]
    speed = h.front_axle_speed(m, d)
    if coupled:
        assert speed == pytest.approx(1.5, rel=0.1)
        assert wheel[1] < 1.5 * np.mean([wheel[0], wheel[2], wheel[3]])
    else:
        assert speed < 0.4 * 1.5
        assert wheel[1] > 3.0 * np.mean([wheel[0], wheel[2], wheel[3]])
