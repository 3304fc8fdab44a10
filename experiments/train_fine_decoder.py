"""A candidate last stage for the latent model: its fine decoder D_fine trained again on a finer feature grid, with
queries mined where it errs.  Measured and not shipped (results/latent_diagnosis.md, "What did not help").

    python experiments/train_fine_decoder.py --model pretrained --data data/default32 --out runs/fine128 \
        [--grid 128] [--steps 1200] [--lr 7e-4] [--threads 1] [--resume]

Why: the shipped model's UDF is blurred between surfaces a few centimetres apart.  On the centre line between
the legs of fresh procedural trousers the truth is 2-3 cm from the nearest surface and the shipped model says
0.3-0.6 cm, so MeshUDF meshes a membrane there.  Fine-tuning its 64^3 fine decoder on mined queries moved those
values by a few millimetres only.

What: WordRobe's split is kept (the fine stage trains D_fine alone, encoder and D_coarse frozen), so the encoder's
codes stay the model's.  D_fine is rebuilt with a ``--grid``^3 feature grid (`latent.models.GridUDFDecoder`, zero
output at the start) and trained on the training garments' stored fine queries, the hard negatives of the training
recipe, and *error-mined* queries: of 4096 candidates per garment (surface samples moved by N(0, 3 cm)), the 768
where the exact UDF and the prediction differ most (online hard-example mining, Shrivastava et al., CVPR 2016).
AdamW with cosine decay, batch 4.  Writes ``OUT/model.pt`` (fp16, a model file `LatentSpace.load` reads) at the
end, and ``OUT/checkpoint.pt`` (fp32 weights, optimiser, step, random state; atomic) every ``--checkpoint-every``
steps, from which ``--resume`` continues exactly.  1200 steps at lr 7e-4 take about 75 min on one thread.  A
model from it needs the rest re-derived before it is used: `experiments/train_mapping.sh` (the prior's bank is
fitted through the decoder), `experiments/train_directions.sh`, then every result.

What it measured with all of that re-derived (1200 steps, lr 7e-4): the legs part (generated trousers joined below
0.6 m on 1 of 9 garments instead of 6, reconstructed crotches 0-8 cm below the truth's instead of 7-16; real
held-out garments of the right kind 29 of 29 instead of 27), but thin parts tear: a fresh sleeveless dress loses a
strap, generated long sleeves and straps tear, hems are more ragged (boundary within 15 % of the truth's on 9 of 19
fresh garments instead of 12), and the hooded sleeveless jackets' fits grow sleeves.  700 steps at lr 1e-3 tore
more.  A 128^3 grid makes each code-fitting step 3x dearer; `GridUDFDecoder.local_features` brings it back.
"""
from __future__ import annotations

import argparse
import dataclasses
import io
import math
import time
from pathlib import Path

import numpy as np
import torch

from wordrobe_lite.fileio import atomic_write_bytes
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


def save(model, grid: int, template: Path, path: Path) -> None:
    """``model`` as an fp16 model file like ``template`` (the model it started from), its config's fine grid set."""
    asset = torch.load(template, weights_only=False, map_location="cpu")
    asset["model"] = {k: v.to(torch.float16) if v.is_floating_point() else v for k, v in model.state_dict().items()}
    asset["config"] = dict(asset["config"], grid_res=[asset["config"]["grid_res"][0], int(grid)])
    buf = io.BytesIO()
    torch.save(asset, buf)
    atomic_write_bytes(path, buf.getvalue())


def save_checkpoint(path: Path, model, opt, step: int, rng, args) -> None:
    """What ``--resume`` needs to continue exactly: D_fine's fp32 weights, the optimiser, the next step, the state of
    the mining's random generator, and the arguments (a resumed run must use the same)."""
    buf = io.BytesIO()
    torch.save({"fine": model.fine.state_dict(), "opt": opt.state_dict(), "step": int(step),
                "rng": rng.bit_generator.state, "args": _run_args(args)}, buf)
    atomic_write_bytes(path, buf.getvalue())


def _run_args(args) -> dict:
    return {k: (str(v) if isinstance(v, Path) else v) for k, v in vars(args).items() if k not in ("threads", "resume", "checkpoint_every")}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--model", default="pretrained", help="the model to start from (a model file, or 'pretrained': the shipped one)")
    ap.add_argument("--data", default="data/default32")
    ap.add_argument("--out", type=Path, default=Path("runs/fine128"), help="run folder (model.pt, checkpoint.pt)")
    ap.add_argument("--grid", type=int, default=128)
    ap.add_argument("--steps", type=int, default=1200)
    ap.add_argument("--lr", type=float, default=7e-4)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--resume", action="store_true", help="continue from OUT/checkpoint.pt")
    ap.add_argument("--checkpoint-every", type=int, default=100, help="steps between checkpoints")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    template = DEFAULT_ASSET if args.model == "pretrained" else Path(args.model)
    if not template.is_file():
        raise SystemExit(f"error: no model file {template}; give --model a model.pt (or 'pretrained')")
    space = LatentSpace.pretrained() if args.model == "pretrained" else LatentSpace.load(template)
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
    ckpt, start = args.out / "checkpoint.pt", 0
    if args.resume:
        if not ckpt.is_file():
            raise SystemExit(f"error: nothing to resume: {ckpt} does not exist; run without --resume")
        state = torch.load(ckpt, weights_only=False, map_location="cpu")
        if state["args"] != _run_args(args):
            raise SystemExit(f"error: {ckpt} was written with other arguments ({state['args']}); resume with those")
        model.fine.load_state_dict(state["fine"])
        opt.load_state_dict(state["opt"])
        rng.bit_generator.state = state["rng"]
        start = int(state["step"])
    t0 = time.time()
    for step in range(start, args.steps):
        idx = rng.choice(len(trainset), cfg.batch_size, replace=False)
        batch = mined_queries(model, trainset, trainset.batch(idx, "fine", args.seed, step), idx, rng)
        for group in opt.param_groups:
            group["lr"] = args.lr * 0.5 * (1 + math.cos(math.pi * step / args.steps))
        loss = training_step(forward, opt, batch, cfg, "fine", "cpu", None)
        if step % 50 == 0:
            print(f"step {step} loss {float(loss[0]):.4f} ({time.time() - t0:.0f} s)", flush=True)
        if (step + 1) % args.checkpoint_every == 0 and step + 1 < args.steps:
            save_checkpoint(ckpt, model, opt, step + 1, rng, args)
    model.eval()
    save(model, args.grid, template, args.out / "model.pt")
    save_checkpoint(ckpt, model, opt, args.steps, rng, args)
    print(f"wrote {args.out / 'model.pt'} ({time.time() - t0:.0f} s)")


if __name__ == "__main__":
    main()
