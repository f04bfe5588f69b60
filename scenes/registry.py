"""The one registry of worlds: world spec strings, parsed in one place.

Accepted forms (``ACCEPTED_FORMS``):

- ``sphere_box:N[:SEED]`` and ``planes:N[:SEED]`` (SEED defaults to 0); ``sbN`` aliases
  ``sphere_box:N:0`` (e.g. ``sb120``) and ``plN`` aliases ``planes:N:0``;
- the scanned worlds ``sun3d`` and ``bundlefusion_apt0`` (alias ``bf``), read from the data directory;
- a path to a ``.ply``/``.obj``/``.stl`` mesh, a ``.xml`` MJCF, or a scan folder (RGB-D keyframes,
  3DMatch fragments or an RGB-D sequence).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from scenes.generators import generate

ACCEPTED_FORMS = ("sphere_box:N[:SEED]", "planes:N[:SEED]", "sbN", "plN", "sun3d",
                  "bundlefusion_apt0 (bf)", "PATH.{ply,obj,stl}", "PATH.xml", "SCAN_FOLDER")
GENERATED_KINDS = ("sphere_box", "planes")
SCAN_NAMES = {"sun3d": "sun3d", "bundlefusion_apt0": "bundlefusion_apt0", "bf": "bundlefusion_apt0"}
MESH_SUFFIXES = (".ply", ".obj", ".stl")


class WorldSpecError(ValueError):
    """A world spec that names no known world."""


@dataclass(frozen=True)
class WorldSpec:
    """A parsed world spec. ``kind`` is one of 'sphere_box', 'planes', 'scan', 'mesh', 'mjcf'.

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


_GEN = re.compile(r"^(sphere_box|planes):(\d+)(?::(\d+))?$")
_ALIAS = re.compile(r"^(sb|pl)(\d+)$")


def parse_world_spec(text: str) -> WorldSpec:
    """Parse a world spec string; raises ``WorldSpecError`` naming the accepted forms."""
    s = text.strip()
    if not s:  # Path("") is the working directory: never take an empty spec for a scan folder
        raise WorldSpecError(f"empty world spec; accepted forms: {', '.join(ACCEPTED_FORMS)}")
    if m := _GEN.match(s):
        n, seed = int(m.group(2)), int(m.group(3) or 0)
        return WorldSpec(m.group(1), f"{m.group(1)}:{n}:{seed}", n, seed)
    if m := _ALIAS.match(s):
        kind = {"sb": "sphere_box", "pl": "planes"}[m.group(1)]
        return WorldSpec(kind, f"{kind}:{int(m.group(2))}:0", int(m.group(2)), 0)
    if s in SCAN_NAMES:
        return WorldSpec("scan", SCAN_NAMES[s])
    p = Path(s).expanduser()
    if p.suffix.lower() in MESH_SUFFIXES + (".xml",):
        if not p.is_file():
            raise WorldSpecError(f"world file not found: {p}")
        kind = "mjcf" if p.suffix.lower() == ".xml" else "mesh"
        return WorldSpec(kind, str(p.resolve()), path=str(p.resolve()))
    if p.is_dir():
        return WorldSpec("scan", str(p.resolve()), path=str(p.resolve()))
    raise WorldSpecError(f"unknown world {text!r}; accepted forms: {', '.join(ACCEPTED_FORMS)}")


def generated_world(spec: WorldSpec, start_m=None, goal_m=None):
    """The ``World`` of a generated spec, with the paper's start/goal keep-out if given."""
    if not spec.is_generated:
        raise WorldSpecError(f"{spec.name} is not a generated world")
    return generate(spec.kind, spec.n_obstacles, spec.seed, start_m, goal_m)
