"""``wordrobe compose PROMPT PROMPT``: two garments worn together (WordRobe's composition figure, notebook 03).

Like ``text2garment`` (`wordrobe_lite.commands.mapping`), the command checks its inputs (both prompts, the output
folder, the settings) before any model is loaded, and writes its folder all at once
(`wordrobe_lite.text.garment.write_outputs`).  The layering is `wordrobe_lite.latent.compose`.
"""
from __future__ import annotations

import numpy as np

from ..latent.compose import compose_from_text, default_gap
from ..prompts import check_prompt
from ..text.garment import Text2Garment, check_out, write_outputs
from . import HelpFormatter
from .mapping import _threads, add_generation_arguments


def add_parser(subparsers) -> None:
    """Register ``wordrobe compose``."""
    p = subparsers.add_parser(
        "compose", help="two garments worn together from two prompts (inner layer under outer)",
        formatter_class=HelpFormatter,
        description="Map each prompt to a garment latent (as text2garment), decode both UDFs, squeeze the inner "
                    "garment inside the outer one where they overlap on the torso (the outer one pushed out where "
                    "the body is in the way) and mesh min(UDF_inner, UDF_outer) with MeshUDF. The first prompt is "
                    "the inner garment unless --inner second: 'a tee' 'a skirt' tucks the tee into the skirt. "
                    "Writes garment.obj (canonical metres; inner garment's faces first), preview.png and "
                    "garment.json (both prompts and latents, the layer order, the model identities) into --out.")
    p.add_argument("prompts", nargs=2, metavar="PROMPT",
                   help='the two garment descriptions, e.g. "a short-sleeved t-shirt" "a knee-length skirt"')
    p.add_argument("--inner", choices=("first", "second"), default="first",
                   help="which prompt is the inner (tucked-in / underneath) garment")
    p.add_argument("--gap", type=float, default=None,
                   help="metres kept between the layers (default: one voxel at --resolution, at least 6 mm)")
    add_generation_arguments(p)
    p.set_defaults(func=_compose)


def _compose(args) -> int:
    if args.resolution < 8:
        raise ValueError(f"--resolution must be at least 8, got {args.resolution}")
    if args.gap is not None and not 0 <= args.gap <= 0.1:
        raise ValueError(f"--gap must be between 0 and 0.1 metres, got {args.gap}")
    check_out(args.out, args.overwrite)
    prompts = []
    for which, text in zip(("first", "second"), args.prompts):
        try:
            prompts.append(check_prompt(text))
        except ValueError as exc:
            raise ValueError(f"{which} prompt: {exc}") from None
    _threads(args.threads)
    t2g = Text2Garment.load(args.mapping, args.embedder, args.embedder_weights, args.latent)
    gap = default_gap(args.resolution) if args.gap is None else float(args.gap)
    mesh, zs, roles = compose_from_text(t2g, prompts, inner=args.inner, resolution=args.resolution, gap=gap)
    inner = roles.index("inner")
    record = t2g.record(zs[inner], kind="compose", resolution=int(args.resolution), inner=args.inner,
                        prompts=prompts,
                        garments=[{"prompt": p, "layer": r, "latent": [float(x) for x in z]}
                                  for p, z, r in zip(prompts, zs, roles)],
                        part_faces=mesh.metadata["part_faces"], layering=mesh.metadata["layering"])
    record.pop("latent")               # two garments: their latents are in "garments"
    title = f"{prompts[inner]} (inner, red) + {prompts[1 - inner]} (outer, blue)"
    colours = np.array([(205, 90, 80), (80, 120, 205)])[mesh.metadata["part"]]
    out = write_outputs(args.out, mesh, record, title, overwrite=args.overwrite, face_colours=colours)
    pf = mesh.metadata["part_faces"]
    print(f"wrote {out}/garment.obj ({pf['inner'][1]} faces of {prompts[inner]!r} inside, "
          f"{pf['outer'][1] - pf['outer'][0]} of {prompts[1 - inner]!r} outside), preview.png and garment.json")
    return 0
