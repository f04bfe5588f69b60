"""``sim.report``: the paired comparison against hand-counted episodes and exact binomial values."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from sim.eval import report, runner
from sim.eval.stats import mcnemar_exact, mean_interval


def test_mean_interval_matches_the_hand_computed_normal_interval():
    # d = (1, 0, -1, 0): mean 0, sample variance 2/3, half-width 1.96 sqrt(2/3) / 2
    assert mean_interval(np.array([1.0, 0.0, -1.0, 0.0])) == pytest.approx((0.0, 0.98 * math.sqrt(2 / 3)))
    assert mean_interval(np.array([0.5, 0.5])) == pytest.approx((0.5, 0.0))
    mean, half = mean_interval(np.array([1.0]))
    assert mean == 1.0 and math.isnan(half)
    assert all(math.isnan(v) for v in mean_interval(np.array([])))


def test_mcnemar_exact_matches_hand_computed_binomial_tails():
    assert mcnemar_exact(0, 0) == 1.0
    assert mcnemar_exact(10, 0) == pytest.approx(2 * 0.5 ** 10)       # 0.00195
    assert mcnemar_exact(3, 1) == pytest.approx(2 * (1 + 4) / 16)     # 0.625
    assert mcnemar_exact(1, 3) == mcnemar_exact(3, 1)
    assert mcnemar_exact(5, 5) == 1.0                                  # capped
    assert mcnemar_exact(12, 2) == pytest.approx(2 * sum(math.comb(14, i) for i in range(3)) / 2 ** 14)


def _csv(path: Path, planner: str, outcomes: str, world: str = "sphere_box:120", goal_y=None,
         noise: str = "0.0") -> Path:
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, runner.COLUMNS)
        w.writeheader()
        for i, o in enumerate(outcomes):
            row = dict.fromkeys(runner.COLUMNS, "0")
            row |= {"world": f"{world}:{i}", "planner": planner, "weights": "", "dynamics": "pointmass",
                    "protocol": "random", "seed": "0", "episode": str(i), "wall_s": "1.0", "noise_std": noise,
                    "outcome": {"s": "success", "t": "timeout", "c": "collision"}[o]}
            if goal_y is not None:
                row |= {"start_y": "1.0", "goal_y": str(goal_y[i])}
            w.writerow(row)
    return path


def test_paired_counts_the_episodes_only_one_planner_solved(tmp_path):
    base = _csv(tmp_path / "b.csv", "baseline", "sstts" "ctsss")
    ffn = _csv(tmp_path / "f.csv", "ffn", "sssss" "stssc")
    other_world = _csv(tmp_path / "p.csv", "ffn", "ssss", world="planes:50")      # no baseline: no row
    lines = report.paired([base, ffn, other_world], "baseline").strip().splitlines()
    assert len(lines) == 3
    cells = [c.strip() for c in lines[2].strip("|").split("|")]
    # ffn solves episodes 2, 3, 5 that the baseline did not; the baseline solves 9 that ffn did not
    assert cells[:9] == ["sphere_box:120", "pointmass", "ffn", "baseline", "10", "8", "6", "3", "1"]
    assert float(cells[9]) == pytest.approx(mcnemar_exact(3, 1), rel=1e-3)


def test_agree_counts_episodes_whose_outcome_or_steps_differ(tmp_path):
    loop = _csv(tmp_path / "loop.csv", "ffn", "sstcs")
    batch = _csv(tmp_path / "batch.csv", "ffn", "sssc")        # episode 2 differs; episode 4 not flown
    with batch.open() as f:
        rows = list(csv.DictReader(f))
    rows[1] |= {"steps": "7", "path_length_m": "0.25"}           # same outcome, another path
    with batch.open("w", newline="") as f:
        w = csv.DictWriter(f, runner.COLUMNS)
        w.writeheader()
        w.writerows(rows)
    line = report.agree([loop, batch]).strip().splitlines()[2]
    assert [c.strip() for c in line.strip("|").split("|")] == ["batch", "loop", "4", "3", "3", "0.25", "2"]


def test_paired_cli_writes_the_table(tmp_path, capsys):
    base = _csv(tmp_path / "b.csv", "baseline", "tttt")
    rnn = _csv(tmp_path / "r.csv", "rnn", "ssss")
    out = tmp_path / "paired.md"
    assert report.main(["paired", str(base), str(rnn), "--out", str(out)]) == 0
    assert "| sphere_box:120 | pointmass | rnn | baseline | 4 | 4 | 0 | 4 | 0 | 0.125 |" in out.read_text()
    assert report.main(["paired", str(tmp_path / "missing.csv"), "--out", str(out)]) == 2


def test_direction_splits_success_by_the_sign_of_travel_along_the_axis(tmp_path):
    # episodes 0-3 fly toward -y (goal_y < start_y = 1), 4-5 toward +y; the -y ones solve 1 of 4
    ffn = _csv(tmp_path / "f.csv", "ffn", "sttt" "ss", world="planes:50", goal_y=[-2, -2, 0.5, -1, 3, 1.0])
    lines = report.direction([ffn], "y").strip().splitlines()
    assert "toward -y" in lines[0]
    assert lines[2] == "| planes:50 | ffn | pointmass | 4 | 1 | 2 | 2 |"
    out = tmp_path / "d.md"
    assert report.main(["direction", str(ffn), "--axis", "y", "--out", str(out)]) == 0
    assert out.read_text().strip().splitlines()[2] == lines[2]


def test_noise_sweep_pairs_each_noise_level_with_the_noiseless_episodes(tmp_path):
    clean = _csv(tmp_path / "f0.csv", "ffn", "ssssst")
    noisy = _csv(tmp_path / "f3.csv", "ffn", "stsssc", noise="0.3")    # loses episode 1; 5 fails both
    base = _csv(tmp_path / "b3.csv", "baseline", "tttttt", noise="0.3")
    series = report.sweep_series([noisy, clean, base], report.SWEEPS["noise"])
    pts = series["ffn (sphere_box:120, pointmass)"]
    assert [q.x for q in pts] == [0.0, 0.3] and [q.summary["success_rate"] for q in pts] == [5 / 6, 4 / 6]
    out = tmp_path / "noise.png"
    assert report.main(["noise", str(clean), str(noisy), str(base), "--out", str(out)]) == 0
    rows = out.with_suffix(".md").read_text().strip().splitlines()
    # at 0.3 ffn solves none that it missed without noise, and misses episode 1 it solved
    assert "| ffn (sphere_box:120, pointmass) | 0.3 | 6 | 0.67 [0.30, 0.90] | 6 | +0 / −1 | 1 |" in rows
    assert out.stat().st_size > 0
    # the paired table never pairs runs at different noise: a noisy baseline is no reference for clean ffn
    lines = report.paired([clean, noisy, base], "baseline").strip().splitlines()
    assert len(lines) == 3 and lines[2].startswith("| sphere_box:120 (noise 0.3) | pointmass | ffn |")


def test_noise_sweep_plots_a_planner_that_solves_every_episode(tmp_path):
    """At a success rate of 1 the Wilson bound may sit an ulp below the rate; the plot must not
    raise on that (sun3d at sigma 0.4 did: "'yerr' must not contain negative values")."""
    runs = [_csv(tmp_path / f"f{s}.csv", "ffn", "s" * 100, noise=s) for s in ("0.0", "0.4")]
    assert report.main(["noise", *map(str, runs), "--out", str(tmp_path / "n.png")]) == 0
    assert "| ffn (sphere_box:120, pointmass) | 0.4 | 100 | 1.00 [0.96, 1.00] | 100 | +0 / −0 | 1 |" \
        in (tmp_path / "n.md").read_text()


def test_density_pairs_each_planner_with_the_reference_at_the_same_count(tmp_path):
    def runs(planner, outcomes):
        return [_csv(tmp_path / f"{planner}{n}.csv", planner, o, world=f"sphere_box:{n}")
                for n, o in zip((50, 80), outcomes, strict=True)]

    base, ffn = runs("baseline", ("sst", "ttt")), runs("ffn", ("sss", "tss"))
    out = tmp_path / "density.png"
    assert report.main(["density", *map(str, base + ffn), "--out", str(out)]) == 0
    rows = out.with_suffix(".md").read_text().strip().splitlines()
    assert "| ffn (sphere_box) | 50 | 3 | 1.00 [0.44, 1.00] | 3 | +1 / −0 | 1 |" in rows
    assert "| ffn (sphere_box) | 80 | 3 | 0.67 [0.21, 0.94] | 3 | +2 / −0 | 0.5 |" in rows
    assert "| baseline (sphere_box) | 80 | 3 | 0.00 [0.00, 0.56] | – | – | – |" in rows
    # pooled over both counts (Fig. 9's legend figure): ffn 5 of 6, only-ffn episodes 50:2, 80:1, 80:2
    assert "| ffn (sphere_box) | 2 | 6 | 0.833 [0.436, 0.970] | 6 | +3 / −0 | 0.25 |" in rows
    assert "| baseline (sphere_box) | 2 | 6 | 0.333 [0.097, 0.700] | – | – | – |" in rows


def test_compare_reports_slowest_query_and_each_planners_memory(tmp_path, scene_cache):
    from scenes.scene import load_scene

    rows = []
    for planner, slowest in (("baseline", ("0.2", "0.4")), ("rrt_star", ("900.0", "1100.0"))):
        path = _csv(tmp_path / f"{planner}.csv", planner, "st", world="sphere_box:0")
        with path.open(newline="") as f:
            rows = list(csv.DictReader(f))
        for r, q in zip(rows, slowest, strict=True):
            r |= {"world": "sphere_box:0:0", "query_ms_max": q, "goal_x": "5", "goal_y": "5", "goal_z": "5"}
        with path.open("w", newline="") as f:
            w = csv.DictWriter(f, runner.COLUMNS)
            w.writeheader()
            w.writerows(rows)
    text = report.compare([tmp_path / "baseline.csv", tmp_path / "rrt_star.csv"])
    base, rrt = (line.split(" | ") for line in text.splitlines()[2:4])
    esdf_mb = load_scene("sphere_box:0:0").esdf.distance_m.nbytes / 1e6
    assert base[1] == "baseline" and base[7] == "0.3" and base[8] == "0.00 |"
    assert rrt[1] == "rrt_star" and rrt[7] == "1000.0" and rrt[8] == f"{esdf_mb:.2f} |"
    assert rrt[3].startswith("0.50 [")


def test_table2_averages_length_and_times_over_the_episodes_every_planner_solved(tmp_path):
    """Hand-counted: episodes 0 and 2 are the only ones all three planners solved; a reactive
    planner's TTA is its query per step times its steps, a map-based one's its planning call."""
    from sim.eval.table2 import table2

    def flown(name, planner, outcomes, lengths, steps, q_mean, q_max):
        path = _csv(tmp_path / name, planner, outcomes)
        rows = list(csv.DictReader(path.open()))
        for r, length, n in zip(rows, lengths, steps, strict=True):
            r |= {"path_length_m": str(length), "steps": str(n), "query_ms_mean": str(q_mean),
                  "query_ms_max": str(q_max)}
        with path.open("w", newline="") as f:
            w = csv.DictWriter(f, runner.COLUMNS)
            w.writeheader()
            w.writerows(rows)
        return path

    base = flown("b.csv", "baseline", "stst", [4.0, 9.0, 6.0, 9.0], [100, 9, 300, 9], 0.5, 2.0)
    ffn = flown("f.csv", "ffn", "ssss", [5.0, 9.0, 7.0, 1.0], [200, 9, 200, 9], 2.0, 8.0)
    rrt = flown("r.csv", "rrt_star", "ssst", [6.0, 9.0, 8.0, 9.0], [9, 9, 9, 9], 1.0,
                300.0)
    text = table2([base, ffn, rrt], lambda r: report.world_family(r["world"]), lambda p, r: 1.5)
    cells = {line.split("|")[2].strip(): [c.strip() for c in line.strip("|").split("|")]
             for line in text.splitlines() if line.startswith("| sphere_box:120")}
    # baseline: success 2/4; length (4 + 6) / 2; TTA 0.5 ms x (100 + 300) / 2 steps; QT 0.5
    assert cells["baseline"][3:8] == ["0.50 [0.75]", "5.00 [7.22]", "100 [169]", "0.5 [0.4]", "1.5 [0.1]"]
    assert cells["ffn"][3:7] == ["1.00 [0.88]", "6.00 [7.13]", "400 [939]", "2.0 [2.8]"]
    # the map-based planner answers once: TTA = QT = its slowest query (the plan)
    assert cells["rrt_star"][2:7] == ["yes", "0.75 [0.98]", "7.00 [7.54]", "300 [100]", "300.0 [100.0]"]
    assert "2 of 4 common episodes" in text
