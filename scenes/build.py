"""CLI: build a world's scene (or load it from the cache) and print what it holds.

    python -m scenes.build WORLD [--data-dir D] [--no-cache] [--json]

Prints the number of primitives, convex hulls and triangles, the bounds, the free and reachable
volume fractions, the build time, whether the scene came from the cache, and the cache path.

Reachability is measured from ``scenes.summary.representative_goal``.

``--data-dir`` (else ``$SCAN_DATA_DIR``) locates raw scans and is passed to ``load_scene``. Bad input
gives one line on stderr and exit status 1.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict

from scenes.scene import load_scene
from scenes.summary import error_line, format_stats, representative_goal, scene_stats


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m scenes.build", description=__doc__.splitlines()[0])
    p.add_argument("world", help="world spec, e.g. sb120, planes:50:0, bf, PATH.ply, PATH.xml, SCAN_FOLDER")
    p.add_argument("--data-dir", default=None, help="raw scan data directory (default $SCAN_DATA_DIR)")
    p.add_argument("--no-cache", action="store_true", help="build afresh and do not write the cache")
    p.add_argument("--json", action="store_true", help="print the statistics as one JSON object")
    return p


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        scene = load_scene(args.world, data_dir=args.data_dir, use_cache=not args.no_cache, progress=True)
        stats = scene_stats(scene, representative_goal(scene))
    except (ValueError, FileNotFoundError) as e:  # WorldSpecError and ScanDataError included
        print(error_line(e), file=sys.stderr)
        return 1
    print(json.dumps(asdict(stats)) if args.json else format_stats(stats))
    return 0


if __name__ == "__main__":
    sys.exit(main())
