"""What the tunnel import needs of the machine, derived from the machine's MJCF: the outline of
its frames about the hinge (:class:`~lhd_mujoco.tunnel.params.VehicleEnvelope`), so the
importer's clearance figures are those of the machine that is simulated."""

from __future__ import annotations

import dataclasses
import functools
import itertools

import mujoco
import numpy as np

from lhd_mujoco import names as C
from lhd_mujoco.config import LhdCfg
from lhd_mujoco.machine.lhd import lhd_spec
from lhd_mujoco.machine.presets import PRESETS
from lhd_mujoco.tunnel.params import ImportParams, VehicleEnvelope


def envelope(cfg: LhdCfg | None = None, name: str = "lhd") -> VehicleEnvelope:
    """The outline of the machine ``cfg`` (collision geoms, bucket in the carry pose) [m]."""
    return _envelope(cfg or LhdCfg(), name)


@functools.lru_cache(maxsize=16)
def _envelope(cfg: LhdCfg, name: str) -> VehicleEnvelope:
    model = lhd_spec(cfg).compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    root = model.body(C.REAR_FRAME).id
    hinge = data.xpos[root]
    tyres = {model.geom(n).id for n in C.TYRE_GEOMS}
    lo, hi, under = np.full(3, np.inf), np.full(3, -np.inf), np.inf
    for g in range(model.ngeom):
        if model.geom_contype[g] == 0 and model.geom_conaffinity[g] == 0:
            continue  # visual only
        centre, half = model.geom_aabb[g, :3], model.geom_aabb[g, 3:]
        rot = data.geom_xmat[g].reshape(3, 3)
        for signs in itertools.product((-1.0, 1.0), repeat=3):
            p = data.geom_xpos[g] + rot @ (centre + half * np.array(signs)) - hinge
            lo, hi = np.minimum(lo, p), np.maximum(hi, p)
            if g not in tyres:
                under = min(under, p[2])
    axle_height = cfg.wheel_radius  # the hinge stands at wheel-axle height above the floor
    return VehicleEnvelope(
        name=name,
        rear=round(float(-lo[0]), 3),
        front=round(float(hi[0]), 3),
        width=round(float(2 * max(-lo[1], hi[1])), 3),
        height=round(float(hi[2] + axle_height), 3),
        axle_front=cfg.front_axle_to_joint,
        axle_rear=cfg.rear_axle_to_joint,
        max_articulation=cfg.articulation_max,
        ground_clearance=round(float(under + axle_height), 3),
    )


def import_params(
    params: ImportParams | None = None, machines: dict[str, LhdCfg] | None = None
) -> ImportParams:
    """``params`` (default: the defaults) with the clearance checked for ``machines`` (default:
    every machine class of :data:`~lhd_mujoco.machine.presets.PRESETS`, named by preset, the
    default machine first: the clearance summary's top-level figures are the first machine's)."""
    params = params or ImportParams()
    default = LhdCfg().preset
    machines = machines or {default: PRESETS[default], **PRESETS}
    vehicles = tuple(envelope(cfg, name) for name, cfg in machines.items())
    return dataclasses.replace(
        params, quality=dataclasses.replace(params.quality, vehicles=vehicles)
    )
