"""``RunConfig``: the one config of a closed-loop run.

It is the single source for the ``sim.run``/``sim.evaluate`` command lines, the log metadata and the
evaluation CSV: every field has a flag, and ``resolved()`` gives the nested dict written to logs.
"""

from __future__ import annotations

import argparse
from dataclasses import asdict, dataclass, field

from sim.loop import EpisodeConfig
from sim.sensing.rays import SensorConfig

DYNAMICS = ("pointmass", "quadrotor")


@dataclass(frozen=True)
class RunConfig:
    world: str = "sun3d"
    planner: str = "auto"             # 'auto' = best available (learned if weights ship)
    dynamics: str = "pointmass"       # the paper's setting
    protocol: str = "random"
    seed: int = 0
    episode: int = 0
    start_m: tuple[float, float, float] | None = None
    goal_m: tuple[float, float, float] | None = None
    data_dir: str | None = None
    sensor: SensorConfig = field(default_factory=SensorConfig)
    loop: EpisodeConfig = field(default_factory=EpisodeConfig)

    def resolved(self) -> dict:
        return asdict(self)


def _vec3(text: str) -> tuple[float, float, float]:
    parts = text.split(",")
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(f"expected x,y,z in metres, got {text!r}")
    try:
        return tuple(float(p) for p in parts)
    except ValueError as e:
        raise argparse.ArgumentTypeError(f"expected x,y,z in metres, got {text!r}") from e


def add_run_arguments(ap: argparse.ArgumentParser, single: bool = True) -> None:
    """The flags of ``RunConfig``; ``single`` adds the one-episode flags (start/goal/episode)."""
    d = RunConfig()
    ap.add_argument("--world", default=d.world, help="world spec (see README)")
    ap.add_argument("--planner", default=d.planner, help="planner name, or 'auto'")
    ap.add_argument("--dynamics", choices=DYNAMICS, default=d.dynamics)
    ap.add_argument("--protocol", choices=("fixed", "random"), default=d.protocol)
    ap.add_argument("--seed", type=int, default=d.seed)
    ap.add_argument("--rays", type=int, default=d.sensor.n_rays, help="number of Halton rays")
    ap.add_argument("--noise", type=float, default=d.sensor.noise_std, help="multiplicative ray noise σ")
    ap.add_argument("--max-steps", type=int, default=d.loop.max_steps)
    ap.add_argument("--data-dir", default=None, help="raw scan data (default $SCAN_DATA_DIR)")
    if single:
        ap.add_argument("--episode", type=int, default=d.episode)
        ap.add_argument("--start", type=_vec3, default=None, metavar="x,y,z")
        ap.add_argument("--goal", type=_vec3, default=None, metavar="x,y,z")


def config_from_args(args: argparse.Namespace) -> RunConfig:
    d = RunConfig()
    sensor = SensorConfig(**{**asdict(d.sensor), "n_rays": args.rays, "noise_std": args.noise})
    loop = EpisodeConfig(**{**asdict(d.loop), "max_steps": args.max_steps})
    return RunConfig(world=args.world, planner=args.planner, dynamics=args.dynamics,
                     protocol=args.protocol, seed=args.seed, episode=getattr(args, "episode", 0),
                     start_m=getattr(args, "start", None), goal_m=getattr(args, "goal", None),
                     data_dir=args.data_dir, sensor=sensor, loop=loop)
