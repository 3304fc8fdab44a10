"""Does the garment match the words?  Everyday words of the garment lexicon, scored on decoded meshes (notebook 03).

Prompts are written from one split of `wordrobe_lite.garments.lexicon` (`wordrobe_lite.text.word_suite`): every
noun alone, every modifier with two nouns, and combinations of a noun with two or three modifiers.  *Held-out*
words never appear in a training caption (of the embedder or the mapping); *dev* words chose the default.  Each
prompt goes the product's way (text embedding -> code -> MeshUDF decoding at ``--resolution``) under each method:

* ``paper``: WordRobe's weakly supervised ``MLP_map`` alone (§3.2);
* ``nearest``: the same code moved onto its nearest training codes (`wordrobe_lite.text.prior.nearest`);
* ``captions``: the retrieval prior over the training captions alone (`wordrobe_lite.text.prior.retrieve` with
  ``lexicon=False``): everything it knows was learned or is the locked text tower's, so on held-out words this row
  is the measure of words never seen;
* ``lexicon``: the same with the lexicon's known words narrowing the garments first: the lexicon knows the held-out
  words as a dictionary does, though no training caption holds them;
* ``default``: what ``wordrobe generate`` does: ``lexicon``, then the decoded garment checked against the words and
  mended with the edit directions where it misses an attribute (`wordrobe_lite.text.repair`).

Each decoded mesh is read by shape (`wordrobe_lite.garments.measure`: kind, sleeves, hem, hood) and scored against
what its words ask for; chance is a training garment drawn at random.  Also counted: pieces over 1 % of the area,
whether the openings read as a garment of the measured kind (`wordrobe_lite.garments.kind.classify`), and how far
the code lies from the training codes (nearest-code distance over the training codes' own nearest-neighbour
distance).  Writes ``OUT.json``, ``OUT.md`` and ``OUT.png`` (a gallery of held-out prompts, one row per method).

    python experiments/text2garment_eval.py --split dev --split heldout --resolution 128 --threads 2
"""
from __future__ import annotations

import argparse
import shlex
import sys
import time
from pathlib import Path

import numpy as np

METHODS = ("paper", "nearest", "captions", "lexicon", "default")
GALLERY_N = 8


def code_for(method: str, t2g, bank, psi, prior_config, prompt: str):
    from dataclasses import replace

    from wordrobe_lite.text import prior as P

    z_map = np.asarray(t2g.mapping(psi[None])[0], np.float64)
    if method == "paper":
        return z_map
    if method == "nearest":
        return P.nearest(bank, z_map, prior_config).z
    if method == "captions":
        return P.retrieve(bank, psi, replace(prior_config, lexicon=False), prompt).z
    if method in ("lexicon", "default"):             # default: then checked and mended (`evaluate`)
        return P.retrieve(bank, psi, replace(prior_config, lexicon=True), prompt).z
    raise ValueError(f"unknown method {method!r}")


def evaluate(t2g, bank, prompts, methods, resolution: int, prior_config, progress: bool = True):
    from tqdm.auto import tqdm

    from wordrobe_lite.garments.kind import NotAGarment, classify
    from wordrobe_lite.garments.measure import shape_attributes
    from wordrobe_lite.geometry.topology import major_parts
    from wordrobe_lite.text import prior as P
    from wordrobe_lite.text.word_suite import score

    rows, meshes = [], {}
    psis = np.asarray(t2g.embedder.embed_text([p.text for p in prompts]), np.float64)
    for method in methods:
        for p, psi in tqdm(list(zip(prompts, psis)), desc=method, disable=not progress):
            z = code_for(method, t2g, bank, psi, prior_config, p.text)
            mesh = t2g.space.decode(z, resolution=int(resolution))
            edits = []
            if method == "default" and len(mesh.faces):
                rep = t2g.checked_decode(z, p.text, int(resolution), mesh=mesh)
                z, mesh, edits = rep.z, rep.mesh, rep.edits
            row = {"method": method, "prompt": p.text, "group": p.group, "words": list(p.words),
                   "expected": {k: sorted(map(str, v)) for k, v in p.expected.items()},
                   "manifold_ratio": round(P.manifold_distance(bank, z)["ratio"], 3), "edits": edits}
            if len(mesh.faces) == 0:
                row.update(measured=None, right={k: False for k in [*p.expected, "all"]}, pieces=0, openings_ok=False)
            else:
                m = shape_attributes(mesh)
                try:
                    shape = classify(mesh)
                    ok = {"pants": ("trousers", "shorts")}.get(shape.kind, (shape.kind,))
                    openings_ok = m["kind"] in ok
                except NotAGarment:
                    openings_ok = False
                row.update(measured=m, right=score(p, m), pieces=int(major_parts(mesh, 0.01)), openings_ok=openings_ok)
            rows.append(row)
            meshes[(method, p.text)] = mesh
    return rows, meshes


def tally(rows, key_fn):
    out: dict = {}
    for r in rows:
        for k, v in r["right"].items():
            key = (*key_fn(r), k)
            a, n = out.get(key, (0, 0))
            out[key] = (a + int(v), n + 1)
    return out


def pct(a_n) -> str:
    if not a_n or a_n[1] == 0:
        return "-"
    return f"{100 * a_n[0] / a_n[1]:.0f} % ({a_n[0]}/{a_n[1]})"


def markdown(rows, chances: dict, splits, methods, command: str, resolution: int, lexicon_stats: dict) -> str:
    attrs = ("kind", "sleeve", "hem", "hood", "all")
    t = tally(rows, lambda r: (r["split"], r["method"]))
    g = tally(rows, lambda r: (r["split"], r["method"], r["group"]))
    lines = ["# Text -> garment: does the garment match the words?", "",
             f"Command: `{command}`", "",
             f"Prompts written from the garment lexicon (`wordrobe_lite.garments.lexicon`: {lexicon_stats['words']} "
             f"words, {lexicon_stats['heldout']} held out, {lexicon_stats['dev']} for development; "
             f"{lexicon_stats['unsupported']} words of things it cannot make, answered with a warning) by "
             "`wordrobe_lite.text.word_suite`: every noun of the split alone, every modifier with two nouns, and 60 "
             "combinations of a noun with 2-3 modifiers (at least one word of the split).  *Held-out* words never "
             "appear in any training caption of the embedder or the mapping; *dev* words chose the default.  Each "
             f"prompt is decoded (MeshUDF {resolution}^3) and the mesh read by shape "
             "(`wordrobe_lite.garments.measure`); an attribute is right when the measured class is one the words "
             "allow, a prompt when all its attributes are.  Chance: a training garment drawn at random.", "",
             "Methods: **paper** = WordRobe's weakly supervised MLP_map (§3.2); **nearest** = its code moved onto the "
             "nearest training codes; **captions** = the retrieval prior over the training captions alone "
             "(`wordrobe_lite.text.prior`, `lexicon=False`): on held-out words, the measure of words never seen; "
             "**lexicon** = the same after the lexicon's known words narrow the garments (the lexicon knows held-out "
             "words as a dictionary does, no training caption holds them); **default** = what `wordrobe generate` "
             "does: *lexicon*, then the decoded garment checked against the words and mended with the edit "
             "directions where it misses a sleeve, hood or hem they ask for (`wordrobe_lite.text.repair`; *mended* "
             "counts the garments kept edited).", ""]
    for split in splits:
        lines += [f"## {split} words", "", "| method | kind | sleeve | hem | hood | every attribute | one piece | "
                  "openings of its kind | code off the manifold (median ratio) | mended |", "|---|---|---|---|---|---|---|---|---|---|"]
        for m in methods:
            rs = [r for r in rows if r["split"] == split and r["method"] == m]
            piece = sum(r["pieces"] == 1 for r in rs)
            op = sum(bool(r["openings_ok"]) for r in rs)
            ratio = float(np.median([r["manifold_ratio"] for r in rs])) if rs else float("nan")
            lines.append(f"| {m} | " + " | ".join(pct(t.get((split, m, a))) for a in attrs) +
                         f" | {piece}/{len(rs)} | {op}/{len(rs)} | {ratio:.2f} | "
                         f"{sum(bool(r.get('edits')) for r in rs)}/{len(rs)} |")
        ch = chances[split]
        lines.append("| chance | " + " | ".join(f"{100 * ch.get(a, float('nan')):.0f} %" for a in attrs) +
                     " | | | | |")
        lines += ["", "By prompt group (every attribute right):", "", "| method | nouns | modifiers | combinations |",
                  "|---|---|---|---|"]
        for m in methods:
            lines.append(f"| {m} | " + " | ".join(pct(g.get((split, m, grp, "all")))
                                                   for grp in ("noun", "modifier", "combination")) + " |")
        lines += ["", "Per prompt (**x** marks an attribute the mesh gets wrong):", "",
                  "| prompt | asks | " + " | ".join(methods) + " |", "|---|---|" + "---|" * len(methods)]
        prompts = list(dict.fromkeys(r["prompt"] for r in rows if r["split"] == split))
        for p in prompts:
            cells = []
            asks = None
            for m in methods:
                r = next(x for x in rows if x["split"] == split and x["method"] == m and x["prompt"] == p)
                asks = asks or ", ".join(f"{k} {'/'.join(v)}" for k, v in r["expected"].items())
                meas = r["measured"] or {}
                cells.append(", ".join((f"**x {k}: {meas.get(k)}**" if not ok else "ok")
                                       for k, ok in r["right"].items() if k != "all" and not ok) or "ok")
            lines.append(f"| {p} | {asks} | " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines) + "\n"


def gallery_png(meshes, prompts, methods, path, size: int = 128):
    from PIL import Image, ImageDraw

    from wordrobe_lite import fileio
    from wordrobe_lite.text.garment import shaded_view

    label_w, head = 70, 30
    canvas = Image.new("RGB", (label_w + size * len(prompts), head + size * len(methods)), (255, 255, 255))
    draw = ImageDraw.Draw(canvas)
    for j, p in enumerate(prompts):
        w = p.split()
        draw.text((label_w + j * size + 2, 2), " ".join(w[:3]), fill=(0, 0, 0))
        draw.text((label_w + j * size + 2, 15), " ".join(w[3:7]), fill=(0, 0, 0))
    for i, m in enumerate(methods):
        draw.text((4, head + i * size + size // 2), m, fill=(0, 0, 0))
        for j, p in enumerate(prompts):
            mesh = meshes.get((m, p))
            if mesh is not None and len(mesh.faces):
                canvas.paste(Image.fromarray(shaded_view(mesh, 0.0, size)), (label_w + j * size, head + i * size))
    return fileio.write_png(path, canvas)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--split", action="append", choices=("dev", "heldout", "train"), default=None,
                    help="lexicon split(s) to write prompts from (default: dev and heldout)")
    ap.add_argument("--method", action="append", choices=METHODS, default=None, help="default: all of them")
    ap.add_argument("--mapping", default=None, help="mapping model file or run (default: the shipped one)")
    ap.add_argument("--pairs", default=None, help="pairs cache of the mapping (for a mapping without a bank)")
    ap.add_argument("--resolution", type=int, default=128, help="MeshUDF resolution of the decoded prompts")
    ap.add_argument("--combinations", type=int, default=60, help="combination prompts per split")
    ap.add_argument("--k", type=int, default=None, help="prior: garments mixed (default: the mapping's)")
    ap.add_argument("--temperature", type=float, default=None, help="prior: softmax temperature")
    ap.add_argument("--out", default="results/text2garment", help="writes OUT.json, OUT.md and OUT.png")
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)

    import torch

    if args.threads:
        torch.set_num_threads(args.threads)
    from wordrobe_lite import fileio
    from wordrobe_lite.garments import lexicon
    from wordrobe_lite.text.garment import Text2Garment
    from wordrobe_lite.text.map_train import pairs_for_mapping
    from wordrobe_lite.text.prior import Bank, PriorConfig
    from wordrobe_lite.text.word_suite import bank_attributes, chance, lexicon_prompts

    splits = args.split or ["dev", "heldout"]
    methods = args.method or list(METHODS)
    t0 = time.perf_counter()
    t2g = Text2Garment.load(args.mapping)
    bank = t2g.mapping.bank
    if bank is None:
        bank = Bank.from_pairs(pairs_for_mapping(t2g.mapping, t2g.embedder, t2g.space, args.pairs,
                                                 progress=not args.no_progress))
    cfg = t2g.mapping.prior
    cfg = PriorConfig("retrieval", args.k or cfg.k, args.temperature or cfg.temperature)
    battrs = bank_attributes(bank)
    rows, meshes, chances, gallery = [], {}, {}, {}
    for split in splits:
        prompts = lexicon_prompts(split, combinations=args.combinations)
        chances[split] = chance(prompts, battrs)
        r, m = evaluate(t2g, bank, prompts, methods, args.resolution, cfg, progress=not args.no_progress)
        for x in r:
            x["split"] = split
        rows += r
        meshes.update(m)
        if split == splits[-1]:
            step = max(len(prompts) // GALLERY_N, 1)
            gallery = [p.text for p in prompts[::step][:GALLERY_N]]
    command = "python experiments/text2garment_eval.py " + " ".join(
        shlex.quote(a) for a in (sys.argv[1:] if argv is None else argv))
    stats = {"words": len(lexicon.WORDS), "heldout": len(lexicon.words(split="heldout")),
             "dev": len(lexicon.words(split="dev")), "unsupported": len(lexicon.UNSUPPORTED)}
    md = markdown(rows, chances, splits, methods, command, args.resolution, stats)
    out = Path(args.out)
    fileio.write_json(out.with_suffix(".json"), {
        "command": command, "resolution": args.resolution, "prior": cfg.to_dict(), "lexicon": stats,
        "chance": chances, "rows": rows, "wall_s": round(time.perf_counter() - t0, 1)})
    fileio.atomic_write_bytes(out.with_suffix(".md"), md.encode("utf-8"))
    print(f"wrote {gallery_png(meshes, gallery, methods, out.with_suffix('.png'))}")
    print(md.split("Per prompt")[0])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
