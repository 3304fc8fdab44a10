"""WordRobe Table 3 on this package's data: the loss of ``MLP_map`` (notebook 03_text_to_garment).

Trains the mapping with each loss -- L2, L1 + cosine, L1 (the paper's choice) -- on the weak-supervision pairs
(§3.2: image embeddings of template-textured renders, no text), plus two rows beyond the paper: text supervision
(caption embeddings of each garment's design-parameter captions) and weak + text mixed, all with L1.  Every row has
the same pairs, steps, batch and schedule (`MappingConfig` preset), and is scored on the same held-out garments:

* ``mse_test``: MSE (latent units) between MLP_map(ψ) and φ over every render of every held-out garment (the
  paper's MSE test);
* ``mse_text``: the same from the held-out garments' *captions* (what inference feeds the network);
* ``mse_const``: the MSE of always answering the training garments' mean latent (the baseline to beat).

Writes ``results/mapping_losses.json`` (one row per loss, supervision and seed, each with its command) and
``results/mapping_losses.md``, whose text says where the ordering matches the paper's (L1 < L1+cos < L2) and where
not.  Resumable: finished rows are read back, an interrupted one resumes exactly; the pairs are cached once.

    python experiments/mapping_losses.py --latent pretrained --preset default --seeds 0 --threads 2
    python experiments/mapping_losses.py --preset tiny --steps 40 --runs /tmp/ml --out /tmp/ml/results   # smoke test
"""
from __future__ import annotations

import argparse
import dataclasses
import shlex
import sys
import time
from pathlib import Path

import numpy as np

#: (loss, supervision) of the rows: the paper's three losses on weak supervision, then text and mixed with L1.
ROWS = (("l2", "weak"), ("l1_cos", "weak"), ("l1", "weak"), ("l1", "text"), ("l1", "mixed"))
LABELS = {"l2": "L2", "l1_cos": "L1 + cos", "l1": "L1"}


def row_command(args, loss: str, sup: str, seed: int, run: Path, pairs: Path) -> str:
    """The `wordrobe train mapping` command that trains one row on its own."""
    cmd = ["wordrobe", "train", "mapping", "--latent", args.latent, "--out", str(run), "--preset", args.preset,
           "--loss", loss, "--supervision", sup, "--seed", str(seed), "--pairs", str(pairs)]
    if args.data:
        cmd += ["--data", args.data]
    if args.steps:
        cmd += ["--steps", str(args.steps)]
    return " ".join(shlex.quote(c) for c in cmd)


def ordering_text(rows: list[dict]) -> str:
    """Where the weak rows' order matches the paper's L1 < L1+cos < L2 (means over seeds, with their spread)."""
    by = {}
    for r in rows:
        by.setdefault((r["loss"], r["supervision"]), []).append(r["mse_test"])
    mean = {k: float(np.mean(v)) for k, v in by.items()}
    spread = {k: float(np.std(v)) if len(v) > 1 else None for k, v in by.items()}
    weak = [l for l in ("l1", "l1_cos", "l2") if (l, "weak") in mean]
    if len(weak) < 3:
        return "Not every weak-supervision row is present; no ordering to compare."
    order = sorted(weak, key=lambda l: mean[(l, "weak")])
    got = " < ".join(LABELS[l] for l in order)
    lines = [f"Measured order (held-out MSE from renders, weak supervision): {got}; the paper's (Table 3): "
             "L1 < L1 + cos < L2."]
    pairs = [("l1", "l1_cos"), ("l1_cos", "l2"), ("l1", "l2")]
    for a, b in pairs:
        ma, mb = mean[(a, "weak")], mean[(b, "weak")]
        rel = (mb - ma) / max(mb, 1e-12)
        verdict = "matches the paper" if ma < mb else "does NOT match the paper"
        noise = ""
        sa, sb = spread[(a, "weak")], spread[(b, "weak")]
        if sa is not None and sb is not None:
            noise = (" (within the seed spread)" if abs(ma - mb) < sa + sb else " (larger than the seed spread)")
        elif abs(rel) < 0.02:
            noise = " (a difference under 2 % with one seed: it may be noise)"
        lines.append(f"* {LABELS[a]} {ma:.4f} vs {LABELS[b]} {mb:.4f}: {LABELS[a]} is "
                     f"{'lower' if ma < mb else 'higher'} by {abs(rel):.1%} -> {verdict}{noise}.")
    if ("l1", "text") in mean:
        t, w = by[("l1", "text")], mean[("l1", "weak")]
        lines.append(f"* Text supervision reaches {np.mean(t):.4f} from renders (weak L1: {w:.4f}); from captions, "
                     "see the mse_text column: a text-supervised mapping is trained on the inputs inference uses.")
    return "\n".join(lines)


def markdown(res: dict) -> str:
    rows = res["rows"]
    s = res["settings"]
    lines = ["# MLP_map: the loss (WordRobe Table 3) and the supervision", "",
             f"Latent model `{res['latent']['digest']}` ({res['latent']['source']}), embedder "
             f"`{res['embedder']['name']} {res['embedder']['version']}`; preset `{s['preset']}`: {s['n_train']} "
             f"training garments, {s['n_test']} held-out garments (all categories, garments held out, not "
             f"categories), {s['views_per_garment']} template-textured renders each; {s['steps']} steps of "
             f"{s['batch_size']} for every row.", "",
             "mse_test: held-out garments, from their renders (the paper's test); mse_text: from their captions; "
             "mse_const: always the training mean latent.", "",
             "| loss | supervision | seed | mse_test | mse_text | mse_const | train s | command |",
             "|---|---|---:|---:|---:|---:|---:|---|"]
    for r in rows:
        lines.append(f"| {LABELS[r['loss']]} | {r['supervision']} | {r['seed']} | {r['mse_test']:.4f} | "
                     f"{r['mse_text']:.4f} | {r['mse_const']:.4f} | {r['train_s']:.0f} | `{r['command']}` |")
    lines += ["", "## Ordering", "", res["ordering"], "", f"Made by `{res['command']}`."]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--latent", default="pretrained", help="latent model run folder / model file / 'pretrained'")
    ap.add_argument("--data", default=None, help="dataset folder (default: procedural garments)")
    ap.add_argument("--preset", default="default", help="MappingConfig preset (the shared budget)")
    ap.add_argument("--steps", type=int, default=None, help="override the preset's steps (every row)")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--runs", default="runs/mapping_losses", help="folder of the run folders")
    ap.add_argument("--pairs", default=None, help="pairs cache (default: $WORDROBE_CACHE/mapping_pairs/...)")
    ap.add_argument("--out", default="results/mapping_losses", help="writes OUT.json and OUT.md")
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)

    import torch

    if args.threads:
        torch.set_num_threads(args.threads)
    from wordrobe_lite import fileio
    from wordrobe_lite.config import MappingConfig
    from wordrobe_lite.text.map_train import open_models, read_checkpoint, train_mapping
    from wordrobe_lite.text.map_net import latent_identity
    from wordrobe_lite.text.pairs import build_pairs, default_pairs_dir

    base = MappingConfig.preset(args.preset)
    if args.steps:
        base = dataclasses.replace(base, steps=args.steps)
    space, emb = open_models(args.latent)
    rows, t0 = [], time.perf_counter()
    for seed in args.seeds:
        pairs_dir = Path(args.pairs) / f"seed{seed}" if args.pairs else default_pairs_dir(base, seed, args.data)
        pairs = build_pairs(pairs_dir, base, seed, emb, space, data_dir=args.data, progress=not args.no_progress)
        for loss, sup in ROWS:
            cfg = dataclasses.replace(base, loss=loss, supervision=sup)
            run = Path(args.runs) / f"{loss}_{sup}_s{seed}"
            resume = (run / "checkpoint.pt").is_file()
            ck = read_checkpoint(train_mapping(run, pairs, cfg, seed=seed, resume=resume,
                                               progress=not args.no_progress))
            r = ck["result"]
            rows.append({"loss": loss, "supervision": sup, "seed": seed, "mse_test": r["mse_image"],
                         "mse_text": r["mse_text"], "mse_const": r["mse_const"], "steps": r["steps"],
                         "train_s": r["train_s"], "run": str(run),
                         "command": row_command(args, loss, sup, seed, run, pairs_dir)})
            print(f"{loss:>6} {sup:<5} seed {seed}: mse_test {r['mse_image']:.4f}  mse_text {r['mse_text']:.4f}  "
                  f"const {r['mse_const']:.4f}", flush=True)
    train, held = pairs.train(), pairs.held_out()
    res = {"rows": rows, "latent": latent_identity(space), "embedder": emb.identity(),
           "settings": {"preset": args.preset, "steps": base.steps, "batch_size": base.batch_size,
                        "views_per_garment": base.views_per_garment, "n_train": len(train), "n_test": len(held),
                        "data": args.data or "procedural", "seeds": args.seeds},
           "ordering": ordering_text(rows), "wall_s": round(time.perf_counter() - t0, 1),
           "command": "python experiments/mapping_losses.py " + " ".join(shlex.quote(a) for a in
                                                                      (sys.argv[1:] if argv is None else argv))}
    out = Path(args.out)
    fileio.write_json(out.with_suffix(".json"), res)
    fileio.atomic_write_bytes(out.with_suffix(".md"), markdown(res).encode("utf-8"))
    print(markdown(res))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
