"""The Z-bar linkage is a closed loop that stays closed while lift and tilt move the bucket."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from lhd_mujoco import names as C
from lhd_mujoco.machine.drive import Drive, DriveCommand
from lhd_mujoco.machine.lhd import BUCKET_POSES, zbar_loop_violation
from tests.conftest import fresh


def bucket_pitch(d: mujoco.MjData) -> float:
    """Angle of the bucket floor above the horizontal [deg] (positive = rolled back)."""
    x = d.body(C.BUCKET).xmat.reshape(3, 3)[:, 0]
    return math.degrees(math.atan2(x[2], math.hypot(x[0], x[1])))


def test_loop_is_a_closed_kinematic_chain(flat_model) -> None:
    m = flat_model
    eq = m.equality(C.ZBAR_LOOP)
    assert eq.type == mujoco.mjtEq.mjEQ_CONNECT
    # bucket hangs on the boom, the link on the crank: the loop closes only through the equality
    assert m.body_parentid[m.body(C.BUCKET).id] == m.body(C.BOOM).id
    assert m.body_parentid[m.body(C.TILT_LINK).id] == m.body(C.BELL_CRANK).id
    assert m.body_parentid[m.body(C.BELL_CRANK).id] == m.body(C.BOOM).id


def test_loop_stays_closed_through_a_full_lift_and_tilt_cycle(flat_model) -> None:
    m = flat_model
    d = fresh(m)
    drive = Drive(m)
    worst = 0.0
    lips, pitches = {}, {}
    for pose in ("raise", "dump", "raise", "carry"):
        for _ in range(120):  # 12 s per move at the cylinders' rate limit, sampled at 10 Hz
            drive.run(m, d, DriveCommand(bucket=pose), 0.1)
            worst = max(worst, zbar_loop_violation(m, d))
        lips[pose] = d.site(C.BUCKET_LIP_SITE).xpos.copy()
        pitches[pose] = bucket_pitch(d)
        lift, tilt = BUCKET_POSES[pose]
        assert d.ten_length[m.tendon(C.LIFT_CYLINDER).id] == pytest.approx(lift, abs=0.03)
        assert d.ten_length[m.tendon(C.TILT_CYLINDER).id] == pytest.approx(tilt, abs=0.03)
    assert worst < 1e-3
    assert not any(d.warning[i].number for i in range(len(d.warning)))
    # the poses do what their names say
    assert lips["raise"][2] > lips["carry"][2] + 1.5  # raised well up
    assert pitches["carry"] > 20.0  # rolled back to hold the load
    assert pitches["dump"] < -30.0  # tipped forward to empty it
    assert np.isfinite(d.qpos).all()
