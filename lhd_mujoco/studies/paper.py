"""``lhd experiment paper``: the paper's experiments with several seeds each, written up beside
its numbers in ``docs/results.md`` with figures and the exact commands.

1. Hidden-layer sweep (its Sec. 3.1.1, Tables 3-5, Fig. 13): DQN on the straight drift (Eq. 7)
   with 5, 10, 15, 20 and 25 hidden neurons; statistics of episodes 100-140.
2. Turning (Sec. 3.1.2 against 3.2.1, Tables 6-7, Figs. 14-15): DQN with Eq. 8 against TCB-DQN
   with Eq. 9 on the intersection; episodes and wall-clock to convergence; beside them both
   again with the stable learner preset (``configs/learners/stable.toml``).
3. Robustness (Sec. 3.2.2, Figs. 16-17): TCB-DQN with Eq. 10 on the two-intersection network,
   and pure DQN with Eq. 10 on the same budget; beside them TCB-DQN with the stable preset.

Runs are independent: they run in parallel on the local cores (``--jobs``) or on a Ray cluster
(``--ray ADDRESS``); each run is seeded and single-threaded, so the results are identical
whichever way they ran.
"""

from __future__ import annotations

import dataclasses
import math
import os
import platform
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import numpy as np

from lhd_mujoco import __version__
from lhd_mujoco.learning.experiment import load_experiment
from lhd_mujoco.learning.train import train
from lhd_mujoco.recording.runs import Run
from lhd_mujoco.util.atomic import atomic_write_text

PAPER = {
    "table4": {  # group: mean, std, min, median, max of episodes 100-140 (the paper's Table 4)
        5: (-1.58001, 2.07777, -5.11647, -1.54344, 1.82062),
        10: (-14.39721, 1.09886, -15.60397, -14.70304, -11.90487),
        15: (3.08222, 0.45751, 2.67798, 2.86441, 4.21315),
        20: (-7.8594, 1.7001, -11.80333, -7.15154, -6.29695),
        25: (0.39877, 2.04473, -1.75212, -0.21574, 4.82521),
    },
    "turning": {"dqn_converged": 450, "tcb_converged": 100, "time_reduction": 0.77},
    "robustness": {
        "first_intersection": 250,
        "second_intersection": 1800,
        "converged": 2000,
        "dqn_budget": 1200,
    },
}


@dataclasses.dataclass(frozen=True)
class RunSpec:
    """One training run of the study."""

    study: str
    label: str
    experiment: str
    overrides: tuple[str, ...]
    seed: int

    @property
    def name(self) -> str:
        return f"{self.study}-{self.label}-seed{self.seed}"


@dataclasses.dataclass(frozen=True)
class Plan:
    seeds: int
    sweep_episodes: int
    turning_dqn_episodes: int
    turning_tcb_episodes: int
    network_tcb_episodes: int
    network_dqn_episodes: int
    neurons: tuple[int, ...] = (5, 10, 15, 20, 25)
    window: tuple[int, int] = (100, 140)

    @classmethod
    def full(cls, seeds: int = 5) -> Plan:
        return cls(seeds, 141, 600, 300, 1200, 1200)

    @classmethod
    def quick(cls) -> Plan:
        return cls(1, 6, 6, 6, 6, 4, neurons=(5, 15), window=(2, 6))


def plan_runs(plan: Plan) -> list[RunSpec]:
    runs = []
    for seed in range(plan.seeds):
        for n in plan.neurons:
            runs.append(
                RunSpec(
                    "sweep",
                    f"h{n}",
                    "dqn_straight",
                    (f"dqn.hidden={n}", f"episodes={plan.sweep_episodes}"),
                    seed,
                )
            )
        runs.append(
            RunSpec(
                "turning",
                "dqn",
                "dqn_intersection",
                (f"episodes={plan.turning_dqn_episodes}",),
                seed,
            )
        )
        runs.append(
            RunSpec(
                "turning",
                "tcb",
                "tcb_dqn_intersection",
                (f"episodes={plan.turning_tcb_episodes}",),
                seed,
            )
        )
        for label, experiment, episodes in (
            ("dqn_stable", "dqn_intersection", plan.turning_dqn_episodes),
            ("tcb_stable", "tcb_dqn_intersection", plan.turning_tcb_episodes),
        ):  # beside the paper: the same runs with the stable learner preset
            runs.append(
                RunSpec("turning", label, experiment, ("dqn=stable", f"episodes={episodes}"), seed)
            )
        runs.append(
            RunSpec(
                "robustness",
                "tcb",
                "tcb_dqn_network",
                (f"episodes={plan.network_tcb_episodes}",),
                seed,
            )
        )
        runs.append(
            RunSpec(
                "robustness", "dqn", "dqn_network", (f"episodes={plan.network_dqn_episodes}",), seed
            )
        )
        runs.append(  # beside the paper: TCB-DQN on the network with the stable learner preset
            RunSpec(
                "robustness",
                "tcb_stable",
                "tcb_dqn_network",
                ("dqn=stable", f"episodes={plan.network_tcb_episodes}"),
                seed,
            )
        )
    return runs


def _same_training(a, b) -> bool:
    """Whether two experiments train identically (their names, checkpoints and recording
    aside)."""

    def strip(c):
        return dataclasses.replace(
            c, name="", checkpoint_every=0, record="none", record_every=1, rerun_url=""
        )

    return strip(a) == strip(b)


def execute(spec: RunSpec, runs_dir: str) -> dict[str, Any]:
    """Train one run (in a worker process); returns where it is and how long it took. A finished
    run of the same experiment is reused, an interrupted one resumed from its last checkpoint."""
    import torch

    torch.set_num_threads(1)
    cfg = load_experiment(
        spec.experiment,
        # one process per run: the study already runs its runs in parallel, and its results
        # are those of the paper's online DQN on every machine
        ["workers=1", *spec.overrides, f"seed={spec.seed}", f"name='{spec.name}'"],
    )
    # checkpoints so that an interrupted study resumes its runs (they do not change the results)
    cfg = dataclasses.replace(cfg, checkpoint_every=min(50, max(1, cfg.episodes // 3)))
    root = Path(runs_dir) / spec.name
    t0 = time.perf_counter()
    done = Run(root)
    try:
        same = done.config.is_file() and _same_training(done.experiment(), cfg)
    except ValueError:  # a config.json of another version: train afresh
        same = False
    if same and done.curve.is_file() and done.policy.is_file() and len(done.rows()) == cfg.episodes:
        return {"name": spec.name, "root": str(root), "seconds": None, "cached": True}
    resumed = same and bool(done.checkpoint_files())
    if resumed:
        train(None, root, resume=True, progress=False, record="none")  # type: ignore[arg-type]
    else:
        train(cfg, root, force=True, progress=False, record="none")
    return {
        "name": spec.name,
        "root": str(root),
        "seconds": time.perf_counter() - t0,
        "cached": False,
        "resumed": resumed,
    }


def map_jobs(
    fn: Callable[..., Any],
    args: list[tuple],
    jobs: int,
    on_done: Callable[[int, Any], None] | None = None,
) -> list[Any]:
    """``fn(*a)`` for every ``a`` of ``args``, in order, on up to ``jobs`` spawned processes
    (in this one with ``jobs`` <= 1 or a single call; ``fn`` is a module-level function);
    ``on_done(i, result)`` as each call ``i`` finishes (progress). Each call is independent of
    where it runs, so the results are the same whatever ``jobs``."""
    results: list[Any] = [None] * len(args)

    def done(i: int, result: Any) -> None:
        results[i] = result
        if on_done is not None:
            on_done(i, result)

    if jobs <= 1 or len(args) <= 1:
        for i, a in enumerate(args):
            done(i, fn(*a))
        return results
    import multiprocessing as mp

    workers = min(jobs, len(args))
    with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as pool:
        futures = {pool.submit(fn, *a): i for i, a in enumerate(args)}
        for f in as_completed(futures):
            done(futures[f], f.result())
    return results


def run_all(
    specs: list[RunSpec],
    runs_dir: Path,
    jobs: int,
    ray_address: str | None,
    log: Callable[[str], None] = print,
) -> list[dict[str, Any]]:
    """Every run, on local processes or on Ray; the order of ``specs`` is kept."""
    runs_dir.mkdir(parents=True, exist_ok=True)
    out: list[dict[str, Any]] = [{}] * len(specs)
    finished = 0

    def done(i: int, result: dict[str, Any]) -> None:
        nonlocal finished
        out[i], finished = result, finished + 1
        took = "cached" if result["cached"] else f"{result['seconds']:.0f} s"
        if result.get("resumed"):
            took += ", resumed"
        log(f"  [{finished}/{len(specs)}] {result['name']} ({took})")

    if ray_address:
        import ray

        ray.init(address=ray_address, ignore_reinit_error=True, log_to_driver=False)
        remote = ray.remote(num_cpus=1)(execute)
        pending = {remote.remote(s, str(runs_dir)): i for i, s in enumerate(specs)}
        while pending:
            (ref,), _ = ray.wait(list(pending), num_returns=1)
            done(pending.pop(ref), ray.get(ref))
    else:
        map_jobs(execute, [(s, str(runs_dir)) for s in specs], jobs, on_done=done)
    return out


# --- analysis --------------------------------------------------------------------------------
def ci95(values: list[float]) -> tuple[float, float]:
    """Mean and the half-width of a 95 % t confidence interval across seeds."""
    from scipy import stats

    v = np.asarray([x for x in values if math.isfinite(x)], dtype=float)
    if len(v) == 0:
        return math.nan, math.nan
    if len(v) == 1:
        return float(v[0]), math.nan
    return float(v.mean()), float(
        stats.t.ppf(0.975, len(v) - 1) * v.std(ddof=1) / math.sqrt(len(v))
    )


def fmt_ci(values: list[float], digits: int = 1) -> str:
    m, h = ci95(values)
    if math.isnan(m):
        return "n/a"
    return f"{m:.{digits}f}" if math.isnan(h) else f"{m:.{digits}f} ± {h:.{digits}f}"


def converged_at(
    success: np.ndarray, window: int = 20, level: float = 0.8, to_the_end: bool = False
) -> int | None:
    """The convergence criterion: the first episode from which the success rate over the next
    ``window`` episodes is at least ``level`` (with ``to_the_end``, and stays so to the end of
    training: the stricter "stable" reading)."""
    if len(success) < window:
        return None
    rate = np.convolve(success, np.ones(window) / window, mode="valid")
    ok = rate >= level - 1e-9
    if not to_the_end:
        hit = np.flatnonzero(ok)
        return int(hit[0]) if len(hit) else None
    if not ok[-1]:
        return None
    bad = np.flatnonzero(~ok)
    return int(bad[-1] + 1) if len(bad) else 0


def first_episode(flags: np.ndarray) -> int | None:
    hit = np.flatnonzero(flags)
    return int(hit[0]) if len(hit) else None


def load_rows(root: str) -> dict[str, np.ndarray]:
    rows = Run(Path(root)).rows()
    cols = {k: np.array([float(r[k]) for r in rows]) for k in rows[0]} if rows else {}
    return cols


def seeds_provenance(
    command: str,
    quick: bool,
    seeds: int,
    experiment: str,
    trained: str,
    where: str,
    process_s: float,
    runtime: float,
    reused: int = 0,
) -> str:
    """The opening paragraph of a report on the seeds of one experiment: the command, the
    seeds and what each trained (``trained``, e.g. "2000 episodes each"), where they ran, the
    process time they took [s] and this invocation's ``runtime`` [s] (and how many of the
    runs it found finished, ``reused``), the machine, the versions."""
    v = versions()
    return (
        f"Generated by `{command}`"
        + (" (quick mode: the numbers only show the machinery works)" if quick else "")
        + f". {seeds} seed{'s' if seeds != 1 else ''} of `configs/experiments/{experiment}.toml`,"
        f" {trained}, {where}; training took {process_s / 60:.0f} min of process time in all, "
        f"this invocation {runtime / 60:.1f} min"
        + (f", reusing {reused} finished run{'s' if reused != 1 else ''}" if reused else "")
        + f", on {v['machine']}. Versions: "
        + ", ".join(f"{k} {x}" for k, x in v.items() if k != "machine")
        + ".\n"
    )


def refresh_section(path: Path, head: str, section: str) -> bool:
    """Put ``section`` (starting with the heading line ``head``) in place of the section under
    that heading in the markdown file ``path``, up to the next ``## `` heading, and leave the rest
    as it was; False, nothing written, where there is no such file or section."""
    if not path.is_file():
        return False
    text = path.read_text()
    start = text.find(head)
    if start < 0:
        return False
    end = text.find("\n## ", start + len(head))
    end = len(text) if end < 0 else end + 1
    old = text[start:end]
    atomic_write_text(path, text[:start] + section.rstrip("\n") + old[len(old.rstrip("\n")) :]
                      + text[end:])  # fmt: skip
    return True


def versions() -> dict[str, str]:
    import coacd  # noqa: F401
    import gymnasium
    import mujoco
    import rerun
    import torch

    out = {
        "python": platform.python_version(),
        "mujoco": mujoco.__version__,
        "torch": torch.__version__,
        "gymnasium": gymnasium.__version__,
        "rerun-sdk": rerun.__version__,
        "numpy": np.__version__,
    }
    try:
        import open3d

        out["open3d"] = open3d.__version__
    except ImportError:  # pragma: no cover
        pass
    out["lhd_mujoco"] = __version__
    out["machine"] = f"{platform.machine()}, {os.cpu_count()} cores"
    return out
