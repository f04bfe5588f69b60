"""The ray sensor in batch through MuJoCo Warp: ``mujoco_warp.rays`` over a BVH, on a GPU or the CPU.

Same geoms as ``sim.sensing.rays`` (``RAY_GROUPS``, minus the ``RaySensor``'s ``exclude_body``), same
directions (the sensor's, world frame), same raw convention (range in m, -1 on a miss), so
``sim.sensing.rays.finalize`` turns a row into the reading ``RaySensor.read`` gives. Unlike MJX
(``sim.sensing.mjx``, brute force over every triangle), MuJoCo Warp descends a bounding-volume
hierarchy over the geoms and, inside each mesh, over its triangles (``create_render_context``), so
full-resolution scans (1e5+ faces) can be cast in batch.

Precision: Warp computes in float32: ranges agree with ``mj_multiRay`` to ~1e-4 m (measured in
``tests/test_mjwarp.py``); a grazing ray may flip between hit and miss, which the closed loop
tolerates (issue 13: ≥ 97 of 100 ``sphere_box:120`` outcomes equal).

Devices (``DEVICES``): ``cpu`` is Warp's LLVM CPU backend (one thread; for tests and small runs),
``gpu`` the first CUDA device. Kernels compile on first use (~30 s per module on the CPU) and are
cached by Warp under ``~/.cache/warp``.

B origins in one scene are cast as one Warp "world" holding B x N rays (``pnt``/``vec`` (1, B*N)):
the scene is static, so one ``Data`` serves every origin.
"""

from __future__ import annotations

import time

import mujoco_warp as mjw
import numpy as np
import warp as wp
from mujoco_warp._src.types import vec6

from scenes.mjcf import RAY_GROUPS
from sim.sensing.mjx import check_origins
from sim.sensing.rays import RaySensor

DEVICES = {"cpu": "cpu", "gpu": "cuda:0"}   # the project's device names -> Warp's


@wp.kernel
def _broadcast_origins(origins: wp.array(dtype=wp.vec3), n_rays: int, pnt: wp.array2d(dtype=wp.vec3)):
    """``pnt[0, i] = origins[i // n_rays]``: each origin (B,) under its N rays, on the device."""
    i = wp.tid()
    pnt[0, i] = origins[i // n_rays]


def warp_device(device: str) -> str:
    """Warp's name of ``device`` (``cpu`` | ``gpu``); ValueError if unknown or absent here."""
    if device not in DEVICES:
        raise ValueError(f"unknown device {device!r}; choose one of {', '.join(DEVICES)}")
    wp.config.quiet = True
    wp.init()
    if device == "gpu" and not wp.is_cuda_available():
        raise ValueError("--device gpu: Warp finds no CUDA device on this machine; use --device cpu")
    return DEVICES[device]


def sensed_groups() -> list[int]:
    """The geom groups the sensor sees (``RAY_GROUPS``), as the render context's BVH takes them."""
    return [g for g, on in enumerate(RAY_GROUPS) if on]


class WarpRays:
    """``RayBackend`` (``sim.eval.batch``) through MuJoCo Warp: ``read_batch(origins (B, 3)) -> (B, N)``.

    ``sensor``: the scene's ``RaySensor`` (its model, geom poses at ``qpos0``, directions and
    ``exclude_body``); ``device``: ``cpu`` | ``gpu`` (``DEVICES``). Raw ranges are float32 computed,
    returned as float64 (m; -1 = miss; a hit beyond the range is left for ``finalize``).
    """

    def __init__(self, sensor: RaySensor, device: str = "cpu"):
        self.sensor, self.dirs, self.device = sensor, np.asarray(sensor.dirs, float), warp_device(device)
        self._groups = vec6(*(int(g) for g in RAY_GROUPS))
        with wp.ScopedDevice(self.device):
            self._m = mjw.put_model(sensor.model)
            self._d = mjw.put_data(sensor.model, sensor.data)
            self._rc = mjw.create_render_context(sensor.model, nworld=1, cam_active=[], render_rgb=False,
                                                 render_depth=False, enabled_geom_groups=sensed_groups())
            mjw.refit_bvh(self._m, self._d, self._rc)  # the BVH over the geoms at their ``qpos0`` poses
        self._n_origins = -1

    def _buffers(self, n_origins: int) -> None:
        """(Re)allocate the ray buffers for ``n_origins`` x N rays; directions uploaded once per size."""
        if n_origins == self._n_origins:
            return
        n = n_origins * len(self.dirs)
        with wp.ScopedDevice(self.device):
            self._vec = wp.array(np.tile(self.dirs, (n_origins, 1))[None].astype(np.float32), dtype=wp.vec3)
            self._pnt = wp.empty((1, n), dtype=wp.vec3)
            self._origins = wp.empty(n_origins, dtype=wp.vec3)
            self._exclude = wp.array(np.full(n, self.sensor.exclude_body, np.int32), dtype=int)
            self._dist = wp.empty((1, n), dtype=float)
            self._geomid = wp.empty((1, n), dtype=int)
            self._normal = wp.empty((1, n), dtype=wp.vec3)
        self._n_origins = n_origins

    def read_batch(self, origins_m: np.ndarray) -> np.ndarray:
        """(B, N) raw ranges from ``origins_m`` (B, 3) world frame (m; -1 = miss)."""
        o = self._cast_from(origins_m)
        with wp.ScopedDevice(self.device):
            raw = self._dist.numpy()
        return raw.reshape(len(o), len(self.dirs)).astype(np.float64)

    def read_batch_torch(self, origins_m: np.ndarray):
        """(B, N) raw ranges as a float32 torch tensor on the cast's device (m; -1 = miss): no
        download, so a torch plan on the same device reads them where they are. A view of the
        ranges buffer, which the next cast overwrites: copy what must outlive it."""
        o = self._cast_from(origins_m)
        with wp.ScopedDevice(self.device):
            return wp.to_torch(self._dist).reshape(len(o), len(self.dirs))

    def _cast_from(self, origins_m: np.ndarray) -> np.ndarray:
        """Cast from ``origins_m`` (B, 3): B x 3 up, the B x N points laid out on the device; the
        checked origins."""
        o = check_origins(origins_m, 1)
        self._buffers(len(o))
        with wp.ScopedDevice(self.device):
            self._origins.assign(o.astype(np.float32))
            wp.launch(_broadcast_origins, dim=len(o) * len(self.dirs),
                      inputs=[self._origins, len(self.dirs), self._pnt])
            self._cast()
        return o

    def _cast(self) -> None:
        """One ``mjw.rays`` launch over the current buffers (results stay on the device)."""
        mjw.rays(self._m, self._d, self._pnt, self._vec, self._groups, True, self._exclude,
                 self._dist, self._geomid, self._normal, rc=self._rc)

    def kernel_seconds(self, repeats: int = 10) -> float:
        """Best wall seconds of one cast on the last ``read_batch``'s buffers, without host copies.

        The device is synchronised around each launch, so this is the ray kernel's own time: the
        ceiling ``read_batch`` approaches when origins and ranges stay on the device.
        """
        if self._n_origins < 0:
            raise ValueError("kernel_seconds: call read_batch first (it sizes and fills the buffers)")
        best = np.inf
        with wp.ScopedDevice(self.device):
            for _ in range(repeats):
                wp.synchronize_device()
                t0 = time.perf_counter()
                self._cast()
                wp.synchronize_device()
                best = min(best, time.perf_counter() - t0)
        return best
