"""Does the garment match the words?  The prompt suite of `wordrobe_lite.text.prompt_suite` for the weakly
supervised and the text-supervised mapping (notebook 03_text_to_garment).

For each mapping: category prompts for all 19 categories (paraphrases the training captions never use) classified
by the nearest training latent (of the predicted latent, and of the decoded mesh encoded again), attribute pairs
(mini vs maxi, long vs short sleeves, with vs without a hood, loose vs fitted) measured on the nearest training
garment's design parameters and on the decoded mesh; top-1 / top-3 / kind top-1 and pair accuracy with chance.

Writes ``results/text2garment.json``, ``results/text2garment.md`` and ``results/text2garment.png`` (a gallery of
decoded prompts, one row per mapping).  The mappings default to the L1 weak and L1 text runs of
``experiments/mapping_losses.py`` (run it first), or name them:

    python experiments/text2garment_eval.py --runs runs/mapping_losses --resolution 64 --threads 2
    python experiments/text2garment_eval.py --mapping weak=pretrained --mapping text=runs/x --resolution 64
"""
from __future__ import annotations

import argparse
import shlex
import sys
import time
from pathlib import Path

#: Prompts of the gallery figure.
GALLERY = ("a pair of slacks", "a mini skirt", "a maxi skirt", "a long-sleeved t-shirt", "a short-sleeved t-shirt",
           "a jacket with a hood", "a sleeveless dress", "a boiler suit with sleeves")


def gallery_png(meshes: dict, path, size: int = 128) -> Path:
    """One row per mapping, one front view per gallery prompt (all of them suite prompts), labelled."""
    from PIL import Image, ImageDraw

    from wordrobe_lite import fileio
    from wordrobe_lite.text.garment import shaded_view

    names = list(meshes)
    label_w, head = 90, 28
    canvas = Image.new("RGB", (label_w + size * len(GALLERY), head + size * len(names)), (255, 255, 255))
    draw = ImageDraw.Draw(canvas)
    for j, p in enumerate(GALLERY):
        words = p.split()
        draw.text((label_w + j * size + 2, 2), " ".join(words[:3]), fill=(0, 0, 0))
        draw.text((label_w + j * size + 2, 14), " ".join(words[3:]), fill=(0, 0, 0))
    for i, name in enumerate(names):
        draw.text((4, head + i * size + size // 2), name, fill=(0, 0, 0))
        for j, p in enumerate(GALLERY):
            m = meshes[name].get(p)
            if m is not None and len(m.faces):
                canvas.paste(Image.fromarray(shaded_view(m, 0.0, size)), (label_w + j * size, head + i * size))
    return fileio.write_png(path, canvas)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--mapping", action="append", default=None, metavar="NAME=RUN",
                    help="a mapping to evaluate (run folder, model file or 'pretrained'); repeatable")
    ap.add_argument("--runs", default="runs/mapping_losses",
                    help="runs of experiments/mapping_losses.py (used when no --mapping is given)")
    ap.add_argument("--seed", type=int, default=0, help="seed of those runs")
    ap.add_argument("--latent", default=None, help="latent model (default: what the mappings were trained against)")
    ap.add_argument("--pairs", default=None, help="pairs cache of the mappings (default: their recorded settings)")
    ap.add_argument("--resolution", type=int, default=64, help="MeshUDF resolution of the decoded prompts")
    ap.add_argument("--no-decode", action="store_true", help="latent-only measures (seconds instead of minutes)")
    ap.add_argument("--out", default="results/text2garment", help="writes OUT.json, OUT.md and OUT.png")
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)

    import torch

    if args.threads:
        torch.set_num_threads(args.threads)
    from wordrobe_lite import fileio
    from wordrobe_lite.text.garment import Text2Garment
    from wordrobe_lite.text.map_train import pairs_for_mapping
    from wordrobe_lite.text.prompt_suite import evaluate_prompts, results_markdown

    specs = args.mapping or [f"weak=runs/mapping_losses/l1_weak_s{args.seed}".replace("runs/mapping_losses", args.runs),
                             f"text=runs/mapping_losses/l1_text_s{args.seed}".replace("runs/mapping_losses", args.runs)]
    results, meshes, timings = {}, {}, {}
    t2g = None
    for spec in specs:
        name, _, where = spec.partition("=")
        if not where:
            raise SystemExit(f"--mapping takes NAME=RUN, got {spec!r}")
        if where != "pretrained" and not Path(where).exists():
            raise SystemExit(f"{where} does not exist: run experiments/mapping_losses.py first or pass --mapping")
        t0 = time.perf_counter()
        if t2g is None:
            t2g = Text2Garment.load(None if where == "pretrained" else where, latent=args.latent)
        else:                                                 # same embedder and latent model, checked
            from wordrobe_lite.text.mapping import load_mapping

            t2g = Text2Garment(load_mapping(None if where == "pretrained" else where), t2g.embedder, t2g.space)
        pairs = pairs_for_mapping(t2g.mapping, t2g.embedder, t2g.space, args.pairs, progress=not args.no_progress)
        res = evaluate_prompts(t2g.mapping, t2g.embedder, t2g.space, pairs, resolution=args.resolution,
                               decode=not args.no_decode, progress=not args.no_progress, keep_meshes=True)
        meshes[name] = res.pop("meshes", {})
        timings[name] = round(time.perf_counter() - t0, 1)
        results[name] = res
        c, a = res["category"]["latent"], res["attributes"]
        print(f"{name}: category top-1 {c['top1']:.0%} top-3 {c['top3']:.0%}; attribute pairs params "
              f"{a['params']:.0%} geometry {a['geometry'] if a['geometry'] is None else format(a['geometry'], '.0%')}"
              f" ({timings[name]:.0f} s)", flush=True)
    command = "python experiments/text2garment_eval.py " + " ".join(
        shlex.quote(a) for a in (sys.argv[1:] if argv is None else argv))
    out = Path(args.out)
    fileio.write_json(out.with_suffix(".json"), {"results": results, "timings_s": timings, "command": command})
    fileio.atomic_write_bytes(out.with_suffix(".md"), results_markdown(results, command=command).encode("utf-8"))
    if not args.no_decode:
        print(f"wrote {gallery_png(meshes, out.with_suffix('.png'))}")
    print(results_markdown(results, command=command))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
