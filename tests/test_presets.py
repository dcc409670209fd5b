"""The machine presets: each class's MJCF is generated, committed, loads on its own, is exactly
the machine its preset simulates, matches the class's published outline, and drives by
articulated-vehicle kinematics."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from lhd_mujoco import names as C
from lhd_mujoco.config import LhdCfg
from lhd_mujoco.machine.drive import Drive, DriveCommand
from lhd_mujoco.machine.envelope import envelope, import_params
from lhd_mujoco.machine.generate import generated, preset_xml
from lhd_mujoco.machine.lhd import LhdHandles, lhd_spec, machine_xml, zbar_loop_violation
from lhd_mujoco.machine.presets import PRESETS, PUBLISHED, machine
from lhd_mujoco.machine.scene import Pose, build_scene
from tests.conftest import fresh
from tests.test_kinematics import circle_radius
from tests.test_lhd_model import _arrays

NAMES = sorted(PRESETS)


def test_the_presets_are_the_common_classes() -> None:
    assert {"lhd_3t", "lhd_10t", "lhd_14t", "lhd_18t"} <= set(PRESETS)
    assert PRESETS["lhd_14t"] == LhdCfg()  # the default machine is the 14-t one
    assert all(cfg.preset == name for name, cfg in PRESETS.items())
    masses = [PRESETS[n].operating_mass for n in ("lhd_3t", "lhd_10t", "lhd_14t", "lhd_18t")]
    assert masses == sorted(masses)
    with pytest.raises(ValueError, match="lhd_18t"):
        machine("lhd_99t")
    with pytest.raises(ValueError, match="unknown machine"):
        lhd_spec(LhdCfg(preset="lhd_99t"))


@pytest.mark.parametrize("name", sorted(generated()))
def test_generated_files_are_what_the_generator_writes(name: str) -> None:
    """``tools/gen_machines.py`` regenerates the committed files byte for byte."""
    assert machine_xml(name).read_bytes() == preset_xml(name).encode("utf-8")


@pytest.mark.parametrize("name", NAMES)
def test_preset_file_is_the_machine_as_simulated(name: str) -> None:
    """What a user opens in MuJoCo's viewer (the preset's own file, radar included) is exactly
    the machine ``lhd_spec(PRESETS[name])`` simulates."""
    from lhd_mujoco.config import RadarCfg
    from lhd_mujoco.machine.radar import configure_radar

    cfg = PRESETS[name]
    as_written = mujoco.MjModel.from_xml_path(str(machine_xml(name)))
    spec = lhd_spec(cfg)
    configure_radar(spec, RadarCfg(), sensors=True)
    simulated = spec.compile()
    a, b = _arrays(as_written), _arrays(simulated)
    for key in a:
        np.testing.assert_allclose(a[key], b[key], atol=1e-4, err_msg=key)
    total = as_written.body_subtreemass[as_written.body(C.REAR_FRAME).id]
    assert total == pytest.approx(cfg.operating_mass, rel=1e-5)  # MJCF keeps 6 digits
    assert as_written.geom(C.TYRE_GEOMS[0]).size[0] == pytest.approx(cfg.wheel_radius)


def test_the_presets_differ() -> None:
    sizes = {n: _arrays(lhd_spec(PRESETS[n]).compile())["geom_size"] for n in NAMES}
    for a in NAMES:
        for b in NAMES:
            if a < b:
                assert not np.allclose(sizes[a], sizes[b]), (a, b)


@pytest.mark.parametrize("name", NAMES)
def test_envelope_matches_the_published_outline(name: str) -> None:
    e, p, cfg = envelope(PRESETS[name], name), PUBLISHED[name], PRESETS[name]
    assert e.rear + e.front == pytest.approx(p.length, rel=0.03)
    assert e.width == pytest.approx(p.width, rel=0.03)
    assert e.height == pytest.approx(p.height, rel=0.03)
    assert 0.05 < e.ground_clearance < 0.6
    assert e.ground_clearance >= cfg.ground_clearance - 1e-3  # the belly raised to it
    assert (e.axle_front, e.axle_rear) == (cfg.front_axle_to_joint, cfg.rear_axle_to_joint)
    assert e.max_articulation == cfg.articulation_max


def test_import_checks_clearance_for_every_class() -> None:
    vehicles = import_params().quality.vehicles
    assert vehicles[0].name == "lhd_14t"  # the summary's figures are the default's
    assert sorted(v.name for v in vehicles) == sorted(PRESETS)
    widths = {v.name: v.width for v in vehicles}
    assert widths["lhd_3t"] < widths["lhd_10t"] < widths["lhd_14t"] < widths["lhd_18t"]


@pytest.mark.parametrize("name", NAMES)
def test_steps_a_second_without_warnings_loop_closed(name: str) -> None:
    m = build_scene(None, Pose(0.0, 0.0, 0.0), PRESETS[name])
    d = fresh(m)
    drive = Drive(m, PRESETS[name])
    drive.run(m, d, DriveCommand(speed=1.0, articulation=math.radians(20.0)), 1.0)
    assert all(int(w.number) == 0 for w in d.warning), [int(w.number) for w in d.warning]
    assert np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()
    assert zbar_loop_violation(m, d) < 2e-3
    # wheels on the floor, the machine upright
    assert d.xmat[m.body(C.REAR_FRAME).id].reshape(3, 3)[2, 2] > 0.99


@pytest.mark.parametrize("gamma_deg", [15.0, 35.0])
@pytest.mark.parametrize("name", NAMES)
def test_steady_turning_radius_matches_closed_form(name: str, gamma_deg: float) -> None:
    """R_f = (L_f cos g + L_r) / sin g for each class (a short arc: 12 s at 0.5 m/s)."""
    cfg = PRESETS[name]
    m = build_scene(None, Pose(0.0, 0.0, 0.0), cfg)
    d = fresh(m)
    drive, h = Drive(m, cfg), LhdHandles(m, cfg)
    drive.run(m, d, DriveCommand(articulation=math.radians(gamma_deg)), 2.5)
    drive.run(m, d, DriveCommand(speed=0.5), 3.0)
    points, gammas = [], []
    for _ in range(60):
        drive.run(m, d, DriveCommand(speed=0.5), 0.2)
        points.append(h.front_axle_xy(d))
        gammas.append(h.articulation(d))
    gamma = float(np.mean(gammas))
    assert math.degrees(gamma) == pytest.approx(gamma_deg, abs=0.5)
    measured, expected = circle_radius(np.array(points)), cfg.turning_radius(gamma)
    print(f"{name} gamma {gamma_deg}: R_f {measured:.3f} m, closed form {expected:.3f} m")
    assert measured == pytest.approx(expected, rel=0.05)


@pytest.mark.parametrize("name", NAMES)
def test_articulation_limit_is_the_presets(name: str) -> None:
    cfg = PRESETS[name]
    m = lhd_spec(cfg).compile()
    lim = m.jnt_range[m.joint(C.ARTICULATION_JOINT).id][1]
    assert lim == pytest.approx(math.radians(cfg.articulation_max))


# --- where a machine is chosen ------------------------------------------------------------------


def test_experiment_names_a_machine(tmp_path) -> None:
    from lhd_mujoco.learning.experiment import load_experiment

    assert load_experiment(None, ["env.lhd=lhd_18t"]).env.lhd == PRESETS["lhd_18t"]
    toml = tmp_path / "e.toml"
    toml.write_text('[env.lhd]\npreset = "lhd_10t"\npayload = 10000.0\n')
    cfg = load_experiment(toml).env.lhd
    assert cfg == LhdCfg(**{**PRESETS["lhd_10t"].__dict__, "payload": 10000.0})
    assert load_experiment(None).env.lhd == PRESETS["lhd_14t"]
    with pytest.raises(ValueError, match="unknown machine"):
        load_experiment(None, ["env.lhd=lhd_99t"])


def test_every_command_that_chooses_a_machine_takes_machine() -> None:
    from lhd_mujoco.cli.main import build_parser

    parser = build_parser()
    for argv in (
        ["train", "--config", "x", "--machine", "lhd_3t"],
        ["drive", "--machine", "lhd_3t"],
        ["sim", "--machine", "lhd_3t"],
        ["scene", "export", "--scenario", "x", "-o", "x.xml", "--machine", "lhd_3t"],
    ):
        assert parser.parse_args(argv).machine == "lhd_3t", argv
    with pytest.raises(SystemExit):
        parser.parse_args(["sim", "--machine", "lhd_99t"])


def test_scene_export_of_a_machine(tmp_path) -> None:
    from lhd_mujoco.cli.main import main

    out = tmp_path / "scene.xml"
    argv = ["scene", "export", "--scenario", "intersection", "-o", str(out), "--machine", "lhd_3t"]
    assert main(argv) == 0
    m = mujoco.MjModel.from_xml_path(str(out))
    assert m.geom(C.TYRE_GEOMS[0]).size[0] == pytest.approx(PRESETS["lhd_3t"].wheel_radius)
    lhd = m.body_subtreemass[m.body(C.REAR_FRAME).id]
    assert lhd == pytest.approx(PRESETS["lhd_3t"].operating_mass, rel=1e-5)
