"""``python -m sim.run``, ``python -m sim.inspect`` and ``sim.evaluate`` as a user runs them.

The sim.run/inspect checks go through a subprocess (exit status, stderr, files); sim.evaluate runs
in-process through ``main`` (its worker pool is still a real spawn pool, one job).
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import pytest

from sim import evaluate
from sim.config import resolve_config
from sim.eval import runner
from sim.logs.reader import read_log

EMPTY = "sphere_box:0:0"
FLIGHT = ("--world", EMPTY, "--planner", "baseline", "--start", "1,1,1", "--goal", "9,9,9",
          "--max-steps", "40", "--rays", "1024")
REQUIRED = {"world", "planner", "dynamics", "seed", "start", "goal", "outcome", "steps", "sim_time_s",
            "path_length_m", "min_clearance_m", "query_ms_mean", "query_ms_p95"}
EVAL = ("--world", "sphere_box:30", "--planner", "baseline", "--max-steps", "150", "--jobs", "1")


@pytest.fixture(scope="module", autouse=True)
def _use_scene_cache(scene_cache):
    """Every test here shares the session scene cache (see conftest.py)."""
    return scene_cache


def _sim(cwd: Path, *args: str, module: str = "sim.run") -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", module, *args], cwd=cwd, capture_output=True, text=True,
                          env=os.environ.copy(), timeout=300)


def _one_line_error(r: subprocess.CompletedProcess) -> str:
    assert r.returncode != 0 and r.stdout == ""
    assert "Traceback" not in r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    return lines[0]


def test_bad_world_is_one_line_on_stderr(tmp_path):
    line = _one_line_error(_sim(tmp_path, "--world", "no_such_world", "--no-log"))
    assert "no_such_world" in line and "accepted forms" in line
    assert not (tmp_path / "runs").exists()


def test_existing_log_is_not_overwritten_without_force(tmp_path):
    log = tmp_path / "taken.mcap"
    payload = os.urandom(4096)
    log.write_bytes(payload)
    line = _one_line_error(_sim(tmp_path, *FLIGHT, "--log", str(log)))
    assert "exists" in line and "--force" in line
    assert log.read_bytes() == payload


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory):
    """The same flight twice with the default log path, from a fresh working directory."""
    cwd = tmp_path_factory.mktemp("cwd")
    runs = [_sim(cwd, *FLIGHT) for _ in range(2)]
    for r in runs:
        assert r.returncode == 0, r.stderr
    return cwd, [json.loads(r.stdout.strip().splitlines()[-1]) for r in runs], runs


def test_json_line_has_every_key(two_runs):
    _, (rec, _), (run, _) = two_runs
    assert REQUIRED <= set(rec)
    assert rec["world"] == EMPTY and rec["planner"] == "baseline" and rec["dynamics"] == "pointmass"
    assert rec["seed"] == 0 and rec["start"] == [1.0, 1.0, 1.0] and rec["goal"] == [9.0, 9.0, 9.0]
    assert rec["outcome"] == "timeout" and rec["steps"] == 40 and rec["sim_time_s"] == pytest.approx(1.6)
    assert 0 < rec["path_length_m"] < 40 * 0.04 * 5 and rec["min_clearance_m"] == pytest.approx(1.2, abs=0.01)
    assert 0 < rec["query_ms_mean"] and 0 < rec["query_ms_p95"]
    human = run.stdout.strip().splitlines()[0]
    assert human.startswith("TIMEOUT: baseline/pointmass") and rec["log"] in human


def test_default_log_path_never_overwrites(two_runs):
    cwd, recs, _ = two_runs
    logs = sorted((cwd / "runs").glob("*.mcap"))
    assert [p.name for p in logs] == ["sphere_box_0_0-baseline-pointmass-s0-1.mcap",
                                      "sphere_box_0_0-baseline-pointmass-s0.mcap"]
    assert {cwd / r["log"] for r in recs} == set(logs)
    for p in logs:
        s = read_log(p)
        assert not s.recovered and s.outcome == "timeout" and s.topics["/pose"].count == 40


def test_inspect_recovers_a_truncated_log(two_runs, tmp_path):
    cwd, (rec, _), _ = two_runs
    full = read_log(cwd / rec["log"])
    data = (cwd / rec["log"]).read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(0.6 * len(data))])
    r = _sim(tmp_path, str(cut), "--json", module="sim.inspect")
    assert r.returncode == 0, r.stderr
    assert r.stderr.startswith("warning:") and "truncated" in r.stderr
    s = json.loads(r.stdout)
    assert s["recovered"] is True
    assert 0 < s["topics"]["/pose"]["count"] < full.topics["/pose"].count
    assert full.n_messages > s["n_messages"] > 3
    assert s["metadata"]["run"]["seed"] == "0"


# ------------------------------------------------------------------------------------- evaluate


def _rows(path: Path) -> list[dict]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def three_episodes(tmp_path_factory):
    out = tmp_path_factory.mktemp("eval") / "baseline.csv"
    assert evaluate.main([*EVAL, "--runs", "3", "--out", str(out)]) == 0
    return out


def test_evaluate_resumes_after_a_torn_line(three_episodes, tmp_path, capsys):
    out = tmp_path / "resume.csv"
    shutil.copy(three_episodes, out)
    before = _rows(out)
    assert [int(r["episode"]) for r in sorted(before, key=lambda r: int(r["episode"]))] == [0, 1, 2]
    assert [r["world"] for r in before] == [f"sphere_box:30:{int(r['episode'])}" for r in before]
    # A kill inside the last field of a 4th row: every column is there, but the line is unterminated.
    with out.open(newline="") as f:
        lines = f.read().splitlines(keepends=True)
    torn = lines[-1].rstrip("\r\n").split(",")
    torn[list(runner.COLUMNS).index("episode")] = "3"
    torn_text = ",".join(torn)[:-1]
    with out.open("a", newline="") as f:
        f.write(torn_text)
    capsys.readouterr()
    assert evaluate.main([*EVAL, "--runs", "4", "--out", str(out)]) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    after = _rows(out)
    assert after[:3] == before                       # not recomputed: same wall_s and all
    assert len(after) == 4 and after[3]["episode"] == "3" and after[3]["world"] == "sphere_box:30:3"
    assert torn_text not in out.read_text()
    assert all(None not in r.values() and len(r) == len(runner.COLUMNS) for r in after)
    assert summary["episodes"] == 4 and sum(summary["outcomes"].values()) == 4


def test_read_rows_drops_a_torn_line_mid_row(three_episodes, tmp_path):
    out = tmp_path / "torn.csv"
    shutil.copy(three_episodes, out)
    with out.open("a", newline="") as f:
        f.write("sphere_box:30:3,baseline,pointmass,random,0,3,1.2")
    assert runner.read_rows(out) == _rows(three_episodes)


def test_same_episode_same_start_goal_for_every_planner(three_episodes):
    base = {int(r["episode"]): r for r in _rows(three_episodes)}
    cfg = resolve_config([("world.spec", "sphere_box:30"), ("planner.name", "expert"), ("loop.max_steps", 2)])
    keys = ("world", "start_x", "start_y", "start_z", "goal_x", "goal_y", "goal_z")
    starts = set()
    for i in (0, 2):
        row = runner.run_one(cfg, i)
        assert row["planner"] == "expert"
        assert {k: str(row[k]) for k in keys} == {k: base[i][k] for k in keys}
        starts.add(base[i]["start_x"])
    assert len(starts) == 2                           # episodes differ from one another


def test_evaluate_refuses_a_csv_of_another_planner(three_episodes, tmp_path, capsys):
    out = tmp_path / "other.csv"
    shutil.copy(three_episodes, out)
    before = out.read_bytes()
    capsys.readouterr()
    argv = ["--world", "sphere_box:30", "--planner", "expert", "--max-steps", "150", "--jobs", "1"]
    assert evaluate.main([*argv, "--runs", "4", "--out", str(out)]) == 2
    captured = capsys.readouterr()
    err = captured.err.strip().splitlines()
    assert captured.out == "" and len(err) == 1
    assert "another run" in err[0] and "planner.name" in err[0] and "--out" in err[0]
    assert out.read_bytes() == before


def test_evaluate_refuses_rows_of_other_weights(tmp_path):
    """A CSV written with other weights of the same planner is not resumed into (results never mix);
    rows without the column (older files, planners without weights) read as no weights."""
    from planner.registry import planner_identity

    cfg = resolve_config([("world.spec", "sphere_box:30"), ("planner.name", "sffn")])
    row = {"planner": "sffn", "dynamics": "pointmass", "protocol": "random", "seed": "0"}
    current = planner_identity("sffn")
    assert len(current) == 12 and planner_identity("baseline") == ""
    runner.check_identity([row | {"weights": current}], cfg, tmp_path / "x.csv")
    for stale in ("0" * 12, ""):
        with pytest.raises(ValueError, match="another run.*planner.weights_sha256"):
            runner.check_identity([row | {"weights": stale}], cfg, tmp_path / "x.csv")
    base_cfg = resolve_config([("world.spec", "sphere_box:30"), ("planner.name", "baseline")])
    runner.check_identity([row | {"planner": "baseline"}], base_cfg, tmp_path / "x.csv")


def test_evaluate_refuses_rows_of_other_sensor_noise(tmp_path):
    """Noise, ray count and step limit are part of a CSV's identity; rows of files written before
    those columns existed read as the defaults they ran with."""
    cfg = resolve_config([("world.spec", "sphere_box:30"), ("planner.name", "baseline")])
    noisy = replace(cfg, sensor=replace(cfg.sensor, noise_std=0.3))
    row = {"planner": "baseline", "weights": "", "dynamics": "pointmass", "protocol": "random", "seed": "0"}
    runner.check_identity([row], cfg, tmp_path / "x.csv")                       # old file: defaults
    runner.check_identity([row | {"noise_std": "0.3"}], noisy, tmp_path / "x.csv")
    for rows, c in (([row], noisy), ([row | {"noise_std": "0.3"}], cfg), ([row | {"max_steps": "50"}], cfg)):
        with pytest.raises(ValueError, match="another run"):
            runner.check_identity(rows, c, tmp_path / "x.csv")
    old = tmp_path / "old.csv"
    old.write_text("world,planner,episode,outcome,wall_s\nsphere_box:30:0,baseline,0,success,1.0\n")
    (r,) = runner.read_rows(old)
    assert (r["noise_std"], r["n_rays"], r["max_steps"], r["weights"]) == ("0.0", "1024", "1000", "")


def test_evaluate_refuses_an_unknown_world_before_writing(tmp_path, capsys):
    """An unknown world is one line on stderr, exit 2, and no CSV or config file is left behind."""
    out = tmp_path / "none.csv"
    assert evaluate.main(["--world", "no_such_world", "--planner", "baseline", "--runs", "1",
                          "--jobs", "1", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "no_such_world" in err and "accepted forms" in err
    assert list(tmp_path.iterdir()) == []
