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
