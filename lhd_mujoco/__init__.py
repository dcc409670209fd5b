"""lhd_mujoco: a MuJoCo simulator and DQN / TCB-DQN trainer for underground LHD loaders.

Importing the package registers the gymnasium environment ``lhd_mujoco/LhdTunnel-v0``
(``gymnasium.make("lhd_mujoco/LhdTunnel-v0", config=...)``); wrap it in
:class:`lhd_mujoco.envs.tcb.TcbWrapper` for the paper's TCB hand-over, or make
``lhd_mujoco/LhdTunnelTcb-v0`` (:class:`lhd_mujoco.envs.tcb.TcbEnv`) directly.
"""

from __future__ import annotations

import gymnasium as _gym

__version__ = "0.1.0"

ENV_ID = "lhd_mujoco/LhdTunnel-v0"
TCB_ENV_ID = "lhd_mujoco/LhdTunnelTcb-v0"

if ENV_ID not in _gym.registry:
    _gym.register(id=ENV_ID, entry_point="lhd_mujoco.envs.tunnel_env:LhdTunnelEnv")
if TCB_ENV_ID not in _gym.registry:
    _gym.register(id=TCB_ENV_ID, entry_point="lhd_mujoco.envs.tcb:TcbEnv")
