"""Experiment configs: ``configs/experiments/<name>.toml`` plus dotted command-line overrides,
resolved into an :class:`ExperimentCfg`, and the environment each algorithm trains on."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

from lhd_mujoco import paths
from lhd_mujoco.config import ExperimentCfg, apply_overrides, from_dict, load_toml
from lhd_mujoco.envs.rewards import reward_config
from lhd_mujoco.envs.scenario import route_configs, scenario_config
from lhd_mujoco.machine.presets import machine

ALGORITHMS = ("dqn", "tcb_dqn")


def _expand_names(tree: dict[str, Any]) -> dict[str, Any]:
    """Named references: ``env.scenario = "intersection"``, ``env.routes = ["configs/routes/x",
    "network"]`` (folders of scenario files, files, names), ``env.reward = "eq9"`` and
    ``env.lhd = "lhd_18t"`` (a machine preset) — a name, or a table with ``preset = NAME`` and
    fields merged on top (``[env.lhd] preset = "lhd_10t"  payload = 10000.0``); likewise the
    learner: ``dqn = "stable"`` or ``[dqn] preset = "stable"  epsilon_decay = 600``."""
    env = tree.get("env", {})
    for key, loader in (
        ("scenario", scenario_config),
        ("reward", reward_config),
        ("lhd", machine),
    ):
        value = env.get(key)
        if isinstance(value, str):
            env[key] = dataclasses.asdict(loader(value))
        elif isinstance(value, dict) and "preset" in value:
            base = dataclasses.asdict(loader(value.pop("preset")))
            base.update(value)
            env[key] = base
    routes = env.get("routes")
    if isinstance(routes, list) and any(isinstance(r, str) for r in routes):
        names = [r for r in routes if isinstance(r, str)]
        tables = [r for r in routes if not isinstance(r, str)]
        env["routes"] = tables + [dataclasses.asdict(c) for c in route_configs(names)]
    if env:
        tree["env"] = env
    learner = tree.get("dqn")
    if isinstance(learner, str):  # a named learner preset: configs/learners/<name>.toml
        tree["dqn"] = learner_config(learner)
    elif isinstance(learner, dict) and "preset" in learner:  # a preset with fields on top
        tree["dqn"] = {**learner_config(learner.pop("preset")), **learner}
    return tree


def learner_config(name: str) -> dict[str, Any]:
    """A learner preset (``configs/learners/<name>.toml``) as a table of DQNCfg overrides."""
    path = paths.CONFIGS_DIR / "learners" / f"{name}.toml"
    if not path.is_file():
        known = sorted(p.stem for p in path.parent.glob("*.toml"))
        raise ValueError(f"{path}: no such learner preset (bundled: {', '.join(known)})")
    return load_toml(path)


def load_experiment(
    source: str | Path | None = None, overrides: list[str] | None = None
) -> ExperimentCfg:
    """An experiment from a TOML file (or a bundled name), with ``key=value`` overrides."""
    tree: dict[str, Any] = {}
    where = "experiment"
    if source is not None:
        path = Path(source)
        if not path.suffix:
            path = paths.CONFIGS_DIR / "experiments" / f"{source}.toml"
        tree = load_toml(path)
        where = str(path)
    tree = _expand_names(tree)  # named scenario / reward first, so overrides can refine them
    tree = apply_overrides(tree, overrides)
    cfg = from_dict(ExperimentCfg, _expand_names(tree), where=where)
    if cfg.algorithm not in ALGORITHMS:
        raise ValueError(f"{where}: algorithm {cfg.algorithm!r} is not one of {ALGORITHMS}")
    if cfg.episodes < 1:
        raise ValueError(f"{where}: episodes must be at least 1")
    return cfg
