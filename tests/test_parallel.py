"""Training on every core: rounds of episodes in worker processes feed one learner. One worker is
the online loop of the paper (the learner acts and learns in one process); two workers are
deterministic for a seed, resume identically after a SIGKILL, and record every step; a sweep on
a local Ray cluster gives the results of local processes."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from lhd_mujoco.envs.make import inner, make_env
from lhd_mujoco.learning.dqn import DQNAgent
from lhd_mujoco.learning.experiment import load_experiment
from lhd_mujoco.learning.train import episode_seed, load_policy, run_episode, train
from lhd_mujoco.learning.workers import resolve_workers
from lhd_mujoco.recording.runs import CSV_FIELDS, KILL_ENV, Run

QUICK = ["episodes=6", "checkpoint_every=2", "dqn.learn_start=8", "dqn.batch_size=8"]
REPO = Path(__file__).resolve().parents[1]


def strip_time(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k != "wall_time"} for r in rows]


def same_policy(a: Run, b: Run) -> bool:
    qa, _ = load_policy(a.policy)
    qb, _ = load_policy(b.policy)
    return all(
        torch.equal(x, y)
        for x, y in zip(qa.state_dict().values(), qb.state_dict().values(), strict=True)
    )


@pytest.fixture(scope="module")
def two_workers(tmp_path_factory) -> Run:
    cfg = load_experiment("tcb_dqn_procedural", [*QUICK, "workers=2"])
    return train(cfg, tmp_path_factory.mktemp("w2") / "run", progress=False)


def test_one_worker_is_the_online_loop(tmp_path) -> None:
    """workers = 1: every episode acted and learned from in the learner's process, exactly the
    loop of :func:`run_episode` on one agent (what training was before there were workers)."""
    cfg = load_experiment("tcb_dqn_procedural", [*QUICK, "episodes=4", "workers=1"])
    run = train(cfg, tmp_path / "w1", progress=False, record="none")
    torch.set_num_threads(1)
    env = make_env(cfg.env, cfg.algorithm)
    agent = DQNAgent(
        env.observation_space.shape[0],
        env.action_space.n,
        cfg.dqn,
        cfg.seed,
        inner(env).observation_scale(),
    )
    rows = [run_episode(env, agent, cfg, ep, episode_seed(cfg, ep)).row for ep in range(4)]
    expected = [{k: str(r[k]) for k in CSV_FIELDS if k != "wall_time"} for r in rows]
    assert strip_time(run.rows()) == expected
    assert run.experiment().workers == 1
    # a run folder from before the setting existed trained in one process, and resumes so
    tree = json.loads(run.config.read_text())
    del tree["workers"]
    run.config.write_text(json.dumps(tree))
    assert run.experiment().workers == 1


def test_every_core_is_the_default_and_is_saved(tmp_path) -> None:
    assert resolve_workers(0) == len(os.sched_getaffinity(0))
    assert resolve_workers(3) == 3
    with pytest.raises(ValueError):
        resolve_workers(-1)
    assert load_experiment("tcb_dqn_procedural").workers == 0


def test_two_workers_are_deterministic(two_workers: Run, tmp_path) -> None:
    run = two_workers
    rows = run.rows()
    assert [int(r["episode"]) for r in rows] == list(range(6))
    assert run.experiment().workers == 2
    for r in rows:
        assert int(r["length"]) == int(r["agent_steps"]) + int(r["follower_steps"])
    # checkpoints at the ends of rounds: (0, 1), (2, 3), (4, 5)
    assert [p.name for p in run.checkpoint_files()] == [
        "episode_00001.pt",
        "episode_00003.pt",
        "episode_00005.pt",
    ]
    again = train(run.experiment(), tmp_path / "again", progress=False, record="none")
    assert strip_time(again.rows()) == strip_time(rows)
    assert again.logs.read_bytes() == run.logs.read_bytes()
    assert same_policy(again, run)
    # the learner learned: epsilon decays with the decisions the workers made
    decisions = sum(int(r["agent_steps"]) for r in rows)
    assert run.experiment().dqn.epsilon_decay > 0 and float(rows[-1]["epsilon"]) < 1.0
    assert decisions > 0


def test_two_workers_record_every_step(two_workers: Run) -> None:
    import rerun.chunk as rc

    rewards = []
    for chunk in rc.RrdReader(str(two_workers.recording)).stream():
        if chunk.entity_path == "/plots/reward":
            batch = chunk.to_record_batch()
            rewards += list(
                zip(
                    batch.column("decision").to_pylist(),
                    [v[0] for v in batch.column("Scalars:scalars").to_pylist()],
                    strict=True,
                )
            )
    steps = [s for log in two_workers.episode_logs() for s in log.steps]
    assert len(rewards) == len(steps) > 0
    rewards.sort()
    assert [round(r, 5) for _, r in rewards] == [round(s.reward, 5) for s in steps]


def test_two_workers_killed_resume_identically(two_workers: Run, tmp_path) -> None:
    """``lhd train`` with two workers SIGKILLed half-way through episode 3's row (its workers
    follow it), then resumed: the files of the uninterrupted run."""
    root = tmp_path / "killed"
    env = {**os.environ, "PYTHONPATH": str(REPO), "MUJOCO_GL": "egl", KILL_ENV: "csv:3"}
    args = ["--config", "tcb_dqn_procedural", *QUICK, "--workers", "2", "--out", str(root)]
    p = subprocess.run(
        [sys.executable, "-m", "lhd_mujoco.cli.main", "train", *args],
        env=env,
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert p.returncode == -signal.SIGKILL, p.stderr[-2000:]
    assert not _orphans("csv:3")  # the workers saw their learner go and ended too
    run = Run(root)
    assert [p.name for p in run.checkpoint_files()] == ["episode_00001.pt"]
    from lhd_mujoco.cli.main import main as lhd

    assert lhd(["train", "--resume", str(root), "--workers", "3"]) == 2  # its count is fixed
    assert lhd(["train", "--resume", str(root)]) == 0
    assert strip_time(run.rows()) == strip_time(two_workers.rows())
    assert run.logs.read_bytes() == two_workers.logs.read_bytes()
    assert same_policy(run, two_workers)
    assert (root / "training_from_00002.rrd").is_file()


def _orphans(kill_at: str, wait: float = 10.0) -> list[int]:
    """Processes still alive (after up to ``wait`` s) that were started with ``kill_at``."""
    import time

    import psutil

    t0 = time.monotonic()
    while True:
        alive = []
        for proc in psutil.process_iter():
            try:
                if proc.environ().get(KILL_ENV) == kill_at:
                    alive.append(proc.pid)
            except (psutil.Error, OSError):
                continue
        if not alive or time.monotonic() - t0 > wait:
            return alive
        time.sleep(0.2)


def test_a_sweep_on_a_local_ray_cluster_matches_local_processes(tmp_path, monkeypatch) -> None:
    """``lhd experiment paper --ray``'s path on a two-CPU local cluster gives the runs of the
    in-process scheduler (which test_paper shows equal to local worker processes, ``--jobs``)."""
    ray = pytest.importorskip("ray")  # in the test extra: skipped only where it is not installed
    from lhd_mujoco.studies.paper import RunSpec, run_all

    specs = [
        RunSpec("ray", "a", "tcb_dqn_procedural", ("episodes=2",), 0),
        RunSpec("ray", "b", "tcb_dqn_procedural", ("episodes=2", "dqn.hidden=5"), 1),
    ]
    quiet = lambda *_: None  # noqa: E731
    run_all(specs, tmp_path / "local", jobs=1, ray_address=None, log=quiet)
    path = os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])
    monkeypatch.setenv("PYTHONPATH", path)  # the cluster's workers import this checkout
    # Ray's own memory monitor kills tasks when the whole machine runs low, whoever uses the
    # memory (seen on a shared machine); this test is about results, not that policy
    monkeypatch.setenv("RAY_memory_monitor_refresh_ms", "0")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        out = run_all(specs, tmp_path / "ray", jobs=1, ray_address="local", log=quiet)
    finally:
        ray.shutdown()
    assert [r["name"] for r in out] == [s.name for s in specs]
    for spec in specs:
        mine, theirs = (Run(tmp_path / d / spec.name) for d in ("ray", "local"))
        assert len(mine.rows()) == 2
        assert strip_time(mine.rows()) == strip_time(theirs.rows())
        assert mine.logs.read_bytes() == theirs.logs.read_bytes()


def test_a_configuration_error_in_the_workers_is_one_line(tmp_path, capsys) -> None:
    from lhd_mujoco.cli.main import main as lhd

    args = ["train", "--config", "tcb_dqn_procedural", "env.scenario.tunnel='scan:nope.pcd'"]
    assert lhd([*args, "--workers", "2", "--out", str(tmp_path / "r"), "--rerun", "none"]) == 2
    err = capsys.readouterr().err
    assert "no such scan file" in err and err.count("\n") == 1
