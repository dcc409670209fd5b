"""lhd_mujoco: a MuJoCo simulator and DQN / TCB-DQN trainer for underground LHD loaders."""

from __future__ import annotations

__version__ = "0.1.0"
