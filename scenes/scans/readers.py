"""Readers for the raw scan formats: BundleFusion keyframes, 3DMatch fragments and RGB-D sequences.

Frames: every pose returned here is camera-to-world ``(4, 4)`` in the *scan's* world frame (not
gravity aligned), camera convention x right, y down, z forward (OpenCV). Depth is metres, 0 = no
reading.

Layouts (see ``shared/data/README.md``):

- ``rgbd_keyframes`` (BundleFusion, MVS-Texturing cameras): ``depth_XX.png`` (16-bit mm) and
  ``color_XX.cam`` (line 1: world-to-camera ``t`` (3) then ``R`` row-major (9), so that
  ``x_cam = R x_world + t``; line 2: ``f d0 d1 aspect cx cy``).
- ``fragments`` (3DMatch test scenes): ``cloud_bin_N.pth`` (old-style torch pickle of an N×3
  float64 array in the fragment's camera frame) and ``cloud_bin_N.info.txt`` (header line, then
  the 4×4 fragment-to-world pose).
- ``rgbd_sequence`` (3DMatch full scenes): ``camera-intrinsics.txt`` (3×3) and
  ``seq-XX/frame-XXXXXX.depth.png`` (16-bit mm) + ``frame-XXXXXX.pose.txt`` (camera-to-world).
"""

from __future__ import annotations

import functools
import importlib
import pickle
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from skimage import io as skio

FORMATS = ("rgbd_keyframes", "fragments", "rgbd_sequence")
BUILD_HINT = "convert it with `python -m scenes.build <world> --data-dir DIR` (or set SCAN_DATA_DIR)"
SOURCES = ("originals: SUN3D sun3d.cs.princeton.edu, 3DMatch 3dmatch.cs.princeton.edu, "
           "BundleFusion graphics.stanford.edu/projects/bundlefusion")


class ScanDataError(FileNotFoundError, ValueError):
    """Missing, unknown or corrupt scan data. The message is always one line."""

    def __init__(self, message: str) -> None:
        super().__init__(" ".join(str(message).split()))

    def __str__(self) -> str:  # OSError would format (errno, strerror); keep the plain line
        return str(self.args[0])


def missing_data_error(what: str, expected: str) -> ScanDataError:
    """The one-line error for absent data: what is missing, the files expected, where to get them."""
    return ScanDataError(f"{what}: expected {expected}; {SOURCES}; {BUILD_HINT}")


@dataclass(frozen=True, eq=False)
class DepthFrame:
    """One depth image: ``depth_m`` (H, W) float32 metres (0 = none), pinhole ``K`` (3, 3),
    ``cam_to_world`` (4, 4) and its ``origin`` label (file name)."""

    depth_m: np.ndarray
    K: np.ndarray
    cam_to_world: np.ndarray
    origin: str = ""


@dataclass(frozen=True, eq=False)
class Fragment:
    """A fused point-cloud fragment: ``points_m`` (N, 3) in its camera frame, ``cam_to_world`` (4, 4)."""

    points_m: np.ndarray
    cam_to_world: np.ndarray
    origin: str = ""


def _natural_key(p: Path) -> tuple:
    return tuple(int(t) if t.isdigit() else t for t in re.split(r"(\d+)", p.name))


def detect_format(folder: Path) -> str:
    """Which layout ``folder`` holds: one of ``FORMATS``; raises ``ScanDataError`` otherwise."""
    folder = Path(folder)
    if not folder.is_dir():
        raise missing_data_error(f"scan folder {folder} does not exist",
                                 "depth_XX.png + color_XX.cam, cloud_bin_N.pth + .info.txt, "
                                 "or camera-intrinsics.txt + seq-XX/")
    if any(folder.glob("depth_*.png")) and any(folder.glob("color_*.cam")):
        return "rgbd_keyframes"
    if any(folder.glob("cloud_bin_*.pth")):
        return "fragments"
    if (folder / "camera-intrinsics.txt").is_file() and any(folder.glob("seq-*/frame-*.depth.png")):
        return "rgbd_sequence"
    raise ScanDataError(f"unknown scan layout in {folder}: expected depth_XX.png + color_XX.cam "
                        f"(BundleFusion), cloud_bin_N.pth + .info.txt (3DMatch fragments) or "
                        f"camera-intrinsics.txt + seq-XX/frame-XXXXXX.depth.png (3DMatch); {SOURCES}")


def list_items(folder: Path, fmt: str) -> list[Path]:
    """The per-frame files of ``folder`` in natural order (depth PNGs or ``.pth`` fragments)."""
    pattern = {"rgbd_keyframes": "depth_*.png", "fragments": "cloud_bin_*.pth",
               "rgbd_sequence": "seq-*/frame-*.depth.png"}[fmt]
    items = sorted(Path(folder).glob(pattern), key=lambda p: (p.parent.name, _natural_key(p)))
    if not items:
        raise missing_data_error(f"no frames in {folder}", pattern)
    return items


def read_depth_png(path: Path, scale_m: float = 1e-3) -> np.ndarray:
    """A 16-bit depth PNG as (H, W) float32 metres; 0 stays 0 (no reading)."""
    try:
        img = skio.imread(path)
    except Exception as exc:  # imageio/PIL raise many types for truncated or corrupt files
        raise ScanDataError(f"cannot read depth image {path}: {type(exc).__name__}: {exc}") from exc
    if img.ndim != 2 or img.dtype != np.uint16:
        raise ScanDataError(f"depth image {path} must be single-channel 16-bit, got "
                            f"{img.dtype} with shape {img.shape}")
    return img.astype(np.float32) * np.float32(scale_m)


def _read_numbers(path: Path, count: int | None = None, skip_lines: int = 0) -> np.ndarray:
    try:
        lines = Path(path).read_text().splitlines()[skip_lines:]
        vals = np.array(" ".join(lines).split(), dtype=np.float64)
    except (OSError, ValueError) as exc:
        raise ScanDataError(f"cannot read numbers from {path}: {exc}") from exc
    if count is not None and vals.size < count:
        raise ScanDataError(f"{path}: expected {count} numbers, found {vals.size}")
    return vals if count is None else vals[:count]


def _mvs_intrinsics(intr: np.ndarray, width: int, height: int) -> np.ndarray:
    f, aspect, cx, cy = intr[0], intr[3], intr[4], intr[5]
    if f < 10.0:  # normalised intrinsics (MVS-Texturing convention)
        f, cx, cy = f * max(width, height), cx * width, cy * height
    return np.array([[f, 0, cx], [0, f * aspect, cy], [0, 0, 1.0]])


def read_mvs_cam(path: Path, width: int, height: int) -> tuple[np.ndarray | None, np.ndarray]:
    """An MVS-Texturing ``.cam`` file -> (K (3, 3) or None, cam_to_world (4, 4)).

    Line 1 is world-to-camera (``x_cam = R x_world + t``). Line 2 is ``f d0 d1 aspect cx cy``
    (``f``/``cx``/``cy`` may be normalised by the image size, recognised by ``f < 10``); some
    files omit it (apt0's first 16), then K is None and the folder's intrinsics apply.
    """
    try:
        lines = [np.array(ln.split(), float) for ln in Path(path).read_text().splitlines() if ln.strip()]
    except (OSError, ValueError) as exc:
        raise ScanDataError(f"cannot parse camera file {path} (need 12 + 6 numbers): {exc}") from exc
    if not lines or lines[0].size != 12 or (len(lines) > 1 and lines[1].size < 6):
        raise ScanDataError(f"camera file {path}: expected 12 pose numbers, then 6 intrinsics")
    t, R = lines[0][:3], lines[0][3:].reshape(3, 3)
    c2w = np.eye(4)
    c2w[:3, :3], c2w[:3, 3] = R.T, -R.T @ t
    K = _mvs_intrinsics(lines[1], width, height) if len(lines) > 1 else None
    return K, c2w


@functools.lru_cache(maxsize=16)
def folder_intrinsics(folder: Path, width: int, height: int) -> np.ndarray:
    """K (3, 3) of the first ``color_*.cam`` in ``folder`` that has an intrinsics line."""
    for cam in sorted(Path(folder).glob("color_*.cam"), key=_natural_key):
        lines = [ln for ln in cam.read_text().splitlines() if ln.strip()]
        if len(lines) > 1:
            return read_mvs_cam(cam, width, height)[0]
    raise ScanDataError(f"no color_XX.cam in {folder} has an intrinsics line (f 0 0 1 cx cy)")


def read_keyframe(depth_png: Path) -> DepthFrame:
    """A BundleFusion keyframe ``depth_XX.png`` with its ``color_XX.cam``."""
    depth = read_depth_png(depth_png)
    cam = depth_png.with_name(depth_png.name.replace("depth_", "color_")).with_suffix(".cam")
    if not cam.is_file():
        raise missing_data_error(f"camera file {cam} is missing", "color_XX.cam beside depth_XX.png")
    K, c2w = read_mvs_cam(cam, depth.shape[1], depth.shape[0])
    if K is None:
        K = folder_intrinsics(depth_png.parent, depth.shape[1], depth.shape[0]).copy()
    return DepthFrame(depth, K, c2w, depth_png.name)


def read_sequence_frame(depth_png: Path) -> DepthFrame:
    """A 3DMatch sequence frame ``seq-XX/frame-XXXXXX.depth.png`` with pose and scene intrinsics."""
    depth = read_depth_png(depth_png)
    pose_file = depth_png.with_name(depth_png.name.replace(".depth.png", ".pose.txt"))
    intr_file = depth_png.parent.parent / "camera-intrinsics.txt"
    c2w = _read_numbers(pose_file, 16).reshape(4, 4)
    K = _read_numbers(intr_file, 9).reshape(3, 3)
    return DepthFrame(depth, K, c2w, f"{depth_png.parent.name}/{depth_png.name}")


# --- 3DMatch fragments: old-style torch pickles, loaded without executing arbitrary code ----------

def _multiarray():
    name = "numpy._core.multiarray" if np.lib.NumpyVersion(np.__version__) >= "2.0.0" \
        else "numpy.core.multiarray"
    return importlib.import_module(name)


class ForbiddenGlobalError(pickle.UnpicklingError):
    """A pickle asked for a global outside the numpy-array allow-list."""


def _latin1_encode(text: str, encoding: str = "utf-8") -> bytes:
    """``_codecs.encode`` as protocol-2 numpy pickles use it (bytes stored as latin1 text), only."""
    if encoding != "latin1" or not isinstance(text, str):
        raise ForbiddenGlobalError(f"refusing _codecs.encode with encoding {encoding!r}")
    return text.encode("latin1")


class NumpyOnlyUnpickler(pickle.Unpickler):
    """An unpickler whose globals are limited to numpy array reconstruction.

    Admitted: ``numpy.(_)core.multiarray._reconstruct``, ``numpy.ndarray``, ``numpy.dtype``,
    ``numpy.(_)core.multiarray.scalar`` and ``_codecs.encode`` restricted to latin1 (how
    protocol-2 pickles store raw bytes). Anything else raises ``ForbiddenGlobalError``.
    """

    def find_class(self, module: str, name: str):
        ma = _multiarray()
        allowed = {
            ("numpy.core.multiarray", "_reconstruct"): ma._reconstruct,
            ("numpy._core.multiarray", "_reconstruct"): ma._reconstruct,
            ("numpy.core.multiarray", "scalar"): ma.scalar,
            ("numpy._core.multiarray", "scalar"): ma.scalar,
            ("numpy", "ndarray"): np.ndarray,
            ("numpy", "dtype"): np.dtype,
            ("_codecs", "encode"): _latin1_encode,
        }
        if (module, name) not in allowed:
            raise ForbiddenGlobalError(f"refusing to load global {module}.{name}: only numpy "
                                         f"arrays are allowed in scan data")
        return allowed[(module, name)]


def load_numpy_pickle(path: Path) -> np.ndarray:
    """The first numpy array in an (old-style torch) pickle stream, via ``NumpyOnlyUnpickler``.

    Raises ``ScanDataError`` (one line) for forbidden globals, truncation or a missing array.
    """
    try:
        with open(path, "rb") as fh:
            for _ in range(8):  # magic number, protocol version, sys info, then the payload
                obj = NumpyOnlyUnpickler(fh).load()
                if isinstance(obj, np.ndarray):
                    return obj
    except FileNotFoundError as exc:
        raise missing_data_error(f"fragment {path} is missing", "cloud_bin_N.pth") from exc
    except ForbiddenGlobalError as exc:
        raise ScanDataError(f"unsafe pickle {path}: {exc}") from exc
    except (pickle.UnpicklingError, EOFError, ValueError, TypeError, AttributeError, IndexError) as exc:
        raise ScanDataError(f"truncated or corrupt pickle {path}: {type(exc).__name__}: {exc}") from exc
    raise ScanDataError(f"no numpy array found in {path}")


def read_fragment(pth: Path) -> Fragment:
    """A 3DMatch fragment ``cloud_bin_N.pth`` (N×3 float, metres) with its ``.info.txt`` pose."""
    pts = load_numpy_pickle(pth)
    if pts.ndim != 2 or pts.shape[1] != 3 or pts.dtype.kind != "f":
        raise ScanDataError(f"fragment {pth}: expected an N×3 float array, got {pts.dtype} {pts.shape}")
    info = pth.with_suffix(".info.txt")
    if not info.is_file():
        raise missing_data_error(f"pose file {info} is missing", "cloud_bin_N.info.txt beside .pth")
    pose = _read_numbers(info, 16, skip_lines=1).reshape(4, 4)
    return Fragment(np.asarray(pts, dtype=np.float64), pose, pth.name)


READERS = {"rgbd_keyframes": read_keyframe, "rgbd_sequence": read_sequence_frame,
           "fragments": read_fragment}


def read_item(fmt: str, path: Path) -> DepthFrame | Fragment:
    """Read one frame or fragment of layout ``fmt``."""
    return READERS[fmt](Path(path))
