"""Ray backends: the sensor's rays in one scene cast from many origins per call (``RayBackend``).

``sim.eval.batch`` (the lockstep batch loop) reads every episode's rays of a step through one of
these. ``cpu`` (``CpuRays``): ``mj_multiRay`` per origin through the sensor's octant cull, so each row
is exactly the raw range ``RaySensor.read`` finalizes. ``warp`` (``sim.sensing.mjwarp.WarpRays``):
MuJoCo Warp over a BVH, float32, on the CPU or a GPU.
"""

from __future__ import annotations

import functools
from typing import Protocol

import numpy as np

from sim.configtree import ConfigError
from sim.sensing.rays import OctantCull, RaySensor, check_origin


class RayBackend(Protocol):
    """The sensor's rays in one scene, cast from many origins.

    ``dirs`` (N, 3): world-frame unit directions (the sensor's Halton set). ``read_batch(origins_m)``:
    origins (B, 3) m, world frame -> raw ranges (B, N) m along ``dirs``, negative on a miss
    (``mj_multiRay``'s convention; ``sim.sensing.rays.finalize`` turns them into readings).
    """

    dirs: np.ndarray

    def read_batch(self, origins_m: np.ndarray) -> np.ndarray:
        ...


class CpuRays:
    """``RayBackend`` on the CPU: the ``RaySensor``'s model, geom poses and octant cull, one
    ``mj_multiRay`` pass per origin, so each row is the raw range ``sensor.read`` finalizes."""

    def __init__(self, sensor: RaySensor):
        self.sensor, self.dirs = sensor, sensor.dirs
        self._cull = OctantCull(sensor.model, sensor.data, sensor.dirs)
        self._geomid = np.empty(len(sensor.dirs), np.int32)

    def read_batch(self, origins_m: np.ndarray) -> np.ndarray:
        s = self.sensor
        out = np.empty((len(origins_m), len(self.dirs)))
        for row, origin in zip(out, origins_m, strict=True):
            self._cull.cast(s.model, s.data, check_origin(origin), row, self._geomid, s.cfg.max_range_m,
                            s.exclude_body)
        return out


RAY_BACKENDS = ("cpu", "warp")   # cpu: mj_multiRay per origin (CpuRays); warp: MuJoCo Warp (WarpRays)
TORCH_DEVICES = {"cpu": "cpu", "gpu": "cuda"}


def ray_backend(name: str, device: str = "cpu"):
    """``rays(sensor) -> RayBackend`` of backend ``name`` (``RAY_BACKENDS``) on ``device`` (cpu | gpu).

    ``cpu`` rays run on the CPU whatever the device; ``warp`` casts on ``device`` (``sim.sensing.mjwarp``,
    imported only here, so a CPU run never loads Warp)."""
    if name not in RAY_BACKENDS:
        raise ConfigError(f"unknown ray backend {name!r}; choose one of {', '.join(RAY_BACKENDS)}")
    if device not in TORCH_DEVICES:
        raise ConfigError(f"unknown device {device!r}; choose one of {', '.join(TORCH_DEVICES)}")
    if name == "cpu":
        return CpuRays
    from sim.sensing.mjwarp import WarpRays

    return functools.partial(WarpRays, device=device)
