"""Reading episode logs written by ``sim.logs.writer.EpisodeLogger``, robust to truncated or corrupt files.

A finalised file is read through its summary (``mcap.reader``). A file without a valid footer or
summary (the process was killed hard, the disk filled) is streamed record by record until the first
unreadable record; what came before is kept and the result says ``recovered=True`` with a warning.
A file that is not MCAP at all raises ``LogReadError``.
"""

from __future__ import annotations

import json
import math
import struct
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from google.protobuf.message import DecodeError
from mcap.exceptions import InvalidMagic, McapError
from mcap.reader import make_reader
from mcap.records import Channel, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

RECORD_SIZE_LIMIT = 1 << 30      # a corrupt length field must not make us allocate more than 1 GiB
SCALAR_SCHEMA_NAME = "reactive_escape.Scalar"
# What a damaged MCAP stream can raise from mcap's record parsing and chunk decompression (zstandard
# and lz4 errors derive from these or from RuntimeError).
_READ_ERRORS = (McapError, EOFError, OSError, ValueError, struct.error, RuntimeError, KeyError,
                IndexError, MemoryError)


class LogReadError(Exception):
    """The file is missing or not a readable MCAP log."""


def quat_xyzw_to_wxyz(q) -> np.ndarray:
    """A Foxglove ``Quaternion`` message (fields x, y, z, w) as this project's ``[w, x, y, z]`` (4,)."""
    return np.array([q.w, q.x, q.y, q.z], dtype=np.float64)


@dataclass(frozen=True)
class TopicInfo:
    schema: str
    encoding: str
    count: int


@dataclass(frozen=True, eq=False)
class WorldGeometry:
    """``/world`` decoded: boxes (center (3,), size (3,), quat [w,x,y,z]), spheres (center, radius),
    each with an ``is_wall`` flag; scan meshes as (vertices (V, 3), faces (F, 3)). World frame, m."""

    boxes: list[tuple[np.ndarray, np.ndarray, np.ndarray, bool]] = field(default_factory=list)
    spheres: list[tuple[np.ndarray, float, bool]] = field(default_factory=list)
    meshes: list[tuple[np.ndarray, np.ndarray]] = field(default_factory=list)


@dataclass(frozen=True, eq=False)
class EpisodeLog:
    """The decoded series of one log. Times are sim seconds.

    ``pose_t_s`` (T,), ``pose_m`` (T, 3); ``metrics`` the /metrics JSON objects in order;
    ``scalars`` topic -> (t_s (n,), value (n,)); ``world`` is None when not decoded or absent.
    """

    path: str
    recovered: bool
    warning: str | None
    topics: dict[str, TopicInfo]
    metadata: dict[str, dict[str, str]]
    t_first_s: float
    t_last_s: float
    pose_t_s: np.ndarray
    pose_m: np.ndarray
    metrics: list[dict]
    scalars: dict[str, tuple[np.ndarray, np.ndarray]]
    world: WorldGeometry | None
    start_m: np.ndarray | None
    goal_m: np.ndarray | None

    def metric(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(t_s (n,), value (n,)) of a numeric /metrics field; null values become NaN."""
        rows = [m for m in self.metrics if name in m]
        t = np.array([m.get("t_s", np.nan) for m in rows], dtype=np.float64)
        v = np.array([np.nan if m[name] is None else m[name] for m in rows], dtype=np.float64)
        return t, v


@dataclass(frozen=True)
class LogSummary:
    """One episode at a glance. Lengths in m, times in s, query times in ms (NaN when absent)."""

    path: str
    recovered: bool
    warning: str | None
    outcome: str | None
    duration_s: float
    path_length_m: float
    min_clearance_m: float
    query_time_ms_mean: float
    query_time_ms_p95: float
    query_time_ms_max: float
    lstm_influence_mean: float         # /planner/lstm_influence (RNN planners; NaN otherwise)
    lstm_influence_max: float
    n_messages: int
    topics: dict[str, TopicInfo]
    metadata: dict[str, dict[str, str]]

    def to_dict(self) -> dict:
        """JSON-safe (NaN -> None)."""
        d = asdict(self)
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in d.items()}


class _Decoder:
    """Protobuf message classes built from the schemas' FileDescriptorSets, one pool per schema."""

    def __init__(self) -> None:
        self._classes: dict[int, type] = {}

    def decode(self, schema: Schema, data: bytes):
        cls = self._classes.get(schema.id)
        if cls is None:
            fds = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
            pool = descriptor_pool.DescriptorPool()
            for fd in fds.file:
                pool.Add(fd)
            cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name))
            self._classes[schema.id] = cls
        return cls.FromString(data)


def _vec(v) -> np.ndarray:
    return np.array([v.x, v.y, v.z], dtype=np.float64)


def _decode_world(update) -> WorldGeometry:
    g = WorldGeometry()
    for e in update.entities:
        wall = e.id == "walls"
        for c in e.cubes:
            g.boxes.append((_vec(c.pose.position), _vec(c.size), quat_xyzw_to_wxyz(c.pose.orientation), wall))
        for s in e.spheres:
            g.spheres.append((_vec(s.pose.position), 0.5 * float(s.size.x), wall))
        for tri in e.triangles:
            v = np.array([(p.x, p.y, p.z) for p in tri.points], dtype=np.float64).reshape(-1, 3)
            idx = np.asarray(tri.indices, dtype=np.int64)
            f = idx.reshape(-1, 3) if len(idx) else np.arange(len(v) - len(v) % 3).reshape(-1, 3)
            g.meshes.append((v, f))
    return g


class _Accumulator:
    """Collects what the summary and plots need from records, in file or log-time order."""

    def __init__(self, geometry: bool) -> None:
        self.geometry = geometry
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.counts: dict[int, int] = {}
        self.metadata: dict[str, dict[str, str]] = {}
        self.t_ns: list[int] = []
        self.pose: list[tuple[float, float, float, float]] = []
        self.metrics: list[dict] = []
        self.scalars: dict[str, list[tuple[float, float]]] = {}
        self.world: WorldGeometry | None = None
        self.markers: dict[str, np.ndarray] = {}
        self.n_undecodable = 0
        self.decoder = _Decoder()

    def add(self, record) -> None:
        if isinstance(record, Schema):
            self.schemas[record.id] = record
        elif isinstance(record, Channel):
            self.channels[record.id] = record
        elif isinstance(record, Metadata):
            self.metadata[record.name] = dict(record.metadata)
        elif isinstance(record, Message):
            self.message(record)

    def message(self, msg: Message) -> None:
        channel = self.channels.get(msg.channel_id)
        if channel is None:
            self.n_undecodable += 1
            return
        self.counts[msg.channel_id] = self.counts.get(msg.channel_id, 0) + 1
        self.t_ns.append(msg.log_time)
        schema = self.schemas.get(channel.schema_id)
        try:
            self._decode(channel.topic, schema, msg)
        except (DecodeError, ValueError, TypeError, KeyError, AttributeError):
            self.n_undecodable += 1

    def _decode(self, topic: str, schema: Schema | None, msg: Message) -> None:
        t_s = msg.log_time * 1e-9
        if topic == "/pose":
            p = self.decoder.decode(schema, msg.data).pose.position
            self.pose.append((t_s, p.x, p.y, p.z))
        elif topic == "/metrics":
            self.metrics.append({"t_s": t_s, **json.loads(msg.data)})
        elif schema is not None and schema.name == SCALAR_SCHEMA_NAME:
            value = json.loads(msg.data).get("value")
            self.scalars.setdefault(topic, []).append((t_s, np.nan if value is None else float(value)))
        elif topic in ("/start", "/goal"):
            update = self.decoder.decode(schema, msg.data)
            self.markers[topic[1:]] = _vec(update.entities[0].spheres[0].pose.position)
        elif topic == "/world" and self.geometry:
            self.world = _decode_world(self.decoder.decode(schema, msg.data))

    def result(self, path: Path, recovered: bool, warning: str | None) -> EpisodeLog:
        topics = {}
        for cid, n in sorted(self.counts.items()):
            ch = self.channels[cid]
            schema = self.schemas.get(ch.schema_id)
            topics[ch.topic] = TopicInfo(schema.name if schema else "", ch.message_encoding, n)
        if self.n_undecodable:
            extra = f"{self.n_undecodable} message(s) could not be decoded"
            warning = f"{warning}; {extra}" if warning else extra
        pose = np.asarray(self.pose, dtype=np.float64).reshape(-1, 4)
        t = np.asarray(self.t_ns, dtype=np.int64)
        return EpisodeLog(
            path=str(path), recovered=recovered, warning=warning, topics=topics, metadata=self.metadata,
            t_first_s=float(t.min()) * 1e-9 if len(t) else math.nan,
            t_last_s=float(t.max()) * 1e-9 if len(t) else math.nan,
            pose_t_s=pose[:, 0], pose_m=pose[:, 1:], metrics=self.metrics,
            scalars={k: (np.array([a for a, _ in v]), np.array([b for _, b in v]))
                     for k, v in self.scalars.items()},
            world=self.world, start_m=self.markers.get("start"), goal_m=self.markers.get("goal"))


def _read_indexed(f, geometry: bool) -> _Accumulator | None:
    """Read a finalised file through its summary; None when it has no usable summary."""
    try:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
    except _READ_ERRORS:
        return None
    if summary is None or not summary.chunk_indexes:
        return None
    acc = _Accumulator(geometry)
    try:
        for record in (*summary.schemas.values(), *summary.channels.values(), *reader.iter_metadata()):
            acc.add(record)
        for _, _, msg in reader.iter_messages(log_time_order=True):
            acc.message(msg)
    except _READ_ERRORS:
        return None         # a damaged chunk behind a valid summary: stream instead
    return acc


def _read_streaming(f, geometry: bool) -> tuple[_Accumulator, str | None]:
    """Stream records until the footer or the first unreadable record; the error text, if any."""
    f.seek(0)
    acc = _Accumulator(geometry)
    records = iter(StreamReader(f, validate_crcs=True, record_size_limit=RECORD_SIZE_LIMIT).records)
    while True:
        try:
            record = next(records)
        except StopIteration:
            return acc, "file ends without a footer"
        except InvalidMagic:
            raise
        except _READ_ERRORS as e:
            return acc, f"{type(e).__name__}: {e}" if str(e) else type(e).__name__
        if isinstance(record, Footer):
            return acc, None
        acc.add(record)


def read_episode(path: str | Path, geometry: bool = True) -> EpisodeLog:
    """Decode a log (``geometry``: also decode /world). Raises ``LogReadError`` if unreadable."""
    path = Path(path)
    if not path.is_file():
        raise LogReadError(f"{path}: no such file")
    try:
        with path.open("rb") as f:
            acc = _read_indexed(f, geometry)
            if acc is not None:
                return acc.result(path, recovered=False, warning=None)
            acc, err = _read_streaming(f, geometry)
    except InvalidMagic as e:
        raise LogReadError(f"{path}: not an MCAP file ({e})") from e
    except OSError as e:
        raise LogReadError(f"{path}: {e.strerror or e}") from e
    if err is None:
        return acc.result(path, recovered=False, warning=None)
    n = sum(acc.counts.values())
    if n == 0:
        raise LogReadError(f"{path}: damaged MCAP log with no recoverable messages ({err})")
    warning = f"{path}: truncated or corrupt log ({err}); recovered {n} message(s) before the damage"
    return acc.result(path, recovered=True, warning=warning)


def _nan_stat(fn, v: np.ndarray) -> float:
    v = v[np.isfinite(v)]
    return float(fn(v)) if len(v) else math.nan


def summarize(log: EpisodeLog) -> LogSummary:
    """The ``LogSummary`` of a decoded log: outcome = the last /metrics ``outcome``."""
    outcomes = [m["outcome"] for m in log.metrics if m.get("outcome") is not None]
    steps = np.diff(log.pose_m, axis=0)
    _, clearance = log.metric("clearance_m")
    _, query = log.metric("query_time_ms")
    influence = log.scalars.get("/planner/lstm_influence", (None, np.array([])))[1]
    duration = log.t_last_s - log.t_first_s
    return LogSummary(
        path=log.path, recovered=log.recovered, warning=log.warning,
        outcome=outcomes[-1] if outcomes else None,
        duration_s=float(duration) if math.isfinite(duration) else math.nan,
        path_length_m=float(np.linalg.norm(steps, axis=1).sum()),
        min_clearance_m=_nan_stat(np.min, clearance),
        query_time_ms_mean=_nan_stat(np.mean, query),
        query_time_ms_p95=_nan_stat(lambda v: np.percentile(v, 95), query),
        query_time_ms_max=_nan_stat(np.max, query),
        lstm_influence_mean=_nan_stat(np.mean, influence),
        lstm_influence_max=_nan_stat(np.max, influence),
        n_messages=sum(t.count for t in log.topics.values()),
        topics=log.topics, metadata=log.metadata)


def read_log(path: str | Path) -> LogSummary:
    """Summarise the log at ``path`` (see ``LogSummary``); raises ``LogReadError`` if unreadable."""
    return summarize(read_episode(path, geometry=False))
