"""Configs load from TOML overrides, reject what they do not know and round-trip as dicts."""

from __future__ import annotations

import pytest

from lhd_mujoco.config import LhdCfg, RadarCfg, from_dict, load_toml, to_dict


def test_overrides_and_round_trip(tmp_path) -> None:
    path = tmp_path / "lhd.toml"
    path.write_text("front_axle_to_joint = 1.6\npayload = 14000\n")
    cfg = from_dict(LhdCfg, load_toml(path))
    assert cfg.front_axle_to_joint == 1.6 and cfg.payload == 14000.0
    assert cfg.rear_axle_to_joint == LhdCfg().rear_axle_to_joint
    assert from_dict(LhdCfg, to_dict(cfg)) == cfg


def test_unknown_keys_and_wrong_types_are_errors(tmp_path) -> None:
    with pytest.raises(ValueError, match=r"unknown key.*front_rangee"):
        from_dict(RadarCfg, {"front_rangee": 3.0})
    with pytest.raises(ValueError, match="front_rays: expected an integer"):
        from_dict(RadarCfg, {"front_rays": 2.5})
    with pytest.raises(ValueError, match="expected a number"):
        from_dict(LhdCfg, {"payload": "heavy"})
    bad = tmp_path / "bad.toml"
    bad.write_text("payload = = 3")
    with pytest.raises(ValueError, match=r"bad\.toml: not valid TOML"):
        load_toml(bad)
    with pytest.raises(ValueError, match=r"missing\.toml: no such file"):
        load_toml(tmp_path / "missing.toml")


def test_turning_radius_closed_form() -> None:
    import math

    cfg = LhdCfg()
    # R_f = (L_f cos g + L_r) / sin g at 38 deg: (1.8 * 0.788 + 2.0) / 0.616
    assert cfg.turning_radius(math.radians(38.0)) == pytest.approx(5.5524, abs=1e-3)


def test_fields_given_after_a_preset_name_go_on_top_of_the_preset() -> None:
    """``dqn=stable dqn.gamma=0.99`` is the stable learner with its discount changed (a table
    merged into a name goes on top of it), not the paper's learner with that discount;
    ``dqn.preset=stable`` keeps the experiment's own learner fields; a name given last
    replaces what came before; a machine preset likewise."""
    from lhd_mujoco.config import DQNCfg
    from lhd_mujoco.learning.experiment import learner_config, load_experiment

    stable = learner_config("stable")
    cfg = load_experiment("dqn_intersection", ["dqn=stable", "dqn.gamma=0.99"])
    assert (cfg.dqn.hidden, cfg.dqn.double, cfg.dqn.gamma) == (stable["hidden"], True, 0.99)
    assert cfg.dqn.epsilon_decay == DQNCfg().epsilon_decay  # the file's [dqn] replaced
    kept = load_experiment("dqn_intersection", ["dqn.preset=stable"])
    assert kept.dqn.hidden == stable["hidden"] and kept.dqn.epsilon_decay == 6000
    last = load_experiment("dqn_intersection", ["dqn.gamma=0.99", "dqn=stable"])
    assert last.dqn.gamma == DQNCfg().gamma and last.dqn.hidden == stable["hidden"]
    machine = load_experiment("tcb_dqn_intersection", ["env.lhd=lhd_3t", "env.lhd.payload=900"])
    assert machine.env.lhd.preset == "lhd_3t" and machine.env.lhd.payload == 900.0
    assert (
        machine.env.lhd.wheel_radius
        == load_experiment("tcb_dqn_intersection", ["env.lhd=lhd_3t"]).env.lhd.wheel_radius
    )
