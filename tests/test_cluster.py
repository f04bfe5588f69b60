"""``sim.evaluate --ray`` (sim.eval.cluster): a local Ray instance writes the rows of the local backends."""

from __future__ import annotations

import csv

import pytest

from sim.config import resolve_config
from sim.eval import runner

ray = pytest.importorskip("ray")

SAME = ("episode", "world", "config_hash", "start_x", "start_y", "start_z", "goal_x", "goal_y", "goal_z",
        "outcome", "steps", "sim_time_s", "path_length_m", "min_clearance_m")


@pytest.fixture(scope="module", autouse=True)
def _use_scene_cache(scene_cache):
    return scene_cache


def _rows(path) -> dict[int, dict]:
    with path.open(newline="") as f:
        return {int(r["episode"]): {k: r[k] for k in SAME} for r in csv.DictReader(f)}


def test_ray_rows_are_the_multiprocessing_rows(tmp_path):
    """Three episodes through the spawned pool, then on a local two-CPU Ray instance, per episode
    (--backend loop) and in batches of two (--backend batch): the same rows."""
    cfg = resolve_config([("world.spec", "sphere_box:120"), ("world.field.voxel_m", "0.2"),
                          ("planner.name", "baseline"), ("loop.max_steps", "60")])
    runner.evaluate(cfg, 3, tmp_path / "mp.csv", jobs=1)
    ray.init(address="local", num_cpus=2, include_dashboard=False)
    try:
        runner.evaluate(cfg, 3, tmp_path / "ray.csv", jobs=2, ray_address="")
        runner.evaluate(cfg, 3, tmp_path / "ray_batch.csv", jobs=2, backend="batch", batch_size=2,
                        ray_address="")
        assert ray.is_initialized()  # a Ray this process had joined stays up
    finally:
        ray.shutdown()
    want = _rows(tmp_path / "mp.csv")
    assert sorted(want) == [0, 1, 2]
    assert _rows(tmp_path / "ray.csv") == want
    assert _rows(tmp_path / "ray_batch.csv") == want
