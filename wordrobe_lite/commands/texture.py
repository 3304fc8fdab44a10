"""``wordrobe texture MESH "prompt" --out DIR``: view-composited texturing of a garment mesh (notebook 04)."""
from __future__ import annotations

import argparse

from ..texture.export import export_result, load_mesh
from ..texture.pipeline import texture_mesh


def add_parser(subparsers) -> None:
    """Register the ``texture`` subcommand on the top-level parser."""
    p = subparsers.add_parser(
        "texture", help="texture a garment mesh from a text prompt",
        description="Texture a garment mesh from a text prompt by view-composited texturing (WordRobe §3.3): "
                    "writes garment.obj/.mtl, texture.png, garment.glb, depth_composite.png, rgb_composite.png, "
                    "preview.png and report.json into --out.")
    p.add_argument("mesh", help="garment mesh file (OBJ, PLY, GLB, OFF)")
    p.add_argument("prompt", help='texture description, e.g. "red and navy plaid flannel"')
    p.add_argument("--out", required=True, help="output folder (created if missing)")
    p.add_argument("--backend", default="procedural", choices=("procedural", "controlnet"),
                   help="image generator (default: procedural, embedded and offline)")
    p.add_argument("--method", default="composite", choices=("composite", "multiview", "composite4"),
                   help="composite: front|back in one image (paper); composite4: 2x2 views; "
                        "multiview: Text2Tex-style baseline")
    p.add_argument("--resolution", type=int, default=1024, help="texture size in texels (default 1024)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Handler: load, texture, export, print a one-line summary."""
    mesh = load_mesh(args.mesh)
    result = texture_mesh(mesh, args.prompt, backend=args.backend, method=args.method,
                          resolution=args.resolution, seed=args.seed, progress=not args.quiet)
    paths = export_result(result, args.out)
    print(f"textured {args.mesh} ({len(result.atlas.faces)} faces, {result.atlas.n_charts} charts) with "
          f"{result.backend}/{result.method} in {result.timings['total']:.2f} s: coverage "
          f"{result.coverage:.1%} before inpainting; wrote {len(paths)} files to {args.out}")
    return 0
