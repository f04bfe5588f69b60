"""Scanned worlds: raw RGB-D / fragment scans -> gravity-aligned ``World`` (ray mesh + occupancy).

``reconstruct_scan`` (``scenes.scans.pipeline``) is the entry point; ``SCAN_WORLDS`` names the
paper's two real worlds under the data root (``--data-dir`` or ``$SCAN_DATA_DIR``).
"""

from scenes.scans.pipeline import (
    SCAN_WORLDS,
    ScanConfig,
    build_scan_world,
    reconstruct_scan,
    resolve_data_dir,
    scan_folder,
)
from scenes.scans.readers import ScanDataError, detect_format

__all__ = ["SCAN_WORLDS", "ScanConfig", "ScanDataError", "build_scan_world", "detect_format",
           "reconstruct_scan", "resolve_data_dir", "scan_folder"]
