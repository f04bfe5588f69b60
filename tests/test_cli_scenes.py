"""``python -m scenes.build`` and ``python -m scenes.show``: as a user runs them (subprocess) and
through ``main`` in-process for the variants (same code path, no interpreter start-up)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from scenes import build, show

WORLD = "sphere_box:10:1"


@pytest.fixture(scope="module")
def cache_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("scene_cache")


@pytest.fixture
def env_cache(cache_dir, monkeypatch):
    monkeypatch.setenv("SCENE_CACHE_DIR", str(cache_dir))
    return cache_dir


def _run(cache_dir, cwd, *args: str) -> subprocess.CompletedProcess:
    env = os.environ | {"SCENE_CACHE_DIR": str(cache_dir)}
    return subprocess.run([sys.executable, "-m", *args], capture_output=True, text=True, env=env,
                          timeout=120, cwd=cwd)


def test_build_garbage_exits_with_one_line(cache_dir, tmp_path):
    r = _run(cache_dir, tmp_path, "scenes.build", "garbage")
    assert r.returncode != 0 and r.stdout == ""
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "accepted forms" in lines[0] and "Traceback" not in r.stderr


def test_build_bad_files_are_one_line(env_cache, tmp_path, capsys):
    garbage = tmp_path / "garbage.ply"
    garbage.write_bytes(np.random.default_rng(0).bytes(2048))
    bad_xml = tmp_path / "bad.xml"
    bad_xml.write_text("<mujoco><worldbody><geom")
    empty = tmp_path / "empty.xml"
    empty.write_text("<mujoco><worldbody/></mujoco>")
    cases = {str(tmp_path / "missing.obj"): "not found", str(garbage): "cannot read mesh",
             str(bad_xml): "malformed MJCF", str(empty): "empty", "": "empty world spec"}
    for spec, needle in cases.items():
        assert build.main([spec]) == 1, spec
        out, err = capsys.readouterr()
        assert out == "" and len(err.strip().splitlines()) == 1 and needle in err, (spec, err)


def test_build_reports_and_caches(env_cache, tmp_path, capsys):
    first = _run(env_cache, tmp_path, "scenes.build", WORLD, "--json")
    assert first.returncode == 0, first.stderr
    s = json.loads(first.stdout)
    assert s["world"] == WORLD and s["n_primitives"] == 16 and s["n_hulls"] == 0 and not s["from_cache"]
    assert s["bounds_min_m"] == [-0.2] * 3 and s["bounds_max_m"] == [10.2] * 3
    assert 0.5 < s["free_fraction"] < 1.0 and 0.9 < s["reachable_fraction"] <= 1.0
    assert s["goal_m"] == [9.0, 9.0, 9.0] and s["cache_path"].startswith(str(env_cache))
    assert build.main([WORLD]) == 0
    text = capsys.readouterr().out
    assert "loaded from cache" in text and s["cache_path"] in text and "16 primitives" in text


def test_show_writes_png(env_cache, tmp_path, capsys):
    out = tmp_path / "slice.png"
    r = _run(env_cache, tmp_path, "scenes.show", WORLD, "--out", str(out), "--z", "3.0", "--goal", "2,8,3")
    assert r.returncode == 0, r.stderr
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 20_000
    for args, needle in ((["--goal", "1,2"], "--goal"), (["--goal", "20,1,1"], "outside"),
                         (["--z", "50"], "outside the grid"), (["--out", str(tmp_path / "x.jpg")], ".png")):
        argv = [WORLD, "--out", str(out), *args] if "--out" not in args else [WORLD, *args]
        assert show.main(argv) == 1, args
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1 and needle in err, (args, err)
