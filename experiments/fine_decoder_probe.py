"""Probe: the shipped model's fine decoder trained again at a finer grid, with queries mined where it errs.

    python experiments/fine_decoder_probe.py --data data/default32 --out runs/fine_probe/model.pt \
        [--grid 128] [--steps 700] [--threads 1]

Why: the shipped model's UDF is blurred between surfaces a few centimetres apart.  On the centre line between
the legs of fresh procedural trousers the truth is 2-3 cm from the nearest surface and the shipped model says
0.3-0.6 cm, so MeshUDF meshes a membrane there (results/surface_quality.md: legs meeting 6-16 cm below the
crotch).  Fine-tuning the shipped 64^3 fine decoder on mined queries moved those values by a few millimetres only.

What: WordRobe's split is kept (the fine stage trains D_fine alone, encoder and D_coarse frozen), so the codes,
the mapping's bank and the directions stay the model's.  D_fine is rebuilt with a ``--grid``^3 feature grid
(`latent.models.GridUDFDecoder`, zero output at the start) and trained on the training garments' stored fine
queries, the hard negatives of the training recipe, and *error-mined* queries: of 4096 candidates per garment
(surface samples moved by N(0, 3 cm)), the 768 where the exact UDF and the prediction differ most (online
hard-example mining, Shrivastava et al., CVPR 2016).  AdamW, lr 1e-3 with cosine decay, batch 4.  Writes a model
file `LatentSpace.load` reads (fp16, like the shipped one) every 250 steps and at the end.

What it measured (700 steps, ~40 min on one thread; seed 980000 for fresh garments, the shipped mapping's codes
for the 24 prompts of experiments/surface_quality.py): generated trousers part at the crotch (0.66-0.67 m for
jeans, sweatpants, leggings and palazzo pants, where the shipped model joins them at 0.21-0.48 m; 1 of 9 garments
with legs joined below 0.6 m instead of 6; openings of their kind 15 of 24 instead of 13), and reconstructed
trousers and jumpsuits meet at 0.64-0.66 m (truth 0.67-0.68).  But sleeves and hoods come back tattered (split
sheets on dresses and jackets, more holes on tees and dresses), so it is not shipped: a longer, gentler schedule
comes first, then the cascade a new model needs (the mapping and its bank, the directions, every result).

``--steps 1200 --lr 7e-4`` (75 min on one thread) on 19 fresh garments (seed 980000, against the shipped model):
loops equal to the truth's 13 of 19 (11), boundary within 15 % 11 (8), normal consistency 0.952 (0.951), CD
5.7e-4 (5.8e-4), reconstructed crotches 4 cm from the truth's (28 cm); generated trousers joined below 0.6 m 1 of 9
(6).  But generated long sleeves and hoods, decoded from the prior's mixed codes, still come back with holes (a
hoodie lost its hood), so it is not shipped either: the fine stage needs to see mixed codes, or sleeves need their
own share of the mined queries.
"""
from __future__ import annotations

import argparse
import dataclasses
import io
import math
import os
import time
from pathlib import Path

import numpy as np
import torch

from wordrobe_lite.latent.checkpoint import DEFAULT_ASSET
from wordrobe_lite.latent.models import GridUDFDecoder, logits_to_udf
from wordrobe_lite.latent.space import LatentSpace
from wordrobe_lite.latent.train import TrainSet, _set_stage_mode, stage_forward, training_step

#: Mined queries per garment, the candidates they are chosen from, and the candidates' spread (network units).
MINED, POOL, SPREAD = 768, 4096, 0.03


def mined_queries(model, trainset, batch, idx, rng) -> dict:
    """``batch`` with `MINED` more queries per garment where the fine UDF is furthest from the exact one."""
    surf = trainset.group_sizes[0]
    cands = []
    for i in idx:
        q = trainset.arrays[int(i)]["fine_queries"][:surf]
        c = q[rng.integers(0, len(q), POOL)] + rng.normal(0.0, SPREAD, (POOL, 3))
        cands.append(np.clip(c, -1.0, 1.0).astype(np.float32))
    cands = np.stack(cands)
    with torch.no_grad():
        z = model.encode(batch["points"])
        pred = logits_to_udf(model.logits(z, torch.from_numpy(cands), "fine"), model.udf_clip).numpy()
    extra = {"queries": [], "udf": [], "grad": []}
    for j, i in enumerate(idx):
        u, g = trainset._exact_labels("fine", int(i), cands[j].astype(np.float64))
        top = np.argsort(-np.abs(u - pred[j]))[:MINED]
        for k, v in (("queries", cands[j][top]), ("udf", u[top]), ("grad", g[top])):
            extra[k].append(v)
    out = dict(batch)
    for k, v in extra.items():
        out[k] = torch.cat([batch[k], torch.from_numpy(np.stack(v))], 1)
    return out


def save(model, grid: int, path: Path) -> None:
    asset = torch.load(DEFAULT_ASSET, weights_only=False, map_location="cpu")
    asset["model"] = {k: v.to(torch.float16) if v.is_floating_point() else v for k, v in model.state_dict().items()}
    asset["config"] = dict(asset["config"], grid_res=[asset["config"]["grid_res"][0], int(grid)])
    buf = io.BytesIO()
    torch.save(asset, buf)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_bytes(buf.getvalue())
    os.replace(tmp, path)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", default="data/default32")
    ap.add_argument("--out", type=Path, default=Path("runs/fine_probe/model.pt"))
    ap.add_argument("--grid", type=int, default=128)
    ap.add_argument("--steps", type=int, default=700)
    ap.add_argument("--lr", type=float, default=1e-3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    space = LatentSpace.pretrained()
    model = space.model.float()
    cfg = dataclasses.replace(space.config, hard_negatives=512, mined_negatives=0)
    torch.manual_seed(args.seed)
    model.fine = GridUDFDecoder(cfg.latent_dim, args.grid, 8, zero_output=True, width=cfg.grid_width,
                                n_freqs=cfg.grid_freqs)
    trainset = TrainSet(args.data, cfg, stages=["fine"])
    _set_stage_mode(model, "fine")
    opt = torch.optim.AdamW(model.fine.parameters(), lr=args.lr, weight_decay=cfg.weight_decay)
    forward = stage_forward(model, "fine", "fine")
    rng = np.random.default_rng(args.seed)
    t0 = time.time()
    for step in range(args.steps):
        idx = rng.choice(len(trainset), cfg.batch_size, replace=False)
        batch = mined_queries(model, trainset, trainset.batch(idx, "fine", args.seed, step), idx, rng)
        for group in opt.param_groups:
            group["lr"] = args.lr * 0.5 * (1 + math.cos(math.pi * step / args.steps))
        loss = training_step(forward, opt, batch, cfg, "fine", "cpu", None)
        if step % 50 == 0:
            print(f"step {step} loss {float(loss[0]):.4f} ({time.time() - t0:.0f} s)", flush=True)
        if step and step % 250 == 0:
            save(model, args.grid, args.out)
    model.eval()
    save(model, args.grid, args.out)
    print(f"wrote {args.out} ({time.time() - t0:.0f} s)")


if __name__ == "__main__":
    main()
