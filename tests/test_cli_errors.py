"""The rough edges a new user hits: every one is one line on stderr and a non-zero exit, no traceback.

What only a process can show (the exit status and stderr of ``python -m ...``) goes through a
subprocess for representative cases; the rest calls the CLIs' ``main`` in-process (seconds of imports
saved per case) and checks the same thing: an exception escaping ``main`` is the traceback a user
would see (the test errors), and a warning under Python's default filters is added to the captured
stderr as the interpreter would print it (so the one-line check fails). ``sim.evaluate``'s worker
pool is a real spawn pool either way. The one tolerated extra on stderr is ``sim.evaluate``'s
progress bar before an error in a run that had started (``_error_after_progress``).
"""

from __future__ import annotations

import csv
import json
import os
import re
import shutil
import subprocess
import sys
import time
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pytest

from planner.learned import weights_path
from scenes.generators import MAX_COUNT
from scenes.sampling import SamplingConfig, SamplingError, episode_rng, sample_pair
from scenes.scene import load_scene
from sim import evaluate
from sim import run as sim_run
from sim.config import resolve_config
from sim.configtree import config_hash
from sim.eval import runner
from sim.logs.reader import read_log

FFN, SFFN = weights_path("ffn"), weights_path("sffn")
needs_weights = pytest.mark.skipif(not (FFN.is_file() and SFFN.is_file()), reason="shipped weights absent")
# the fixed protocol's start/goal: no start/goal sampling (and its geodesic) before the error
RUN = ("--world", "sphere_box:30", "--protocol", "fixed", "--no-log")
EVAL = ("--world", "sphere_box:30", "--planner", "baseline", "--max-steps", "50", "--jobs", "1")
# a tqdm progress line (sim.evaluate's bar, on stderr) as it reads after splitting at \r and \n
PROGRESS = re.compile(r"^.*\|\s*\d+/\d+ \[[^\]]*\]$")


@pytest.fixture(scope="module", autouse=True)
def _use_scene_cache(scene_cache):
    """Every test here shares the session scene cache (see conftest.py)."""
    return scene_cache


def _subprocess(cwd: Path, module: str, *args: str) -> tuple[int, str, str, float]:
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", module, *args], cwd=cwd, capture_output=True, text=True,
                       env=os.environ.copy(), timeout=120)
    return r.returncode, r.stdout, r.stderr, time.perf_counter() - t0


def _in_process(capfd, main, argv: list[str]) -> tuple[int, str, str]:
    """``main(argv)`` under Python's default warning filters; (exit status, stdout, stderr with the
    warnings it would have printed)."""
    capfd.readouterr()
    with warnings.catch_warnings(record=True) as caught:
        warnings.resetwarnings()   # the interpreter's defaults: what a user's shell would print
        for category in (DeprecationWarning, PendingDeprecationWarning, ImportWarning, ResourceWarning):
            warnings.filterwarnings("ignore", category=category)
        try:
            rc = main(argv)
        except SystemExit as e:  # argparse
            rc = e.code
    out, err = capfd.readouterr()
    # as the interpreter would print them on stderr (two lines each: location and source line)
    err += "".join(warnings.formatwarning(w.message, w.category, w.filename, w.lineno) for w in caught)
    return rc, out, err


def _one_line_error(prog: str, rc: int, out: str, err: str) -> str:
    assert rc != 0, (out, err)
    assert "Traceback" not in err, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"{prog}: error: "), lines[0]
    return lines[0]


# the two CLIs that fly a planner, with the flags of a valid run of each
CLIS = [(sim_run.main, "sim.run", list(RUN)),
        (evaluate.main, "sim.evaluate", ["--world", "sphere_box:30", "--runs", "1", "--out", "x.csv"])]


# ------------------------------------------------------------------------------ corrupt checkpoints


@pytest.fixture(scope="module")
def bad_checkpoints(tmp_path_factory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("checkpoints")
    out = {"random": d / "random.pt", "truncated": d / "truncated.pt", "other_arch": SFFN,
           "empty": d / "empty.pt"}
    out["random"].write_bytes(np.random.default_rng(0).bytes(64 * 1024))
    data = FFN.read_bytes() if FFN.is_file() else b""
    out["truncated"].write_bytes(data[: len(data) // 2])
    out["empty"].write_bytes(b"")
    return out


CHECKPOINT_MESSAGE = {"random": "not a torch checkpoint", "truncated": "not a torch checkpoint",
                      "other_arch": "model type 'sffn', expected ffn", "empty": "not a torch checkpoint"}


@needs_weights
def test_random_bytes_checkpoint_through_the_shell(bad_checkpoints, tmp_path):
    """The brief's command as a user types it."""
    bad = bad_checkpoints["random"]
    rc, out, err, _ = _subprocess(tmp_path, "sim.run", "--world", "sphere_box:30", "--planner", "ffn",
                                  "--weights", str(bad), "--no-log")
    line = _one_line_error("sim.run", rc, out, err)
    assert str(bad) in line and "not a torch checkpoint" in line
    assert out == "" and not (tmp_path / "runs").exists()


@needs_weights
@pytest.mark.parametrize("case", ["truncated", "other_arch", "empty"])
def test_corrupt_checkpoint_sim_run(bad_checkpoints, case, capfd):
    bad = bad_checkpoints[case]
    line = _one_line_error("sim.run", *_in_process(
        capfd, sim_run.main, [*RUN, "--planner", "ffn", "--weights", str(bad)]))
    assert str(bad) in line and CHECKPOINT_MESSAGE[case] in line


@needs_weights
@pytest.mark.parametrize("case", ["random", "truncated", "other_arch"])
def test_corrupt_checkpoint_sim_evaluate(bad_checkpoints, case, tmp_path, capfd):
    bad, out_csv = bad_checkpoints[case], tmp_path / "e.csv"
    line = _one_line_error("sim.evaluate", *_in_process(capfd, evaluate.main, [
        "--world", "sphere_box:30", "--planner", "ffn", "--weights", str(bad), "--runs", "2", "--jobs", "1",
        "--out", str(out_csv)]))
    assert str(bad) in line and CHECKPOINT_MESSAGE[case] in line
    assert not out_csv.exists()                      # refused before any worker or file


@needs_weights
def test_checkpoint_with_corrupted_weights_is_refused(tmp_path, capfd):
    """A checkpoint whose zip directory is intact but whose tensor bytes are damaged (a bad copy or a
    bit flip on disk): the archive carries a CRC-32 of every member, so this is detectable."""
    bad = tmp_path / "bitflip.pt"
    data = bytearray(FFN.read_bytes())
    with zipfile.ZipFile(FFN) as z:
        member = max(z.infolist(), key=lambda i: i.file_size)   # the largest weight tensor
        start = member.header_offset + 30 + len(member.filename.encode()) + len(member.extra)
    data[start + 1000: start + 1064] = np.full(16, 1.0, np.float32).tobytes()   # plausible weights
    bad.write_bytes(bytes(data))
    with zipfile.ZipFile(bad) as z:
        assert z.testzip() == member.filename          # the damage is visible to a CRC check
    line = _one_line_error("sim.run", *_in_process(
        capfd, sim_run.main, [*RUN, "--planner", "ffn", "--weights", str(bad), "--max-steps", "5"]))
    assert str(bad) in line


@needs_weights
@pytest.mark.parametrize("main,prog,extra", CLIS)
def test_weights_for_a_planner_without_weights(main, prog, extra, capfd, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    line = _one_line_error(prog, *_in_process(capfd, main, [*extra, "--planner", "baseline", "--weights",
                                                            str(FFN)]))
    assert "'baseline' loads no weights" in line and "--weights" in line
    assert not (tmp_path / "x.csv").exists()


# ------------------------------------------------------------------------------ config errors

CONFIG_CASES = {
    "unknown key": (["--set", "planner.obstacle.nope=1"],
                    ["'planner.obstacle.nope'", "planner.obstacle has eta_rep, eta_damp"]),
    "bad type": (["--set", "planner.obstacle.eta_rep=abc"],
                 ["planner.obstacle.eta_rep: expected float, got 'abc'"]),
    "no equals": (["--set", "planner.obstacle.eta_rep"], ["--set expects KEY=VALUE"]),
    "missing config": (["--config", "{tmp}/missing.toml"], ["missing.toml not found"]),
    "malformed config": (["--config", "{tmp}/bad.toml"], ["bad.toml", "line 2"]),
    "unknown key in config": (["--config", "{tmp}/unknown.toml"], ["'planner.obstacle.nope'"]),
}


@pytest.mark.parametrize("case", sorted(CONFIG_CASES))
@pytest.mark.parametrize("main,prog,extra", CLIS)
def test_bad_set_or_config_file(case, main, prog, extra, capfd, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "bad.toml").write_text("[planner.obstacle]\neta_rep = = 3\n")
    (tmp_path / "unknown.toml").write_text("[planner.obstacle]\nnope = 3.0\n")
    args, wants = CONFIG_CASES[case]
    args = [a.format(tmp=tmp_path) for a in args]
    line = _one_line_error(prog, *_in_process(capfd, main, [*extra, "--planner", "baseline", *args]))
    for want in wants:
        assert want in line
    assert not (tmp_path / "x.csv").exists() and not (tmp_path / "runs").exists()


def test_non_finite_gain_is_refused_naming_the_key(capfd, tmp_path, monkeypatch):
    """``eta_rep=nan`` parses as a float; it must be refused up front, not fail mid-flight."""
    monkeypatch.chdir(tmp_path)
    line = _one_line_error("sim.run", *_in_process(capfd, sim_run.main, [
        "--world", "sphere_box:0:0", "--start", "1,1,1", "--goal", "9,9,9", "--planner", "baseline",
        "--max-steps", "20", "--no-log", "--set", "planner.obstacle.eta_rep=nan"]))
    assert "planner.obstacle.eta_rep" in line


# ------------------------------------------------------------------------------ worlds


def test_absurd_obstacle_count_returns_at_once(tmp_path, capfd):
    rc, out, err, wall = _subprocess(tmp_path, "sim.run", "--world", "sphere_box:99999999", "--no-log")
    line = _one_line_error("sim.run", rc, out, err)
    assert "sphere_box:99999999" in line and f"0..{MAX_COUNT['sphere_box']}" in line
    assert wall < 60                                   # the interpreter's imports, not a generator
    t0 = time.perf_counter()
    line = _one_line_error("sim.run", *_in_process(capfd, sim_run.main, ["--world", "planes:123456789",
                                                                         "--no-log"]))
    assert time.perf_counter() - t0 < 3 and f"0..{MAX_COUNT['planes']}" in line


@pytest.mark.parametrize("world", ["~nosuchuser_of_this_machine/world.ply", "w" * 300])
def test_unusable_world_paths_are_one_line_errors(world, capfd, tmp_path, monkeypatch):
    """An unknown ``~user`` or an over-long name is a bad world spec like any other."""
    monkeypatch.chdir(tmp_path)
    line = _one_line_error("sim.run", *_in_process(capfd, sim_run.main, ["--world", world, "--no-log"]))
    assert world[:40] in line


# ------------------------------------------------------------------------------ evaluation


def _rows(path: Path) -> list[dict]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def _error_after_progress(prog: str, rc: int, out: str, err: str) -> str:
    """The one error line of a run that had started (its progress bar precedes it on stderr)."""
    assert rc != 0 and out == "" and "Traceback" not in err, err
    lines = [s for s in re.split(r"[\r\n]+", err.strip()) if s.strip()]
    assert lines and all(PROGRESS.match(s) for s in lines[:-1]), lines
    assert lines[-1].startswith(f"{prog}: error: ")
    return lines[-1]


@pytest.fixture(scope="module")
def sampling_case(scene_cache):
    """Sampling rules under which episode 0 of sphere_box:0 finds a start/goal pair and episode 1
    cannot (an empty box: the pair's separation alone decides), and the protocol seed that gives it."""
    cfg = SamplingConfig(min_separation_m=8.0, max_tries=2, require_no_los=False)
    esdf = [load_scene(f"sphere_box:0:{i}").esdf for i in (0, 1)]

    def ok(seed: int, i: int) -> bool:
        try:
            sample_pair(esdf[i], episode_rng(seed, i), cfg)
            return True
        except SamplingError:
            return False
    seed = next(s for s in range(500) if ok(s, 0) and not ok(s, 1))
    return cfg, seed


def test_unsampleable_episode_names_it_and_keeps_the_rows_before(sampling_case, tmp_path, capfd):
    cfg, seed = sampling_case
    out = tmp_path / "s.csv"
    argv = ["--world", "sphere_box:0", "--planner", "baseline", "--max-steps", "50", "--jobs", "1",
            "--seed", str(seed), "--runs", "3", "--out", str(out),
            "--set", f"world.sampling.min_separation_m={cfg.min_separation_m}",
            "--set", f"world.sampling.max_tries={cfg.max_tries}",
            "--set", "world.sampling.require_no_los=false"]
    line = _error_after_progress("sim.evaluate", *_in_process(capfd, evaluate.main, argv))
    assert line.startswith("sim.evaluate: error: episode 1: no start/goal pair after 2 tries"), line
    assert line.endswith(f"(1 rows kept in {out})")
    rows = _rows(out)
    assert [r["episode"] for r in rows] == ["0"] and rows[0]["world"] == "sphere_box:0:0"
    assert runner.read_rows(out) == rows


@pytest.fixture(scope="module")
def two_episodes(tmp_path_factory):
    out = tmp_path_factory.mktemp("resume") / "F.csv"
    assert evaluate.main([*EVAL, "--runs", "2", "--out", str(out)]) == 0
    return out


def test_resume_with_a_changed_gain_is_refused(two_episodes, tmp_path, capfd):
    out = tmp_path / "F.csv"
    shutil.copy(two_episodes, out)
    shutil.copy(runner.config_dump_path(two_episodes), runner.config_dump_path(out))
    before, dump_before = out.read_bytes(), runner.config_dump_path(out).read_bytes()
    line = _one_line_error("sim.evaluate", *_in_process(capfd, evaluate.main, [
        *EVAL, "--set", "planner.obstacle.eta_rep=100", "--runs", "3", "--out", str(out)]))
    assert "another run" in line and "differing keys: planner.obstacle.eta_rep)" in line and "--out" in line
    assert out.read_bytes() == before and runner.config_dump_path(out).read_bytes() == dump_before


def test_config_dump_holds_the_tree_and_every_rows_hash(two_episodes):
    dump = json.loads(runner.config_dump_path(two_episodes).read_text())
    assert set(dump) == {"config_hash", "config"}
    cfg = resolve_config([("world.spec", "sphere_box:30"), ("planner.name", "baseline"),
                          ("loop.max_steps", 50)])
    assert dump["config"] == cfg.identity() and dump["config"]["planner"]["obstacle"]["eta_rep"] == 88.0
    assert dump["config_hash"] == config_hash(dump["config"]) == cfg.identity_hash()
    rows = _rows(two_episodes)
    assert sorted(r["episode"] for r in rows) == ["0", "1"]
    assert {r["config_hash"] for r in rows} == {dump["config_hash"]}


# ------------------------------------------------------------------------------ run identity


def test_run_json_line_and_log_carry_the_config_hash_and_tree(tmp_path, capfd):
    log = tmp_path / "run.mcap"
    argv = ["--world", "sphere_box:0:0", "--planner", "baseline", "--start", "1,1,1", "--goal", "9,9,9",
            "--max-steps", "20", "--set", "planner.obstacle.eta_rep=70", "--log", str(log)]
    rc, out, err = _in_process(capfd, sim_run.main, argv)
    assert rc == 0, err
    rec = json.loads(out.strip().splitlines()[-1])
    cfg = resolve_config([("world.spec", "sphere_box:0:0"), ("planner.name", "baseline"),
                          ("loop.max_steps", 20), ("planner.obstacle.eta_rep", "70")])
    assert rec["config_hash"] == cfg.identity_hash() and rec["log"] == str(log)
    run = read_log(log).metadata["run"]
    assert run["config_hash"] == rec["config_hash"]
    tree = json.loads(run["config"])                   # the whole tree, the episode's choice included
    assert tree["planner"]["obstacle"]["eta_rep"] == 70.0 and tree["start_m"] == [1.0, 1.0, 1.0]
    identity = {k: v for k, v in tree.items() if k not in ("episode", "start_m", "goal_m", "data_dir")}
    assert identity == cfg.identity() and config_hash(identity) == rec["config_hash"]
