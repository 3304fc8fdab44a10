"""``wordrobe drape GARMENT --out DIR``: let a garment fall onto the body proxy with a cloth simulator
(`wordrobe_lite.sim.drape`; Newton's VBD solver, the optional ``[sim]`` extra).

Writes draped.obj (the input's vertex order, faces and UVs), draped.glb, preview.png (before | draped) and
report.json (engine and version, frames, wall and compile time, penetration, rest distance, stretch, settling,
lost vertices) into DIR.  A garment that cannot be draped (several pieces, non-manifold edges, too many
vertices) or a missing simulator is one line on stderr and exit status 2.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..sim.drape import PRESETS, DrapeConfig, DrapeError, drape, write_outputs
from ..texture.export import load_mesh


def add_parser(subparsers) -> None:
    """Register ``wordrobe drape``."""
    p = subparsers.add_parser(
        "drape", help="drape a garment on the body proxy with a cloth simulator (optional [sim] extra)",
        description="Drape a garment mesh (canonical frame, metres, e.g. the garment.obj of `wordrobe generate`) "
                    "on the body proxy with Newton's VBD cloth solver (pip install -e \".[sim]\"). The first run "
                    "compiles the simulator's kernels (about 2 min, cached). Writes draped.obj, draped.glb, "
                    "preview.png and report.json into --out.")
    p.add_argument("garment", metavar="GARMENT", help="garment mesh (OBJ, PLY, GLB, OFF) or a folder with garment.obj")
    p.add_argument("--out", required=True, help="output folder (created if missing)")
    p.add_argument("--preset", default="default", choices=PRESETS, help="simulation settings")
    p.add_argument("--seconds", type=float, default=None,
                   help="simulated seconds (default: the preset's; stops earlier once settled)")
    p.add_argument("--quiet", action="store_true", help="no progress")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Handler of ``wordrobe drape`` (module docstring)."""
    path = Path(args.garment)
    if path.is_dir():
        path = path / "garment.obj"
    config = DrapeConfig.preset(args.preset)
    if args.seconds is not None:
        if not args.seconds > 0:
            raise ValueError(f"--seconds must be positive, got {args.seconds}")
        config = config.replace(seconds=float(args.seconds))
    mesh = load_mesh(path)
    paths, result = drape_and_write(mesh, config, args.out, str(path), quiet=args.quiet)
    m, info = result.metrics, result.info
    settled = m["settled_at_s"]
    print(f"draped {path} ({info['particles']} particles, {info['frames']} frames = {info['simulated_s']:.2f} s) "
          f"in {info['wall_s']:.1f} s ({info['compile_s']:.1f} s compiling): p99 depth "
          f"{1000 * m['penetration']['p99_depth']:.1f} mm, rest {1000 * m['rest_distance']['median']:.1f} mm, "
          f"p99 stretch {100 * m['stretch']['p99']:.1f} %, "
          f"{'settled at %.2f s' % settled if settled is not None else 'not settled'}, "
          f"{m['lost_vertices']} lost; wrote {len(paths)} files to {args.out}")
    return 0


def drape_and_write(mesh, config, out, source: str, quiet: bool = False):
    """Drape ``mesh`` and write its files into ``out`` (also ``wordrobe generate --drape``); returns ``(paths,
    DrapeResult)``.  A garment that cannot be draped (checked first), or a missing simulator, raises ValueError
    (one line)."""
    try:
        progress = None if quiet else (
            lambda k, n: print(f"\rdrape: frame {k}/{n}", end="", file=sys.stderr, flush=True))
        result = drape(mesh, config, progress=progress)
    except DrapeError as exc:
        raise ValueError(str(exc)) from None
    if progress is not None:
        print(file=sys.stderr)
    return write_outputs(mesh, result, out, source=source), result
