"""Episode logging (sim.logs.writer), reading (sim.logs.reader) and the inspect CLI (sim.inspect)."""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from scenes.world import Box, Sphere, TriMesh, World
from sim.logs.reader import LogReadError, _Decoder, read_episode, read_log
from sim.logs.writer import EpisodeLogger, LoggerConfig, quat_wxyz_to_xyzw, run_metadata

ROOT = Path(__file__).resolve().parents[1]
N_STEPS = 50
DT_S = 0.04
SPEED_MPS = 1.5
TRAJ_EVERY = 5
CONFIG = {"world": "synthetic", "sensor": {"n_rays": 64, "noise_std": 0.0}, "loop": {"max_steps": 50}}
# Small chunks so a file cut at 60 % still holds complete chunks (the default is 256 KiB).
SMALL_CHUNKS = LoggerConfig(chunk_size_bytes=8 * 1024, trajectory_every=TRAJ_EVERY)
EXPECTED = {"/world": ("foxglove.SceneUpdate", 1), "/start": ("foxglove.SceneUpdate", 1),
            "/goal": ("foxglove.SceneUpdate", 1), "/tf": ("foxglove.FrameTransform", N_STEPS),
            "/pose": ("foxglove.PoseInFrame", N_STEPS),
            "/trajectory": ("foxglove.SceneUpdate", math.ceil(N_STEPS / TRAJ_EVERY)),
            "/rays": ("foxglove.PointCloud", N_STEPS), "/rmp": ("foxglove.SceneUpdate", N_STEPS),
            "/metrics": ("reactive_escape.Metrics", N_STEPS),
            "/planner/output": ("foxglove.PointCloud", N_STEPS),
            "/planner/lstm_influence": ("reactive_escape.Scalar", N_STEPS)}


def _world() -> World:
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0.5]], dtype=float) + [4.0, 4.0, 0.0]
    mesh = TriMesh(v, np.array([[0, 1, 2], [1, 3, 2]]), name="scan")
    wall = Box((5.0, -0.05, 2.5), (10.0, 0.1, 5.0))
    prims = (Sphere((3.0, 1.0, 1.0), 0.5), Box((6.0, -1.0, 1.0), (1.0, 2.0, 1.0), (0.9239, 0, 0, 0.3827)),
             wall)
    return World("synthetic", (0, -5, 0), (10, 5, 5), prims, (mesh,), meta={"n_walls": 1})


def _log_episode(path: Path, world: World) -> None:
    """A straight flight along +x at SPEED_MPS for N_STEPS steps; every topic logged."""
    rng = np.random.default_rng(0)
    md = run_metadata(CONFIG, seed=7, world_spec="synthetic:3", world_hash=world.content_hash())
    with EpisodeLogger(path, md, config=SMALL_CHUNKS) as log:
        log.log_world(world)
        log.log_start_goal([0.0, 0.0, 1.0], [10.0, 0.0, 1.0])
        path_m = []
        for k in range(N_STEPS):
            t = (k + 1) * DT_S
            pos = np.array([SPEED_MPS * t, 0.0, 1.0])
            path_m.append(pos)
            dirs = rng.normal(size=(64, 3))
            dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
            dist = rng.uniform(0.5, 12.0, 64)
            log.log_state(t, pos, [1.0, 0.0, 0.0, 0.0])
            log.log_trajectory(t, np.asarray(path_m))
            log.log_rays(t, pos, dirs, dist, max_range_m=10.0)
            log.log_rmp(t, pos, [("goal", [1.0, 0, 0]), ("obstacle", [0, 0.5, 0]), ("resolved", [1, .5, 0])])
            log.log_direction_distribution(t, pos, dirs, np.full(64, 1 / 64))
            log.log_scalar("/planner/lstm_influence", t, k / N_STEPS)
            log.log_metrics(t, {"step": k, "query_time_ms": float(k + 1), "speed_mps": SPEED_MPS,
                                "clearance_m": 2.0 - 0.01 * k if k else math.inf,
                                "outcome": "success" if k == N_STEPS - 1 else "running"})


@pytest.fixture(scope="module")
def episode(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("log") / "episode.mcap"
    _log_episode(path, _world())
    return path


def _inspect(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "sim.inspect", *args], cwd=ROOT, capture_output=True,
                          text=True, timeout=120)


def test_topics_schemas_and_counts(episode):
    with episode.open("rb") as f:
        summary = make_reader(f).get_summary()
    counts = summary.statistics.channel_message_counts
    got = {ch.topic: (summary.schemas[ch.schema_id].name, counts[cid])
           for cid, ch in summary.channels.items()}
    assert got == EXPECTED


def test_log_times_are_sim_time(episode):
    with episode.open("rb") as f:
        reader = make_reader(f)
        times = [m.log_time for _, ch, m in reader.iter_messages(topics=["/pose"])]
    assert times == [round((k + 1) * DT_S * 1e9) for k in range(N_STEPS)]


def test_metadata_round_trips(episode):
    s = read_log(episode)
    run = s.metadata["run"]
    assert json.loads(run["config"]) == CONFIG
    assert run["seed"] == "7" and run["world_spec"] == "synthetic:3"
    assert run["world_hash"] == _world().content_hash()
    assert run["git_revision"]
    packages = {"mujoco", "numpy", "torch", "jax", "foxglove-sdk", "reactive-escape"}
    assert packages <= set(s.metadata["versions"])


def test_quaternion_conversion():
    s = math.sqrt(0.5)
    assert quat_wxyz_to_xyzw([s, 0.0, 0.0, s]) == pytest.approx((0.0, 0.0, s, s))
    assert quat_wxyz_to_xyzw([2.0, 0.0, 0.0, 0.0]) == pytest.approx((0.0, 0.0, 0.0, 1.0))
    with pytest.raises(ValueError):
        quat_wxyz_to_xyzw([0.0, 0.0, 0.0, 0.0])


def _first_decoded(path: Path, topic: str):
    with path.open("rb") as f:
        schema, _, msg = next(make_reader(f).iter_messages(topics=[topic]))
    return _Decoder().decode(schema, msg.data)


def test_tf_carries_xyzw_rotation(tmp_path):
    path = tmp_path / "tf.mcap"
    q_wxyz = np.array([0.5, 0.5, -0.5, 0.5])
    with EpisodeLogger(path, {}) as log:
        log.log_state(1.25, [1.0, 2.0, 3.0], q_wxyz)
    tf = _first_decoded(path, "/tf")
    assert (tf.parent_frame_id, tf.child_frame_id) == ("world", "base_link")
    r = tf.rotation
    assert (r.x, r.y, r.z, r.w) == pytest.approx((0.5, -0.5, 0.5, 0.5))
    assert (tf.translation.x, tf.translation.y, tf.translation.z) == (1.0, 2.0, 3.0)
    assert (tf.timestamp.seconds, tf.timestamp.nanos) == (1, 250_000_000)


def test_rays_cloud_holds_hits_only(episode):
    cloud = _first_decoded(episode, "/rays")
    rng = np.random.default_rng(0)
    rng.normal(size=(64, 3))
    n_hits = int((rng.uniform(0.5, 12.0, 64) < 10.0).sum())      # replays the first step's draws
    assert [f.name for f in cloud.fields] == ["x", "y", "z", "distance"]
    assert cloud.point_stride == 16 and len(cloud.data) == 16 * n_hits
    xyzd = np.frombuffer(cloud.data, dtype=np.float32).reshape(-1, 4)
    origin = np.array([SPEED_MPS * DT_S, 0.0, 1.0])
    np.testing.assert_allclose(np.linalg.norm(xyzd[:, :3] - origin, axis=1), xyzd[:, 3], rtol=1e-5)
    assert cloud.frame_id == "world"


def test_box_orientation_reaches_the_file(episode):
    boxes = read_episode(episode).world.boxes
    obstacle = next(b for b in boxes if not b[3])
    np.testing.assert_allclose(obstacle[2], np.array([0.9239, 0, 0, 0.3827]) / np.hypot(0.9239, 0.3827))
    assert sum(b[3] for b in boxes) == 1          # the wall is flagged


def test_refuses_overwrite(episode, tmp_path):
    size = episode.stat().st_size
    with pytest.raises(FileExistsError):
        EpisodeLogger(episode, {})
    assert episode.stat().st_size == size
    target = tmp_path / "again.mcap"
    target.write_bytes(b"old")
    with EpisodeLogger(target, {"seed": "1"}, force=True) as log:
        log.log_state(0.0, [0, 0, 0], [1, 0, 0, 0])
    assert read_log(target).topics["/pose"].count == 1


def test_summary_values(episode):
    s = read_log(episode)
    assert not s.recovered and s.warning is None
    assert s.outcome == "success"
    assert s.duration_s == pytest.approx(N_STEPS * DT_S)        # /world at t = 0 ... last step
    assert s.path_length_m == pytest.approx(SPEED_MPS * DT_S * (N_STEPS - 1))
    assert s.min_clearance_m == pytest.approx(2.0 - 0.01 * (N_STEPS - 1))
    assert s.query_time_ms_mean == pytest.approx((N_STEPS + 1) / 2)
    assert s.query_time_ms_max == pytest.approx(N_STEPS)
    assert s.query_time_ms_p95 == pytest.approx(np.percentile(np.arange(1, N_STEPS + 1), 95))
    assert s.lstm_influence_mean == pytest.approx((N_STEPS - 1) / 2 / N_STEPS)   # k / N, k = 0..N-1
    assert s.lstm_influence_max == pytest.approx((N_STEPS - 1) / N_STEPS)
    assert {t: (i.schema, i.count) for t, i in s.topics.items()} == EXPECTED


def test_truncated_log_is_recovered(episode, tmp_path):
    cut = tmp_path / "cut.mcap"
    data = episode.read_bytes()
    cut.write_bytes(data[: int(0.6 * len(data))])
    s = read_log(cut)
    assert s.recovered and "truncated" in s.warning
    assert 0 < s.topics["/pose"].count < N_STEPS
    r = _inspect(str(cut))
    assert r.returncode == 0, r.stderr
    assert r.stderr.startswith("warning:") and "outcome" in r.stdout


def test_garbage_file_fails_with_one_line(tmp_path):
    bad = tmp_path / "garbage.mcap"
    bad.write_bytes(np.random.default_rng(1).bytes(4096))
    with pytest.raises(LogReadError):
        read_log(bad)
    r = _inspect(str(bad))
    assert r.returncode != 0 and r.stdout == ""
    assert len(r.stderr.strip().splitlines()) == 1
    r = _inspect(str(tmp_path / "missing.mcap"))
    assert r.returncode != 0 and len(r.stderr.strip().splitlines()) == 1


def test_sigterm_leaves_finalised_file(tmp_path):
    path = tmp_path / "killed.mcap"
    script = textwrap.dedent(f"""
        import itertools, sys
        from pathlib import Path
        from sim.logs.writer import EpisodeLogger
        with EpisodeLogger(Path({str(path)!r}), {{"seed": "0"}}) as log:
            for k in itertools.count():
                log.log_state(k * 0.01, [k * 0.01, 0.0, 1.0], [1.0, 0.0, 0.0, 0.0])
                log.log_metrics(k * 0.01, {{"step": k, "outcome": "running"}})
                if k == 200:
                    print("ready", flush=True)
    """)
    proc = subprocess.Popen([sys.executable, "-c", script], cwd=ROOT, stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "ready"
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=60) == -signal.SIGTERM
    with path.open("rb") as f:
        summary = make_reader(f).get_summary()           # footer + summary were written
    assert summary is not None and summary.statistics.message_count > 400
    s = read_log(path)
    assert not s.recovered and s.topics["/pose"].count > 200 and s.metadata["run"]["seed"] == "0"


@pytest.fixture
def default_sigint():
    """Python's default SIGINT handler for the test: a shell's background job inherits SIGINT
    ignored, and the logger leaves an ignored signal ignored (by design)."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


def test_sigint_finalises_then_raises_keyboard_interrupt(tmp_path, default_sigint):
    path = tmp_path / "int.mcap"
    with pytest.raises(KeyboardInterrupt):
        with EpisodeLogger(path, {"seed": "2"}) as log:
            log.log_state(0.0, [0, 0, 0], [1, 0, 0, 0])
            signal.raise_signal(signal.SIGINT)
    assert log.closed and signal.getsignal(signal.SIGINT) is signal.default_int_handler
    s = read_log(path)
    assert not s.recovered and s.topics["/pose"].count == 1


def test_signal_handlers_restored(tmp_path):
    before = signal.getsignal(signal.SIGTERM)
    with EpisodeLogger(tmp_path / "h.mcap", {}) as log:
        assert signal.getsignal(signal.SIGTERM) != before
        log.log_state(0.0, [0, 0, 0], [1, 0, 0, 0])
    assert signal.getsignal(signal.SIGTERM) == before


def test_inspect_json_and_plot(episode, tmp_path):
    png = tmp_path / "episode.png"
    r = _inspect(str(episode), "--json", "--plot", str(png))
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["outcome"] == "success" and out["topics"]["/pose"]["count"] == N_STEPS
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
