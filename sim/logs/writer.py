"""Episode logging to MCAP in Foxglove's well-known schemas (opens natively in Foxglove and Rerun).

Every message's MCAP ``log_time`` (and its header ``timestamp``) is the *sim* time in nanoseconds, so
Foxglove's timeline is sim time (it starts at the epoch, 1970-01-01, for t = 0). Everything is in the
``world`` frame, metres, z up; the vehicle frame is ``base_link``.

Topics (schema): ``/world`` (foxglove.SceneUpdate, once), ``/start`` and ``/goal`` (SceneUpdate
spheres, once), ``/tf`` (foxglove.FrameTransform world -> base_link), ``/pose`` (foxglove.PoseInFrame),
``/trajectory`` (SceneUpdate line strip of the path so far), ``/planner/path`` (SceneUpdate line
strip of a map-based planner's plan, once), ``/rays`` (foxglove.PointCloud of ray hits,
fields x, y, z, distance), ``/rmp`` (SceneUpdate arrows, one entity per policy), ``/metrics`` (JSON with
a JSON schema), ``/planner/output`` (PointCloud x, y, z, probability) and scalar JSON topics such as
``/planner/lstm_influence``.

Quaternions are ``[w, x, y, z]`` in this project and ``x, y, z, w`` in Foxglove: the one conversion is
``quat_wxyz_to_xyzw``. Run metadata (config, versions, git revision, seed, world) goes into MCAP
metadata records at open (see ``run_metadata``). Read logs back with ``sim.logs.reader.read_log``.
"""

from __future__ import annotations

import json
import math
import signal
import subprocess
import threading
from dataclasses import dataclass
from importlib import metadata as importlib_metadata
from pathlib import Path

import foxglove
import numpy as np
from foxglove import channels as fch
from foxglove import messages as fm
from foxglove.mcap import MCAPCompression, MCAPWriteOptions

from scenes.world import Box, Sphere, World

WORLD_FRAME = "world"
BODY_FRAME = "base_link"
RUN_RECORD = "run"
METRICS_SCHEMA: dict = {
    "title": "reactive_escape.Metrics",
    "type": "object",
    "description": "Per-step closed-loop metrics; non-finite numbers are written as null.",
    "properties": {
        "t_s": {"type": "number", "description": "sim time, s"},
        "step": {"type": "integer", "description": "planner step index"},
        "query_time_ms": {"type": ["number", "null"], "description": "planner wall time, ms"},
        "speed_mps": {"type": ["number", "null"], "description": "vehicle speed, m/s"},
        "clearance_m": {"type": ["number", "null"], "description": "distance to nearest obstacle, m"},
        "goal_distance_m": {"type": ["number", "null"], "description": "distance to goal, m"},
        "outcome": {"type": "string", "description": "running | success | collision | timeout"},
    },
    "additionalProperties": True,
}
SCALAR_SCHEMA: dict = {
    "title": "reactive_escape.Scalar",
    "type": "object",
    "properties": {"t_s": {"type": "number"}, "value": {"type": ["number", "null"]}},
}
VERSION_PACKAGES = ("mujoco", "numpy", "torch", "jax", "foxglove-sdk", "mcap", "reactive-escape")
RGBA = tuple[float, float, float, float]
_PALETTE: tuple[RGBA, ...] = ((0.12, 0.47, 0.71, 1.0), (1.0, 0.5, 0.05, 1.0), (0.17, 0.63, 0.17, 1.0),
                              (0.84, 0.15, 0.16, 1.0), (0.58, 0.4, 0.74, 1.0), (0.55, 0.34, 0.29, 1.0),
                              (0.89, 0.47, 0.76, 1.0), (0.74, 0.74, 0.13, 1.0), (0.09, 0.75, 0.81, 1.0))


@dataclass(frozen=True)
class LoggerConfig:
    """Appearance and writer settings of ``EpisodeLogger``.

    ``trajectory_every``: log every Nth ``log_trajectory`` call (1 = all; the first call always logs).
    ``trajectory_max_points``: the line strip is subsampled to at most this many points (last kept).
    ``rmp_scale_s2``: arrow length per unit acceleration, m per (m/s^2). ``direction_scale_m``: radius
    of the ``/planner/output`` direction sphere around the vehicle. ``chunk_size_bytes`` bounds what a
    hard kill (SIGKILL, crash) can lose: at most one unfinished chunk.
    """

    obstacle_rgba: RGBA = (0.55, 0.6, 0.7, 0.55)
    wall_rgba: RGBA = (0.7, 0.7, 0.7, 0.06)
    mesh_rgba: RGBA = (0.8, 0.75, 0.65, 0.7)
    start_rgba: RGBA = (0.1, 0.8, 0.2, 0.9)
    goal_rgba: RGBA = (0.9, 0.15, 0.15, 0.9)
    trajectory_rgba: RGBA = (1.0, 0.85, 0.1, 1.0)
    plan_rgba: RGBA = (0.2, 0.8, 1.0, 0.9)
    resolved_rgba: RGBA = (1.0, 1.0, 1.0, 1.0)
    marker_diameter_m: float = 0.3
    trajectory_thickness_px: float = 3.0
    trajectory_every: int = 1
    trajectory_max_points: int = 5000
    rmp_scale_s2: float = 0.1
    rmp_shaft_diameter_m: float = 0.04
    direction_scale_m: float = 1.0
    compression: str | None = "zstd"      # 'zstd', 'lz4' or None
    chunk_size_bytes: int = 256 * 1024
    compression_threads: int = 0          # 0: compress on the logging thread (no extra threads)


def quat_wxyz_to_xyzw(quat_wxyz) -> tuple[float, float, float, float]:
    """The project's ``[w, x, y, z]`` (4,) quaternion as Foxglove's ``(x, y, z, w)``, normalised."""
    q = np.asarray(quat_wxyz, dtype=np.float64).reshape(4)
    n = float(np.linalg.norm(q))
    if not math.isfinite(n) or n < 1e-12:
        raise ValueError(f"cannot convert quaternion {q.tolist()}: zero or non-finite norm")
    w, x, y, z = (q / n).tolist()
    return x, y, z, w


def _fquat(quat_wxyz) -> fm.Quaternion:
    x, y, z, w = quat_wxyz_to_xyzw(quat_wxyz)
    return fm.Quaternion(x=x, y=y, z=z, w=w)


def _vec3(p) -> fm.Vector3:
    x, y, z = np.asarray(p, dtype=np.float64).reshape(3).tolist()
    return fm.Vector3(x=x, y=y, z=z)


def _pose(position_m, quat_wxyz=(1.0, 0.0, 0.0, 0.0)) -> fm.Pose:
    return fm.Pose(position=_vec3(position_m), orientation=_fquat(quat_wxyz))


def _color(rgba: RGBA) -> fm.Color:
    r, g, b, a = rgba
    return fm.Color(r=r, g=g, b=b, a=a)


def _points(xyz: np.ndarray) -> list[fm.Point3]:
    """(K, 3) metres -> Point3 list (the SDK takes no arrays; ``tolist`` keeps this ~1 us a point)."""
    return [fm.Point3(x=x, y=y, z=z) for x, y, z in np.asarray(xyz, dtype=np.float64).tolist()]


def sim_time_ns(t_s: float) -> int:
    """Sim time ``t_s`` (s, >= 0) as integer nanoseconds, the MCAP log time."""
    if not (math.isfinite(t_s) and t_s >= 0.0):
        raise ValueError(f"sim time must be finite and >= 0 s, got {t_s}")
    return int(round(t_s * 1e9))


def _stamp(t_ns: int) -> fm.Timestamp:
    return fm.Timestamp(t_ns // 1_000_000_000, t_ns % 1_000_000_000)


def _arrow_quat_wxyz(v: np.ndarray) -> np.ndarray:
    """The rotation taking +x onto the unit vector ``v`` (3,), as [w, x, y, z]."""
    if v[0] < -1.0 + 1e-9:
        return np.array([0.0, 0.0, 0.0, 1.0])          # half-turn about z
    q = np.array([1.0 + v[0], 0.0, -v[2], v[1]])
    return q / np.linalg.norm(q)


def _json_value(v):
    """Numbers as JSON-safe Python scalars (non-finite -> None), strings as-is."""
    if isinstance(v, str) or v is None:
        return v
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    f = float(v)
    return f if math.isfinite(f) else None


def _cloud(t_ns: int, xyz: np.ndarray, extra: np.ndarray, extra_name: str) -> fm.PointCloud:
    """A world-frame PointCloud of float32 x, y, z and one float32 ``extra_name`` field (N,)."""
    data = np.empty((len(xyz), 4), dtype=np.float32)
    data[:, :3] = xyz
    data[:, 3] = extra
    f32 = fm.PackedElementFieldNumericType.Float32
    fields = [fm.PackedElementField(name=n, offset=4 * i, type=f32)
              for i, n in enumerate(("x", "y", "z", extra_name))]
    return fm.PointCloud(timestamp=_stamp(t_ns), frame_id=WORLD_FRAME, pose=_pose(np.zeros(3)),
                         point_stride=16, fields=fields, data=data.tobytes())


def _world_entities(world: World, cfg: LoggerConfig, stamp: fm.Timestamp) -> list[fm.SceneEntity]:
    """Entities ``obstacles``, ``walls`` (the last ``meta['n_walls']`` primitives), ``mesh/<name>``."""
    n_walls = int(world.meta.get("n_walls", 0))
    split = len(world.primitives) - n_walls
    groups = {"obstacles": (world.primitives[:split], cfg.obstacle_rgba),
              "walls": (world.primitives[split:], cfg.wall_rgba)}
    entities = []
    for name, (prims, rgba) in groups.items():
        color = _color(rgba)
        cubes = [fm.CubePrimitive(pose=_pose(p.center_m, p.quat_wxyz), size=_vec3(p.size_m), color=color)
                 for p in prims if isinstance(p, Box)]
        spheres = [fm.SpherePrimitive(pose=_pose(p.center_m), size=_vec3([2.0 * p.radius_m] * 3),
                                      color=color) for p in prims if isinstance(p, Sphere)]
        if cubes or spheres:
            entities.append(fm.SceneEntity(timestamp=stamp, frame_id=WORLD_FRAME, id=name,
                                           cubes=cubes, spheres=spheres))
    for mesh in world.meshes:
        # Shared vertices + an index list: V Point3 objects instead of 3F (about 2x fewer, smaller).
        tri = fm.TriangleListPrimitive(pose=_pose(np.zeros(3)), points=_points(mesh.vertices_m),
                                       color=_color(cfg.mesh_rgba), indices=mesh.faces.ravel().tolist())
        entities.append(fm.SceneEntity(timestamp=stamp, frame_id=WORLD_FRAME, id=f"mesh/{mesh.name}",
                                       triangles=[tri]))
    return entities


def _metadata_records(metadata: dict[str, str | dict]) -> dict[str, dict[str, str]]:
    """String values -> record ``run``; a dict value -> its own record (non-string values as JSON)."""
    records: dict[str, dict[str, str]] = {RUN_RECORD: {}}
    for key, value in metadata.items():
        if isinstance(value, dict):
            records[key] = {str(k): v if isinstance(v, str) else json.dumps(v, sort_keys=True)
                            for k, v in value.items()}
        elif isinstance(value, str):
            records[RUN_RECORD][key] = value
        else:
            raise TypeError(f"metadata '{key}': expected str or dict, got {type(value).__name__}")
    return {name: rec for name, rec in records.items() if rec}


def _package_versions() -> dict[str, str]:
    versions = {}
    for pkg in VERSION_PACKAGES:
        try:
            versions[pkg] = importlib_metadata.version(pkg)
        except importlib_metadata.PackageNotFoundError:
            versions[pkg] = "not installed"
    return versions


def _git(*args: str) -> str | None:
    repo = Path(__file__).resolve().parent
    try:
        out = subprocess.run(["git", *args], cwd=repo, capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return out.stdout.strip() if out.returncode == 0 else None


def run_metadata(config: dict, seed: int, world_spec: str, world_hash: str) -> dict[str, str | dict]:
    """The ``metadata`` argument of ``EpisodeLogger``: resolved config (JSON), seed, world, versions, git.

    Record ``run`` holds ``config`` (sorted JSON), ``seed``, ``world_spec``, ``world_hash``,
    ``git_revision`` ('unknown' outside a git checkout) and ``git_dirty`` ('true'/'false'/'unknown');
    record ``versions`` maps package -> version.
    """
    rev, dirty = git_state()
    return {"config": json.dumps(config, sort_keys=True, default=str), "seed": str(int(seed)),
            "world_spec": world_spec, "world_hash": world_hash, "git_revision": rev,
            "git_dirty": dirty, "versions": _package_versions()}


def git_state() -> tuple[str, str]:
    """(HEAD revision or 'unknown', tracked files modified: 'true'/'false'/'unknown') of this checkout."""
    rev = _git("rev-parse", "HEAD")
    status = _git("status", "--porcelain", "--untracked-files=no") if rev else None
    return rev or "unknown", "unknown" if status is None else str(bool(status)).lower()


_CHANNEL_TYPES = {"/world": fch.SceneUpdateChannel, "/start": fch.SceneUpdateChannel,
                  "/goal": fch.SceneUpdateChannel, "/trajectory": fch.SceneUpdateChannel,
                  "/planner/path": fch.SceneUpdateChannel,
                  "/rmp": fch.SceneUpdateChannel, "/tf": fch.FrameTransformChannel,
                  "/pose": fch.PoseInFrameChannel, "/rays": fch.PointCloudChannel,
                  "/planner/output": fch.PointCloudChannel}
_HANDLED_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class EpisodeLogger:
    """Writes one episode to ``path`` (MCAP); a context manager.

    ``metadata``: see ``run_metadata``; written as MCAP metadata records at open. Refuses an existing
    ``path`` unless ``force``. While open (and when created on the main thread) SIGINT/SIGTERM close
    the file first and are then handed to the previous handler (SIGTERM's default kills the process
    with the conventional status, -15 / 143; SIGINT's raises KeyboardInterrupt); handlers are restored
    on close. Each logger has its own ``foxglove.Context``, so loggers never share channels.
    """

    def __init__(self, path: Path, metadata: dict[str, str | dict], force: bool = False,
                 config: LoggerConfig = LoggerConfig()) -> None:
        self.path = Path(path)
        self.cfg = config
        if self.path.exists() and not force:
            raise FileExistsError(f"log {self.path} exists; pass force=True to overwrite")
        if config.trajectory_every < 1 or config.trajectory_max_points < 2:
            raise ValueError("trajectory_every must be >= 1 and trajectory_max_points >= 2")
        records = _metadata_records(metadata)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._ctx = foxglove.Context()
        self._writer = foxglove.open_mcap(self.path, allow_overwrite=force, context=self._ctx,
                                          writer_options=self._write_options())
        for name, record in records.items():
            self._writer.write_metadata(name, record)
        self._channels: dict[str, object] = {}
        self._colors: dict[str, RGBA] = {}
        self._n_trajectory_calls = 0
        self._closed = False
        self._previous_handlers: dict[int, object] = {}
        self._install_signal_handlers()

    def _write_options(self) -> MCAPWriteOptions:
        comp = {"zstd": MCAPCompression.Zstd, "lz4": MCAPCompression.Lz4, None: None}
        if self.cfg.compression not in comp:
            raise ValueError(f"compression must be 'zstd', 'lz4' or None, got {self.cfg.compression!r}")
        return MCAPWriteOptions(compression=comp[self.cfg.compression],
                                chunk_size=self.cfg.chunk_size_bytes,
                                compression_threads=self.cfg.compression_threads)

    # -- lifetime --------------------------------------------------------------------------------

    def __enter__(self) -> EpisodeLogger:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def closed(self) -> bool:
        return self._closed

    def close(self) -> None:
        """Finalise the file (summary, footer) and restore signal handlers; idempotent."""
        if self._closed:
            return
        self._closed = True
        try:
            self._writer.close()
        finally:
            self._restore_signal_handlers()

    def _install_signal_handlers(self) -> None:
        if threading.current_thread() is not threading.main_thread():
            return                      # Python allows signal handlers on the main thread only
        for sig in _HANDLED_SIGNALS:
            previous = signal.getsignal(sig)
            if previous is signal.SIG_IGN:
                continue                # an ignored signal stays ignored
            self._previous_handlers[sig] = previous
            signal.signal(sig, self._on_signal)

    def _restore_signal_handlers(self) -> None:
        for sig, previous in self._previous_handlers.items():
            signal.signal(sig, previous if previous is not None else signal.SIG_DFL)
        self._previous_handlers = {}

    def _on_signal(self, signum: int, frame) -> None:
        previous = self._previous_handlers.get(signum, signal.SIG_DFL)
        self.close()                    # finalise first; this also restores the previous handler
        if callable(previous):
            previous(signum, frame)
        else:                           # SIG_DFL (or unknown, None): die as the signal would have
            signal.signal(signum, signal.SIG_DFL)
            signal.raise_signal(signum)

    # -- channels --------------------------------------------------------------------------------

    def _channel(self, topic: str, json_schema: dict | None = None, channel_type=None):
        ch = self._channels.get(topic)
        if ch is None:
            if json_schema is not None:
                ch = foxglove.Channel(topic, schema=json_schema, context=self._ctx)
            else:
                ch = (channel_type or _CHANNEL_TYPES[topic])(topic, context=self._ctx)
            self._channels[topic] = ch
        return ch

    def _log(self, topic: str, msg, t_ns: int, channel_type=None) -> None:
        """Log ``msg`` on ``topic``; a topic outside ``_CHANNEL_TYPES`` names its ``channel_type``."""
        if self._closed:
            raise RuntimeError(f"log {self.path} is closed; cannot log on {topic}")
        self._channel(topic, channel_type=channel_type).log(msg, log_time=t_ns)

    def _log_json(self, topic: str, schema: dict, payload: dict, t_ns: int) -> None:
        if self._closed:
            raise RuntimeError(f"log {self.path} is closed; cannot log on {topic}")
        self._channel(topic, schema).log(payload, log_time=t_ns)

    # -- topics ----------------------------------------------------------------------------------

    def log_world(self, world: World, t_s: float = 0.0) -> None:
        """``/world``: obstacles (cubes, spheres: size = diameter), faint walls, scan meshes.

        The chunk is finished right after, so the (possibly large) world sits in chunks of its own and
        a truncated log loses at most the last ``cfg.chunk_size_bytes`` of the episode.
        """
        t = sim_time_ns(t_s)
        self._log("/world", fm.SceneUpdate(entities=_world_entities(world, self.cfg, _stamp(t))), t)
        self._writer.flush()

    def log_start_goal(self, start_m, goal_m, t_s: float = 0.0) -> None:
        """``/start`` and ``/goal`` (3,) m: SceneUpdate spheres (entity ids 'start'/'goal')."""
        t = sim_time_ns(t_s)
        d = self.cfg.marker_diameter_m
        for name, p, rgba in (("start", start_m, self.cfg.start_rgba), ("goal", goal_m, self.cfg.goal_rgba)):
            sphere = fm.SpherePrimitive(pose=_pose(p), size=_vec3([d, d, d]), color=_color(rgba))
            entity = fm.SceneEntity(timestamp=_stamp(t), frame_id=WORLD_FRAME, id=name, spheres=[sphere])
            self._log(f"/{name}", fm.SceneUpdate(entities=[entity]), t)

    def log_state(self, t_s: float, position_m, quat_wxyz) -> None:
        """``/tf`` world -> base_link and ``/pose`` (PoseInFrame, world): position (3,) m, [w,x,y,z]."""
        t = sim_time_ns(t_s)
        tf = fm.FrameTransform(timestamp=_stamp(t), parent_frame_id=WORLD_FRAME, child_frame_id=BODY_FRAME,
                               translation=_vec3(position_m), rotation=_fquat(quat_wxyz))
        self._log("/tf", tf, t)
        self._log("/pose", fm.PoseInFrame(timestamp=_stamp(t), frame_id=WORLD_FRAME,
                                          pose=_pose(position_m, quat_wxyz)), t)

    def log_trajectory(self, t_s: float, points_m) -> None:
        """``/trajectory``: the path so far, ``points_m`` (K, 3) m, as one line strip (entity 'path').

        Logs every ``cfg.trajectory_every``-th call (the first always); long paths are subsampled.
        """
        k = self._n_trajectory_calls
        self._n_trajectory_calls += 1
        if k % self.cfg.trajectory_every:
            return
        pts = np.asarray(points_m, dtype=np.float64).reshape(-1, 3)
        if len(pts) > self.cfg.trajectory_max_points:
            idx = np.linspace(0, len(pts) - 1, self.cfg.trajectory_max_points).round().astype(int)
            pts = pts[idx]
        self._line_strip("/trajectory", "path", t_s, pts, self.cfg.trajectory_rgba)

    def log_planned_path(self, t_s: float, points_m, topic: str = "/planner/path") -> None:
        """``topic`` (default ``/planner/path``): a planner's plan ``points_m`` (K, 3) m, one line strip."""
        self._line_strip(topic, "plan", t_s, np.asarray(points_m, float).reshape(-1, 3), self.cfg.plan_rgba)

    def _line_strip(self, topic: str, entity_id: str, t_s: float, pts: np.ndarray, rgba: RGBA) -> None:
        t = sim_time_ns(t_s)
        line = fm.LinePrimitive(type=fm.LinePrimitiveLineType.LineStrip, pose=_pose(np.zeros(3)),
                                thickness=self.cfg.trajectory_thickness_px, scale_invariant=True,
                                points=_points(pts), color=_color(rgba))
        entity = fm.SceneEntity(timestamp=_stamp(t), frame_id=WORLD_FRAME, id=entity_id, lines=[line])
        self._log(topic, fm.SceneUpdate(entities=[entity]), t, fch.SceneUpdateChannel)

    def log_vector(self, t_s: float, origin_m, topic: str, vector) -> None:
        """``topic``: one arrow from ``origin_m`` (3,) along ``vector`` (3,) world frame, of length
        ``cfg.direction_scale_m`` per unit (a unit direction is drawn as long as the output sphere)."""
        t = sim_time_ns(t_s)
        v = np.asarray(vector, np.float64).reshape(3) * self.cfg.direction_scale_m / self.cfg.rmp_scale_s2
        entity = self._arrow_entity(t, origin_m, topic.rsplit("/", 1)[-1], v)
        self._log(topic, fm.SceneUpdate(entities=[entity]), t, fch.SceneUpdateChannel)

    def log_rays(self, t_s: float, origin_m, dirs, distance_m, max_range_m: float) -> None:
        """``/rays``: hit points ``origin + dirs * distance`` for rays with distance < ``max_range_m``.

        ``dirs`` (N, 3) unit vectors, world frame; ``distance_m`` (N,) m (misses are >= max range,
        inf or NaN). Fields x, y, z, distance (float32); an all-miss step logs an empty cloud.
        """
        d = np.asarray(distance_m, dtype=np.float64).reshape(-1)
        hit = np.isfinite(d) & (d < max_range_m)
        origin = np.asarray(origin_m, np.float64).reshape(1, 3)
        xyz = origin + np.asarray(dirs, np.float64).reshape(-1, 3)[hit] * d[hit, None]
        t = sim_time_ns(t_s)
        self._log("/rays", _cloud(t, xyz, d[hit], "distance"), t)

    def _term_color(self, name: str) -> RGBA:
        if name == "resolved":
            return self.cfg.resolved_rgba
        if name not in self._colors:
            self._colors[name] = _PALETTE[len(self._colors) % len(_PALETTE)]
        return self._colors[name]

    def log_rmp(self, t_s: float, origin_m, terms) -> None:
        """``/rmp``: one arrow entity per ``(name, accel_mps2 (3,))`` term, id = name, from ``origin_m``.

        Name each policy's term by the policy and the resolved acceleration 'resolved' (white). Arrow
        length = |a| * ``cfg.rmp_scale_s2``; each update first deletes all entities, so policies that
        vanish do not linger.
        """
        t = sim_time_ns(t_s)
        entities = [self._arrow_entity(t, origin_m, name, accel) for name, accel in terms]
        deletion = fm.SceneEntityDeletion(timestamp=_stamp(t), type=fm.SceneEntityDeletionType.All)
        self._log("/rmp", fm.SceneUpdate(deletions=[deletion], entities=entities), t)

    def _arrow_entity(self, t_ns: int, origin_m, name: str, accel) -> fm.SceneEntity:
        a = np.asarray(accel, dtype=np.float64).reshape(3)
        mag = float(np.linalg.norm(a)) if np.isfinite(a).all() else 0.0
        quat = _arrow_quat_wxyz(a / mag) if mag > 1e-12 else np.array([1.0, 0.0, 0.0, 0.0])
        length = mag * self.cfg.rmp_scale_s2
        sd = self.cfg.rmp_shaft_diameter_m
        arrow = fm.ArrowPrimitive(pose=_pose(origin_m, quat), shaft_length=0.75 * length,
                                  shaft_diameter=sd, head_length=0.25 * length, head_diameter=2.0 * sd,
                                  color=_color(self._term_color(name)))
        meta = [fm.KeyValuePair(key="accel_mps2", value=json.dumps(np.round(a, 6).tolist()))]
        return fm.SceneEntity(timestamp=_stamp(t_ns), frame_id=WORLD_FRAME, id=name, arrows=[arrow],
                              metadata=meta)

    def log_metrics(self, t_s: float, metrics: dict[str, float | int | str]) -> None:
        """``/metrics`` (JSON, schema ``METRICS_SCHEMA``): ``metrics`` plus ``t_s``; NaN/inf -> null."""
        t = sim_time_ns(t_s)
        payload = {"t_s": float(t_s), **{k: _json_value(v) for k, v in metrics.items()}}
        self._log_json("/metrics", METRICS_SCHEMA, payload, t)

    def log_direction_distribution(self, t_s: float, origin_m, dirs, probs,
                                   topic: str = "/planner/output") -> None:
        """``topic`` (default ``/planner/output``): a direction distribution as a PointCloud.

        Points at ``origin_m + dirs * cfg.direction_scale_m`` for ``dirs`` (M, 3) unit vectors, with a
        float32 ``probability`` field ``probs`` (M,) (colour by it in Foxglove).
        """
        d = np.asarray(dirs, dtype=np.float64).reshape(-1, 3)
        p = np.asarray(probs, dtype=np.float64).reshape(-1)
        if len(p) != len(d):
            raise ValueError(f"{len(d)} directions but {len(p)} probabilities")
        xyz = np.asarray(origin_m, np.float64).reshape(1, 3) + d * self.cfg.direction_scale_m
        t = sim_time_ns(t_s)
        self._log(topic, _cloud(t, xyz, p, "probability"), t, fch.PointCloudChannel)

    def log_scalar(self, topic: str, t_s: float, value: float) -> None:
        """A scalar time series on ``topic`` (JSON ``{"t_s", "value"}``), e.g. /planner/lstm_influence."""
        if topic in _CHANNEL_TYPES or topic == "/metrics":
            raise ValueError(f"topic {topic} is reserved for another message type")
        t = sim_time_ns(t_s)
        self._log_json(topic, SCALAR_SCHEMA, {"t_s": float(t_s), "value": _json_value(value)}, t)
