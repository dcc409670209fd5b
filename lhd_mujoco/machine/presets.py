"""Named machine presets: the common LHD classes, each a full :class:`LhdCfg` and an MJCF file.

``lhd_14t`` is the default machine (``assets/lhd/lhd.xml``, hand written). The others are
generated from it by :func:`lhd_mujoco.machine.generate.preset_xml` into
``assets/lhd/presets/<name>.xml`` (``tools/gen_machines.py``): the frames scaled to the class's
published length, width and height, masses to its operating mass, wheels, tyres and the
articulation limit set from the preset.
``lhd_spec(PRESETS[name])`` loads that file unchanged. ``assets/lhd/README.md`` lists every
figure and its source; :data:`PUBLISHED` holds the outline each machine must match.
"""

from __future__ import annotations

import dataclasses

from lhd_mujoco.config import LhdCfg

#: The machine classes. Frame scales are relative to the 14-t ``lhd.xml``; they were solved so
#: that each machine's envelope (``lhd_mujoco.machine.envelope``) matches :data:`PUBLISHED`.
PRESETS: dict[str, LhdCfg] = {
    # 3-t class, Sandvik LH202 size (6.2 m x 1.5 m x 2.1 m, 8.8 t); wheelbase, tyres estimated.
    "lhd_3t": LhdCfg(
        preset="lhd_3t",
        front_axle_to_joint=1.05,
        rear_axle_to_joint=1.15,
        wheel_radius=0.53,
        tyre_width=0.28,
        track=1.22,
        operating_mass=8800.0,
        articulation_max=42.0,
        length_scale=0.574,
        width_scale=0.577,
        height_scale=1.0,
        ground_clearance=0.2,
    ),
    # 10-t class, Sandvik LH410 / Epiroc ST1030 size; 17.5R25 tyres.
    "lhd_10t": LhdCfg(
        preset="lhd_10t",
        front_axle_to_joint=1.6,
        rear_axle_to_joint=1.75,
        wheel_radius=0.675,
        tyre_width=0.445,
        track=1.85,
        operating_mass=26500.0,
        articulation_max=42.5,
        length_scale=0.89,
        width_scale=0.923,
        height_scale=1.1,
    ),
    # 14-t class, Sandvik LH514 / Epiroc ST14 size: the project's machine (lhd.xml).
    "lhd_14t": LhdCfg(),
    # 17-18-t class, Sandvik LH517i / Epiroc ST18 size; 29.5R25 tyres.
    "lhd_18t": LhdCfg(
        preset="lhd_18t",
        front_axle_to_joint=1.95,
        rear_axle_to_joint=2.1,
        wheel_radius=0.935,
        tyre_width=0.75,
        track=2.15,
        operating_mass=45000.0,
        articulation_max=42.5,
        length_scale=1.047,
        width_scale=1.115,
        height_scale=1.06,
    ),
}


@dataclasses.dataclass(frozen=True)
class Published:
    """A machine class's published outline (bucket in carry, over tyres and bucket) [m]."""

    length: float
    width: float
    height: float


#: The outline each preset's envelope must match within a few percent (see the README).
PUBLISHED: dict[str, Published] = {
    "lhd_3t": Published(length=6.2, width=1.5, height=2.1),
    "lhd_10t": Published(length=9.6, width=2.4, height=2.4),
    "lhd_14t": Published(length=10.8, width=2.6, height=2.46),
    "lhd_18t": Published(length=11.3, width=2.9, height=2.6),
}


def machine(name: str) -> LhdCfg:
    """The preset ``name``, with the known names in the error."""
    try:
        return PRESETS[name]
    except KeyError:
        raise ValueError(f"unknown machine {name!r}; machines are {sorted(PRESETS)}") from None
