"""``python -m training.onpolicy``: a planner's own flights as dense-dataset shards (issue 12).

DAgger's aggregation (Ross et al. 2011; the paper's Sec. IV-C, there for the RNN) applied to the
feed-forward network: fly a registry planner (default ``ffn_mix_trail``) in training worlds, keep
the states it visited, and label each with the privileged geodesic direction at that position. The
transfer study's failures are states a uniform dense set rarely holds (the tenth session's traces:
at a doorway the FFN sends most of its mass back down the corridor, then the vehicle sways
between two modes), so a fine-tune on these states (``training.train --data BASE ONPOLICY``) is
supervised exactly where the planner goes wrong.

- Worlds: ``training.worlds.rollout_worlds`` over ``--kinds`` (taken in turn), from seed offset
  ``OnPolicyConfig.offset``: never an evaluation world, nor one of DAgger's rollouts.
- Flights: ``training.rollouts.rollout_world`` (point mass, the paper's DAgger start/goal rules),
  or with ``--rung R`` ``rollout_rung``: the planner on fidelity rung R (``sim.eval.rungs``, e.g.
  the quadrotor's full realism with the body levers; issue 14's DAgger on the quadrotor rungs),
  its network's inputs as it was handed them, labelled at the body's true positions with the
  geodesic field grown by ``--inflation`` (the body's configuration space, as
  ``training.dataset --inflation``); up to ``max_steps``; every ``stride``-th state is kept, at
  most ``max_states`` per flight (evenly spaced), so a long stall does not fill the set with one place.
- Output: one shard per flight in ``--out`` (format v1: the geodesic label only, rays d/L as
  float16) and ``manifest.json``; flights are split train/validation by a hash of the world, as the
  dense set is. The shards of an existing directory are kept (a rerun adds only missing flights).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import multiprocessing as mp
import os
import sys
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np
from tqdm import tqdm

from planner.learned import limit_threads
from planner.registry import available_planners, make_planner
from sim.configtree import identity_dict, later
from sim.eval.rungs import RUNGS
from training.dataset import (
    FORMAT_V1,
    DatasetConfig,
    publish_manifest,
    quantise_rays,
    shard_info,
    write_shard,
)
from training.rollouts import RolloutConfig, rollout_rung, rollout_world
from training.worlds import ALL_KINDS, is_validation_key, rollout_worlds

STRUCTURED_HEAVY = ("rooms", "corridors", "traps") * 2 + ("sphere_box", "planes")


@dataclass(frozen=True)
class OnPolicyConfig:
    planner: str = "ffn_mix_trail"      # the registry planner whose flights are recorded
    worlds: int = 600                   # flights, one per world
    kinds: tuple[str, ...] = STRUCTURED_HEAVY  # taken in turn: 3/4 structured, 1/4 the paper's kinds
    stride: int = 4                     # keep every 4th visited state (40 ms steps: ~5 cm apart at 1 m/s)
    max_states: int = 256               # per flight, evenly spaced if more were kept
    max_steps: int = 2000               # the transfer study's episode length
    offset: int = 3_000_000             # world-list offset: DAgger uses 0 .. 40_000 and 900_000
    seed: int = 0
    val_fraction: float = 0.1           # flights held out, chosen by world hash (as the dense set)
    rung: str = later("")               # a fidelity rung to fly on (sim.eval.rungs); "": the point mass
    label_inflation_m: float = later(0.0)  # the label field's obstacle growth (training.dataset --inflation)

    def __post_init__(self) -> None:
        if self.planner not in available_planners():
            raise ValueError(f"unknown planner {self.planner!r}")
        if self.rung and self.rung not in RUNGS:
            raise ValueError(f"unknown rung {self.rung!r}; rungs: {', '.join(RUNGS)}")
        if self.label_inflation_m and not self.rung:
            raise ValueError("an inflated label (--inflation) needs a rung whose body it is (--rung)")
        if self.label_inflation_m < 0:
            raise ValueError("--inflation must be >= 0")
        if self.stride < 1 or self.max_states < 1 or self.worlds < 1:
            raise ValueError("stride, max_states and worlds must be >= 1")

    def data_config(self) -> DatasetConfig:
        """The dense-set config the shards match: the label's inflation and, where the rung hands
        the network its body's swept ranges (``planner.body.for_network``), that body's radius."""
        if not self.rung:
            return DatasetConfig()
        over = dict(RUNGS[self.rung].overrides)
        body = over.get("planner.body.radius_m", 0.0) if over.get("planner.body.for_network") else 0.0
        return DatasetConfig(inflation_m=self.label_inflation_m, body_radius_m=float(body))

    def manifest_config(self) -> dict:
        """The manifest's config, which names the set's hash: the dense config the shards match and
        this config less its later fields at their defaults, so that every point-mass set keeps
        the hash it was built with (its dense config written out whole, as it was then)."""
        data = self.data_config().to_dict() if self.rung else asdict(DatasetConfig())
        return data | {"onpolicy": identity_dict(self)}


def kept_steps(valid: np.ndarray, stride: int, max_states: int) -> np.ndarray:
    """Indices of the states kept from one flight: every ``stride``-th step whose label is defined,
    at most ``max_states`` of them evenly spaced (the first and the last kept)."""
    idx = np.arange(0, len(valid), stride)
    idx = idx[valid[idx]]
    if len(idx) > max_states:
        idx = idx[np.round(np.linspace(0, len(idx) - 1, max_states)).astype(int)]
    return idx


def flight_arrays(rollout: dict, cfg: OnPolicyConfig, data: DatasetConfig) -> dict:
    """The dense-dataset arrays (format v1) of one rollout's kept states."""
    k = kept_steps(rollout["valid"], cfg.stride, cfg.max_states)
    rays_m = rollout["rays_m"][k].astype(np.float32)
    return {"rays": quantise_rays(rays_m, data), "rel_goal_m": rollout["rel_goal_m"][k],
            "label_dir": rollout["label_dir"][k], "position_m": rollout["position_m"][k]}


def shard_name(world: str) -> str:
    return world.replace(":", "_") + ".npz"


def _fly(job: tuple[OnPolicyConfig, str, int, str]) -> tuple[str, int, str]:
    """Worker: one flight of ``cfg.planner`` in ``world``, written as its shard."""
    cfg, world, seed, out = job
    limit_threads(1)
    rollout = RolloutConfig(max_steps=cfg.max_steps)
    r = rollout_rung(world, seed, cfg.planner, cfg.rung, cfg.label_inflation_m, rollout) if cfg.rung \
        else rollout_world(world, seed, make_planner(cfg.planner).direction_source, rollout)
    data = cfg.data_config()
    if r is None:
        arrays = {"rays": quantise_rays(np.zeros((0, data.n_rays)), data)} | {
            k: np.zeros((0, 3), np.float32) for k in ("rel_goal_m", "label_dir", "position_m")}
        outcome = "no_episode"
    else:
        arrays, outcome = flight_arrays(r, cfg, data), r["outcome"]
    meta = {"world": world, "rollout_seed": seed, "outcome": outcome,
            "status": "ok" if len(arrays["rays"]) else "rejected", "config": asdict(cfg)}
    write_shard(Path(out) / shard_name(world), arrays, meta)
    return world, len(arrays["rays"]), outcome


def write_manifest(out: Path, cfg: OnPolicyConfig, worlds: list[tuple[str, int]]) -> dict:
    """``manifest.json`` of the flights' shards (train/validation by world hash)."""
    data = cfg.manifest_config()
    h, entries = hashlib.sha256(json.dumps(data, sort_keys=True, default=list).encode()), []
    for world, _ in worlds:
        path = out / shard_name(world)
        k, sha, _ = shard_info(path)
        split = "val" if is_validation_key(world, cfg.val_fraction) else "train"
        entries.append({"key": world, "shard": path.name, "n_samples": k, "split": split,
                        "sha256": sha, "status": "ok" if k else "rejected"})
        h.update(f"{path.name}:{sha}".encode())
    return publish_manifest(out, FORMAT_V1, data, entries, True, h.hexdigest()[:16])


def build(cfg: OnPolicyConfig, out: Path, jobs: int = 1, progress: bool = True) -> dict:
    """Fly every missing flight of ``cfg`` into ``out`` with ``jobs`` processes; the manifest."""
    out.mkdir(parents=True, exist_ok=True)
    worlds = rollout_worlds(cfg.kinds, cfg.seed, cfg.worlds, cfg.offset)
    todo = [(cfg, w, s, str(out)) for w, s in worlds if not (out / shard_name(w)).is_file()]
    outcomes: dict[str, int] = {}
    bar = tqdm(total=len(todo), desc=f"flights ({cfg.planner})", unit="flight", disable=not progress)
    ctx = mp.get_context("forkserver" if sys.platform.startswith("linux") else "spawn")
    with ctx.Pool(max(1, min(jobs, len(todo) or 1)), maxtasksperchild=16) as pool:
        for _, _, outcome in pool.imap_unordered(_fly, todo):
            outcomes[outcome] = outcomes.get(outcome, 0) + 1
            bar.update(1)
            bar.set_postfix(outcomes)
    bar.close()
    return write_manifest(out, cfg, worlds) | {"flown": outcomes}


def main(argv: list[str] | None = None) -> int:
    d = OnPolicyConfig()
    ap = argparse.ArgumentParser(prog="python -m training.onpolicy", description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, help="output directory (shards + manifest.json)")
    ap.add_argument("--planner", default=d.planner, help=f"registry planner to fly (default {d.planner})")
    ap.add_argument("--kinds", nargs="+", default=list(d.kinds), choices=ALL_KINDS)
    for name in ("worlds", "stride", "max_states", "max_steps", "offset", "seed"):
        ap.add_argument(f"--{name.replace('_', '-')}", type=int, default=getattr(d, name))
    ap.add_argument("--rung", default=d.rung, help="fly on this fidelity rung (sim.eval.rungs; "
                    "default: the point mass)")
    ap.add_argument("--inflation", type=float, default=d.label_inflation_m,
                    help="label field's obstacle growth, m (the rung's body; default 0)")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--no-progress", action="store_true")
    a = ap.parse_args(argv)
    try:
        cfg = replace(d, planner=a.planner, kinds=tuple(a.kinds), worlds=a.worlds, stride=a.stride,
                      max_states=a.max_states, max_steps=a.max_steps, offset=a.offset, seed=a.seed,
                      rung=a.rung, label_inflation_m=a.inflation)
    except ValueError as e:
        print(f"training.onpolicy: {e}", file=sys.stderr)
        return 2
    man = build(cfg, Path(a.out), a.jobs, progress=not a.no_progress)
    print(json.dumps({k: man[k] for k in ("dataset_hash", "n_samples", "flown")}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
