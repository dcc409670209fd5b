"""``lhd replay``: open a recording in the rerun viewer; find a run's recorded episode (the
MuJoCo viewer's exact re-simulation is in :mod:`lhd_mujoco.viewer`)."""

from __future__ import annotations

import subprocess
import sys
import warnings
from pathlib import Path

from lhd_mujoco.recording.episode import EpisodeLog
from lhd_mujoco.recording.runs import Run


def check_recording(path: Path) -> int:
    """The number of chunks in a readable ``.rrd`` file (raises ValueError otherwise). The file
    of a killed recorder (no footer) reads up to its last complete message."""
    import rerun.chunk as rc

    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such recording")
    try:
        with warnings.catch_warnings():  # "no footer": expected of a killed run's last part
            warnings.simplefilter("ignore")
            return sum(1 for _ in rc.RrdReader(str(path)).stream())
    except Exception as e:  # the reader's errors are not a public type
        raise ValueError(f"{path}: not a readable rerun recording ({e})") from None


def recording_files(target: Path) -> list[Path]:
    """The recording(s) ``target`` names: a ``.rrd`` file, or every part of a run's training
    recording (``training.rrd``, ``training_from_NNNNN.rrd``...), the unreadable ones left out
    with a one-line note."""
    if target.is_dir():
        parts = Run(target).recording_parts()
        if not parts:
            raise FileNotFoundError(f"{target}: no training recording (training*.rrd)")
    else:
        parts = [target]
    good = []
    for part in parts:
        try:
            check_recording(part)
        except ValueError as e:
            if len(parts) == 1:
                raise
            print(f"lhd replay: skipping {e}", file=sys.stderr)
            continue
        good.append(part)
    if not good:
        raise ValueError(f"{target}: none of its recordings is readable")
    return good


def open_in_rerun(target: Path) -> int:
    """Open a recording, or all parts of a run's, in the rerun viewer (the ``rerun`` executable
    shipped with rerun-sdk); the parts share one recording id, so they show as one."""
    files = recording_files(target)
    return subprocess.call([sys.executable, "-m", "rerun", *map(str, files)])


def find_episode(run_dir: Path, episode: int, eval_episodes: bool = False) -> EpisodeLog:
    """A training episode's log (``episodes.jsonl.gz``) or an evaluation episode's."""
    if eval_episodes:
        return EpisodeLog.load(run_dir / "eval" / "episodes" / f"episode_{episode:05d}.json")
    return Run(run_dir).episode_log(episode)
