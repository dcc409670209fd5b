"""Every parameter of the tunnel import, one frozen dataclass per step.

Defaults suit a handheld-LiDAR SLAM map of a mine drift (~5 m wide, ~5 m high, 5-15 cm point
spacing). A TOML preset (``configs/tunnels/*.toml``) holds only overrides, by section::

    [surface]
    voxel = 0.15

The resolved parameters are written into each tunnel's ``manifest.json`` and are part of its
cache key. All lengths are metres.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path
from typing import Any

from lhd_mujoco import config as _config
from lhd_mujoco.paths import CONFIGS_DIR
from lhd_mujoco.tunnel.errors import TunnelImportError

#: Scale factor to metres of each accepted ``--units`` value.
UNIT_SCALES: dict[str, float] = {"m": 1.0, "cm": 0.01, "mm": 0.001}
#: Column order that turns a scan with the named axis up into the world frame (z up); each
#: is a rotation (a cyclic permutation), so the scan is not mirrored.
UP_AXES: dict[str, tuple[int, int, int]] = {"x": (1, 2, 0), "y": (2, 0, 1), "z": (0, 1, 2)}
#: Where the named presets live (``--preset NAME`` reads ``configs/tunnels/NAME.toml``).
PRESETS_DIR = CONFIGS_DIR / "tunnels"


@dataclasses.dataclass(frozen=True)
class LoadParams:
    """Reading and validating the scan."""

    units: str = "m"
    """Units of the scan's coordinates: ``m``, ``cm`` or ``mm``."""
    up_axis: str = "z"
    """The scan's axis that points up (``x``, ``y`` or ``z``): the scan is turned so that it
    becomes the world's z (x up: world = (y, z, x); y up: world = (z, x, y))."""
    min_points: int = 2000
    """Fewest finite points a scan must have."""
    max_nonfinite_fraction: float = 0.05
    """Share of points with NaN/inf coordinates that is dropped silently; more is an error."""
    max_extent: float = 20000.0
    """Largest plausible extent of a tunnel scan [m] (robust 0.1-99.9 percentile box). A
    scan in millimetres read as metres is 1000 times too big and fails this check."""
    max_vertical_extent: float = 1500.0
    """Largest plausible height range of a scan [m] (a decline spanning mine levels is a few
    hundred metres; a 5 m drift in millimetres read as metres is 5000)."""
    min_extent: float = 3.0
    """Smallest plausible horizontal extent of a tunnel scan [m]."""
    recenter_beyond: float = 10000.0
    """Shift the scan to near the origin when a coordinate exceeds this [m] (e.g. UTM
    coordinates, which float32 meshes cannot hold to a centimetre). The shift is recorded."""


@dataclasses.dataclass(frozen=True)
class CleanParams:
    """Removing stray points, downsampling and normals."""

    cluster_voxel: float = 0.5
    """Cell [m] of the connectivity test: points in touching cells belong to one cluster."""
    min_cluster_fraction: float = 0.02
    """Clusters with fewer points than this share of the largest are strays (SLAM outliers,
    dust, ghosts): removed."""
    max_surface_variation: float = 0.1
    """Points of a scan lie on surfaces; a cloud whose median local scatter exceeds this is
    rejected as no scan of a tunnel (see ``pointcloud.surface_variation``)."""
    outlier_neighbors: int = 12
    """Neighbours of the local outlier test."""
    outlier_ratio: float = 3.0
    """A point whose mean distance to its neighbours exceeds this many times the median of
    its neighbours' own mean distances is an outlier (adapts to the scan's varying density:
    a sparse far wall stays, a lone point beside a dense wall goes)."""
    voxel: float = 0.08
    """Downsampling cell [m]: one averaged point per occupied cell."""
    normal_radius: float = 0.35
    """Radius [m] of the neighbourhood the normals are fitted over."""
    normal_max_nn: int = 30
    """Most neighbours used for a normal."""


@dataclasses.dataclass(frozen=True)
class FloorParams:
    """Finding the floor and flattening it into a drivable surface."""

    cell: float = 0.2
    """Cell [m] of the plan-view rasters (footprint, route graph); also the surface grid."""
    estimate_cell: float = 0.5
    """Cell [m] of the first, coarse floor-height estimate."""
    median_window: float = 3.0
    """Width [m] of the median filter that removes debris and ponding from the floor."""
    smooth: float = 1.0
    """Gaussian smoothing [m] of the floor: contact stays smooth while ramps are followed."""
    roof_drop: float = 1.5
    """A level surface with points of the tunnel this much [m] or more below it within
    ``roof_reach`` is a roof seen where the floor under it was not scanned (a sparse map's
    drift end, a scan shadow): not floor. 0 turns the test off."""
    roof_reach: float = 3.0
    """Plan radius [m] of that test: about a drift's half width, so the walls' feet are seen
    from its middle."""
    max_debris_height: float = 0.6
    """Clutter on the floor lower than this [m] is flattened away (the paper flattened
    ponding and debris); anything taller is an obstacle and stays."""
    wall_band: tuple[float, float] = (0.6, 2.4)
    """Heights above the floor [m] whose points are walls and obstacles at machine height."""
    min_roof_height: float = 2.6
    """Points higher than this above the floor [m] are roof: the open space has a roof."""
    clutter_voxel: float = 0.2
    """Cell [m] of the connectivity test for small things standing free in the open space
    (the scanner's operator seen at every scan, dust, people)."""
    clutter_points: int = 150
    """Clusters (cells of ``clutter_voxel`` sharing a face) with fewer points than this,
    standing free inside the open space below the roof, are clutter: removed. About what a
    person standing in the drift gives; real obstacles are bigger."""
    min_obstacle_area: float = 0.5
    """Things standing free at machine height with a smaller plan area [m^2] are clutter
    (the scanner's operator, dust), not obstacles: removed."""
    wall_coverage: float = 0.6
    """A plan cell is wall or obstacle when its points (with its 8 neighbours') fill at least
    this share of the ``wall_band``'s 0.2 m height slices from the band's foot up to their
    highest point: rock, parked equipment and a low block are seen as surfaces from the floor
    up, while the scanner's operator and people walking through a
    handheld map leave sparse traces in the open space (removed as clutter, listed in the
    manifest's ``floor.transients``). 0 counts any point (every trace stays, as rock)."""
    float_gap: float = 0.2
    """Points in a plan cell (``cell``, no neighbours) whose points above the floor and under
    the ``wall_band``'s top all lie at least this much [m] above the band's foot and below
    its top float in the open space: a handheld scanner's operator at chest height (on the
    real drift blobs of 0.8-1.9 m beside the walls, where the coverage test sees the wall's
    points), removed however dense. Rock and standing things reach the floor, hanging ones
    the roof (0 turns the test off)."""
    float_max_area: float = 0.6
    """Such floating cells (joined at their corners) are removed when they cover at most this
    plan area [m^2] or reach no higher than ``person_height``: a larger overhang reaching
    higher (a parked machine's body over its wheels) stays. (A long low overhang on legs, a
    conveyor's belt, would go: set ``float_gap`` 0 for such a drift.)"""
    person_height: float = 2.0
    """Things standing free in the open space no taller than this [m] and no larger than
    ``person_area``, whose points mostly lie within 1 m of the traces already removed, are
    people (a handheld scanner's operator where he stood or turned, leaving a denser blob
    on his trail): removed and listed with the traces. Rock reaches the roof; parked
    equipment is taller or larger (0 turns the test off)."""
    person_area: float = 6.0
    """Largest plan area [m^2] (cells of ``cell`` holding its points) of such a blob."""
    edge_margin: float = 0.3
    """Real floor points within this distance [m] of a wall are kept (the wall foot)."""
    min_area: float = 15.0
    """Smallest drivable area [m^2] of a tunnel, and of a disconnected piece kept."""
    max_hole_area: float = 40.0
    """Holes in the scanned floor or roof up to this area [m^2] are filled (under parked
    equipment, scan shadows); larger ones are pillars between drifts (a ring of drifts)."""
    shadow_reach: float = 8.0
    """Columns under a scanned roof whose floor was not scanned (a sparse map's drift ends,
    where the scanner saw the roof and walls but not the floor at a grazing angle) are open
    space over the floor carried on from the nearest scanned floor, up to this far [m] from
    it. 0 turns it off."""
    shadow_bridge: float = 2.0
    """Radius [m] of the closing that bridges holes in the scanned floor and roof (scan
    shadows behind parked equipment, a sparse map's gaps): gaps up to twice this wide."""


@dataclasses.dataclass(frozen=True)
class SurfaceParams:
    """Reconstructing the scanned surface around the open space (a signed distance field
    from the oriented points, its zero isosurface extracted with open3d)."""

    voxel: float = 0.2
    """Grid cell [m] of the signed distance field (the isosurface is sub-cell accurate)."""
    close_gaps: float = 0.2
    """Dilation [m] of the point occupancy that seals scan gaps: holes up to about
    ``2 * close_gaps + voxel`` wide are closed, larger ones follow the open-space mask."""
    band: float = 0.6
    """Distance [m] from the points within which the surface follows the points."""
    neighbors: int = 16
    """Points blended into each grid value."""
    kernel: float = 0.25
    """Gaussian weight width [m] of the blend (smooths scanner noise)."""
    max_height: float = 12.0
    """Highest open space [m] above the floor considered part of the tunnel."""
    max_triangles: int = 400000
    """The visual mesh is decimated (quadric) to at most this many triangles."""
    fill: float = 0.4
    """Dents and creases narrower than about this [m] are filled with rock (a Gaussian blur
    of the field that may only add rock beyond ``inset``): scanner noise and every hollow
    would otherwise cost hulls. ``surface_to_scan`` in the manifest measures what it costs."""
    inset: float = 0.1
    """The smoothed surface lies at most this far [m] behind the raw reconstruction: only
    things thinner than about twice this (cables, thin pipes) are smoothed away."""


@dataclasses.dataclass(frozen=True)
class DecomposeParams:
    """Turning the rock around the open space into convex collision hulls."""

    method: str = "shell"
    """``shell``: hulls of surface patches swept into the rock, split until each hull enters
    the open space by at most ``tolerance`` (fast, every wall triangle covered by
    construction). ``coacd``: CoACD on each patch's rock slab (slow: minutes)."""
    thickness: float = 0.5
    """Rock thickness [m] behind the scanned wall (thinner behind thin objects)."""
    patch: float = 3.0
    """Length [m] along the drift of the patches the wall is cut into before any split."""
    patch_angle: float = 20.0
    """Angle [deg] around the drift's axis of those patches."""
    tolerance: float = 0.08
    """Hulls follow the surface within +-half this [m] (half proud, half behind) near the
    drivable centre lines."""
    behind: float = 0.25
    """Where a hull's inner face lies, as a fraction of the tolerance behind the scanned
    surface (0.5: the band +-tolerance/2 is centred; less: rays that graze a wall meet the
    hull where they meet the wall, at the cost of more splits)."""
    near: float = 8.0
    """Distance [m] in plan from a drivable centre line within which ``tolerance`` holds."""
    far_tolerance: float = 0.25
    """The looser band [m] farther away (blocked side drifts, niches): fewer hulls there."""
    floor_band: float = 0.25
    """Surface lower than this above the floor [m] and facing up is floor, not wall."""
    floor_overlap: float = 0.3
    """Walls reach this far [m] below the drivable floor: no gap at the wall foot."""
    max_depth: int = 10
    """Most halvings of one patch."""
    merge: bool = True
    """Join neighbouring pieces of a halved patch again where their joint hull keeps to the
    tolerance (fewer, larger hulls; the simulation's cost grows with the hull count)."""
    coacd_threshold: float = 0.2
    """CoACD concavity threshold (relative to the slab's size), ``method = "coacd"`` only.
    CoACD's default 0.05 cuts a thin 3 m slab into ~100 hulls in up to 90 s."""
    coacd_max_hulls: int = 8
    """Most hulls CoACD may make of one slab."""
    coacd_resolution: int = 200
    """CoACD sampling resolution."""
    coacd_mcts_iterations: int = 20
    """CoACD tree-search iterations."""
    coacd_mcts_nodes: int = 8
    """CoACD tree-search nodes."""
    workers: int = 0
    """Processes for CoACD (0: one per CPU core)."""
    seed: int = 0
    """Seed of CoACD's random search."""


@dataclasses.dataclass(frozen=True)
class TopologyParams:
    """The route graph: centre lines, junctions, dead ends, widths."""

    opening: float = 0.6
    """Morphological opening [m] of the footprint before thinning (removes notches)."""
    min_branch_length: float = 4.0
    """Dead-end branches shorter than this [m] beyond the drift they leave (refuge bays,
    wall niches) are not drifts of their own."""
    spacing: float = 0.5
    """Point spacing [m] of the edge polylines."""
    smooth: float = 2.5
    """Smoothing window [m] of the centre lines."""
    width_height: float = 1.5
    """Height above the floor [m] at which drift widths are measured wall to wall."""
    merge_junctions: float = 3.0
    """Junction nodes closer than this [m] are one junction."""
    min_width: float = 2.6
    """Narrowest drift [m] the route graph follows (the 14-t loader's width). The graph follows
    the tunnel's open columns, so clutter standing in a drift (parked equipment, pipes, the
    scanner's operator) and scan shadows do not cut a drift out of the network."""
    end_clearance: float = 2.5
    """A dead end is carried on along its drift until the face (or the scan's end) is this
    close ahead [m] (a thinned wide drift stops about its half width short of it)."""


@dataclasses.dataclass(frozen=True)
class VehicleEnvelope:
    """What the clearance check needs of a machine class [m, deg]: the outline of its two
    frames about the articulation hinge and where its axles are. Given by the caller (the
    machine package derives it from the machine's MJCF)."""

    name: str
    rear: float
    """Hinge to the rear end."""
    front: float
    """Hinge to the front end (the bucket lip in the carry pose)."""
    width: float
    height: float
    """Floor to the highest point."""
    axle_front: float
    """Hinge to the front axle (L_f)."""
    axle_rear: float
    """Hinge to the rear axle (L_r)."""
    max_articulation: float
    """Articulation limit either side [deg]."""
    ground_clearance: float = 0.15
    """Floor to the underside of the outline."""


@dataclasses.dataclass(frozen=True)
class QualityParams:
    """The figures checked after the import (and by the tests)."""

    station_spacing: float = 1.0
    """Spacing [m] of the ray stations along the centre lines."""
    fan_rays: int = 36
    """Rays of the horizontal fan at each station and height."""
    fan_heights: tuple[float, ...] = (0.5, 1.5, 2.5)
    """Heights above the floor [m] of the horizontal fans."""
    up_rays: int = 13
    """Rays of the upward fan across the drift (from one wall over the roof to the other)."""
    fidelity_median: float = 0.10
    """Largest accepted median |collision - scanned wall| along a ray [m]."""
    fidelity_p95: float = 0.30
    """Largest accepted 95th percentile of it [m]."""
    leak_tolerance: float = 0.30
    """A ray that gets deeper than this [m] into scanned rock without meeting collision
    geometry leaks."""
    clearance_margin: float = 0.25
    """A drift fits the machine when it is at least machine width + 2 * margin wide [m]."""
    clearance_spacing: float = 1.0
    """Spacing [m] of the machine placements along each drift."""
    vehicles: tuple[VehicleEnvelope, ...] = ()
    """The machine classes whose clearance is checked (given by the caller: ``lhd tunnel
    import`` passes every machine preset); none: clearance is not checked."""


@dataclasses.dataclass(frozen=True)
class MjcfParams:
    """Writing the MuJoCo tunnel."""

    hfield_cell: float = 0.4
    """Cell [m] of the floor height field. The floor model is smoothed over 1 m
    (``floor.smooth``): the 0.4 m field is within 3.8 cm (real drift) / 6.7 cm (mine map, on
    steep, curved ramps; 99 % of the footprint within 1.5 cm) of it, and the tyres' contacts
    with it cost a fifth of the 0.2 m field's (``tools/bench_tile_step.py``)."""
    hfield_base: float = 1.0
    """Thickness [m] of the solid below the floor height field's lowest point."""
    wall_friction: tuple[float, float, float] = (0.7, 0.005, 0.0001)
    """MuJoCo friction of the walls (sliding, torsional, rolling)."""
    floor_friction: tuple[float, float, float] = (0.9, 0.005, 0.0001)
    """MuJoCo friction of the floor."""
    rock_rgba: tuple[float, float, float, float] = (0.55, 0.52, 0.48, 1.0)
    """Colour of the visual (radar) mesh."""


@dataclasses.dataclass(frozen=True)
class ImportParams:
    """All parameters of one import."""

    load: LoadParams = dataclasses.field(default_factory=LoadParams)
    clean: CleanParams = dataclasses.field(default_factory=CleanParams)
    floor: FloorParams = dataclasses.field(default_factory=FloorParams)
    surface: SurfaceParams = dataclasses.field(default_factory=SurfaceParams)
    decompose: DecomposeParams = dataclasses.field(default_factory=DecomposeParams)
    topology: TopologyParams = dataclasses.field(default_factory=TopologyParams)
    quality: QualityParams = dataclasses.field(default_factory=QualityParams)
    mjcf: MjcfParams = dataclasses.field(default_factory=MjcfParams)

    def to_dict(self) -> dict[str, Any]:
        """Plain dict (JSON/TOML-serialisable) of every parameter."""
        return _config.to_dict(self)

    def digest(self) -> str:
        """SHA-256 of the parameters (part of the cache key)."""
        text = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()

    def with_overrides(self, overrides: dict[str, Any], where: str = "overrides") -> ImportParams:
        """A copy with ``{"section": {"key": value}}`` overrides applied (validated)."""
        merged = _config.merge(self.to_dict(), overrides)
        try:
            return _config.from_dict(ImportParams, merged, where)
        except (ValueError, TypeError) as e:
            raise TunnelImportError(where, str(e)) from None

    def check(self) -> ImportParams:
        """Validate values that types alone do not; returns self."""
        if self.load.units not in UNIT_SCALES:
            raise TunnelImportError(
                "parameters", f"unknown units {self.load.units!r} (use {', '.join(UNIT_SCALES)})"
            )
        if self.load.up_axis not in UP_AXES:
            raise TunnelImportError(
                "parameters", f"unknown load.up_axis {self.load.up_axis!r} (use x, y or z)"
            )
        if self.decompose.method not in ("shell", "coacd"):
            raise TunnelImportError(
                "parameters", f"unknown decompose.method {self.decompose.method!r}"
            )
        positive = {
            "clean.voxel": self.clean.voxel,
            "floor.cell": self.floor.cell,
            "surface.voxel": self.surface.voxel,
            "decompose.thickness": self.decompose.thickness,
            "decompose.patch": self.decompose.patch,
            "decompose.tolerance": self.decompose.tolerance,
            "mjcf.hfield_cell": self.mjcf.hfield_cell,
        }
        for name, value in positive.items():
            if not value > 0:
                raise TunnelImportError("parameters", f"{name} must be positive, got {value}")
        return self


def load_params(
    preset: str | Path | None = None, overrides: dict[str, Any] | None = None
) -> ImportParams:
    """Default parameters, then a preset (a name in ``configs/tunnels/`` or a TOML path), then
    ``overrides`` (``{"section": {"key": value}}``)."""
    params = ImportParams()
    if preset is not None:
        path = Path(preset)
        if path.suffix != ".toml" and not path.exists():
            path = PRESETS_DIR / f"{preset}.toml"
        if not path.is_file():
            raise TunnelImportError(path, "no such parameter preset")
        try:
            data = _config.load_toml(path)
        except ValueError as e:
            raise TunnelImportError(path, str(e).split(": ", 1)[-1]) from None
        params = params.with_overrides(data, where=str(path))
    if overrides:
        params = params.with_overrides(overrides)
    return params.check()


def parse_assignment(text: str) -> dict[str, Any]:
    """``"surface.voxel=0.15"`` -> ``{"surface": {"voxel": 0.15}}`` (the value is TOML)."""
    key = text.partition("=")[0]
    if "." not in key or key.count(".") > 1:
        raise TunnelImportError("--set", f"expected SECTION.KEY=VALUE, got {text!r}")
    try:
        return _config.parse_override(text)
    except ValueError:
        raise TunnelImportError("--set", f"expected SECTION.KEY=VALUE, got {text!r}") from None
