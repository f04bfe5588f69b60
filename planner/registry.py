"""The one planner registry: name -> factory, with an availability hook (e.g. weights present).

Planner modules register with ``@register(name, available=...)``; the first lookup
(``make_planner``, ``available_planners``, ...) imports every module in ``PLANNER_MODULES``, so the
registry is complete whenever it is asked. A new planner module is added by appending it there.
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
from collections.abc import Callable
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from planner.base import Planner

PlannerFactory = Callable[..., "Planner"]

PLANNERS: dict[str, PlannerFactory] = {}
AVAILABLE: dict[str, Callable[[], bool]] = {}  # name -> "can this planner run here?"
IDENTITY: dict[str, Callable[[], str]] = {}    # name -> short id of what it loads ("" = nothing)
# best_available_planner ranking, from the shipped weights' paired episodes (results/closed_loop/paired.md,
# results/scans/eval_paired.md; `sim.report paired ... --ref ffn`): on sphere_box:120 and planes:50 the
# rnn's edge over the ffn is not significant (+4/-1, p 0.38; +5/-1, p 0.22), in sun3d it loses 21
# episodes the ffn solves (p < 1e-6), so the ffn leads; sffn trails the ffn on both generated worlds.
# ffn_mix_trail (ninth session; results/transfer/README.md) leads them all: structured test split
# 0.80 / 0.71 / 0.85 against the ffn's 0.42 / 0.40 / 0.58, sphere_box:120 0.93 (ffn 0.89), planes:50
# 0.88 (0.79, p 0.035), sun3d 1.00 (1.00), bundlefusion_apt0 0.60 (0.61: +0/-1 against the ffn,
# results/scans/eval_paired_vs_ffn.md). Against it (tenth session,
# results/scans/eval2000b100_paired_vs_ffn.md): on the real fr079 floor it loses to the ffn, 0.80
# against 0.92 (+0/-6, p 0.031, 50 episodes; ffn_trail 0.94, not significantly above either);
# ffn_ens_trail (eleventh session; planner.learned ENSEMBLES: ffn and ffn_mix mixed) is first by the
# rule of results/transfer/choose_default.py (results/transfer/default.md): no real-scan loss against
# the ffn, then the most development-split successes (71 of 90; ffn_mix_trail, 74, loses fr079).
# Test split 0.75 / 0.72 / 0.79; fr079 0.99 (ffn 0.95, +4/-0; baseline 0.86, +13/-0);
# bundlefusion_apt0 0.65 (ffn 0.61, +4/-0); sphere_box:120 0.96, planes:50 0.90 (ffn 0.89, 0.79).
# ffn_ens_stall (twelfth session; the same mixture, mode selection re-opened at 3 s stalls,
# planner.decoding.StallConfig) is first by the same rule: 72 of 90 development-split successes;
# test split 0.81 / 0.70 / 0.85 (ffn_ens_trail +15/-5 pooled, p 0.041); fr079 0.98 (baseline 0.86,
# +12/-0); bundlefusion_apt0 0.70 (ffn 0.61, +9/-0, p 0.0039; baseline 0.57, +13/-0); sun3d 1.00;
# sphere_box:120 0.97, planes:50 0.91 (ffn +8/-0 and +12/-0).
# ffn_ens_hold (fourteenth session; the followed mode stays a candidate below the mass floor,
# StallConfig.hold_followed) is first by the same rule (fifteenth session, once it flew fr079):
# 74 of 90 development-split successes; test split 0.84 / 0.77 / 0.89 (ffn_ens_stall +15/-1
# pooled); fr079 0.98 (ffn_ens_stall +0/-0; baseline +12/-0); bundlefusion_apt0 0.77 (baseline
# +20/-0; ffn +16/-0; 0.87 at rmp_dl's 2000 steps, +30/-0); sun3d 1.00; sphere_box:120 0.97,
# planes:50 0.90.
# ffn_bmix_hold (twenty-ninth session; the same mixture and decoding in the body's configuration
# space: ffn_body64 with ffn_bodymix, ffn_mix fine-tuned on the 0.1 m body's inflated field) is
# first by the same rule: 81 of 90 development-split successes; test split 0.87 / 0.87 / 0.89
# (ffn_ens_hold +21/-8 pooled); fr079 0.98, bundlefusion_apt0 0.81, sun3d 1.00. On the body it is
# flown with the body levers and its nets read the body's ranges (rungs *+body+net).
BEST_ORDER = ("ffn_bmix_hold", "ffn_ens_hold", "ffn_ens_stall", "ffn_ens_trail", "ffn", "ffn_mix_trail", "rnn",
              "sffn", "baseline")
PLANNER_MODULES = ("planner.reactive", "planner.learned", "planner.mapbased")


class UnknownPlannerError(KeyError, ValueError):
    """An unknown planner name; ``str()`` is one line listing the registered names."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""


def _always() -> bool:
    return True


def _nothing() -> str:
    return ""


def register(name: str, available: Callable[[], bool] = _always,
             identity: Callable[[], str] = _nothing) -> Callable[[PlannerFactory], PlannerFactory]:
    """Decorator registering ``factory(**overrides) -> Planner`` under ``name``.

    ``available()`` tells whether the planner can be built here (e.g. its weights file exists);
    ``identity()`` names what it would load (e.g. a hash of its weights), "" for a planner without.
    """
    def deco(factory: PlannerFactory) -> PlannerFactory:
        if name in PLANNERS and PLANNERS[name] is not factory:
            raise ValueError(f"planner {name!r} is already registered by {PLANNERS[name].__module__}")
        PLANNERS[name] = factory
        AVAILABLE[name] = available
        IDENTITY[name] = identity
        return factory
    return deco


def available_planners() -> tuple[str, ...]:
    """Registered planner names, sorted."""
    _ensure_loaded()
    return tuple(sorted(PLANNERS))


def is_available(name: str) -> bool:
    """Whether ``name`` is registered and its availability hook says it can run."""
    _ensure_loaded()
    return name in PLANNERS and bool(AVAILABLE[name]())


def planner_identity(name: str) -> str:
    """What planner ``name`` loads, e.g. the first 12 hex digits of its weights' SHA-256 ("" if none).

    Evaluation CSVs and run records carry it, so results of different weights never mix."""
    _ensure_loaded()
    return IDENTITY[name]() if name in PLANNERS else ""


def make_planner(name: str, **overrides) -> Planner:
    """Build planner ``name``; ``overrides`` go to its factory (e.g. ``obstacle=ObstacleConfig(...)``)."""
    _ensure_loaded()
    if name not in PLANNERS:
        raise UnknownPlannerError(f"unknown planner {name!r}; available: {', '.join(available_planners())}")
    return PLANNERS[name](**overrides)


def planner_parameters(name: str) -> dict[str, object]:
    """The tunable sections of planner ``name``: its factory's keyword arguments whose defaults are
    frozen config dataclasses (``obstacle``, ``goal``, ``rmp``, ``decode``, ``map_plan``), with them."""
    _ensure_loaded()
    if name not in PLANNERS:
        raise UnknownPlannerError(f"unknown planner {name!r}; available: {', '.join(available_planners())}")
    params = inspect.signature(PLANNERS[name]).parameters.values()
    return {p.name: p.default for p in params if dataclasses.is_dataclass(p.default)}


def takes_weights(name: str) -> bool:
    """Whether planner ``name`` flies a checkpoint (its factory takes ``checkpoint=PATH``)."""
    _ensure_loaded()
    return name in PLANNERS and "checkpoint" in inspect.signature(PLANNERS[name]).parameters


def best_available_planner(order: tuple[str, ...] = BEST_ORDER) -> str:
    """Name of the best-ranked registered planner in ``order`` that is available."""
    for name in order:
        if is_available(name):
            return name
    raise LookupError(f"none of {', '.join(order)} is available; "
                      f"registered: {', '.join(available_planners())}")


def _ensure_loaded() -> None:
    """Import every planner module once, on first lookup (not at import: they import this module)."""
    for module in PLANNER_MODULES:
        importlib.import_module(module)
