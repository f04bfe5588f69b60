"""``python -m training.probe``: how far a network's direction is from the geodesic one, in any world.

The training validation's label error (``val_top1_deg``, ``val_top50_deg`` of ``training.train``)
measured in a registered world, scans included, without flying: at the goals of the evaluation's
random-protocol episodes (``sim.episodes.make_episode``, so the same goals ``sim.evaluate`` flies
to), uniform free positions are labelled exactly as the dense dataset labels them
(``training.dataset.labelled_positions``: the geodesic direction, the unit goal vector within
0.2 m), read by the CPU ray sensor, and passed through the network once each (the RNN from its
zero state, i.e. its first step). The geodesic field is privileged: this is a diagnostic, not a
planner input. Comparing a scan's figures with a generated world's says how much of the network's
geometric intuition survives the domain change.

Usage: ``python -m training.probe --world sun3d --planner ffn [--weights FILE] [--episodes 8]
[--positions 256] [--seed 0] [--data-dir DIR]``; ``--weights`` probes that checkpoint (of the
``--planner`` architecture) instead of the shipped weights, the flag every CLI that flies a planner
takes. Prints one JSON line: mean and median angle (degrees) between the label and the network's
top-1 direction, its top-k decoded direction, and the straight line to the goal (the direction a
planner without intuition takes).
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np
import torch

from planner.checkpoint import CheckpointError, load_model
from planner.learned import weights_id, weights_path
from planner.networks import ARCHS, HaltonDirectionNet
from scenes.registry import WorldSpecError
from scenes.sampling import SamplingError
from scenes.scans.readers import ScanDataError
from scenes.scene import Scene
from sim.episodes import make_episode
from training.dataset import DatasetConfig, PreparedWorld, labelled_positions, world_rays
from training.labels import angle_deg

DEFAULT_DATASET = DatasetConfig()  # labelling rules, ray count and range of the shipped weights' data


@dataclass(frozen=True)
class ProbeConfig:
    episodes: int = 8                  # random-protocol episodes whose goals are probed
    positions_per_episode: int = 256   # labelled free positions per goal
    seed: int = 0                      # protocol seed (as sim.evaluate --seed) and position draws


class ProbeSamples(NamedTuple):
    """``rays_m`` (K, n), ``rel_goal_m`` = x_g - x (K, 3) and unit ``label`` (K, 3), world frame."""

    rays_m: np.ndarray
    rel_goal_m: np.ndarray
    label: np.ndarray


def labelled_samples(scene: Scene, goal_m: np.ndarray, geodesic, n: int, rng: np.random.Generator,
                     dcfg: DatasetConfig = DEFAULT_DATASET) -> ProbeSamples:
    """Up to ``n`` valid positions of ``scene`` for ``goal_m`` (3,), labelled as the dataset labels."""
    prep = PreparedWorld(scene.world, scene.esdf, geodesic, np.asarray(goal_m, float), float("nan"))
    pts, valid, label = labelled_positions(prep, replace(dcfg, samples_per_world=n), rng)
    keep = np.flatnonzero(valid)[:n]
    return ProbeSamples(world_rays(scene.model, pts[keep], dcfg), prep.goal - pts[keep], label[keep])


def direction_errors(model: HaltonDirectionNet, s: ProbeSamples,
                     k: int | None = None) -> dict[str, np.ndarray]:
    """Angles (K,) in degrees from each label to the top-1, top-k and straight-line directions."""
    rays = torch.as_tensor(s.rays_m, dtype=torch.float32)
    rel = torch.as_tensor(s.rel_goal_m, dtype=torch.float32)
    lab = torch.as_tensor(s.label, dtype=torch.float32)
    k = k or model.cfg.top_k
    with torch.no_grad():
        logits = model(rays, rel).logits
        decoded, _ = model.decode(logits, k)
        top1 = model.directions[logits.argmax(-1)]
    return {"top1_deg": angle_deg(top1, lab).numpy(), f"top{k}_deg": angle_deg(decoded, lab).numpy(),
            "straight_deg": angle_deg(rel, lab).numpy()}


def probe(world: str, model: HaltonDirectionNet, cfg: ProbeConfig = ProbeConfig(),
          data_dir: str | None = None) -> dict[str, np.ndarray]:
    """``direction_errors`` pooled over the goals of episodes 0 .. ``cfg.episodes`` - 1."""
    parts = []
    for i in range(cfg.episodes):
        ep = make_episode(world, "random", cfg.seed, i, data_dir)
        rng = np.random.default_rng([cfg.seed, i])
        parts.append(direction_errors(model, labelled_samples(ep.scene, ep.goal_m, ep.geodesic,
                                                              cfg.positions_per_episode, rng)))
    return {key: np.concatenate([p[key] for p in parts]) for key in parts[0]}


def summary(errors: dict[str, np.ndarray]) -> dict[str, float]:
    out: dict[str, float] = {"samples": int(len(next(iter(errors.values()))))}
    for key, v in errors.items():
        out |= {f"{key}_mean": round(float(v.mean()), 2), f"{key}_median": round(float(np.median(v)), 2)}
    return out


def main(argv: list[str] | None = None) -> int:
    d = ProbeConfig()
    ap = argparse.ArgumentParser(prog="python -m training.probe", description=__doc__.splitlines()[0])
    ap.add_argument("--world", required=True)
    ap.add_argument("--planner", choices=ARCHS, default="ffn", help="shipped weights to probe")
    ap.add_argument("--weights", default=None, metavar="FILE",
                    help="probe this checkpoint (of the --planner architecture) instead of the shipped one")
    ap.add_argument("--episodes", type=int, default=d.episodes)
    ap.add_argument("--positions", type=int, default=d.positions_per_episode)
    ap.add_argument("--seed", type=int, default=d.seed)
    ap.add_argument("--data-dir", default=None, help="raw scan data (default $SCAN_DATA_DIR)")
    a = ap.parse_args(argv)
    cfg = ProbeConfig(a.episodes, a.positions, a.seed)
    try:
        model, _ = load_model(a.weights or weights_path(a.planner), expect_arch=a.planner)
        torch.set_num_threads(1)
        errors = probe(a.world, model.eval(), cfg, a.data_dir)
    except (CheckpointError, WorldSpecError, ScanDataError, SamplingError, ValueError) as e:
        print(f"training.probe: error: {e}", file=sys.stderr)
        return 2
    rec = {"world": a.world, "planner": a.planner, "weights": "" if a.weights else weights_id(a.planner),
           "episodes": cfg.episodes, "seed": cfg.seed}
    print(json.dumps(rec | summary(errors)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
