"""How well can a recipe FIT its training garments?  A capacity / optimisation probe (results/latent_diagnosis.md).

    python experiments/latent_fit_probe.py --data DS --out RUNS --steps 400 \
        --variant base= --variant wide="grid_width=128" --variant lr5="lr=5e-3"

Trains the coarse stage only (encoder + coarse decoder) of each variant of the default preset for the same number
of steps on the training garments of ``--data`` (a small dataset: this measures fitting, not generalisation) and
prints, per variant, the mean L_dist and L_grad over the last quarter of the steps, L_dist's excess over the
entropy floor of the stored query mix (BCE against soft labels cannot go below the labels' entropy), and the wall
time.  A recipe that cannot drive the excess down on a dozen garments cannot reconstruct held-out ones.

A variant named ``oracle...`` replaces the encoder by free, directly optimised per-garment codes (an auto-decoder,
as DeepSDF): if it fits much better than the encoder at the same step count, the encoder is the bottleneck.
"""
from __future__ import annotations

import argparse
import ast
import dataclasses
import json
import time
from pathlib import Path

import numpy as np


def parse_variant(text: str):
    name, _, rest = text.partition("=")
    sets = {}
    for item in rest.split():
        k, v = item.split("=", 1)
        try:
            sets[k] = ast.literal_eval(v)
        except (ValueError, SyntaxError):
            sets[k] = v
    return name, sets


def entropy_floor(trainset, target: str = "coarse", clip: float = 0.1) -> float:
    """Mean binary entropy of the labels of the stored queries, weighted by the config's query mix."""
    sizes = trainset.group_sizes
    mix = trainset.config.query_mix or tuple(s / sum(sizes) for s in sizes)
    starts = np.concatenate([[0], np.cumsum(sizes)])
    floors = []
    for a in trainset.arrays:
        t = 1.0 - np.clip(a[f"{target}_udf"], 0.0, clip) / clip
        t = np.clip(t, 1e-7, 1 - 1e-7)
        h = -(t * np.log(t) + (1 - t) * np.log(1 - t))
        floors.append(sum(m * h[starts[i]:starts[i + 1]].mean() for i, m in enumerate(mix)))
    return float(np.mean(floors))


def train_oracle(data, cfg, steps: int, seed: int) -> list[dict]:
    """Coarse-stage training with free codes ``nn.Embedding(garments, latent_dim)`` instead of the encoder."""
    import torch

    from wordrobe_lite.latent.losses import dist_loss, grad_loss
    from wordrobe_lite.latent.models import GarmentUDF, udf_and_grad
    from wordrobe_lite.latent.train import TrainSet
    from wordrobe_lite.runs import learning_rate

    torch.manual_seed(seed)
    ts = TrainSet(data, cfg, stages=("coarse",))
    model = GarmentUDF(cfg)
    codes = torch.nn.Embedding(len(ts), cfg.latent_dim)
    torch.nn.init.normal_(codes.weight, 0.0, 1.0)
    opt = torch.optim.AdamW(list(model.coarse.parameters()) + list(codes.parameters()), lr=cfg.lr,
                            weight_decay=cfg.weight_decay)
    rng = np.random.default_rng(seed)
    rows = []
    for step in range(steps):
        idx = np.sort(rng.choice(len(ts), min(cfg.batch_size, len(ts)), replace=False))
        for g in opt.param_groups:
            g["lr"] = learning_rate(step, cfg.lr, steps - 1, int(round(cfg.lr_warmup * steps)), cfg.lr_final,
                                    cfg.lr_schedule)
        b = ts.batch(idx, "coarse", seed, step)
        z = codes(torch.as_tensor(idx))
        logits, _, pred_grad = udf_and_grad(model, z, b["queries"], "coarse", create_graph=True)
        l_dist = dist_loss(logits, b["udf"], cfg.udf_clip)
        l_grad = grad_loss(pred_grad, b["grad"], b["udf"], cfg.udf_clip)
        loss = cfg.lambda_dist * l_dist + cfg.lambda_grad * l_grad
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        rows.append({"event": "step", "dist": float(l_dist), "grad": float(l_grad)})
    return rows


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", required=True)
    ap.add_argument("--out", required=True, type=Path)
    ap.add_argument("--variant", action="append", default=[], help="NAME=field=value field=value ...")
    ap.add_argument("--steps", type=int, default=400)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    import torch

    torch.set_num_threads(args.threads)
    from wordrobe_lite.config import LatentConfig
    from wordrobe_lite.latent.train import TrainSet, train_latent

    base = LatentConfig.default()
    for text in args.variant or ["base="]:
        name, sets = parse_variant(text)
        cfg = dataclasses.replace(base, epochs_fine=0, **sets)
        stored = TrainSet(args.data, dataclasses.replace(cfg, hard_negatives=0), stages=("coarse",))
        n_train, floor = len(stored), entropy_floor(stored)
        del stored  # training loads its own copy
        steps_per_epoch = -(-n_train // cfg.batch_size)
        cfg = dataclasses.replace(cfg, epochs_coarse=max(1, args.steps // steps_per_epoch))
        run = args.out / name
        t0 = time.perf_counter()
        if name.startswith("oracle"):
            rows = train_oracle(args.data, cfg, args.steps, args.seed)
        else:
            train_latent(args.data, run, cfg, resume=(run / "checkpoint.pt").is_file(), seed=args.seed,
                         progress=False)
            rows = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]
        wall = time.perf_counter() - t0
        steps = [r for r in rows if r["event"] == "step"]
        tail = steps[-max(1, len(steps) // 4):]
        dist = float(np.mean([r["dist"] for r in tail]))
        rec = {"variant": name, "sets": sets, "steps": len(steps), "dist": round(dist, 4), "floor": round(floor, 4),
               "excess": round(dist - floor, 4), "grad": round(float(np.mean([r["grad"] for r in tail])), 4),
               "wall_s": round(wall, 1)}
        print(json.dumps(rec), flush=True)


if __name__ == "__main__":
    main()
