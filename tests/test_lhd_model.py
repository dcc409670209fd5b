"""The LHD MJCF: names, classes, contact bits, dimensions and its parameterisation."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pytest

from lhd_mujoco import names as C
from lhd_mujoco import paths
from lhd_mujoco.config import LhdCfg
from lhd_mujoco.machine.lhd import lhd_spec
from lhd_mujoco.machine.scene import Pose, build_scene


def test_every_element_of_the_xml_is_named() -> None:
    root = ET.parse(paths.LHD_XML).getroot()
    named = {
        "body",
        "geom",
        "joint",
        "freejoint",
        "site",
        "camera",
        "fixed",
        "spatial",
        "connect",
        "general",
        "intvelocity",
        "material",
    }
    # elements inside <default> are templates and those inside <tendon> are references
    skip = {id(el) for tag in ("default", "tendon") for d in root.iter(tag) for el in d.iter()}
    elements = [el for el in root.iter() if el.tag in named and id(el) not in skip]
    unnamed = [el.tag for el in elements if not el.get("name")]
    assert len(elements) > 80
    assert unnamed == []


def test_every_name_python_uses_exists(flat_model: mujoco.MjModel) -> None:
    m = flat_model
    for name in C.LHD_BODIES:
        m.body(name)
    for name in (
        C.ROOT_JOINT,
        C.ARTICULATION_JOINT,
        C.BOOM_JOINT,
        C.BUCKET_JOINT,
        C.BELL_CRANK_JOINT,
        C.TILT_LINK_JOINT,
        *C.WHEEL_JOINTS,
    ):
        m.joint(name)
    for name in C.TYRE_GEOMS:
        m.geom(name)
    for name in (C.DRIVE_TENDON, C.LIFT_CYLINDER, C.TILT_CYLINDER):
        m.tendon(name)
    for name in C.ACTUATORS:
        m.actuator(name)
    for name in C.RADARS:
        m.camera(name)
    for name in (
        C.FRONT_AXLE_SITE,
        C.REAR_AXLE_SITE,
        C.HINGE_SITE,
        C.REAR_END_SITE,
        C.BUCKET_LIP_SITE,
        C.LINK_END_SITE,
        C.BUCKET_LINK_SITE,
        C.LIFT_BASE_SITE,
        C.LIFT_ROD_SITE,
        C.TILT_BASE_SITE,
        C.TILT_ROD_SITE,
    ):
        m.site(name)
    m.equality(C.ZBAR_LOOP)
    # a name that is not in the model must raise, or the lookups above prove nothing
    with pytest.raises(KeyError):
        m.body("no_such_body")


def test_visual_and_collision_classes_are_separate(flat_model: mujoco.MjModel) -> None:
    m = flat_model
    lhd_bodies = {m.body(n).id for n in C.LHD_BODIES}
    n_vis = n_col = 0
    for g in range(m.ngeom):
        if m.geom_bodyid[g] not in lhd_bodies:
            continue
        name = m.geom(g).name
        if name.endswith("_vis"):
            n_vis += 1
            assert (m.geom_contype[g], m.geom_conaffinity[g], m.geom_group[g]) == (0, 0, 2), name
        else:
            n_col += 1
            assert m.geom_group[g] == 3, name
            assert (m.geom_contype[g], m.geom_conaffinity[g]) == (C.LHD_CONTYPE, C.LHD_CONAFFINITY)
    assert n_vis > 20 and n_col > 15
    # vehicle geoms never collide with each other, only with the tunnel
    assert (C.LHD_CONTYPE & C.LHD_CONAFFINITY) == 0
    assert (C.LHD_CONTYPE & C.TUNNEL_CONAFFINITY) and (C.TUNNEL_CONTYPE & C.LHD_CONAFFINITY)


def test_default_dimensions_are_a_14t_class_loader(flat_model: mujoco.MjModel) -> None:
    m, d = flat_model, mujoco.MjData(flat_model)
    mujoco.mj_forward(m, d)
    cfg = LhdCfg()
    front = d.site(C.FRONT_AXLE_SITE).xpos
    rear = d.site(C.REAR_AXLE_SITE).xpos
    hinge = d.site(C.HINGE_SITE).xpos
    assert np.linalg.norm(front - hinge) == pytest.approx(cfg.front_axle_to_joint)
    assert np.linalg.norm(rear - hinge) == pytest.approx(cfg.rear_axle_to_joint)
    # overall length bucket lip to rear end, and width over the tyres and bucket
    length = d.site(C.BUCKET_LIP_SITE).xpos[0] - d.site(C.REAR_END_SITE).xpos[0]
    assert length == pytest.approx(10.8, abs=0.15)
    tyre_y = [abs(d.geom(name).xpos[1]) + m.geom(name).size[2] for name in C.TYRE_GEOMS]
    assert 2 * max(tyre_y) == pytest.approx(2.6, abs=0.05)
    assert 2 * max(tyre_y) == pytest.approx(cfg.track + 2 * m.geom(C.TYRE_GEOMS[0]).size[2])
    assert m.body_subtreemass[m.body(C.REAR_FRAME).id] == pytest.approx(37500.0)


def test_config_changes_the_machine() -> None:
    cfg = LhdCfg(
        front_axle_to_joint=1.5,
        rear_axle_to_joint=2.4,
        wheel_radius=0.8,
        max_speed=3.0,
        articulation_max=30.0,
        articulation_rate=10.0,
        payload=14000.0,
    )
    m = lhd_spec(cfg).compile()
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    assert d.site(C.FRONT_AXLE_SITE).xpos[0] - d.site(C.HINGE_SITE).xpos[0] == pytest.approx(1.5)
    assert d.site(C.HINGE_SITE).xpos[0] - d.site(C.REAR_AXLE_SITE).xpos[0] == pytest.approx(2.4)
    assert m.geom(C.TYRE_GEOMS[0]).size[0] == pytest.approx(0.8)
    drive = m.actuator(C.DRIVE_ACTUATOR)
    assert drive.actrange[1] == pytest.approx(3.0 / 0.8)
    artic = m.actuator(C.ARTICULATION_ACTUATOR)
    assert artic.ctrlrange[1] == pytest.approx(math.radians(10.0))
    assert artic.actrange[1] == pytest.approx(math.radians(30.0))
    assert m.jnt_range[m.joint(C.ARTICULATION_JOINT).id][1] == pytest.approx(math.radians(30.0))
    assert m.body_subtreemass[0] == pytest.approx(37500.0 + 14000.0)


def test_pose_places_the_machine() -> None:
    m = build_scene(None, Pose(3.0, -2.0, math.radians(90.0), z=1.5))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    hinge = d.site(C.HINGE_SITE).xpos
    assert hinge == pytest.approx([3.0, -2.0, 1.5 + LhdCfg().wheel_radius])
    front = d.site(C.FRONT_AXLE_SITE).xpos
    assert front[:2] == pytest.approx([3.0, -2.0 + 1.8])


def _arrays(m: mujoco.MjModel) -> dict[str, np.ndarray]:
    keys = (
        "geom_size geom_pos geom_quat body_pos body_mass body_inertia jnt_range "
        "actuator_ctrlrange actuator_actrange cam_fovy cam_resolution cam_pos site_pos "
        "sensor_cutoff sensor_dim"
    ).split()
    return {k: np.array(getattr(m, k)) for k in keys}


def test_the_xml_is_the_machine_as_simulated() -> None:
    """What a user opens in MuJoCo's viewer (assets/lhd/lhd.xml, radar included) is exactly the
    machine the default config simulates: same geometry, masses, limits, radar fans."""
    from lhd_mujoco.config import RadarCfg
    from lhd_mujoco.machine.radar import configure_radar

    as_written = mujoco.MjModel.from_xml_path(str(paths.LHD_XML))
    spec = lhd_spec(LhdCfg())
    configure_radar(spec, RadarCfg(), sensors=True)
    simulated = spec.compile()
    assert as_written.nsensor == simulated.nsensor == 3
    assert as_written.nsensordata == simulated.nsensordata == 27  # 9 rays a radar
    a, b = _arrays(as_written), _arrays(simulated)
    for key in a:
        np.testing.assert_allclose(a[key], b[key], atol=1e-4, err_msg=key)
    # ...and a changed config does change it (the comparison can fail)
    other = lhd_spec(LhdCfg(max_speed=3.0, track=2.2)).compile()
    assert not np.allclose(_arrays(other)["actuator_actrange"], a["actuator_actrange"])


def test_exported_scene_loads_on_its_own_with_the_chase_camera_in_the_tunnel(tmp_path) -> None:
    """``lhd scene export`` writes machine, tunnel and radar as one MJCF that loads from any
    folder; its chase camera (where the viewers open) is inside the tunnel: straight below it
    is the tunnel floor, straight above it the rock."""
    import os
    import subprocess
    import sys

    out = tmp_path / "scene.xml"
    subprocess.run(
        [sys.executable, "-m", "lhd_mujoco.cli.main", "scene", "export", "--scenario",
         "intersection", "-o", str(out)],
        check=True, cwd=tmp_path, capture_output=True, env={**os.environ},
    )  # fmt: skip
    m = mujoco.MjModel.from_xml_path(str(out))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    assert m.nsensor == 3 and m.ngeom > 1000  # the radar and the tunnel's hulls
    cam = d.cam_xpos[m.camera(C.CHASE_CAMERA).id].copy()
    geomid = np.zeros(1, np.int32)
    scanned = np.zeros(6, np.uint8)
    scanned[C.RADAR_GEOM_GROUP] = 1  # the scanned surface (the hulls are invisible to rays)
    down = mujoco.mj_ray(m, d, cam, np.array([0, 0, -1.0]), scanned, 1, -1, geomid)
    assert m.geom(int(geomid[0])).name.startswith("tunnel/" + C.TUNNEL_RADAR_PREFIX)
    up = mujoco.mj_ray(m, d, cam, np.array([0, 0, 1.0]), scanned, 1, -1, geomid)
    assert m.geom(int(geomid[0])).name.startswith("tunnel/" + C.TUNNEL_RADAR_PREFIX)
    # the surface below is the floor the machine stands on (not the roof seen from above it)
    floor_z = d.xpos[m.body(C.REAR_FRAME).id][2] - LhdCfg().wheel_radius
    assert cam[2] - down == pytest.approx(floor_z, abs=0.3)
    assert 0.5 < up < 3.0  # and the roof is close above
