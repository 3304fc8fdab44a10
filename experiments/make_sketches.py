"""Write the shipped garment sketches (``wordrobe_lite/assets/sketches/*.png``), the same bytes on every run.

    python experiments/make_sketches.py [--out DIR] [--check]

The drawings are code (`wordrobe_lite.text.embedders.sketches`: polylines in the canonical frame, a seeded hand's wobble);
this script only writes them.  ``--check`` writes nothing and exits with status 1 when a shipped file differs from
what the code draws now.
"""
from __future__ import annotations

import argparse
import hashlib
import sys
from pathlib import Path


def main(argv=None) -> int:
    from wordrobe_lite import fileio
    from wordrobe_lite.text.embedders.sketches import SKETCH_DIR, SKETCHES, draw_sketch, write_sketches

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=None, help=f"folder to write into (default {SKETCH_DIR})")
    ap.add_argument("--check", action="store_true", help="compare the shipped files with the code, write nothing")
    args = ap.parse_args(argv)
    if args.check:
        stale = []
        for name in SKETCHES:
            path = Path(args.out or SKETCH_DIR) / f"{name}.png"
            same = path.is_file() and path.read_bytes() == fileio.png_bytes(draw_sketch(name))
            print(f"{path}: {'up to date' if same else 'DIFFERS'}")
            stale += [] if same else [name]
        return 1 if stale else 0
    for path in write_sketches(args.out):
        data = path.read_bytes()
        print(f"{path}  {len(data)} bytes  sha256 {hashlib.sha256(data).hexdigest()[:16]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
