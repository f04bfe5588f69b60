"""The scene cache key hashes only the modules that build a scene (issue 15).

Editing a module that only reads built scenes (start/goal sampling, the CLIs, the viewer) must keep
every cached scene; editing a builder must change the key of the worlds it builds, and only theirs;
editing the convex decomposition changes only the hulls' key. Hulls are built on first use.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

import scenes.scene as scene_mod
from scenes.registry import GENERATED_KINDS, parse_world_spec
from scenes.scene import (
    BUILD_SOURCES,
    HULL_SOURCES,
    NOT_BUILD_SOURCES,
    _cache_key,
    build_sources,
    code_version,
    hull_key,
    load_scene,
)

PKG = Path(scene_mod.__file__).resolve().parent
KINDS = (*GENERATED_KINDS, "scan", "octomap", "mesh", "mjcf")


def test_every_scenes_module_is_classified():
    """A new module of scenes/ must be declared a builder (hashed) or not: no silent stale caches."""
    listed = {p for p, _ in BUILD_SOURCES} | set(NOT_BUILD_SOURCES) | set(HULL_SOURCES)
    present = {p.relative_to(PKG).as_posix() for p in PKG.rglob("*.py")}
    missing = sorted(present - listed)
    assert not missing, f"add these to BUILD_SOURCES or NOT_BUILD_SOURCES (scenes/scene.py): {missing}"
    assert not {p for p, _ in BUILD_SOURCES} & set(NOT_BUILD_SOURCES)
    assert not {p for p, _ in BUILD_SOURCES} & set(HULL_SOURCES)


def test_readers_are_not_in_the_key_and_builders_are():
    for kind in KINDS:
        srcs = build_sources(kind)
        assert not {"sampling.py", "show.py", "build.py"} & set(srcs), kind
        assert {"scene.py", "world.py", "fields.py", "mjcf.py"} <= set(srcs), kind
    for kind in GENERATED_KINDS:
        assert {"generators.py", "structured.py", "floorplan.py", "registry.py"} <= set(build_sources(kind))
    scan = set(build_sources("scan"))
    assert {"scans/readers.py", "scans/pipeline.py", "scans/surface.py", "scans/tsdf.py"} <= scan
    assert "generators.py" not in scan and "scans/octomap.py" not in scan
    assert {"scans/octomap.py", "scans/pipeline.py", "scans/surface.py"} <= set(build_sources("octomap"))
    assert {"scans/meshes.py", "scans/surface.py"} <= set(build_sources("mesh"))
    assert all("decompose.py" not in build_sources(k) for k in KINDS)  # hulls are keyed apart
    assert "scans/surface.py" not in build_sources("mjcf")


@pytest.fixture
def pkg_copy(tmp_path, monkeypatch):
    """A copy of scenes/ that ``code_version`` hashes instead of the real package."""
    copy = tmp_path / "scenes"
    shutil.copytree(PKG, copy, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(scene_mod, "_PKG_DIR", copy)
    return copy


def _touch(path: Path) -> None:
    path.write_text(path.read_text() + "\n# edited\n")


def test_editing_sampling_keeps_every_key(pkg_copy):
    before = {k: code_version(k) for k in KINDS}
    for rel in ("sampling.py", "show.py", "build.py"):
        _touch(pkg_copy / rel)
    assert {k: code_version(k) for k in KINDS} == before


def test_editing_a_builder_changes_only_its_kinds(pkg_copy):
    before = {k: code_version(k) for k in KINDS}
    _touch(pkg_copy / "scans" / "surface.py")
    after = {k: code_version(k) for k in KINDS}
    assert {k for k in KINDS if after[k] != before[k]} == {"scan", "octomap", "mesh"}
    _touch(pkg_copy / "generators.py")
    again = {k: code_version(k) for k in KINDS}
    assert {k for k in KINDS if again[k] != after[k]} == set(GENERATED_KINDS)
    spec = parse_world_spec("sb3")
    key = _cache_key(spec, {})
    _touch(pkg_copy / "fields.py")
    assert _cache_key(spec, {}) != key


def test_editing_the_decomposition_changes_only_the_hull_key(pkg_copy):
    before, hulls = {k: code_version(k) for k in KINDS}, hull_key()
    _touch(pkg_copy / "decompose.py")
    assert {k: code_version(k) for k in KINDS} == before and hull_key() != hulls


def test_hulls_are_built_on_first_use_and_cached(tmp_path, monkeypatch):
    """Loading a mesh-file world runs no CoACD; the first ``hulls`` access does, once, and saves them in
    the entry; a second load reads them back equal without decomposing."""
    import trimesh

    import scenes.decompose as dec

    monkeypatch.setenv("SCENE_CACHE_DIR", str(tmp_path / "cache"))
    calls = []
    real = dec.convex_decompose
    monkeypatch.setattr(dec, "convex_decompose", lambda *a, **k: calls.append(1) or real(*a, **k))
    path = tmp_path / "box.ply"
    trimesh.creation.box(extents=(2.0, 1.0, 1.0)).export(path)
    scene = load_scene(str(path))
    assert scene.model.ngeom == 6 + 1 and not calls  # six slabs and the ray mesh; no decomposition
    hulls = scene.hulls
    assert len(calls) == 1 and len(hulls) > 0
    assert (scene.cache_path / f"hulls-{hull_key()}.npz").is_file()
    again = load_scene(str(path))
    assert again.from_cache and len(again.hulls) == len(hulls) and len(calls) == 1
    for a, b in zip(again.hulls, hulls, strict=True):
        np.testing.assert_array_equal(a.vertices_m, b.vertices_m)
        np.testing.assert_array_equal(a.faces, b.faces)
