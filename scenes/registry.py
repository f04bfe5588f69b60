"""The one registry of worlds: world spec strings, parsed in one place.

Accepted forms (``ACCEPTED_FORMS``):

- ``sphere_box:N[:SEED]`` and ``planes:N[:SEED]`` (SEED defaults to 0); ``sbN`` aliases
  ``sphere_box:N:0`` (e.g. ``sb120``) and ``plN`` aliases ``planes:N:0``;
- the structured indoor worlds of ``scenes.structured``: ``rooms:N[:SEED]`` (office floor, N furniture
  items), ``rooms2:N[:SEED]`` (two such storeys joined by a shaft), ``corridors:N[:SEED]`` (corridor
  network, N clutter items) and ``traps:N[:SEED]`` (a hall with N U/cup traps);
- the scanned worlds ``sun3d`` and ``bundlefusion_apt0`` (alias ``bf``), read from the data directory;
- the OctoMap world ``fr079`` (the Freiburg FR-079 office floor), read from the data directory, or a
  path to any ``.bt``/``.ot`` OctoMap file;
- a path to a ``.ply``/``.obj``/``.stl`` mesh, a ``.xml`` MJCF, or a scan folder (RGB-D keyframes,
  3DMatch fragments or an RGB-D sequence).

A generated spec whose N exceeds ``scenes.generators.MAX_COUNT`` of its kind (e.g. ``sphere_box:N``
with N > 2000) is refused with a ``WorldSpecError`` naming the allowed range.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from scenes.generators import MAX_COUNT, PAPER_KINDS, STRUCTURED_KINDS, generate

ACCEPTED_FORMS = ("sphere_box:N[:SEED]", "planes:N[:SEED]", "rooms:N[:SEED]", "rooms2:N[:SEED]",
                  "corridors:N[:SEED]", "traps:N[:SEED]", "sbN", "plN", "sun3d",
                  "bundlefusion_apt0 (bf)", "fr079", "PATH.{bt,ot}", "PATH.{ply,obj,stl}", "PATH.xml",
                  "SCAN_FOLDER")
GENERATED_KINDS = PAPER_KINDS + STRUCTURED_KINDS
SCAN_NAMES = {"sun3d": "sun3d", "bundlefusion_apt0": "bundlefusion_apt0", "bf": "bundlefusion_apt0"}
MESH_SUFFIXES = (".ply", ".obj", ".stl")
OCTOMAP_NAMES = ("fr079",)
OCTOMAP_SUFFIXES = (".bt", ".ot")


class WorldSpecError(ValueError):
    """A world spec that names no known world."""


@dataclass(frozen=True)
class WorldSpec:
    """A parsed world spec. ``kind`` is one of ``GENERATED_KINDS`` ('sphere_box', 'planes', 'rooms',
    'rooms2', 'corridors', 'traps'), 'scan', 'octomap', 'mesh', 'mjcf'.

    ``name`` is canonical (``sphere_box:120:0``, ``bundlefusion_apt0``, or the resolved path).
    """

    kind: str
    name: str
    n_obstacles: int = 0
    seed: int = 0
    path: str = ""

    @property
    def is_generated(self) -> bool:
        return self.kind in GENERATED_KINDS


_GEN = re.compile(rf"^({'|'.join(GENERATED_KINDS)}):(\d+)(?::(\d+))?$")
_ALIAS = re.compile(r"^(sb|pl)(\d+)$")
MAX_DIGITS = 18  # of a count or seed: int() of a 4300-digit string raises, and no world needs more


def _number(digits: str, what: str, kind: str) -> int:
    if len(digits.lstrip("0")) > MAX_DIGITS:
        raise WorldSpecError(f"{kind}: {what} {digits[:24]}... is too large; the obstacle count N must be in "
                             f"0..{MAX_COUNT[kind]} for {kind} and a seed below 10^{MAX_DIGITS}")
    return int(digits)


def _generated(kind: str, n_text: str, seed_text: str | None) -> WorldSpec:
    """The spec of a generated world; raises ``WorldSpecError`` for N above ``MAX_COUNT[kind]``."""
    n, seed = _number(n_text, "count", kind), _number(seed_text or "0", "seed", kind)
    if n > MAX_COUNT[kind]:
        raise WorldSpecError(f"{kind}:{n}: obstacle count N must be in 0..{MAX_COUNT[kind]} for {kind}")
    return WorldSpec(kind, f"{kind}:{n}:{seed}", n, seed)


def parse_world_spec(text: str) -> WorldSpec:
    """Parse a world spec string; raises ``WorldSpecError`` naming the accepted forms."""
    s = text.strip()
    if not s:  # Path("") is the working directory: never take an empty spec for a scan folder
        raise WorldSpecError(f"empty world spec; accepted forms: {', '.join(ACCEPTED_FORMS)}")
    if m := _GEN.match(s):
        return _generated(m.group(1), m.group(2), m.group(3))
    if m := _ALIAS.match(s):
        return _generated({"sb": "sphere_box", "pl": "planes"}[m.group(1)], m.group(2), None)
    if s in SCAN_NAMES:
        return WorldSpec("scan", SCAN_NAMES[s])
    if s in OCTOMAP_NAMES:
        return WorldSpec("octomap", s)
    try:
        return _path_spec(s)
    except (OSError, RuntimeError) as e:  # an unknown ~user, a name too long for the file system, ...
        raise WorldSpecError(f"unusable world path {text[:80]!r}: {type(e).__name__}: {e}") from e


def _path_spec(s: str) -> WorldSpec:
    """The spec of a world file or scan folder ``s``; raises ``WorldSpecError``."""
    p = Path(s).expanduser()
    if p.suffix.lower() in OCTOMAP_SUFFIXES:
        if not p.is_file():
            raise WorldSpecError(f"world file not found: {p}")
        return WorldSpec("octomap", str(p.resolve()), path=str(p.resolve()))
    if p.suffix.lower() in MESH_SUFFIXES + (".xml",):
        if not p.is_file():
            raise WorldSpecError(f"world file not found: {p}")
        kind = "mjcf" if p.suffix.lower() == ".xml" else "mesh"
        return WorldSpec(kind, str(p.resolve()), path=str(p.resolve()))
    if p.is_dir():
        return WorldSpec("scan", str(p.resolve()), path=str(p.resolve()))
    raise WorldSpecError(f"unknown world {s[:80]!r}; accepted forms: {', '.join(ACCEPTED_FORMS)}")


def generated_world(spec: WorldSpec, start_m=None, goal_m=None):
    """The ``World`` of a generated spec, with the paper's start/goal keep-out if given."""
    if not spec.is_generated:
        raise WorldSpecError(f"{spec.name} is not a generated world")
    return generate(spec.kind, spec.n_obstacles, spec.seed, start_m, goal_m)
