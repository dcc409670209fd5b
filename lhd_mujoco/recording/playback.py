"""``lhd replay``: open a recording in the rerun viewer; find a run's recorded episode (the
MuJoCo viewer's exact re-simulation is in :mod:`lhd_mujoco.viewer`)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from lhd_mujoco.learning.train import Run
from lhd_mujoco.recording.episode import EpisodeLog


def check_recording(path: Path) -> int:
    """The number of chunks in a readable ``.rrd`` file (raises ValueError otherwise)."""
    import rerun.chunk as rc

    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such recording")
    try:
        return sum(1 for _ in rc.RrdReader(str(path)).stream())
    except Exception as e:  # the reader's errors are not a public type
        raise ValueError(f"{path}: not a readable rerun recording ({e})") from None


def open_in_rerun(path: Path) -> int:
    """Open ``path`` in the rerun viewer (the ``rerun`` executable shipped with rerun-sdk)."""
    check_recording(path)
    return subprocess.call([sys.executable, "-m", "rerun", str(path)])


def find_episode(run_dir: Path, episode: int, eval_episodes: bool = False) -> EpisodeLog:
    """A training episode's log (``episodes.jsonl.gz``) or an evaluation episode's."""
    if eval_episodes:
        return EpisodeLog.load(run_dir / "eval" / "episodes" / f"episode_{episode:05d}.json")
    return Run(run_dir).episode_log(episode)
