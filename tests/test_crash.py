"""Runs that survive being killed: a real ``lhd train`` process SIGKILLed at several points
(half-way through a CSV row, an episode log, a checkpoint, between a checkpoint and its
checksum, and at a moment picked by the clock), then a damaged checkpoint, resumes to exactly the
files of an uninterrupted run; the recording's parts are readable and together hold every
decision; torn or damaged logs are told apart; a second trainer on a run folder is refused."""

from __future__ import annotations

import gzip
import io
import json
import logging
import os
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import pytest
import torch

from lhd_mujoco.cli.main import main as lhd
from lhd_mujoco.learning.experiment import load_experiment
from lhd_mujoco.learning.train import load_policy, train
from lhd_mujoco.recording.runs import (
    KILL_ENV,
    Run,
    append_episode_log,
    scan_logs,
    scan_rows,
)

TINY = ["episodes=8", "checkpoint_every=2", "dqn.learn_start=8", "dqn.batch_size=8", "workers=1"]
REPO = Path(__file__).resolve().parents[1]


def strip_time(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k != "wall_time"} for r in rows]


def lhd_process(args: list[str], kill_at: str | None = None) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(REPO), "MUJOCO_GL": "egl"}
    env.pop(KILL_ENV, None)
    if kill_at:
        env[KILL_ENV] = kill_at
    return subprocess.Popen(
        [sys.executable, "-m", "lhd_mujoco.cli.main", "train", *args],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )


def rewards_by_decision(path: Path) -> dict[int, float]:
    import rerun.chunk as rc

    out: dict[int, float] = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "no footer": the killed parts
        for chunk in rc.RrdReader(str(path)).stream():
            if chunk.entity_path != "/plots/reward":
                continue
            batch = chunk.to_record_batch()
            for d, v in zip(
                batch.column("decision").to_pylist(),
                batch.column("Scalars:scalars").to_pylist(),
                strict=True,
            ):
                out[int(d)] = float(v[0])
    return out


def _inside_largest_record(data: bytes) -> int:
    """A byte in the middle of the data of a checkpoint's largest zip record: damage there is
    damage to the state (the middle of the file may fall on alignment padding, which no CRC
    covers and which does not change what loads)."""
    import zipfile

    info = max(zipfile.ZipFile(io.BytesIO(data)).infolist(), key=lambda i: i.compress_size)
    off = info.header_offset
    start = off + 30 + int.from_bytes(data[off + 26 : off + 28], "little")
    start += int.from_bytes(data[off + 28 : off + 30], "little")
    return start + info.compress_size // 2


def same(a, b) -> bool:
    """Deep equality of checkpoint states (tensors, replay memory, RNG states, optimizer)."""
    if isinstance(a, torch.Tensor):
        return isinstance(b, torch.Tensor) and a.dtype == b.dtype and torch.equal(a, b)
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b, strict=True))
    return a == b


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Run:
    cfg = load_experiment("tcb_dqn_procedural", TINY)
    return train(cfg, tmp_path_factory.mktemp("ref") / "run", progress=False)


def test_killed_at_every_point_resumes_identically(reference: Run, tmp_path, caplog) -> None:
    root = tmp_path / "killed"
    run = Run(root)
    # checkpoints after episodes 1, 3, 5, 7; each kill leaves the run at a different stage
    chain = [
        (["--config", "tcb_dqn_procedural", *TINY, "--out", str(root)], "csv:2"),
        (["--resume", str(root)], "log:3"),  # resumes after 1
        (["--resume", str(root)], "checkpoint:3"),  # after 1 again, dies mid-checkpoint
        (["--resume", str(root)], "sidecar:5"),  # after 1, writes 3, dies before 5's checksum
    ]
    for args, point in chain:
        p = lhd_process(args, point)
        _, err = p.communicate(timeout=120)
        assert p.returncode == -signal.SIGKILL, (point, err[-2000:])
        assert run.rows(), point  # readable after every kill
    # a kill at a moment the clock picks: as soon as episode 6 is in the CSV
    p = lhd_process(["--resume", str(root)])
    t0 = time.monotonic()
    while p.poll() is None and time.monotonic() - t0 < 120:
        if len(run.rows()) >= 7:
            p.send_signal(signal.SIGKILL)
            break
        time.sleep(0.01)
    p.communicate(timeout=120)
    parts = run.recording_parts()
    assert len(parts) >= 3 and all(rewards_by_decision(part) for part in parts)
    # then the newest checkpoint is damaged on disk: reported, and the previous one is used
    newest = run.latest_checkpoint()
    data = bytearray(newest.read_bytes())
    data[_inside_largest_record(bytes(data))] ^= 0xFF
    newest.write_bytes(bytes(data))
    with caplog.at_level(logging.WARNING, logger="lhd_mujoco.recording.runs"):
        assert lhd(["train", "--resume", str(root), "--rerun", "file"]) == 0
    damaged = [r.getMessage() for r in caplog.records if "damaged" in r.getMessage()]
    assert len(damaged) == 1 and newest.name in damaged[0] and "\n" not in damaged[0]

    assert strip_time(run.rows()) == strip_time(reference.rows())
    assert run.logs.read_bytes() == reference.logs.read_bytes()  # byte for byte
    assert [p.name for p in run.checkpoint_files()] == [
        p.name for p in reference.checkpoint_files()
    ]
    assert not list(run.checkpoints.glob(".*tmp*"))  # the torn checkpoint's temporary file
    for mine, theirs in zip(run.checkpoint_files(), reference.checkpoint_files(), strict=True):
        # the same state (pickle's memo makes the bytes differ where strings were shared)
        assert same(*(torch.load(p, weights_only=True) for p in (mine, theirs))), mine.name
    a, _ = load_policy(reference.policy)
    b, _ = load_policy(run.policy)
    for pa, pb in zip(a.state_dict().values(), b.state_dict().values(), strict=True):
        assert torch.equal(pa, pb)
    # the parts together hold every decision of the uninterrupted recording, on one timeline
    merged: dict[int, float] = {}
    for part in run.recording_parts():
        for d, v in rewards_by_decision(part).items():
            assert merged.setdefault(d, v) == v  # where parts overlap they agree
    assert merged == rewards_by_decision(reference.recording)


def test_logs_and_rows_tolerate_a_torn_tail_and_detect_damage(tmp_path) -> None:
    path = tmp_path / "episodes.jsonl.gz"
    with path.open("wb") as f:
        for ep in range(3):
            append_episode_log(f, {"episode": ep, "steps": [ep] * 50})
    with gzip.open(path, "rt") as f:  # still one ordinary gzip file
        assert [json.loads(line)["episode"] for line in f] == [0, 1, 2]
    whole = path.read_bytes()
    scan = scan_logs(path, block=7)  # members straddle read blocks
    assert [e["episode"] for e in scan.episodes] == [0, 1, 2] and scan.problem is None
    ends = [end for end, _ in scan.members]
    path.write_bytes(whole[: ends[1] + 5])  # killed while writing episode 2
    scan = scan_logs(path)
    assert [e["episode"] for e in scan.episodes] == [0, 1] and "torn" in scan.problem
    bad = bytearray(whole)
    bad[ends[0] + 12] ^= 0xFF  # a flipped bit inside episode 1
    path.write_bytes(bytes(bad))
    scan = scan_logs(path)
    assert [e["episode"] for e in scan.episodes] == [0] and "damaged" in scan.problem

    csv_path = tmp_path / "episodes.csv"
    from lhd_mujoco.recording.runs import CSV_FIELDS, csv_header

    line = ",".join(["1"] * len(CSV_FIELDS)) + "\r\n"
    csv_path.write_text(csv_header() + line + line[:7], newline="")
    scan = scan_rows(csv_path)
    assert len(scan.rows) == 1 and "torn" in scan.problem


def test_a_second_trainer_and_an_unwritable_folder_are_refused(tmp_path, capsys) -> None:
    root = tmp_path / "busy"
    with Run(root).lock():
        code = lhd(["train", "--config", "tcb_dqn_procedural", "episodes=1", "--out", str(root)])
        assert code == 2
        err = capsys.readouterr().err
        assert f"pid {os.getpid()}" in err and err.count("\n") == 1
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    assert lhd(["train", "--config", "tcb_dqn_procedural", "--out", str(blocker / "run")]) == 2
    err = capsys.readouterr().err
    assert "cannot write the run folder" in err and err.count("\n") == 1
    full = tmp_path / "full"
    full.mkdir()
    (full / "episodes.csv").symlink_to("/dev/full")  # every write: no space left on device
    code = lhd(
        [
            "train",
            "--config",
            "tcb_dqn_procedural",
            "episodes=1",
            "--out",
            str(full),
            "--rerun",
            "none",
        ]
    )
    err = capsys.readouterr().err
    assert code == 2 and "No space left on device" in err and err.count("\n") == 1
