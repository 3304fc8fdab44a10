"""Latent-space ablation: WordRobe's Tables 1 and 4 (Srivastava et al., ECCV 2024) on this package's data.

Trains each variant with the same data, seed and budget (`LatentConfig.ablation`), evaluates reconstruction
(CD, P2S) and interpolation smoothness (Delta-area, Delta-volume) on the unseen-category garments and the
held-out seen-category garments with `wordrobe_lite.latent.evaluate.evaluate_latent`, and writes
``results/latent_ablation.json`` (one row per variant and split) and ``results/latent_ablation.md``.

Variants (names as in the result files):

* ``ours``: WordRobe's two-stage method with this package's default recipe (`LatentConfig.default`: grid decoder,
  hard negatives, L_latent at weight 0.05 estimated over the batch plus a queue of 248 recent codes, and L_consist
  at 0.2): stage 1 = encoder + coarse decoder on the coarse ground truth with L_dist + 0.3 L_grad + 0.05 L_latent
  + 0.2 L_consist; stage 2 = residual fine decoder on the fine ground truth, stage 1 frozen.
* ``no_grad``: ``ours`` with lambda_grad = 0 in both stages (Ours w/o L_grad).
* ``no_latent``: ``ours`` with lambda_latent = 0 (Ours w/o L_latent).
* ``single_stage`` (the paper's Ours*): the same networks (encoder, coarse decoder + residual fine decoder) trained
  jointly in ONE stage directly on the fine ground truth (the loss on the fine output, with L_latent and
  L_consist); no coarse ground truth, no freezing.  It gets all the epochs of the two stages of ``ours``.
* ``drapenet_like``: a DrapeNet-style autoencoder: encoder + a single decoder trained on the fine ground truth
  with L_dist + 0.3 L_grad and no L_latent, for all the epochs of ``ours``; decoded with that decoder.
* ``no_hard_negatives`` (our addition): ``ours`` without the hard-negative queries on the other garments' surfaces.
* ``batch_latent`` (the paper's literal formula): ``ours`` with L_latent = ||cov(Z) - I||^2 of the batch
  (``latent_estimator = "batch"``) at the paper's weight 0.2.

Every variant takes the same number of optimisation steps (``epochs_coarse + epochs_fine`` epochs of the same
batches).  Resumable: finished trainings and evaluations are skipped, an interrupted training resumes exactly.

    python experiments/latent_ablation.py --data data/default32 --out runs/ablation --resolution 128 \
        --eval-per-category 2 --pairs 4 --method mesh --samples 5000
    python experiments/latent_ablation.py --data data/default32 --out runs/ablation --resolution 128 \
        --figure docs/latent_ablation.png          # the variants' reconstructions of unseen garments
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import shlex
import sys
import time
from pathlib import Path

VARIANTS = ("drapenet_like", "single_stage", "no_grad", "no_latent", "ours", "no_hard_negatives", "batch_latent")
SPLITS = ("unseen", "seen")
REPO = Path(__file__).resolve().parents[1]


def variant_config(name: str, base=None):
    """The `LatentConfig` of an ablation variant (``base``: the shared budget, default `LatentConfig.ablation`)."""
    from wordrobe_lite.config import LatentConfig

    base = LatentConfig.ablation() if base is None else base
    total = base.epochs_coarse + base.epochs_fine
    changes = {
        "ours": {},
        "no_hard_negatives": {"hard_negatives": 0},
        "batch_latent": {"latent_estimator": "batch", "lambda_latent": 0.2, "latent_queue": 0},
        "no_grad": {"lambda_grad": 0.0},
        "no_latent": {"lambda_latent": 0.0},
        "single_stage": {"single_stage": True, "epochs_coarse": total, "epochs_fine": 0},
        "drapenet_like": {"stage1_target": "fine", "lambda_latent": 0.0, "latent_consistency": 0.0,
                          "epochs_coarse": total, "epochs_fine": 0},
    }
    if name not in changes:
        raise ValueError(f"unknown variant {name!r}; choose from {', '.join(VARIANTS)}")
    return dataclasses.replace(base, **changes[name])


def _finished(run: Path, config) -> bool:
    from wordrobe_lite.runs import CHECKPOINT, read_checkpoint

    if not (run / CHECKPOINT).is_file():
        return False
    ckpt = read_checkpoint(run)
    need = ["coarse"] + (["fine"] if config.epochs_fine > 0 else [])
    return all(s in ckpt["completed"] for s in need) and ckpt["epoch"] >= (
        config.epochs_fine if config.epochs_fine > 0 else config.epochs_coarse)


def run_variant(name: str, data: Path, out: Path, args) -> list[dict]:
    """Train (or resume / skip) and evaluate one variant; returns its result rows."""
    from wordrobe_lite import fileio
    from wordrobe_lite.latent.evaluate import evaluate_latent, write_result
    from wordrobe_lite.runs import CHECKPOINT
    from wordrobe_lite.latent.train import train_latent

    config = variant_config(name)
    run = out / name
    timing_path = run / "timing.json"
    timing = fileio.read_json(timing_path) if timing_path.is_file() else {}
    if _finished(run, config):
        print(f"[{name}] training finished earlier: {run}", flush=True)
    else:
        print(f"[{name}] training -> {run}", flush=True)
        t0 = time.perf_counter()
        train_latent(data, run, config, resume=(run / CHECKPOINT).is_file(), seed=args.seed, progress=True)
        timing["train_s"] = timing.get("train_s", 0.0) + time.perf_counter() - t0
        fileio.write_json(timing_path, timing)
    if args.train_only:
        return []
    settings = {"method": args.method, "per_category": args.eval_per_category, "n_pairs": args.pairs,
                "seed": args.seed, "n_samples": args.samples, "bf16": args.bf16}
    rows = []
    for split in SPLITS:
        path = run / f"eval_{split}.json"
        res = fileio.read_json(path) if path.is_file() else None
        if res is None or any(res.get(k if k != "per_category" else "per_category_limit") != v
                              for k, v in settings.items() if k != "n_pairs") \
                or res["interpolation"]["n_pairs"] > args.pairs:
            print(f"[{name}] evaluating {split}", flush=True)
            t0 = time.perf_counter()
            res = evaluate_latent(run, data, split=split, resolution=args.resolution, n_pairs=args.pairs,
                                  seed=args.seed, per_category=args.eval_per_category, n_samples=args.samples,
                                  method=args.method, bf16=args.bf16)
            write_result(res, path)
            timing[f"eval_{split}_s"] = time.perf_counter() - t0
            fileio.write_json(timing_path, timing)
        o, it = res["overall"], res["interpolation"]
        rows.append({"variant": name, "split": split, "cd": o["cd"], "p2s": o["p2s"],
                     "delta_area": it["delta_area"], "delta_vol": it["delta_vol"], "seed": args.seed,
                     "n_garments": o["n"], "n_empty": o["n_empty"], "n_pairs": it["n_pairs"],
                     "command": _command(args, name)})
    return rows


def _command(args, name: str | None = None) -> str:
    """The runner's command line for ``args`` (one variant, or all when ``name`` is None)."""
    variants = [] if name is None else ["--variants", name]
    return shlex.join(["python", "experiments/latent_ablation.py", "--data", str(args.data), "--out", str(args.out),
                       *variants, "--seed", str(args.seed), "--resolution", str(args.resolution),
                       "--eval-per-category", str(args.eval_per_category), "--pairs", str(args.pairs),
                       "--method", args.method, "--samples", str(args.samples)] + (["--bf16"] if args.bf16 else []))


def _fmt(v, scale, digits=2):
    return "n/a" if v is None else f"{v * scale:.{digits}f}"


def write_markdown(rows: list[dict], path: Path, args, timings: dict) -> None:
    """The results table, definitions, budget, commands and an automatic comparison with the paper's ordering."""
    from wordrobe_lite import fileio
    from wordrobe_lite.config import LatentConfig

    base = LatentConfig.ablation()
    lines = ["# Latent-space ablation (WordRobe Tables 1 and 4 on wordrobe_lite's procedural data)", "",
             "Generated by `experiments/latent_ablation.py`; numbers from `results/latent_ablation.json`.", "",
             "CD: chamfer distance (sum of the two mean squared nearest-neighbour distances) x 10^4, P2S: "
             "point-to-surface distance x 10^2, both in network units (metres / 0.95); Delta-area and "
             "Delta-volume in percent (decoded garment at random alpha between two decoded garments vs. the "
             "linear blend of their area / hole-filled volume). Lower is better everywhere.", ""]
    for split in SPLITS:
        title = "Unseen categories" if split == "unseen" else "Seen categories (held-out test garments)"
        lines += [f"## {title}", "", "| variant | CD x1e4 | P2S x1e2 | Delta-area % | Delta-vol % | garments (empty) "
                  "| precision (train / decode) |", "|---|---:|---:|---:|---:|---:|---|"]
        for r in rows:
            if r["split"] == split:
                train_prec = "bf16" if variant_config(r["variant"]).bf16 else "fp32"
                decode_prec = "bf16" if "--bf16" in r["command"].split() else "fp32"
                lines.append(f"| {r['variant']} | {_fmt(r['cd'], 1e4)} | {_fmt(r['p2s'], 1e2, 3)} | "
                             f"{_fmt(r['delta_area'], 100)} | {_fmt(r['delta_vol'], 100)} | "
                             f"{r['n_garments']} ({r['n_empty']}) | {train_prec} / {decode_prec} |")
        lines.append("")
    lines += ["## How our ordering compares with the paper's", ""]
    lines += comparison(rows)
    lines += ["", "## Variants (exact definitions)", ""]
    lines += [f"* `{v}`: {d}" for v, d in DEFINITIONS.items()]
    from wordrobe_lite.data.dataset import open_dataset

    per_cat = open_dataset(args.data).config.per_category
    default = LatentConfig.default()
    lines += ["", "## Budget (the same for every variant; a REDUCED budget, not the paper's)", "",
              f"* Data: `{args.data}` built with `wordrobe data make --out {args.data} --per-category {per_cat} "
              f"--seed 0` (default DataConfig preset: 19 categories x {per_cat} garments; the 12 seen categories "
              "train, the 7 unseen categories are test-only).",
              f"* Training: `LatentConfig.ablation()` = the `default()` recipe ({base.decoder} decoder, feature "
              f"grids {base.grid_res[0]}^3 / {base.grid_res[1]}^3, latent {base.latent_dim}, k = {base.k}, "
              f"{base.n_points} encoder points, batch {base.batch_size}, {base.queries_per_garment} + "
              f"{base.hard_negatives} hard-negative queries per garment, AdamW lr {base.lr:g}"
              + (f" with a {base.lr_warmup:.0%} warm-up" if base.lr_warmup else "") +
              f" and a cosine decay to {base.lr_final:g} x lr in each stage, "
              f"{'bf16 autocast' if base.bf16 else 'fp32'}, L_latent by the {base.latent_estimator!r} formula over "
              f"the batch and a queue of {base.latent_queue} codes at {base.lambda_latent:g}, L_consist at "
              f"{base.latent_consistency:g}) with {base.epochs_coarse} + {base.epochs_fine} epochs (the default preset: "
              f"{default.epochs_coarse} + {default.epochs_fine}; the paper 20 + 10 epochs on ~25x more garments); "
              f"single-stage variants train {base.epochs_coarse + base.epochs_fine} epochs in their one stage. "
              f"Seed {args.seed}.",
              f"* Evaluation: method `{args.method}` (" + ("NDF-style projected points, see the discussion"
              if args.method == "points" else f"MeshUDF meshes at resolution {args.resolution}") +
              f"; decoding precision per row in the tables), at most {args.eval_per_category} garment(s) per "
              f"category (the first by id), {args.samples} "
              f"surface samples per garment, {args.pairs} random interpolation pairs per split.",
              "* Hardware: every row on the same 2-core 2 GHz Xeon, fp32, 1 torch thread per process (two variants "
              "ran at a time, so wall times are only indicative).", "",
              "| variant | train (s) | eval unseen (s) | eval seen (s) |",
              "|---|---:|---:|---:|"]
    for v in dict.fromkeys(r["variant"] for r in rows):
        t = timings.get(v, {})
        cells = [f"{t[k]:.0f}" if k in t else "n/a" for k in ("train_s", "eval_unseen_s", "eval_seen_s")]
        lines.append(f"| {v} | " + " | ".join(cells) + " |")
    lines += ["", "## Commands", "", "```",
              f"wordrobe data make --out {args.data} --per-category {per_cat} --seed 0",
              _command(args),
              "```", "", "Each row of the JSON also holds the command that reproduces that variant alone.", ""]
    shipped = {sp: args.results / f"latent_default_{sp}.json" for sp in SPLITS}
    if all(f.is_file() for f in shipped.values()):
        lines += ["## Shipped model (`LatentSpace.pretrained()`, `wordrobe_lite/assets/latent_default.pt`)", "",
                  f"The `default()` preset at its full budget ({default.epochs_coarse} + {default.epochs_fine} "
                  f"epochs, {default.queries_per_garment} queries per garment, "
                  f"{'bf16' if default.bf16 else 'fp32'}) on the shipped model's dataset "
                  "(`data/default32`: the default DataConfig with 32 garments per category, 312 of them training), "
                  "seed 0, fp16 weights, its encoder then fine-tuned by the cycle stage (`wordrobe train cycle`, "
                  "not part of the ablation); made and evaluated by "
                  "`bash experiments/train_default_model.sh` (4 test garments per category instead of the "
                  "table's 2, so compare orders of magnitude, not digits).",
                  "The mean-garment columns score the decoded mean training code against the same garments: the "
                  "baseline a reconstruction has to beat.",
                  "", "| split | CD x1e4 | P2S x1e2 | mean garment CD x1e4 | mean garment P2S x1e2 | Delta-area % "
                  "| Delta-vol % | garments (empty) | evaluation |",
                  "|---|---:|---:|---:|---:|---:|---:|---:|---|"]
        for sp, f in shipped.items():
            res = fileio.read_json(f)
            o, it = res["overall"], res["interpolation"]
            how = (f"{res['method']}" + (f" @ {res['resolution']}" if res.get("resolution") else "") +
                   f", {res['n_samples']} samples, {it['n_pairs']} pairs")
            mg = res.get("mean_garment") or {}
            lines.append(f"| {sp} | {_fmt(o['cd'], 1e4)} | {_fmt(o['p2s'], 1e2, 3)} | {_fmt(mg.get('cd'), 1e4)} | "
                         f"{_fmt(mg.get('p2s'), 1e2, 3)} | {_fmt(it['delta_area'], 100)} | "
                         f"{_fmt(it['delta_vol'], 100)} | {o['n']} ({o['n_empty']}) | {how} |")
        lines += [""]
    if args.notes and Path(args.notes).is_file():
        lines += [Path(args.notes).read_text(encoding="utf-8").rstrip(), ""]
    fileio.atomic_write_bytes(path, "\n".join(lines).encode("utf-8"))


DEFINITIONS = {
    "ours": "two stages with the default recipe (grid decoder, hard negatives): encoder + coarse decoder on the coarse "
            "GT (L_dist + 0.3 L_grad + 0.05 L_latent over the batch and a queue of 248 recent codes + 0.2 L_consist), "
            "then the residual fine decoder on the fine GT (L_dist + 0.3 L_grad), stage 1 frozen; decoded with the "
            "fine output.",
    "no_grad": "`ours` with lambda_grad = 0 in both stages.",
    "no_latent": "`ours` with lambda_latent = 0.",
    "single_stage": "Ours*: the same encoder + coarse + residual fine decoders trained jointly in one stage, the loss "
                    "(L_dist + 0.3 L_grad + 0.05 L_latent + 0.2 L_consist) on the fine output against the fine GT only; "
                    "all epochs.",
    "drapenet_like": "encoder + one decoder trained directly on the fine GT with L_dist + 0.3 L_grad, no L_latent, "
                     "no L_consist, all epochs (DrapeNet's garment autoencoder, without its draping part).",
    "no_hard_negatives": "`ours` without the hard-negative queries (`hard_negatives = 0`; our addition).",
    "batch_latent": "`ours` with the paper's literal L_latent: ||cov(Z) - I||^2 of the batch of 8 codes "
                    "(`latent_estimator = \"batch\"`, no queue) at the paper's weight 0.2.",
}

#: Test garments drawn by ``--figure``: one unseen-category garment per row (the first test garment by id).
FIGURE_CATEGORIES = ("jumpsuit", "wb_jumpsuit_sleeveless", "jacket_hood_sleeveless", "dress")


def draw_figure(data: Path, out: Path, variants, path: Path, resolution: int, seed: int = 0) -> Path:
    """One row per `FIGURE_CATEGORIES` garment: the input (labelled with its category), then its reconstruction by each trained variant
    (front views, MeshUDF at ``resolution``), written to ``path``."""
    from wordrobe_lite.data.dataset import open_dataset
    from wordrobe_lite.latent import LatentSpace
    from wordrobe_lite.latent.evaluate import split_entries
    from wordrobe_lite.viz.render import gallery

    names = [v for v in variants if _finished(out / v, variant_config(v))]
    if not names:
        raise SystemExit(f"--figure: no finished variant in {out}")
    dataset = open_dataset(data)
    entries = {e["category"]: e for e in split_entries(dataset, "unseen", 1)}
    rows = [entries[c] for c in FIGURE_CATEGORIES if c in entries]
    spaces = {v: LatentSpace.load(out / v) for v in names}
    items = []
    for i, e in enumerate(rows):
        gt = dataset.mesh(e)
        items.append((e["category"], gt))
        for v in names:
            items.append((v, spaces[v].reconstruct(gt, resolution=resolution, seed=seed + i)))
        print(f"[figure] {e['category']}: {len(names)} reconstructions", flush=True)
    return gallery(items, path, views=("front",), size=150, ncols=1 + len(names))


def comparison(rows: list[dict]) -> list[str]:
    """One bullet per claim and split: does our measurement agree with the paper's ordering?"""
    from wordrobe_lite.results import check_claims, claims_markdown

    return claims_markdown(check_claims(rows, splits=SPLITS))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--data", required=True, type=Path, help="dataset folder (`wordrobe data make`)")
    p.add_argument("--out", required=True, type=Path, help="folder for the variants' run folders")
    p.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=VARIANTS, help="variants to run")
    p.add_argument("--seed", type=int, default=0, help="training and evaluation seed")
    p.add_argument("--resolution", type=int, default=64, help="meshing resolution of the evaluation")
    p.add_argument("--eval-per-category", type=int, default=1, help="evaluated garments per category")
    p.add_argument("--pairs", type=int, default=0, help="random interpolation pairs per split")
    p.add_argument("--samples", type=int, default=3_000, help="surface samples per garment for CD/P2S")
    p.add_argument("--method", choices=("mesh", "points"), default="points",
                   help="decoded surface for CD/P2S: MeshUDF meshes or NDF-projected points (see wordrobe_lite/latent/evaluate.py)")
    p.add_argument("--bf16", action="store_true", help="decode under bfloat16 autocast in the evaluation")
    p.add_argument("--threads", type=int, default=1, help="torch CPU threads")
    p.add_argument("--train-only", action="store_true",
                   help="train (or resume) the variants and stop; evaluate later by running without this flag")
    p.add_argument("--results", type=Path, default=REPO / "results", help="where to write the result files")
    p.add_argument("--notes", type=Path, default=REPO / "results" / "latent_ablation_notes.md",
                   help="hand-written discussion appended to the markdown (if the file exists)")
    p.add_argument("--figure", type=Path, default=None,
                   help="draw unseen test garments reconstructed by every finished variant to this PNG and stop "
                        "(no training, no evaluation)")
    args = p.parse_args(argv)

    import torch

    from wordrobe_lite import fileio

    torch.set_num_threads(args.threads)
    if args.figure:
        print(f"wrote {draw_figure(args.data, args.out, args.variants, args.figure, args.resolution, args.seed)}")
        return 0
    rows_path = args.results / "latent_ablation.json"
    for name in args.variants:  # the result files are rewritten after each variant (partial results survive)
        new = run_variant(name, args.data, args.out, args)
        if args.train_only:
            continue
        rows = json.loads(rows_path.read_text()) if rows_path.is_file() else []  # re-read: another runner may
        rows = sorted([r for r in rows if r["variant"] != name] + new,           # work on other variants
                      key=lambda r: (VARIANTS.index(r["variant"]), SPLITS.index(r["split"])))
        fileio.write_json(rows_path, rows)
        timings = {v: fileio.read_json(args.out / v / "timing.json")
                   for v in dict.fromkeys(r["variant"] for r in rows) if (args.out / v / "timing.json").is_file()}
        write_markdown(rows, args.results / "latent_ablation.md", args, timings)
        print(f"wrote {rows_path} and {args.results / 'latent_ablation.md'}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
