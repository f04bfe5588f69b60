"""Convex decomposition of scan meshes with CoACD (Wei et al., SIGGRAPH 2022), chunk by chunk.

CoACD is slow on large meshes, so the mesh is cut into axis-aligned cells of ``chunk_m``
(faces go to the cell of their centroid), each cell is decimated and decomposed on its own, and
every returned piece is re-hulled with Qhull: a piece is kept only if it is a proper 3-D convex
body (>= 4 non-coplanar vertices, volume above ``min_volume_m3``). Frames: world, metres.

Cells are independent, so large meshes (a 39 m building floor has ~250 cells) are decomposed in
``DecomposeConfig.workers`` processes; each cell's result does not depend on the worker count.
"""

from __future__ import annotations

import multiprocessing
import os
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import coacd
import numpy as np
from scipy.spatial import ConvexHull, QhullError
from tqdm import tqdm

from scenes.scans.surface import compact, decimate
from scenes.world import TriMesh


@dataclass(frozen=True)
class DecomposeConfig:
    """Chunking and CoACD parameters. The concavity threshold and the remeshing resolution are set so
    that the hulls keep to the mesh the rays see (issue 14's phantom contacts; the sweep that chose
    them: ``results/fidelity/coacd_sweep.py``); the search parameters keep a 2 m cell to seconds."""

    chunk_m: float = 2.0               # cell edge; CoACD time grows with the parts per cell
    min_chunk_faces: int = 30          # cells with fewer faces are skipped
    max_chunk_faces: int = 2000        # cells are decimated to this (CoACD remeshes them anyway)
    threshold: float = 0.05            # concavity, in CoACD's normalised cell units (CoACD's default;
    #                                    0.12 until the twelfth session: 7.9 % of sun3d's hull volume
    #                                    over-filled free space, results/fidelity/README.md)
    max_convex_hull: int = -1          # per cell; > 0 turns on hull merging (slow: ~2x time)
    preprocess_mode: str = "on"        # scans are open surfaces: always remesh to a manifold
    preprocess_resolution: int = 40    # CoACD default 50; 40 -> ~5 cm voxels on a 2 m cell (20 until
    #                                    the twelfth session: 10 cm voxels swell the remeshed surface)
    resolution: int = 300              # surface samples for concavity (CoACD default 2000)
    mcts_iterations: int = 10          # CoACD default 150 (fewer than ~10 gives worse cuts, more parts)
    mcts_nodes: int = 5                # CoACD default 20
    mcts_max_depth: int = 1            # CoACD default 3
    max_ch_vertex: int = 32            # vertices per hull after CoACD's hull decimation (default 256)
    min_volume_m3: float = 1e-6
    seed: int = 0
    workers: int = 0                   # processes over the cells (0: one per CPU, at most 8; 1: serial)
    min_parallel_chunks: int = 16      # fewer cells run serially (a process pool takes ~1 s to start)


def chunk_faces(verts: np.ndarray, faces: np.ndarray, chunk_m: float) -> list[np.ndarray]:
    """Face index arrays, one per occupied ``chunk_m`` cell (by face centroid), in cell order."""
    cent = verts[faces].mean(axis=1)
    cell = np.floor((cent - cent.min(0)) / chunk_m).astype(np.int64)
    key = np.ravel_multi_index(cell.T, cell.max(0) + 1)
    order = np.argsort(key, kind="stable")
    splits = np.flatnonzero(np.diff(key[order])) + 1
    return np.split(order, splits)


def valid_hull(points: np.ndarray, min_volume_m3: float) -> tuple[np.ndarray, np.ndarray] | None:
    """The convex hull (vertices (V, 3), outward faces (F, 3)) of ``points``, or None if degenerate."""
    pts = np.unique(np.asarray(points, dtype=np.float64), axis=0)
    if len(pts) < 4:
        return None
    try:
        hull = ConvexHull(pts)
    except QhullError:
        return None
    if hull.volume < min_volume_m3:
        return None
    v, f = compact(pts, hull.simplices)
    centre = v.mean(0)
    normals = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    flip = np.einsum("ij,ij->i", normals, v[f[:, 0]] - centre) < 0
    f[flip] = f[flip][:, ::-1]
    return v, f


def _decompose_chunk(verts: np.ndarray, faces: np.ndarray, cfg: DecomposeConfig) -> list:
    v, f = compact(verts, faces)
    v, f = decimate(v, f, cfg.max_chunk_faces)
    parts = coacd.run_coacd(
        coacd.Mesh(v, f), threshold=cfg.threshold, max_convex_hull=cfg.max_convex_hull,
        preprocess_mode=cfg.preprocess_mode, preprocess_resolution=cfg.preprocess_resolution,
        resolution=cfg.resolution, mcts_nodes=cfg.mcts_nodes, mcts_iterations=cfg.mcts_iterations,
        mcts_max_depth=cfg.mcts_max_depth, merge=cfg.max_convex_hull > 0, decimate=True,
        max_ch_vertex=cfg.max_ch_vertex, seed=cfg.seed)
    return [np.asarray(p[0]) for p in parts]


def _chunk_job(job: tuple[np.ndarray, np.ndarray, DecomposeConfig]) -> list:
    coacd.set_log_level("error")  # a spawned worker starts with CoACD's default logging
    return _decompose_chunk(*job)


def _n_workers(cfg: DecomposeConfig, n_chunks: int) -> int:
    """Processes for ``n_chunks`` cells; 1 inside a daemonic worker (an evaluation pool building a
    scene on a cold cache), which may not start children of its own."""
    if n_chunks < cfg.min_parallel_chunks or multiprocessing.current_process().daemon:
        return 1
    wanted = cfg.workers if cfg.workers > 0 else min(len(os.sched_getaffinity(0)), 8)
    return max(1, min(wanted, n_chunks))


def _chunk_parts(mesh: TriMesh, chunks: list[np.ndarray], cfg: DecomposeConfig, progress: bool):
    """CoACD pieces of every cell, in cell order, serially or in a spawned process pool."""
    jobs = ((*compact(mesh.vertices_m, mesh.faces[c]), cfg) for c in chunks)
    bar = dict(total=len(chunks), desc=f"coacd {mesh.name}", disable=not progress, unit="chunk")
    workers = _n_workers(cfg, len(chunks))
    if workers == 1:
        yield from tqdm(map(_chunk_job, jobs), **bar)
        return
    # spawn, not fork: the parent may hold threads (JAX, BLAS) that a forked child would deadlock on
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        yield from tqdm(pool.map(_chunk_job, jobs), **bar)


def convex_decompose(mesh: TriMesh, cfg: DecomposeConfig = DecomposeConfig(),
                     progress: bool = True) -> tuple[TriMesh, ...]:
    """Convex pieces (each a closed, outward-oriented ``TriMesh``) covering ``mesh``.

    Deterministic for a fixed ``cfg.seed``. Prints the timing and hull count when ``progress``.
    """
    t0 = time.perf_counter()
    coacd.set_log_level("error")
    chunks = [c for c in chunk_faces(mesh.vertices_m, mesh.faces, cfg.chunk_m)
              if len(c) >= cfg.min_chunk_faces]
    hulls: list[TriMesh] = []
    dropped = 0
    for parts in _chunk_parts(mesh, chunks, cfg, progress):
        for pts in parts:
            hull = valid_hull(pts, cfg.min_volume_m3)
            if hull is None:
                dropped += 1
                continue
            hulls.append(TriMesh(hull[0], hull[1], name=f"{mesh.name}_hull{len(hulls)}"))
    if progress:
        print(f"[coacd {mesh.name}] {len(chunks)} chunks -> {len(hulls)} hulls "
              f"({dropped} degenerate dropped) in {time.perf_counter() - t0:.1f}s, "
              f"{_n_workers(cfg, len(chunks))} process(es)")
    return tuple(hulls)
