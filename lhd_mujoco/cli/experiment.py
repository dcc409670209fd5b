"""``lhd experiment paper``: run the paper's studies (``lhd_mujoco.studies.paper``) and write
their report (``lhd_mujoco.studies.paper_report``); ``lhd experiment network``: the seeds of
TCB-DQN told its route on the network (``lhd_mujoco.studies.network``); ``lhd experiment
routes``: the seeds of one policy for any route, judged on unseen mine-map routes
(``lhd_mujoco.studies.any_route``); ``lhd experiment learner``: the far-sighted learner preset
on the intersection (``lhd_mujoco.studies.learner``)."""

from __future__ import annotations

import os
import shutil
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from lhd_mujoco import paths
from lhd_mujoco.studies import any_route, learner, network
from lhd_mujoco.studies.paper import Plan, plan_runs, run_all
from lhd_mujoco.studies.paper_report import write_report


def main(
    out_dir: Path,
    quick: bool,
    jobs: int | None,
    ray_address: str | None,
    seeds: int = 5,
    log: Callable[[str], None] = print,
) -> Path:
    """Run the whole study and write ``out_dir/results.md`` (returns its path)."""
    t0 = time.perf_counter()
    plan = Plan.quick() if quick else Plan.full(seeds)
    results, where = _run("paper", plan_runs(plan), out_dir, quick, jobs, ray_address, log)
    return _write_aside(
        out_dir,
        lambda tmp: write_report(
            plan,
            results,
            tmp,
            runtime=time.perf_counter() - t0,
            quick=quick,
            command=_command("paper", quick, ray_address, seeds),
            where=where,
        ),
        log,
    )


def _seeds_main(
    which: str, study: Any, episodes: int, quick_episodes: int, default_seeds: int, doc: str
) -> Callable[..., Path]:
    """``lhd experiment <which>``: ``main(out_dir, quick, jobs, ray_address, seeds, log)`` runs
    the seeds of ``study`` (``episodes`` each, ``quick_episodes`` in quick mode) and writes its
    report (returns its path)."""

    def main(
        out_dir: Path,
        quick: bool,
        jobs: int | None,
        ray_address: str | None,
        seeds: int = default_seeds,
        log: Callable[[str], None] = print,
    ) -> Path:
        n = quick_episodes if quick else episodes
        return _seeds_study(which, study, n, default_seeds, out_dir, quick, jobs, ray_address,
                            seeds, log)  # fmt: skip

    main.__doc__ = doc
    return main


#: the network seeds: the paper's 2,000 episodes on the network
network_main = _seeds_main(
    "network", network, 2000, 4, 5, "Run the network seeds; ``out_dir/network_dispatch.md``."
)
#: one policy for any route: 3 seeds of 3,000 episodes
routes_main = _seeds_main(
    "routes", any_route, 3000, 4, 3, "Run the any-route seeds; ``out_dir/any_route.md``."
)
#: the learner preset: pure DQN for the paper's longest budget, 2,000 episodes (TCB-DQN: 300)
learner_main = _seeds_main(
    "learner", learner, 2000, 4, 5, "Run the learner preset's seeds; ``out_dir/learner.md``."
)


def _seeds_study(
    which: str,
    study: Any,
    episodes: int,
    default_seeds: int,
    out_dir: Path,
    quick: bool,
    jobs: int | None,
    ray_address: str | None,
    seeds: int,
    log: Callable[[str], None],
) -> Path:
    """The seeds of one experiment (``study``: a module with ``plan_runs`` and
    ``write_report``), one in quick mode, and their report written aside (its greedy drives
    on ``jobs`` processes as well)."""
    t0 = time.perf_counter()
    seeds = 1 if quick else seeds
    results, where = _run(which, study.plan_runs(seeds, episodes), out_dir, quick, jobs,
                          ray_address, log)  # fmt: skip
    return _write_aside(
        out_dir,
        lambda tmp: study.write_report(
            results,
            tmp,
            started=t0,
            command=_command(which, quick, ray_address, seeds, default_seeds),
            where=where,
            quick=quick,
            log=log,
            jobs=jobs or os.cpu_count() or 1,
        ),
        log,
    )


def _run(
    which: str,
    specs: list,
    out_dir: Path,
    quick: bool,
    jobs: int | None,
    ray_address: str | None,
    log: Callable[[str], None],
) -> tuple[list[dict], str]:
    """Every run of a study (its runs in ``runs/<which>/``, or beside ``out_dir`` in quick
    mode), each result with its spec; and where they ran, in words."""
    runs_dir = out_dir.parent / f"{out_dir.name}-runs" if quick else paths.RUNS_DIR / which
    jobs = jobs or os.cpu_count() or 1
    where = f"on Ray at {ray_address}" if ray_address else f"{jobs} local processes at a time"
    log(f"lhd experiment {which}: {len(specs)} runs ({'quick' if quick else 'full'}), {where}")
    log(f"  runs: {runs_dir}")
    results = run_all(specs, runs_dir, jobs, ray_address, log)
    for spec, result in zip(specs, results, strict=True):
        result["spec"] = spec
    return results, where


def _write_aside(out_dir: Path, write: Callable[[Path], Path], log: Callable[[str], None]) -> Path:
    """Write a report into a copy of ``out_dir`` and move the files it wrote into place, each
    with ``os.replace`` (nothing half-written); returns the report's path there. The other
    files of ``out_dir`` are left as they are: a report takes minutes (the greedy drives), and
    a file edited meanwhile keeps the edit."""
    tmp = out_dir.with_name(f".{out_dir.name}.tmp")
    if tmp.exists():
        shutil.rmtree(tmp)
    if out_dir.exists():
        shutil.copytree(out_dir, tmp)  # copies the times too: what the report writes is newer
    else:
        tmp.mkdir(parents=True)
    copied = {p: p.stat().st_mtime_ns for p in tmp.rglob("*") if p.is_file()}
    report = write(tmp)
    written = [p for p in tmp.rglob("*") if p.is_file() and copied.get(p) != p.stat().st_mtime_ns]
    for p in written:
        target = out_dir / p.relative_to(tmp)
        target.parent.mkdir(parents=True, exist_ok=True)
        os.replace(p, target)
    shutil.rmtree(tmp)
    log(f"written: {out_dir / report.name}")
    return out_dir / report.name


def _command(which: str, quick: bool, ray: str | None, seeds: int, default: int = 5) -> str:
    cmd = f"tools/run lhd experiment {which}"
    if quick:
        cmd += " --quick"
    if seeds != default and not quick:
        cmd += f" --seeds {seeds}"
    if ray:
        cmd += f" --ray {ray}"
    return cmd
