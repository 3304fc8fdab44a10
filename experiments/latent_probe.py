"""Train one latent-space recipe and evaluate it quickly (the diagnosis runs of results/latent_diagnosis.md).

    python experiments/latent_probe.py --data DS --out RUN --set decoder=grid epochs_coarse=20 ...
        [--preset default] [--threads 1] [--per-category 3] [--resolution 128]

Trains (resumable: rerun the same command), then evaluates unseen and held-out seen garments with MeshUDF meshes
and prints one JSON line per split (CD, P2S, mean-garment CD/P2S, steps, wall time).
"""
from __future__ import annotations

import argparse
import ast
import dataclasses
import json
import time
from pathlib import Path


def parse_sets(items):
    out = {}
    for it in items:
        k, v = it.split("=", 1)
        try:
            out[k] = ast.literal_eval(v)
        except (ValueError, SyntaxError):
            out[k] = v
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--preset", default="default")
    ap.add_argument("--set", nargs="*", default=[])
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--per-category", type=int, default=3)
    ap.add_argument("--resolution", type=int, default=128)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--eval-only", action="store_true")
    args = ap.parse_args()
    import torch

    torch.set_num_threads(args.threads)
    from wordrobe_lite.config import LatentConfig
    from wordrobe_lite.latent.evaluate import evaluate_latent, write_result
    from wordrobe_lite.runs import CHECKPOINT
    from wordrobe_lite.latent.train import train_latent

    cfg = dataclasses.replace(LatentConfig.preset(args.preset), **parse_sets(args.set))
    out = Path(args.out)
    t0 = time.time()
    if not args.eval_only:
        train_latent(args.data, out, cfg, resume=(out / CHECKPOINT).is_file(), seed=args.seed, progress=True)
    t_train = time.time() - t0
    for split in ("unseen", "seen"):
        t1 = time.time()
        r = evaluate_latent(out, args.data, split=split, resolution=args.resolution, n_pairs=2,
                            per_category=args.per_category, n_samples=5000, progress=False)
        write_result(r, out / f"eval_{split}.json")
        print(json.dumps({"run": out.name, "split": split, "cd": r["overall"]["cd"], "p2s": r["overall"]["p2s"],
                          "mean_cd": r["mean_garment"]["cd"], "mean_p2s": r["mean_garment"]["p2s"],
                          "n_empty": r["overall"]["n_empty"], "d_area": r["interpolation"]["delta_area"],
                          "train_s": round(t_train), "eval_s": round(time.time() - t1)}), flush=True)


if __name__ == "__main__":
    main()
