"""Rerun recordings of training and evaluation.

Entity layout: ``world/tunnel`` (the scanned surface, static, logged once), ``world/route``
(static), ``world/lhd/{rear_frame,front_frame,bucket}`` (poses, with their shapes logged once as
static children), ``world/lhd/front_axle`` (a point), ``world/radar`` (the rays of the last
decision: hits orange, misses grey), ``world/trail`` (this episode's front-axle path so far),
``world/paths/episode_<n>`` (each finished episode's path, blue where the wall-follower drove and
yellow where the agent did, as the paper's Fig. 17), ``plots/reward``, ``plots/q/<action>``,
``plots/return``, ``plots/episode``. Timelines: ``decision`` (a global step counter) and
``sim_time`` (simulated seconds within the episode).

A file recording is written in place and flushed to disk at the end of every episode and at
least every ``flush_every`` seconds within one (2 s by default), so the file of a process killed
outright (SIGKILL, a crash) is readable up to its last flush: a file without a footer reads up to
its last complete message, with :class:`rerun.chunk.RrdReader` and in the viewer.
:func:`recording` closes it properly (the stream is disconnected, which writes the footer)
however the block ends otherwise (errors, Ctrl-C, SIGTERM). A resumed training run records into
a new part (``start_decision`` continues the
``decision`` timeline) that the viewer opens together with the earlier ones.
"""

from __future__ import annotations

import contextlib
import math
import os
import signal
import time
from collections.abc import Iterator
from pathlib import Path

import mujoco
import numpy as np
import rerun as rr

from lhd_mujoco import names as C
from lhd_mujoco.envs.history import StepRecord
from lhd_mujoco.machine.scene import tunnel_geom_name
from lhd_mujoco.util.mjgeom import world_triangles

APP_ID = "lhd_mujoco"
DRIVER_COLORS = {"follower": (40, 110, 230), "agent": (245, 190, 20)}
HIT, MISS = (255, 120, 0), (150, 150, 150)


def tunnel_mesh(model: mujoco.MjModel, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
    """World-frame vertices and triangles of the tunnel's radar surfaces (what the rays see)."""
    radar = [
        g
        for g in range(model.ngeom)
        if tunnel_geom_name(model, g).startswith(C.TUNNEL_RADAR_PREFIX)
    ]
    verts, faces = world_triangles(model, data, np.array(radar, dtype=np.int64))
    return verts, faces.astype(np.int32)


def capture_world(env) -> dict:
    """What :meth:`Recorder.log_world` draws (the tunnel's surface, the route, the machine's
    collision boxes), as plain data."""
    m, d = env.model, env.data
    route, pts = env.scenario.route, None
    if route is not None:
        z = float(env.scenario.start[2]) + 0.05
        pts = np.c_[route.points, np.full(len(route.points), z)]
    shapes = {}
    for name in (C.REAR_FRAME, C.FRONT_FRAME, C.BUCKET):
        body = m.body(name).id
        centers, halves = [], []
        for g in range(m.ngeom):
            if (
                m.geom_bodyid[g] == body
                and m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX
                and m.geom_group[g] == 3
            ):
                centers.append(m.geom_pos[g].copy())
                halves.append(m.geom_size[g].copy())
        if centers:
            shapes[name] = (centers, halves)
    return {"tunnel": tunnel_mesh(m, d), "route": pts, "shapes": shapes}


def capture_frame(env, step: StepRecord, q_values: np.ndarray | None = None) -> dict:
    """What :meth:`Recorder.log_frame` draws of the environment's latest step, as plain data
    (copies), so that a worker process can take it and the recording process draw it."""
    m, d = env.model, env.data
    bodies = {}
    for name in (C.REAR_FRAME, C.FRONT_FRAME, C.BUCKET):
        body = m.body(name).id
        bodies[name] = (d.xpos[body].copy(), d.xquat[body].copy())
    strips, colors = [], []
    for name, fan in env.radar.fans.items():
        origin, dirs = env.radar.ray_frames(d, name)
        dist = env.reading.dist[name]
        for i, direction in enumerate(dirs):
            hit = math.isfinite(dist[i])
            length = dist[i] if hit else fan.limits[i]
            strips.append([origin, origin + direction * length])
            colors.append(HIT if hit else MISS)
    return {
        "time": float(d.time),
        "bodies": bodies,
        "axle": d.site_xpos[env.handles.front_axle].copy(),
        "strips": strips,
        "colors": colors,
        "driver": step.driver,
        "reward": step.reward,
        "q": None if q_values is None else np.array(q_values),
    }


class Recorder:
    """Streams episodes of an :class:`lhd_mujoco.envs.tunnel_env.LhdTunnelEnv` to rerun.

    ``target``: a ``.rrd`` path, ``"spawn"`` (a local viewer) or ``"connect"`` (``url``).
    ``flush_every``: the longest stretch [s of wall-clock] logged data waits before it is flushed
    to the file. ``start_decision``: where the ``decision`` timeline starts (a resumed run).
    """

    def __init__(
        self,
        target: str | Path,
        recording_id: str,
        url: str = "",
        flush_every: float = 2.0,
        start_decision: int = 0,
    ) -> None:
        self.rec = rr.RecordingStream(APP_ID, recording_id=recording_id)
        self.path: Path | None = None
        self.flush_every = flush_every
        if str(target) == "spawn":
            self.rec.spawn()
        elif str(target) == "connect":
            self.rec.connect_grpc(url) if url else self.rec.connect_grpc()
        else:
            self.path = Path(target)
            self.path.parent.mkdir(parents=True, exist_ok=True)
            if self.path.exists():  # a part left by an earlier, killed attempt: written anew
                os.unlink(self.path)
            self.rec.save(self.path)
        self._flushed = time.monotonic()
        self.decision = start_decision
        self._static_done = False
        self._trail: list[tuple[float, float, float]] = []
        self._drivers: list[str] = []
        self.closed = False

    # --- static content -------------------------------------------------------------------
    def log_world(self, env) -> None:
        """The tunnel, the route and the machine's shapes: once per recording."""
        if self._static_done:
            return
        self.log_world_data(capture_world(env))

    def log_world_data(self, world: dict) -> None:
        """:meth:`log_world` from :func:`capture_world`'s data (possibly of another process)."""
        if self._static_done:
            return
        rec = self.rec
        verts, faces = world["tunnel"]
        if len(verts):
            rec.log(
                "world/tunnel",
                rr.Mesh3D(
                    vertex_positions=verts,
                    triangle_indices=faces,
                    vertex_colors=np.tile([[150, 140, 130]], (len(verts), 1)),
                ),
                static=True,
            )
        if world["route"] is not None:
            rec.log(
                "world/route",
                rr.LineStrips3D([world["route"]], colors=[(60, 200, 90)], radii=0.04),
                static=True,
            )
        for name, (centers, halves) in world["shapes"].items():
            rec.log(
                f"world/lhd/{name}/shape",
                rr.Boxes3D(
                    centers=centers,
                    half_sizes=halves,
                    colors=[(240, 175, 20)],
                    fill_mode="solid",
                ),
                static=True,
            )
        self._static_done = True

    def flush(self) -> None:
        """Write everything logged so far to the file (a checkpoint counts on it)."""
        self.rec.flush()
        self._flushed = time.monotonic()

    def maybe_flush(self) -> None:
        """Flush to the file if the last flush is ``flush_every`` seconds old."""
        now = time.monotonic()
        if now - self._flushed >= self.flush_every:
            self.rec.flush()
            self._flushed = now

    # --- per decision ---------------------------------------------------------------------
    def begin_episode(self, episode: int) -> None:
        self._trail, self._drivers = [], []
        self.rec.set_time("decision", sequence=self.decision)
        self.rec.log("plots/episode", rr.Scalars(float(episode)))

    def log_step(
        self,
        env,
        step: StepRecord,
        episode: int,
        q_values: np.ndarray | None = None,
        action_names: list[str] | None = None,
    ) -> None:
        """The state after the environment's latest step (``step``, its record)."""
        self.log_frame(capture_frame(env, step, q_values), action_names)

    def log_frame(self, frame: dict, action_names: list[str] | None = None) -> None:
        """One step's frame (:func:`capture_frame`, possibly taken in another process)."""
        rec = self.rec
        self.decision += 1
        rec.set_time("decision", sequence=self.decision)
        rec.set_time("sim_time", duration=frame["time"])
        for name, (pos, (w, x, y, z)) in frame["bodies"].items():
            rec.log(
                f"world/lhd/{name}",
                rr.Transform3D(translation=pos, quaternion=rr.Quaternion(xyzw=[x, y, z, w])),
            )
        axle, driver = frame["axle"], frame["driver"]
        rec.log(
            "world/lhd/front_axle",
            rr.Points3D([axle], radii=0.15, colors=[DRIVER_COLORS[driver]]),
        )
        rec.log(
            "world/radar",
            rr.LineStrips3D(frame["strips"], colors=frame["colors"], radii=0.02),
        )
        self._trail.append((axle[0], axle[1], axle[2]))
        self._drivers.append(driver)
        rec.log(
            "world/trail",
            rr.LineStrips3D([self._trail], colors=[DRIVER_COLORS[driver]], radii=0.06),
        )
        rec.log("plots/reward", rr.Scalars(frame["reward"]))
        rec.log("plots/driver_is_agent", rr.Scalars(1.0 if driver == "agent" else 0.0))
        q_values = frame["q"]
        if q_values is not None:
            names = action_names or [str(i) for i in range(len(q_values))]
            for name, q in zip(names, q_values, strict=True):
                rec.log(f"plots/q/{name}", rr.Scalars(float(q)))
        self.maybe_flush()

    def end_episode(self, episode: int, episode_return: float) -> None:
        """The finished path, split into stretches by driver, and the episode's return."""
        rec = self.rec
        rec.set_time("decision", sequence=self.decision)
        rec.log("plots/return", rr.Scalars(float(episode_return)))
        if not self._trail:
            self.flush()
            return
        strips, colors, start = [], [], 0
        for i in range(1, len(self._trail) + 1):
            if i == len(self._trail) or self._drivers[i] != self._drivers[start]:
                pts = self._trail[max(0, start - 1) : i]
                if len(pts) >= 2:
                    strips.append(pts)
                    colors.append(DRIVER_COLORS[self._drivers[start]])
                start = i
        if strips:
            rec.log(
                f"world/paths/episode_{episode:05d}",
                rr.LineStrips3D(strips, colors=colors, radii=0.05),
            )
        self.flush()  # every finished episode is in the file

    def close(self) -> None:
        """Flush and disconnect (writes the footer)."""
        if self.closed:
            return
        self.closed = True
        self.rec.flush()
        self.rec.disconnect()


@contextlib.contextmanager
def recording(
    target: str | Path | None, recording_id: str, url: str = "", **kwargs
) -> Iterator[Recorder | None]:
    """A recorder that is closed properly however the block ends (errors, Ctrl-C, SIGTERM);
    ``kwargs`` go to :class:`Recorder`."""
    if target in (None, "none", ""):
        yield None
        return
    rec = Recorder(target, recording_id, url, **kwargs)
    previous = signal.getsignal(signal.SIGTERM)

    def on_term(signum, frame):  # turn SIGTERM into an exception so ``finally`` runs
        raise KeyboardInterrupt(f"signal {signum}")

    try:
        signal.signal(signal.SIGTERM, on_term)
    except ValueError:  # not in the main thread
        previous = None
    try:
        yield rec
    finally:
        rec.close()
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
