"""``wordrobe generate PROMPT --out DIR``: a textured garment from words, end to end (`wordrobe_lite.generation`).

Every input (prompts, the prompts file, the sketch, the output folder, the numbers) is checked before any model
loads; a bad one is one line on stderr and exit status 2 (`wordrobe_lite.cli.main`), with nothing written.  With
``--prompts FILE`` the models load once, a progress bar counts the garments, and ``DIR`` gets one subfolder per
prompt (``001-<prompt>``) and ``sheet.png`` (a contact sheet of all of them); the whole of ``DIR`` is written in a
temporary folder and renamed into place at the end.

`main` runs the command on its own (``main(["PROMPT", "--out", "DIR"])``) with the CLI's error handling, for
tests and scripts.
"""
from __future__ import annotations

import argparse
import os
import time

import torch
from tqdm.auto import tqdm

from .. import generation as G
from ..fileio import json_bytes, png_bytes
from ..sim import metrics as drape_metrics
from ..sim.drape import DrapeConfig, DrapeError, import_newton
from ..text.prior import PRIOR_MODES
from .drape import drape_and_write

EMBEDDERS = ("minilm-lit", "clip")
# the same as wordrobe_lite.generation's (tests check it), repeated so that `wordrobe --help` imports no numpy
BACKENDS = ("procedural", "controlnet")
RESOLUTION_RANGE = (8, 512)
TEXTURE_RESOLUTION = 512


def add_parser(subparsers) -> None:
    """Register ``wordrobe generate``."""
    g = subparsers.add_parser(
        "generate", help="a textured garment from a text prompt (or a sketch), end to end",
        description="Prompt -> text embedding -> MLP_map -> garment latent -> UDF -> MeshUDF mesh -> UV atlas -> "
                    "view-composited texture (WordRobe §3.2-3.3), with the shipped models and no downloads. "
                    "Writes garment.obj + garment.mtl + texture.png, garment.glb, preview.png (front, back, 3/4), "
                    "latent.npz and report.json (prompts, seed, model identities, timings, mesh statistics) "
                    "into --out, all at once.")
    g.add_argument("prompt", metavar="PROMPT", nargs="?", default=None,
                   help='garment description, e.g. "a red and white striped long-sleeve t-shirt" (omit it with '
                        "--prompts, or when both --geometry-prompt and --texture-prompt are given)")
    g.add_argument("--out", required=True, help="output folder (written all at once)")
    g.add_argument("--seed", type=int, default=0, help="seed of the texture (the shape follows the prompt)")
    g.add_argument("--resolution", type=int, default=128,
                   help=f"meshing grid cells along the cube side ({RESOLUTION_RANGE[0]}..{RESOLUTION_RANGE[1]})")
    g.add_argument("--texture-resolution", type=int, default=TEXTURE_RESOLUTION, help="texture size in texels")
    g.add_argument("--backend", default="procedural", choices=BACKENDS,
                   help="texture generator: procedural (embedded, default) or controlnet (local Stable Diffusion "
                        "+ depth ControlNet weights; minutes per garment on a CPU)")
    g.add_argument("--embedder", default=None, choices=EMBEDDERS,
                   help="embedder backend (default: the one the shipped mapping was trained with)")
    g.add_argument("--geometry-prompt", default=None, metavar="P", help="take the shape from P instead of PROMPT")
    g.add_argument("--texture-prompt", default=None, metavar="Q", help="take the texture from Q instead of PROMPT")
    g.add_argument("--sketch", default=None, metavar="IMG",
                   help="take the shape from this sketch or photo (PNG/JPG; its image embedding); the texture "
                        "still comes from the prompt")
    g.add_argument("--prompts", default=None, metavar="FILE",
                   help="many garments: one prompt per line (blank lines and # comments skipped); DIR gets one "
                        "subfolder per prompt and sheet.png")
    g.add_argument("--drape", action="store_true",
                   help="then drape the garment on the body proxy with the cloth simulator (the optional [sim] "
                        "extra; minutes on a CPU, the first run compiles for about 2 min): DIR/drape/ gets "
                        "draped.obj, draped.glb, preview.png and report.json (see `wordrobe drape`)")
    g.add_argument("--prior", default=None, choices=PRIOR_MODES,
                   help="how the prompt becomes a code: retrieval (over the training garments' captions; the "
                        "shipped mapping's default), nearest (MLP_map, then the nearest training codes) or none "
                        "(the paper's MLP_map alone)")
    g.add_argument("--no-check", dest="check", action="store_false",
                   help="keep the decoded garment as it comes: do not measure it against the words' sleeves, hood "
                        "and hem, nor mend what it misses with the edit directions")
    g.add_argument("--overwrite", action="store_true", help="replace a non-empty --out folder")
    g.add_argument("--threads", type=int, default=None, help="torch CPU threads")
    g.add_argument("--quiet", action="store_true", help="no progress bar")
    g.set_defaults(func=run)


def _threads(n) -> None:
    if n is not None:
        if n < 1:
            raise ValueError(f"--threads must be at least 1, got {n}")
        torch.set_num_threads(int(n))


def passive_openmp() -> None:
    """Let idle OpenMP threads sleep instead of spinning (``OMP_WAIT_POLICY=PASSIVE``, unless already set), before
    torch starts its thread pool.  On 2 cores shared with other jobs, spinning threads made the decode of one
    garment (MeshUDF at 128 cells, 2 torch threads) take 142 s wall and 26 s CPU; passive: 20 s wall, 3.6 s CPU
    (1 thread: 15 s wall, 3.1 s CPU)."""
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")


def run(args: argparse.Namespace) -> int:
    """Handler of ``wordrobe generate`` (module docstring)."""
    passive_openmp()
    if args.prompts is not None:
        return _run_batch(args)
    if args.threads is not None and args.threads < 1:
        raise ValueError(f"--threads must be at least 1, got {args.threads}")
    out = G.check_out(args.out, args.overwrite)
    G.check_request(args.prompt, args.geometry_prompt, args.texture_prompt, args.sketch, args.seed,
                             args.resolution, args.texture_resolution)
    if args.drape:
        try:
            import_newton()              # before any model loads: a missing simulator is one line, nothing written
        except DrapeError as exc:
            raise ValueError(str(exc)) from None
    _threads(args.threads)
    t = time.perf_counter()
    models = G.load_models(args.backend, args.embedder)
    load_s = time.perf_counter() - t
    res = G.generate(args.prompt, seed=args.seed, resolution=args.resolution, backend=args.backend,
                     geometry_prompt=args.geometry_prompt, texture_prompt=args.texture_prompt, sketch=args.sketch,
                     models=models, progress=not args.quiet, texture_resolution=args.texture_resolution,
                     prior=args.prior, check=args.check)
    res.report["models_load_s"] = round(load_s, 4)
    for w in res.report.get("warnings", []):
        print(f"warning: {w}")
    res.write(out, overwrite=args.overwrite)
    m, t = res.report["mesh"], res.report["timings"]
    print(f"wrote {out}/: garment.obj/.mtl + texture.png, garment.glb, preview.png, latent.npz, report.json "
          f"({m['faces']} faces, {m['boundary_loops']} openings, {m['area_m2']:.2f} m^2; {t['total']:.1f} s, "
          f"models {res.report['models_load_s']:.1f} s)")
    if args.drape:
        paths, dr = drape_and_write(res.mesh, DrapeConfig.default(), out / "drape", str(out / "garment.obj"),
                                    quiet=args.quiet)
        goals = drape_metrics.goals(dr.metrics, dr.info.get("run_s_without_compile"))
        print(f"draped into {out}/drape/ in {dr.info['wall_s']:.1f} s: " +
              ", ".join(f"{k} {'ok' if v else 'missed'}" for k, v in goals.items()))
    return 0


def _run_batch(args) -> int:
    if args.drape:
        raise ValueError("--drape drapes one garment; drape a batch's garments with `wordrobe drape DIR/NNN-...`")
    if args.prompt is not None:
        raise ValueError("give either PROMPT or --prompts FILE, not both")
    if args.threads is not None and args.threads < 1:
        raise ValueError(f"--threads must be at least 1, got {args.threads}")
    out = G.check_out(args.out, args.overwrite)
    prompts = G.read_prompts(args.prompts)
    G.check_request(prompts[0], args.geometry_prompt, args.texture_prompt, args.sketch, args.seed,
                    args.resolution, args.texture_resolution)      # every prompt is checked by read_prompts
    _threads(args.threads)
    models = G.load_models(args.backend, args.embedder)
    names = [f"{k + 1:03d}-{G.slug(p)}" for k, p in enumerate(prompts)]
    thumbs, index = [], []
    with G.Commit(out, args.overwrite) as tmp:
        for p, name in tqdm(list(zip(prompts, names)), desc="garments", unit="garment", disable=args.quiet):
            try:
                res = G.generate(p, seed=args.seed, resolution=args.resolution, backend=args.backend,
                                 prior=args.prior, check=args.check,
                                 geometry_prompt=args.geometry_prompt, texture_prompt=args.texture_prompt,
                                 sketch=args.sketch, models=models,
                                 texture_resolution=args.texture_resolution)
            except ValueError as exc:
                raise ValueError(f"prompt {name[:3]} ({p!r}): {exc}") from exc
            files, export_s = res.files()
            files["report.json"] = json_bytes(res._finish_report(export_s))
            (tmp / name).mkdir()
            for fname, data in files.items():
                (tmp / name / fname).write_bytes(data)
            thumbs.append(res.views(160))
            index.append({"folder": name, "prompt": p, "faces": res.report["mesh"]["faces"],
                          "seconds": res.report["timings"]["total"]})
        (tmp / "sheet.png").write_bytes(png_bytes(G.contact_sheet(thumbs, labels=prompts)))
        (tmp / "index.json").write_bytes(json_bytes({"prompts": index, "seed": args.seed,
                                                     "resolution": args.resolution}))
    total = sum(r["seconds"] for r in index)
    print(f"wrote {len(prompts)} garments to {out}/ (one folder each) and {out}/sheet.png in {total:.1f} s "
          f"(models loaded once)")
    return 0
