"""``RunConfig``: the one config tree of a closed-loop run, and the flags every CLI builds it from.

The tree nests the components' own frozen configs, in the order the data flows:

- ``world``: spec, protocol, seed, the fields (``scenes.fields.FieldConfig``) and the start/goal
  sampler (``scenes.sampling.SamplingConfig``);
- ``sensor``: ``sim.sensing.rays.SensorConfig``;
- ``planner``: name, weights file and its hash, and the planner's tunables: exactly the keyword
  arguments of its registered factory whose defaults are configs (``obstacle``, ``goal``, ``rmp``,
  ``decode``, ``map_plan``); a section the planner does not take is ``None``;
- ``vehicle``: dynamics kind and its config (``PointMassConfig`` or ``QuadrotorConfig``);
- ``loop``: ``sim.loop.EpisodeConfig``.

``resolve_config`` fills what the names imply (the planner's own defaults, the vehicle's config, the
weights' hash), so the resolved tree says everything that decides a run's outcome. Its ``identity()``
(the tree less the per-episode choice and the data folder) is written whole to MCAP metadata, and
its hash (``identity_hash``) to every CSV row and JSON line: a changed gain is a different run.

Overrides apply in this order: defaults, ``--config FILE.toml``, ``--rung NAME`` (a fidelity rung's
overrides, ``sim.eval.rungs``: the realism and the levers of one ``sim.fidelity`` cell), the named
flags (``--world``...), then ``--set dotted.key=value`` (``sim.configtree``).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field, replace
from pathlib import Path

from planner.checkpoint import file_id
from planner.decoding import DEFAULT_STALL, DEFAULT_TRAIL, DecodeConfig, StallConfig, TrailConfig
from planner.mapbased import MapPlanConfig
from planner.policies import GoalConfig, ObstacleConfig
from planner.raymemory import DEFAULT_MEMORY, RayMemoryConfig
from planner.registry import best_available_planner, planner_identity, planner_parameters, takes_weights
from planner.rmp import RmpConfig
from planner.sweep import DEFAULT_BODY, BodyConfig
from scenes.fields import DEFAULT_FIELD, FieldConfig
from scenes.sampling import DEFAULT_SAMPLING, PROTOCOLS, SamplingConfig
from sim.configtree import (
    ConfigError,
    apply_overrides,
    config_hash,
    identity_dict,
    later,
    parse_set,
    read_toml,
)
from sim.eval.rungs import RUNGS
from sim.loop import EpisodeConfig
from sim.sensing.rays import SensorConfig
from sim.vehicles import VEHICLE_CONFIGS, PointMassConfig, QuadrotorConfig

PLANNER_SECTIONS = ("obstacle", "goal", "rmp", "decode", "map_plan", "memory", "trail", "stall", "body")


@dataclass(frozen=True)
class WorldConfig:
    spec: str = "sun3d"               # world spec (scenes.registry)
    protocol: str = "random"          # the paper's protocols: 'fixed' (a) or 'random' (b)
    seed: int = 0
    field: FieldConfig = DEFAULT_FIELD
    sampling: SamplingConfig = DEFAULT_SAMPLING
    # another draw of each episode's randomness (ray noise and dropouts, state noise, wind and its
    # gusts) over the same starts and goals: 0 is every recorded run's (twenty-third session)
    noise_draw: int = later(0)

    def __post_init__(self) -> None:
        if self.protocol not in PROTOCOLS:
            raise ValueError(f"protocol must be one of {', '.join(PROTOCOLS)}, got {self.protocol!r}")


@dataclass(frozen=True)
class PlannerConfig:
    name: str = "auto"                # registry name; 'auto' = the best available (planner.registry)
    weights: str = ""                 # checkpoint file to fly; "" = the planner's shipped weights
    weights_sha256: str = ""          # filled by resolve_config: hash prefix of what is loaded
    obstacle: ObstacleConfig | None = None
    goal: GoalConfig | None = None
    rmp: RmpConfig | None = None
    decode: DecodeConfig | None = None
    map_plan: MapPlanConfig | None = None
    memory: RayMemoryConfig | None = later(None, neutral=DEFAULT_MEMORY)  # learned planners' input
    trail: TrailConfig | None = later(None, neutral=DEFAULT_TRAIL)  # mode selection's breadcrumbs
    stall: StallConfig | None = later(None, neutral=DEFAULT_STALL)  # mode selection at stalls
    body: BodyConfig | None = later(None, neutral=DEFAULT_BODY)  # the sphere obstacle policies keep clear

    def sections(self) -> dict:
        """The factory keyword arguments this config sets (its non-None sections)."""
        return {k: getattr(self, k) for k in PLANNER_SECTIONS if getattr(self, k) is not None}


@dataclass(frozen=True)
class VehicleConfig:
    dynamics: str = "pointmass"       # the paper's setting
    params: PointMassConfig | QuadrotorConfig | None = None   # None: the dynamics' defaults


@dataclass(frozen=True)
class RunConfig:
    world: WorldConfig = field(default_factory=WorldConfig)
    sensor: SensorConfig = field(default_factory=SensorConfig)
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    vehicle: VehicleConfig = field(default_factory=VehicleConfig)
    loop: EpisodeConfig = field(default_factory=EpisodeConfig)
    # the episode's choice and where data is read from: not part of the run's identity
    episode: int = 0
    start_m: tuple[float, float, float] | None = None
    goal_m: tuple[float, float, float] | None = None
    data_dir: str | None = None

    def identity(self) -> dict:
        """The tree that decides outcomes: everything but the episode choice and the data folder,
        and fields added later at their neutral values (``sim.configtree.later``)."""
        tree = identity_dict(self)
        for k in ("episode", "start_m", "goal_m", "data_dir"):
            tree.pop(k)
        return tree

    def identity_hash(self) -> str:
        return config_hash(self.identity())

    def resolved(self) -> dict:
        """The tree as logged: the identity plus the episode's choice, so that the logged tree less
        ``episode``, ``start_m``, ``goal_m`` and ``data_dir`` hashes to ``identity_hash``."""
        return identity_dict(self)


def _resolve_planner(p: PlannerConfig) -> PlannerConfig:
    name = best_available_planner() if p.name == "auto" else p.name
    defaults = planner_parameters(name)  # raises UnknownPlannerError for an unknown name
    if p.weights and not takes_weights(name):
        raise ConfigError(f"planner {name!r} loads no weights; --weights applies to the learned planners")
    if p.weights and not Path(p.weights).is_file():
        raise ConfigError(f"weights file {p.weights} not found")
    sha = file_id(p.weights) if p.weights else planner_identity(name)
    sections = {k: getattr(p, k) if getattr(p, k) is not None else defaults.get(k)
                for k in PLANNER_SECTIONS}
    if extra := [k for k, v in sections.items() if v is not None and k not in defaults]:
        raise ConfigError(f"planner {name!r} takes no {', '.join(extra)} section; it takes "
                          f"{', '.join(defaults) or 'none'}")
    return replace(p, name=name, weights_sha256=sha, **sections)


def _resolve_vehicle(v: VehicleConfig) -> VehicleConfig:
    if v.dynamics not in VEHICLE_CONFIGS:
        raise ConfigError(f"unknown dynamics {v.dynamics!r}; choose one of {', '.join(VEHICLE_CONFIGS)}")
    want = VEHICLE_CONFIGS[v.dynamics]
    if v.params is None:
        return replace(v, params=want())
    if not isinstance(v.params, want):
        raise ConfigError(f"vehicle.params is a {type(v.params).__name__}, dynamics "
                          f"{v.dynamics!r} takes a {want.__name__}")
    return v


def resolve_config(overrides: list[tuple[str, object]], base: RunConfig | None = None) -> RunConfig:
    """Defaults (or ``base``) with ``overrides`` applied, planner and vehicle sections filled.

    Overrides apply twice: first to pick the planner and dynamics, then again onto the filled
    sections, so ``planner.obstacle.eta_rep`` works though the section is empty before.
    """
    if any(k == "planner.weights_sha256" for k, _ in overrides):
        raise ConfigError("planner.weights_sha256 is computed from the weights; "
                          "set planner.weights (--weights)")
    cfg = apply_overrides(base or RunConfig(), [(k, v) for k, v in overrides if _is_naming(k)])
    cfg = replace(cfg, planner=_resolve_planner(cfg.planner), vehicle=_resolve_vehicle(cfg.vehicle))
    return apply_overrides(cfg, [(k, v) for k, v in overrides if not _is_naming(k)])


def _is_naming(key: str) -> bool:
    """Keys that decide which sections exist: they apply before the sections are filled."""
    return key in ("planner.name", "planner.weights", "vehicle.dynamics") or not key.startswith(
        ("planner.", "vehicle."))


# ---------------------------------------------------------------- command line

# named flags: (flag, dotted key, type, help); each is a shortcut for --set KEY=VALUE
RUN_FLAGS = (
    ("--world", "world.spec", str, "world spec (see README)"),
    ("--planner", "planner.name", str, "planner name, or 'auto'"),
    ("--weights", "planner.weights", str, "checkpoint file to fly (a learned planner's architecture)"),
    ("--dynamics", "vehicle.dynamics", str, "pointmass | quadrotor"),
    ("--protocol", "world.protocol", str, "fixed | random"),
    ("--seed", "world.seed", int, "base seed of the episodes"),
    ("--rays", "sensor.n_rays", int, "number of Halton rays"),
    ("--noise", "sensor.noise_std", float, "multiplicative ray noise σ"),
    ("--max-steps", "loop.max_steps", int, "planner steps before a timeout"),
)


def _vec3(text: str) -> tuple[float, float, float]:
    parts = text.split(",")
    try:
        if len(parts) == 3:
            return tuple(float(p) for p in parts)
    except ValueError:
        pass
    raise argparse.ArgumentTypeError(f"expected x,y,z in metres, got {text!r}")


def add_run_arguments(ap: argparse.ArgumentParser, single: bool = True) -> None:
    """The config flags; ``single`` adds the one-episode flags (start/goal/episode)."""
    for flag, key, kind, text in RUN_FLAGS:
        ap.add_argument(flag, type=kind, default=None, help=f"{text} (= --set {key}=...)")
    ap.add_argument("--config", type=Path, default=None, metavar="FILE.toml",
                    help="config file: TOML tables are the tree's sections")
    ap.add_argument("--rung", default=None, metavar="NAME",
                    help="a fidelity rung's overrides, e.g. full+body+predict+turn2 "
                         "(python -m sim.fidelity --list names them)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="override one config leaf, e.g. planner.obstacle.eta_rep=100 (repeatable)")
    ap.add_argument("--data-dir", default=None, help="raw scan data (default $SCAN_DATA_DIR)")
    if single:
        ap.add_argument("--episode", type=int, default=0)
        ap.add_argument("--start", type=_vec3, default=None, metavar="x,y,z")
        ap.add_argument("--goal", type=_vec3, default=None, metavar="x,y,z")


def overrides_from_args(args: argparse.Namespace) -> list[tuple[str, object]]:
    """Config file, then the rung, then named flags, then ``--set``, as dotted overrides."""
    out = read_toml(args.config) if args.config is not None else []
    out += rung_overrides(args.rung) if args.rung is not None else []
    out += [(key, str(getattr(args, flag[2:].replace("-", "_")))) for flag, key, _, _ in RUN_FLAGS
            if getattr(args, flag[2:].replace("-", "_")) is not None]
    return out + parse_set(args.set)


def rung_overrides(name: str) -> list[tuple[str, object]]:
    """The dotted overrides of the fidelity rung ``name`` (``sim.eval.rungs.RUNGS``), so that one
    run flies exactly the config of that rung's ``sim.fidelity`` cell; raises ``ConfigError``."""
    if name not in RUNGS:
        raise ConfigError(f"unknown rung {name!r}; `python -m sim.fidelity --list` names them")
    return list(RUNGS[name].overrides)


def config_from_args(args: argparse.Namespace) -> RunConfig:
    """The resolved ``RunConfig`` of parsed flags; raises ``ConfigError`` (one line)."""
    base = RunConfig(episode=getattr(args, "episode", 0), start_m=getattr(args, "start", None),
                     goal_m=getattr(args, "goal", None), data_dir=args.data_dir)
    return resolve_config(overrides_from_args(args), base)
