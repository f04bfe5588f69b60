"""Decoding a network's distribution over the Halton directions into one goal direction.

``mode="topk"`` is rmp_dl's decoding (``halton_decoding.MaxSumDecoder``, the paper's
``max_sum50_decoder``): the probability-weighted sum of the k most probable directions, normalised
(``planner.npnet.decode_topk_one``, ``planner.networks.decode_topk``). Where the distribution has
two opposite modes (left or right around a wall) that average points between them, at the wall.

``mode="modes"`` (issue 12 §4) clusters the top-k directions into modes and follows one:

- ``cluster_modes``: greedy, in order of probability: the most probable direction not yet in a
  mode seeds a new one, which absorbs every remaining top-k direction within ``cluster_angle_deg``
  of the seed. A mode is its probability-weighted mean direction (normalised) and its mass, the
  fraction of the top-k probability it holds.
- ``select_mode``: keep the mode nearest to the previous step's chosen direction (if one lies within
  ``keep_angle_deg`` of it) unless the heaviest mode's mass exceeds the kept one's by the factor
  ``switch_margin`` (hysteresis); on the first step, or when the kept mode has vanished, the heaviest.
  Modes lighter than ``min_mode_mass`` are ignored (the heaviest never is).

A ``TrailConfig`` with ``weight > 0`` (issue 12, the ninth session; the ``*_trail`` planners)
discounts the modes by where the vehicle has been: an odometry-only breadcrumb trail, no map of
the world. A crumb is dropped whenever the vehicle is ``spacing_m`` from the last one; a mode's
*visits* are the crumbs within ``radius_m`` of the point ``probe_m`` ahead along its direction, and
``select_mode`` weighs it by ``mass / (1 + weight * visits)`` instead of its mass
(``trail_score``). A mode back into explored space loses to one into unexplored space, which is
what breaks the long cycles the learned planners fly between rooms; a lone mode is followed.

A ``StallConfig`` with ``window_steps > 0`` (issue 12, the twelfth session; the ``*_stall``
planners, which also fly the trail) re-opens the choice where the followed mode makes no
progress: when the vehicle's net travel over the last ``window_steps`` calls is below
``min_progress_m``, the direction followed is recorded as *blocked* at the vehicle's position.
A mode within ``keep_angle_deg`` of a block recorded within ``radius_m`` of the vehicle is not
chosen while a mode with fewer such blocks exists among those selection considers (the heaviest
and those of ``min_mode_mass`` or more; ``unblocked_score``). In the development split's stalls the network holds a mode close to the privileged
geodesic direction while the planner pushes along another into a corner, and the hysteresis keeps
it there for the rest of the episode (``results/transfer/dev/mode_trace.py``); a block that only
halves the blocked mode's score was tried on one such episode first and let the heavier mode back
within a few steps. Odometry only; nothing about obstacles is stored.

With ``StallConfig.hold_followed`` (issue 12, the fourteenth session; the ``*_hold`` planners) the
mode nearest the previous choice (``followed_mode``) stays a candidate of both the block rule and
``select_mode`` whatever its mass. The twelfth session's trace of the stall rule ended at a doorway
where the geodesic mode, once chosen, fell below ``min_mode_mass`` every few steps: no longer
considered, it let the blocked heavy mode back into the room, and the choice flipped every 4 steps.
Held, it keeps the blocked mode off; an unblocked heavier mode still takes over past the switch
margin. No new parameter.

The decoded direction is the chosen mode's mean direction. ``ModeDecoder`` carries the previous
choice (and the trail) over an episode. Both kernels are compiled (numba): a few µs per 40 ms step for k = 50.
Directions are unit vectors (n, 3), world frame; probabilities (n,) sum to 1.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit

from planner.base import later_field
from planner.npnet import kth_largest
from scenes.constants import TOP_K

DECODE_MODES = ("topk", "modes")


@dataclass(frozen=True)
class DecodeConfig:
    """How ``LearnedDirection`` turns the network's distribution into a direction."""

    top_k: int = TOP_K                # rmp_dl max_sum50_decoder: the k most probable directions
    mode: str = "topk"                # 'topk': their weighted mean (rmp_dl); 'modes': mode selection
    cluster_angle_deg: float = 45.0   # a top-k direction within this angle of a mode's seed joins it;
    #                                   one mode's top-50 spans a ~26° cap of the 1024 directions
    switch_margin: float = 3.0        # the heaviest mode takes over only with > 3 x the kept mode's
    #                                   mass (hysteresis; 1 = always the heaviest). At a wall's edge the
    #                                   shipped FFN's two modes swing between 0.3 and 0.7 of the mass
    #                                   from step to step; 1.5 and 2 switched there in a loop
    min_mode_mass: float = 0.05       # modes with less of the top-k mass are ignored (≈ 2-3 directions)
    keep_angle_deg: float = 45.0      # the previous direction's mode continues as the nearest mode
    #                                   within this angle (a mode turns < 10° in one 40 ms step)

    def __post_init__(self) -> None:
        if self.mode not in DECODE_MODES:
            raise ValueError(f"DecodeConfig.mode must be one of {DECODE_MODES}, got {self.mode!r}")
        if isinstance(self.top_k, bool) or not isinstance(self.top_k, int) or self.top_k < 1:
            raise ValueError(f"DecodeConfig.top_k must be a positive int, got {self.top_k!r}")
        for name in ("cluster_angle_deg", "keep_angle_deg"):
            v = getattr(self, name)
            if not 0.0 < v < 90.0:  # below 90°: every member leans towards its seed, so a mean exists
                raise ValueError(f"DecodeConfig.{name} must be in (0, 90) degrees, got {v!r}")
        if not (math.isfinite(self.switch_margin) and self.switch_margin >= 1.0):
            raise ValueError(f"DecodeConfig.switch_margin must be a finite ratio >= 1, "
                             f"got {self.switch_margin!r}")
        if not 0.0 <= self.min_mode_mass < 1.0:
            raise ValueError(f"DecodeConfig.min_mode_mass must be in [0, 1), got {self.min_mode_mass!r}")

    @property
    def cluster_cos(self) -> float:
        return math.cos(math.radians(self.cluster_angle_deg))

    @property
    def keep_cos(self) -> float:
        return math.cos(math.radians(self.keep_angle_deg))


@dataclass(frozen=True)
class TrailConfig:
    """The breadcrumb discount of mode selection (module doc); ``weight`` 0: none (the default)."""

    weight: float = 0.0          # score = mass / (1 + weight * visits)
    spacing_m: float = 0.5       # a crumb every 0.5 m of travel (~12 planner steps at 1 m/s)
    probe_m: float = 1.5         # a mode's visits are counted this far ahead along it ...
    radius_m: float = 1.0        # ... within this radius (a doorway is 0.8-1.2 m wide)

    def __post_init__(self) -> None:
        for name in ("weight", "spacing_m", "probe_m", "radius_m"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0.0):
                raise ValueError(f"TrailConfig.{name} must be a finite number >= 0, got {v!r}")
        if self.spacing_m == 0.0:
            raise ValueError("TrailConfig.spacing_m must be > 0")


@dataclass(frozen=True)
class StallConfig:
    """Mode selection re-opened at a stall (module doc); ``window_steps`` 0: never (the default).

    The values were set before any run from what they stand for, not tuned."""

    window_steps: int = 0        # a stall: net travel below min_progress_m over this many calls;
    min_progress_m: float = 0.5  # 75 and 0.5 m: mode_trace.py's stalled span (3 s at 25 Hz)
    radius_m: float = 1.0        # a block holds within this radius of where it was recorded
    #                              (the trail's radius: a doorway is 0.8-1.2 m)
    # The followed mode stays a candidate below ``DecodeConfig.min_mode_mass`` (``followed_mode``):
    # the ``*_hold`` planners (fourteenth session; added after results were recorded: at False it
    # is no part of a config's identity).
    hold_followed: bool = later_field(False)

    def __post_init__(self) -> None:
        if isinstance(self.window_steps, bool) or not isinstance(self.window_steps, int) \
                or self.window_steps < 0:
            raise ValueError(f"StallConfig.window_steps must be an int >= 0, got {self.window_steps!r}")
        for name in ("min_progress_m", "radius_m"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0.0):
                raise ValueError(f"StallConfig.{name} must be a finite number >= 0, got {v!r}")
        if not isinstance(self.hold_followed, bool):
            raise ValueError(f"StallConfig.hold_followed must be a bool, got {self.hold_followed!r}")


DEFAULT_TRAIL = TrailConfig()                # no trail: every planner but the ``*_trail`` ones
TRAIL = TrailConfig(weight=1.0)              # the ``*_trail`` planners (chosen on the development split)
DEFAULT_DECODE = DecodeConfig()              # rmp_dl's top-50 decoding: the shipped results
MODES_DECODE = DecodeConfig(mode="modes")    # the ``*_modes`` planners
DEFAULT_STALL = StallConfig()                # no stall re-selection: every planner but ``*_stall``
STALL = StallConfig(window_steps=75)         # the ``*_stall`` planners (with TRAIL)
STALL_HOLD = StallConfig(window_steps=75, hold_followed=True)  # the ``*_hold`` planners (with TRAIL)


@njit(cache=True)
def top_k_order(probs, k):  # pragma: no cover - compiled
    """Indices (k,) of the k most probable of ``probs`` (n,), most probable first; ties in index
    order, and of ties at the k-th place the lowest indices (the set ``decode_topk_one`` sums)."""
    k = min(k, len(probs))
    kth = kth_largest(probs, k)
    idx = np.empty(k, np.int64)
    taken = 0
    for strict in (True, False):
        for i in range(len(probs)):
            if taken < k and ((probs[i] > kth) if strict else (probs[i] == kth)):
                idx[taken] = i
                taken += 1
    for a in range(1, k):  # stable insertion sort, descending probability
        j, v = a, idx[a]
        while j > 0 and probs[idx[j - 1]] < probs[v]:
            idx[j] = idx[j - 1]
            j -= 1
        idx[j] = v
    return idx


@njit(cache=True)
def cluster_modes(probs, directions, k, cluster_cos):  # pragma: no cover - compiled
    """Greedy modes of the top-k of ``probs`` (n,) over unit ``directions`` (n, 3): -> (mean
    directions (m, 3) float64 unit, masses (m,) float64 summing to 1), in the order of their seeds'
    probability. Zero-probability directions join no mode (they add nothing)."""
    order = top_k_order(probs, k)
    k = len(order)
    member = np.zeros(k, np.bool_)
    sums, mass = np.zeros((k, 3)), np.zeros(k)
    m = 0
    for a in range(k):
        s = order[a]
        if member[a] or not probs[s] > 0:
            continue
        for b in range(a, k):
            j = order[b]
            if member[b] or not probs[j] > 0:
                continue
            c = directions[s, 0] * directions[j, 0] + directions[s, 1] * directions[j, 1] \
                + directions[s, 2] * directions[j, 2]
            if c >= cluster_cos:
                member[b] = True
                p = np.float64(probs[j])
                for x in range(3):
                    sums[m, x] += p * directions[j, x]
                mass[m] += p
        m += 1
    total = mass[:m].sum()
    for i in range(m):
        sums[i] /= np.sqrt(sums[i, 0] ** 2 + sums[i, 1] ** 2 + sums[i, 2] ** 2)
    return sums[:m].copy(), mass[:m] / total


@njit(cache=True)
def select_mode(mode_dirs, mode_mass, prev_dir, keep_cos, switch_margin, min_mode_mass,
                hold=-1):  # pragma: no cover - compiled
    """(index of the chosen mode, switched, number of modes considered). ``prev_dir`` (3,) is the
    previous step's chosen direction, zero on an episode's first step. The heaviest mode (lowest
    index of equal masses) and mode ``hold`` (-1: none; ``followed_mode``) are always considered
    (``hold`` while its mass is above zero), the others only with ``min_mode_mass`` or more (and
    more than zero)."""
    heaviest = int(np.argmax(mode_mass))
    kept, kept_cos, n = -1, -2.0, 0
    for i in range(len(mode_mass)):
        held = i == hold and mode_mass[i] > 0.0
        if i != heaviest and not held and (mode_mass[i] < min_mode_mass or not mode_mass[i] > 0.0):
            continue
        n += 1
        c = mode_dirs[i, 0] * prev_dir[0] + mode_dirs[i, 1] * prev_dir[1] + mode_dirs[i, 2] * prev_dir[2]
        if c >= keep_cos and c > kept_cos:
            kept, kept_cos = i, c
    if prev_dir[0] == 0.0 and prev_dir[1] == 0.0 and prev_dir[2] == 0.0:
        return heaviest, False, n          # first step
    if kept < 0:
        return heaviest, True, n           # the followed mode vanished
    if mode_mass[heaviest] > switch_margin * mode_mass[kept]:
        return heaviest, heaviest != kept, n
    return kept, False, n


def followed_mode(mode_dirs: np.ndarray, prev_dir: np.ndarray, keep_cos: float) -> int:
    """Index of the mode (``mode_dirs`` (m, 3) unit) nearest the previous choice ``prev_dir`` (3,)
    within the keep angle (cosine ``keep_cos``), whatever its mass; -1 where none is (or on an
    episode's first step, ``prev_dir`` zero)."""
    if not np.any(prev_dir):
        return -1
    c = mode_dirs @ prev_dir
    i = int(np.argmax(c))
    return i if c[i] >= keep_cos else -1


class ModeChoice(NamedTuple):
    """One step of mode selection: unit ``direction`` (3,) of the chosen mode, the number of modes
    considered, whether it switched from the previous step's mode, and all modes found."""

    direction: np.ndarray
    n_modes: int
    switched: bool
    mode_dirs: np.ndarray      # (m, 3)
    mode_mass: np.ndarray      # (m,)
    stalled: bool = False      # a stall re-opened this step's choice (``StallConfig``)


class ModeDecoder:
    """Mode selection with the previous choice (and, with a ``TrailConfig``, the crumbs; with a
    ``StallConfig``, the recent positions and the blocks: world frame, metres) as per-episode state
    (``reset``)."""

    def __init__(self, cfg: DecodeConfig, directions: np.ndarray, trail: TrailConfig = DEFAULT_TRAIL,
                 stall: StallConfig = DEFAULT_STALL):
        self.cfg, self.trail, self.stall = cfg, trail, stall
        self.directions = np.ascontiguousarray(directions, np.float64)
        self._cluster_cos, self._keep_cos = cfg.cluster_cos, cfg.keep_cos
        self.reset()
        self.decode(np.full(len(self.directions), 1.0 / len(self.directions), np.float32), np.zeros(3))
        self.reset()

    def reset(self) -> None:
        self._prev = np.zeros(3)
        self._crumbs = np.zeros((0, 3))   # (c, 3), grown only when a crumb is dropped
        self._track: deque = deque(maxlen=self.stall.window_steps + 1)   # recent positions
        self._since_stall = 0             # calls since the last stall (or the episode's start)
        self._blocks = np.zeros((0, 6))   # (b, 6): where a stall was, and the direction followed

    def decode(self, probs: np.ndarray, position_m: np.ndarray | None = None) -> ModeChoice:
        """The chosen mode of ``probs`` (n,) (float32 or float64) given the previous choice; with a
        trail or a stall config, ``position_m`` (3,) world frame is where the vehicle is now
        (required)."""
        dirs, mass = cluster_modes(probs, self.directions, self.cfg.top_k, self._cluster_cos)
        score, stalled = mass, False
        if self.trail.weight > 0.0 or self.stall.window_steps > 0:
            if position_m is None:
                raise ValueError("ModeDecoder: a trail or a stall config needs the vehicle's position")
            p = np.asarray(position_m, np.float64)
        if self.trail.weight > 0.0:
            if not len(self._crumbs) or np.linalg.norm(p - self._crumbs[-1]) >= self.trail.spacing_m:
                self._crumbs = np.vstack([self._crumbs, p])
            score = trail_score(dirs, mass, self._crumbs, p, self.trail)
        if self.stall.window_steps > 0:
            stalled = self._stalled(p)
            if stalled:
                self._blocks = np.vstack([self._blocks, np.concatenate([p, self._prev])])
        hold = followed_mode(dirs, self._prev, self._keep_cos) if self.stall.hold_followed else -1
        if self.stall.window_steps > 0:
            score = unblocked_score(score, mass, block_counts(dirs, self._blocks, p, self.stall.radius_m,
                                                             self._keep_cos), self.cfg.min_mode_mass, hold)
        i, switched, n = select_mode(dirs, score, self._prev, self._keep_cos, self.cfg.switch_margin,
                                     self.cfg.min_mode_mass, hold)
        self._prev = dirs[i]
        return ModeChoice(dirs[i], n, switched, dirs, mass, stalled)

    def _stalled(self, p: np.ndarray) -> bool:
        """Whether the net travel over the last ``window_steps`` calls, ``p`` included, is below
        ``min_progress_m`` with no stall in that window (then a stall is counted here)."""
        self._track.append(p.copy())      # a copy: a caller may reuse its position array
        self._since_stall += 1
        if self._since_stall < self.stall.window_steps or len(self._track) < self._track.maxlen:
            return False
        if np.linalg.norm(p - self._track[0]) >= self.stall.min_progress_m:
            return False
        self._since_stall = 0
        return True


def unblocked_score(score: np.ndarray, mass: np.ndarray, blocks: np.ndarray, min_mode_mass: float,
                    hold: int = -1) -> np.ndarray:
    """``score`` (m,) with zero (never chosen) for each mode that has more blocks (m,) than the least
    blocked of the modes that ``select_mode`` considers (the heaviest ``mass``, every mode with
    ``min_mode_mass`` or more, and mode ``hold`` if >= 0): a blocked direction yields only to modes
    that count."""
    considered = mass >= min_mode_mass
    considered[int(np.argmax(mass))] = True
    if hold >= 0:
        considered[hold] = True
    fewest = blocks[considered].min()
    return np.where(considered & (blocks <= fewest), score, 0.0)


def block_counts(mode_dirs: np.ndarray, blocks: np.ndarray, position_m: np.ndarray, radius_m: float,
                 keep_cos: float) -> np.ndarray:
    """Blocks (m,) of each mode: the records of ``blocks`` (b, 6: position, unit direction followed;
    world frame) within ``radius_m`` of ``position_m`` (3,) whose direction lies within the keep
    angle (cosine ``keep_cos``) of the mode's (``mode_dirs`` (m, 3) unit)."""
    if not len(blocks):
        return np.zeros(len(mode_dirs))
    near = ((blocks[:, :3] - position_m[None, :]) ** 2).sum(-1) <= radius_m ** 2       # (b,)
    same = mode_dirs @ blocks[:, 3:].T >= keep_cos                                      # (m, b)
    return (same & near[None, :]).sum(1).astype(np.float64)


def trail_score(mode_dirs: np.ndarray, mode_mass: np.ndarray, crumbs_m: np.ndarray,
                position_m: np.ndarray, trail: TrailConfig) -> np.ndarray:
    """``mass / (1 + weight * visits)`` (m,): a mode's visits are the crumbs (c, 3) within
    ``radius_m`` of ``position_m + probe_m * mode_dir`` (mode_dirs (m, 3) unit, world frame)."""
    probes = position_m[None, :] + trail.probe_m * mode_dirs                           # (m, 3)
    d2 = ((probes[:, None, :] - crumbs_m[None, :, :]) ** 2).sum(-1)                    # (m, c)
    visits = (d2 <= trail.radius_m ** 2).sum(1)
    return mode_mass / (1.0 + trail.weight * visits)
