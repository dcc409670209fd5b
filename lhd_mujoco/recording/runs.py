"""The files of a training run (``runs/<name>/``) and how they are written so that a run killed at
any moment (SIGKILL included) can be read and resumed.

- ``config.json``: the resolved experiment (written atomically).
- ``episodes.csv``: one row per episode, appended a whole line at a time; a torn last line (no
  newline) is ignored by the readers.
- ``episodes.jsonl.gz``: every episode's step log, **one gzip member per episode** (still one
  valid gzip file: ``zcat`` and :func:`gzip.open` read it). Each member has its own CRC-32 and
  length, so a torn tail is told from a damaged member; readers keep the members before either.
- ``checkpoints/episode_NNNNN.pt``: written atomically (temporary file, fsync, rename) with a
  sidecar ``episode_NNNNN.json`` holding its size and SHA-256, written after it. The CSV and the
  log are fsynced before a checkpoint is written, so a checkpoint never runs ahead of them.
- ``training.rrd`` and, per resumption, ``training_from_NNNNN.rrd``: the rerun recording in parts
  (see :mod:`lhd_mujoco.recording.rerun_stream`); :meth:`Run.recording_parts` lists them.
- ``.lock``: held with ``fcntl.flock`` by the trainer (its pid inside), so two trainers cannot
  write one run folder.

Resuming (:func:`resume_point`) takes the newest checkpoint that verifies and that the CSV and the
log cover, reports every one it passes over in one line, and cuts the CSV and the log back to it.

This module does not import torch or the trainer (replay and evaluation need only the readers);
the checkpoint functions import torch lazily, or take ``save`` / ``load`` functions.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import gzip
import hashlib
import io
import json
import logging
import os
import signal
import zipfile
import zlib
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from lhd_mujoco.config import ExperimentCfg, from_dict
from lhd_mujoco.recording.episode import EpisodeLog
from lhd_mujoco.util.atomic import atomic_write_bytes, atomic_write_json, fsync_dir

log = logging.getLogger(__name__)

CSV_FIELDS = [
    "episode",
    "return",
    "agent_return",
    "length",
    "agent_steps",
    "follower_steps",
    "success",
    "crash",
    "mid_reached",
    "final_distance",
    "progress",
    "sim_time",
    "epsilon",
    "loss",
    "q_mean",
    "wall_time",
]

#: Test hook: ``"<point>:<episode>"`` makes the process SIGKILL itself at that point (``csv``,
#: ``log`` and ``checkpoint`` half-way through writing that episode's record; ``sidecar`` between
#: a checkpoint and its checksum; ``after_checkpoint`` once the checkpoint is complete).
KILL_ENV = "LHD_TEST_KILL_AT"


class RunLockedError(RuntimeError):
    """Another process holds the run folder."""


class DamagedFileError(ValueError):
    """A checkpoint or log that fails its checksum or size check."""


def _kill_point(point: str, episode: int) -> bool:
    return os.environ.get(KILL_ENV) == f"{point}:{episode}"


def _die(f=None) -> None:
    if f is not None:
        f.flush()
    os.kill(os.getpid(), signal.SIGKILL)


# --- the episode CSV -------------------------------------------------------------------------
def csv_header() -> str:
    buf = io.StringIO()
    csv.DictWriter(buf, CSV_FIELDS).writeheader()
    return buf.getvalue()


def append_row(f, row: dict[str, Any]) -> None:
    """Append one row to the open (text, ``newline=""``) CSV as one write, and flush it."""
    buf = io.StringIO()
    csv.DictWriter(buf, CSV_FIELDS).writerow(row)
    line = buf.getvalue()
    if _kill_point("csv", int(row["episode"])):
        f.write(line[: len(line) // 2])
        _die(f)
    f.write(line)
    f.flush()


@dataclasses.dataclass
class RowScan:
    lines: list[str]
    """The header and the good rows, as written (line ends included)."""
    rows: list[dict[str, Any]]
    problem: str | None = None


def scan_rows(path: Path) -> RowScan:
    """The CSV's good rows: complete lines with every field, up to the first that is not."""
    if not path.is_file():
        return RowScan([], [])
    with path.open(newline="") as f:
        text = f.read()
    lines = text.splitlines(keepends=True)
    problem = None
    if lines and not lines[-1].endswith("\n"):
        lines.pop()
        problem = "a torn last line"
    if not lines:
        return RowScan([], [], problem)
    header = next(csv.reader([lines[0]]))
    if header != CSV_FIELDS:
        return RowScan([], [], f"an unexpected header {header}")
    good, rows = [lines[0]], []
    for i, line in enumerate(lines[1:], start=2):
        values = next(csv.reader([line]), [])
        if len(values) != len(CSV_FIELDS):
            problem = f"line {i} has {len(values)} of {len(CSV_FIELDS)} fields"
            break
        if not values[0].isdigit():
            problem = f"line {i} has no episode number ({values[0][:20]!r})"
            break
        good.append(line)
        rows.append(dict(zip(CSV_FIELDS, values, strict=True)))
    return RowScan(good, rows, problem)


# --- the episode logs ------------------------------------------------------------------------
def append_episode_log(f, data: dict[str, Any]) -> None:
    """Append one episode's log (its JSON) to the open binary file as one gzip member."""
    member = gzip.compress((json.dumps(data) + "\n").encode(), mtime=0)
    if _kill_point("log", int(data["episode"])):
        f.write(member[: len(member) // 2])
        _die(f)
    f.write(member)
    f.flush()


@dataclasses.dataclass
class LogScan:
    members: list[tuple[int, list[dict[str, Any]]]]
    """(end offset in the file, the episodes' JSON) of each good member."""
    problem: str | None = None

    @property
    def episodes(self) -> list[dict[str, Any]]:
        return [e for _, member in self.members for e in member]


def scan_logs(path: Path, block: int = 1 << 16) -> LogScan:
    """The good gzip members of an episode log, up to a torn or damaged one."""
    out = LogScan([])
    if not path.is_file():
        return out
    with path.open("rb") as f:
        pending = b""  # compressed bytes read but not yet fed
        consumed = 0  # file offset of the start of ``pending``
        while True:
            d = zlib.decompressobj(wbits=31)
            start, parts = consumed, []
            while not d.eof:
                if not pending:
                    pending = f.read(block)
                    if not pending:
                        break
                try:
                    parts.append(d.decompress(pending))
                except zlib.error as e:
                    out.problem = f"member at byte {start} is damaged ({e})"
                    return out
                used = len(pending) - len(d.unused_data)
                consumed += used
                pending = d.unused_data
            if not d.eof:
                if consumed > start or pending:
                    out.problem = f"a torn last member at byte {start}"
                return out
            try:
                text = b"".join(parts).decode()
                member = [json.loads(line) for line in text.splitlines() if line.strip()]
            except (UnicodeDecodeError, json.JSONDecodeError) as e:
                out.problem = f"member at byte {start} is not JSON lines ({e})"
                return out
            out.members.append((consumed, member))
            if not pending:
                pending = f.read(block)
                if not pending:
                    return out


# --- checkpoints -----------------------------------------------------------------------------
def _sidecar(path: Path) -> Path:
    return path.with_suffix(".json")


def save_checkpoint(
    path: Path, state: dict[str, Any], save: Callable[[Any, Any], None] | None = None
) -> None:
    """Write ``state`` atomically and then its checksum (``save`` defaults to torch.save)."""
    if save is None:
        import torch  # lazily: the run-folder readers do not need torch

        save = torch.save
    buf = io.BytesIO()
    save(state, buf)
    data = buf.getvalue()
    episode = int(state["episode"])
    if _kill_point("checkpoint", episode):
        tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp{path.suffix}")
        with tmp.open("wb") as f:
            f.write(data[: len(data) // 2])
            _die(f)
    atomic_write_bytes(path, data)
    if _kill_point("sidecar", episode):
        _die()
    digest = {"episode": episode, "bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}
    atomic_write_json(_sidecar(path), digest)
    if _kill_point("after_checkpoint", episode):
        _die()


def load_checkpoint(path: Path, load: Callable[[Any], Any] | None = None) -> dict[str, Any]:
    """A checkpoint's state, after checking its size and checksum (raises DamagedFileError)."""
    if load is None:
        import torch  # lazily, as in save_checkpoint

        def load(f):
            return torch.load(f, weights_only=True)

    data = path.read_bytes()
    side = _sidecar(path)
    if side.is_file():
        try:
            digest = json.loads(side.read_text())
            size, sha = int(digest["bytes"]), str(digest["sha256"])
        except (ValueError, KeyError, TypeError) as e:
            raise DamagedFileError(f"unreadable checksum file {side.name} ({e})") from None
        if len(data) != size:
            raise DamagedFileError(f"{len(data)} bytes, {size} were written")
        if hashlib.sha256(data).hexdigest() != sha:
            raise DamagedFileError("checksum mismatch")
    elif data[:4] == b"PK\x03\x04":
        # no sidecar (killed between the two renames, or a run from before checksums): the file
        # was still written atomically, and torch's zip format has a CRC-32 per record (that
        # torch.load itself does not check)
        try:
            bad = zipfile.ZipFile(io.BytesIO(data)).testzip()
        except (zipfile.BadZipFile, OSError, ValueError) as e:
            raise DamagedFileError(f"not a readable zip archive ({e})") from None
        if bad is not None:
            raise DamagedFileError(f"CRC mismatch in {bad} (no checksum file)")
    try:
        state = load(io.BytesIO(data))
    except Exception as e:  # torch's unpickling and zip errors have no common public type
        raise DamagedFileError(f"does not load ({type(e).__name__}: {e})") from None
    if not isinstance(state, dict) or "episode" not in state:
        raise DamagedFileError("not a training checkpoint")
    return state


# --- the run folder --------------------------------------------------------------------------
class Run:
    """The files of one training run."""

    def __init__(self, root: Path) -> None:
        self.root = Path(root)
        self.config = self.root / "config.json"
        self.csv = self.root / "episodes.csv"
        self.logs = self.root / "episodes.jsonl.gz"
        self.checkpoints = self.root / "checkpoints"
        self.policy = self.root / "policy.pt"
        self.onnx = self.root / "policy.onnx"
        self.curve = self.root / "curve.png"
        self.recording = self.root / "training.rrd"
        self.tb = self.root / "tb"
        self.lockfile = self.root / ".lock"

    def experiment(self) -> ExperimentCfg:
        if not self.config.is_file():
            raise FileNotFoundError(f"{self.root}: not a training run (no config.json)")
        tree = json.loads(self.config.read_text())
        if isinstance(tree, dict):
            tree.setdefault("workers", 1)  # a run from before parallel training: one process
        return from_dict(ExperimentCfg, tree, where=str(self.config))

    def checkpoint_path(self, episode: int) -> Path:
        return self.checkpoints / f"episode_{episode:05d}.pt"

    def checkpoint_files(self) -> list[Path]:
        return sorted(self.checkpoints.glob("episode_*.pt"))

    def latest_checkpoint(self) -> Path | None:
        found = self.checkpoint_files()
        return found[-1] if found else None

    def rows(self) -> list[dict[str, Any]]:
        scan = scan_rows(self.csv)
        if scan.problem and "torn" not in scan.problem:
            log.warning(
                "%s: %s; reading the %d rows before it", self.csv, scan.problem, len(scan.rows)
            )
        return scan.rows

    def episode_logs(self) -> list[EpisodeLog]:
        scan = scan_logs(self.logs)
        if scan.problem and "torn" not in scan.problem:
            log.warning(
                "%s: %s; reading the %d episodes before it",
                self.logs,
                scan.problem,
                len(scan.episodes),
            )
        return [EpisodeLog.from_json(e) for e in scan.episodes]

    def episode_log(self, episode: int) -> EpisodeLog:
        for entry in self.episode_logs():
            if entry.episode == episode:
                return entry
        raise KeyError(f"{self.logs}: no episode {episode}")

    def recording_part(self, start: int) -> Path:
        """The recording of the episodes from ``start`` on (the first part: ``training.rrd``)."""
        return self.recording if start == 0 else self.root / f"training_from_{start:05d}.rrd"

    def recording_parts(self) -> list[Path]:
        """Every part of the training recording, in order."""
        parts = sorted(self.root.glob("training_from_*.rrd"))
        return ([self.recording] if self.recording.is_file() else []) + parts

    @contextlib.contextmanager
    def lock(self) -> Iterator[None]:
        """Hold the run folder (``.lock`` with this pid, ``fcntl.flock``; the kernel releases it
        when the process dies, however it dies)."""
        import fcntl

        self.root.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.lockfile, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            pid = os.read(fd, 64).decode(errors="replace").strip() or "?"
            os.close(fd)
            raise RunLockedError(
                f"{self.root}: another trainer (pid {pid}) is writing this run"
            ) from None
        try:
            os.ftruncate(fd, 0)
            os.write(fd, f"{os.getpid()}\n".encode())
            yield
        finally:
            os.close(fd)

    def clear(self) -> None:
        """Remove everything in the folder but the lock (``--force``; hold the lock)."""
        import shutil

        for p in self.root.iterdir():
            if p == self.lockfile:
                continue
            if p.is_dir() and not p.is_symlink():
                shutil.rmtree(p)
            else:
                p.unlink()


def _reject(path: Path, why: str) -> None:
    """Set a checkpoint aside (``*.pt.rejected``) so that no later resume picks it up."""
    log.warning("%s: %s; using the previous checkpoint", path, why)
    for p in (path, _sidecar(path)):
        if p.exists():
            os.replace(p, p.with_name(p.name + ".rejected"))


def resume_point(
    run: Run, load: Callable[[Any], Any] | None = None
) -> tuple[dict[str, Any] | None, int]:
    """The state to continue from and its next episode, after cutting the CSV and the log back
    to it: the newest checkpoint that verifies and that both cover, else a fresh start."""
    for folder in (run.root, run.checkpoints):  # temporary files of writes a kill cut short
        for tmp in folder.glob(".*.tmp*"):
            tmp.unlink()
    rows = scan_rows(run.csv)
    logs = scan_logs(run.logs)
    for problem, path in ((rows.problem, run.csv), (logs.problem, run.logs)):
        if problem and "torn" not in problem:
            log.warning("%s: %s; keeping what comes before it", path, problem)
    row_eps = [int(float(r["episode"])) for r in rows.rows]
    log_eps = [int(e["episode"]) for e in logs.episodes]
    for ckpt in reversed(run.checkpoint_files()):
        try:
            state = load_checkpoint(ckpt, load)
        except (DamagedFileError, OSError) as e:
            _reject(ckpt, f"damaged checkpoint ({e})")
            continue
        ep = int(state["episode"])
        need = list(range(ep + 1))
        if row_eps[: ep + 1] != need:
            _reject(
                ckpt, f"{run.csv.name} has {len(rows.rows)} good rows, episode {ep} needs {ep + 1}"
            )
            continue
        if log_eps[: ep + 1] != need:
            _reject(
                ckpt,
                f"{run.logs.name} has {len(log_eps)} good episodes, episode {ep} needs {ep + 1}",
            )
            continue
        truncate(run, ep, rows, logs)
        return state, ep + 1
    truncate(run, -1, rows, logs)
    return None, 0


def truncate(
    run: Run, last_episode: int, rows: RowScan | None = None, logs: LogScan | None = None
) -> None:
    """Cut the CSV and the episode log back to the episodes up to ``last_episode``."""
    rows = rows or scan_rows(run.csv)
    keep = [
        line
        for line, r in zip(rows.lines[1:], rows.rows, strict=True)
        if int(float(r["episode"])) <= last_episode
    ]
    text = "".join([csv_header(), *keep]) if last_episode >= 0 else ""
    if not run.csv.is_file() or run.csv.read_bytes() != text.encode():
        atomic_write_bytes(run.csv, text.encode())
    logs = logs or scan_logs(run.logs)
    end, clean = 0, True
    for offset, member in logs.members:
        eps = [int(e["episode"]) for e in member]
        if all(e <= last_episode for e in eps):
            end = offset
            continue
        clean = not any(e <= last_episode for e in eps)
        break
    if clean:  # whole members: cut the file there (what this trainer writes)
        if run.logs.is_file() and run.logs.stat().st_size != end:
            with run.logs.open("rb+") as f:
                f.truncate(end)
                os.fsync(f.fileno())
    else:  # a member holding several episodes (runs written before one member per episode)
        buf = io.BytesIO()
        for e in logs.episodes:
            if int(e["episode"]) <= last_episode:
                append_episode_log(buf, e)
        atomic_write_bytes(run.logs, buf.getvalue())
    fsync_dir(run.root)
