"""``wordrobe train``: the training group (``train latent``: the garment latent space, notebook 01).

``train`` is a group so that other trainers can join it: `train_subparsers` returns its subcommand table
(created on first use), e.g. ``train_subparsers(subparsers).add_parser("mapping", ...)``.
"""
from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import torch

from ..config import CycleConfig, LatentConfig
from ..runs import CHECKPOINT
from ..latent.cycle import refine_encoder
from ..latent.train import train_latent
from . import group_subparsers


def train_subparsers(subparsers):
    """The ``wordrobe train`` group's subcommand table, creating the ``train`` command on first use."""
    return group_subparsers(subparsers, "train", "train the networks (latent space, ...)")


def add_parser(subparsers) -> None:
    """Register ``wordrobe train latent``."""
    sub = train_subparsers(subparsers)
    p = sub.add_parser(
        "latent", help="train the garment latent space (DGCNN encoder + coarse/fine UDF decoders)",
        description="Two-stage DrapeNet/WordRobe training on a dataset from `wordrobe data make`: stage 'coarse' "
                    "(encoder + coarse decoder), then stage 'fine' (residual fine decoder, stage 1 frozen). "
                    "Writes checkpoint.pt, metrics.jsonl and loss_curve.png into --out after every epoch. "
                    "Scale out with `torchrun --nproc_per_node N -m wordrobe_lite.cli train latent ...`.")
    p.add_argument("--data", required=True, help="dataset folder (index.json + garments)")
    p.add_argument("--out", required=True, help="run folder for checkpoint.pt, metrics.jsonl, loss_curve.png")
    p.add_argument("--preset", default="default", choices=LatentConfig.preset_names(),
                   help="LatentConfig preset: tiny (CI, seconds), default (laptop CPU), paper (GPU), ablation "
                        "(the shared budget of experiments/latent_ablation.py)")
    p.add_argument("--stage", default="both", choices=("both", "coarse", "fine"),
                   help="which stage(s) to train; 'fine' continues a run whose coarse stage is complete")
    p.add_argument("--resume", action="store_true", help="continue the interrupted run in --out exactly")
    p.add_argument("--seed", type=int, default=0, help="random seed (same seed, same weights)")
    p.add_argument("--epochs", type=int, nargs="+", metavar="N",
                   help="epochs: one value for both stages, or two values COARSE FINE")
    p.add_argument("--batch-size", type=int, help="garments per step (per process)")
    p.add_argument("--lr", type=float, help="AdamW learning rate")
    p.add_argument("--bf16", action="store_true", help="bfloat16 autocast (fp32 weights)")
    p.add_argument("--device", help="torch device (default: cuda when available, else cpu)")
    p.add_argument("--threads", type=int, help="torch CPU threads")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(func=_train_latent)

    c = sub.add_parser(
        "cycle", help="fine-tune a latent model's encoder to invert its decoders beyond the training garments",
        description="The cycle stage (wordrobe_lite.latent.cycle): codes are drawn beyond the training garments "
                    "(analogies z_i + z_j - z_k of training codes, parts moved between garments, or the training "
                    "codes' Gaussian up to temperature t_max), decoded to surface points, and the encoder (decoders "
                    "frozen) learns to map them to codes that decode the same UDF while every training garment keeps "
                    "fitting its exact UDF (with --twins, so do their part twins: the same garments with a hood, "
                    "sleeves or a waistband added or removed). Writes "
                    "checkpoint.pt, pairs.npz and model.pt into --out; an interrupted run continues with --resume.")
    c.add_argument("--model", required=True, help="a run folder of `wordrobe train latent` or a model file")
    c.add_argument("--data", required=True, help="the dataset the model was trained on")
    c.add_argument("--out", required=True, help="folder for checkpoint.pt, pairs.npz and model.pt")
    c.add_argument("--preset", default="default", choices=CycleConfig.preset_names(), help="CycleConfig preset")
    c.add_argument("--steps", type=int, help="fine-tuning steps (default: the preset's)")
    c.add_argument("--sampling", choices=("gaussian", "analogy", "parts", "mixed"),
                   help="how the synthetic codes are drawn (default: the preset's; see CycleConfig)")
    c.add_argument("--part-delta", choices=("pair", "category"),
                   help="with --sampling parts: move two garments' difference or two categories' mean difference")
    c.add_argument("--head", type=int, metavar="WIDTH",
                   help="give the encoder a residual MLP head of this width first (0: none; default: the preset's)")
    c.add_argument("--twins", action="store_true",
                   help="add each training garment's part twin (a hood, sleeves or a waistband added or removed; "
                        "built into --out/twins) to the training garments")
    c.add_argument("--contrast", type=float, metavar="SHARE",
                   help="with --twins: the share of a paired garment's queries drawn where its twin differs "
                        "(default: the preset's)")
    c.add_argument("--resume", action="store_true", help="continue the interrupted run in --out")
    c.add_argument("--seed", type=int, default=0, help="random seed (same seed, same encoder)")
    c.add_argument("--threads", type=int, help="torch CPU threads")
    c.add_argument("--no-progress", action="store_true", help="no progress bars")
    c.set_defaults(func=_train_cycle)


def _train_cycle(args) -> int:
    config = CycleConfig.preset(args.preset)
    if args.steps is not None:
        config = dataclasses.replace(config, steps=args.steps)
    if args.sampling is not None:
        config = dataclasses.replace(config, sampling=args.sampling)
    if args.part_delta is not None:
        config = dataclasses.replace(config, part_delta=args.part_delta)
    if args.head is not None:
        config = dataclasses.replace(config, head=args.head)
    if args.twins:
        config = dataclasses.replace(config, twins=True)
    if args.contrast is not None:
        config = dataclasses.replace(config, contrast=args.contrast)
    if args.threads:
        torch.set_num_threads(args.threads)
    if (Path(args.out) / CHECKPOINT).is_file() and not args.resume:
        raise ValueError(f"{args.out} already holds a cycle run; pass --resume to continue it, or another --out")
    path = refine_encoder(args.model, args.data, args.out, config, seed=args.seed, resume=True,
                          progress=not args.no_progress)
    print(f"encoder refined: {path} (load it with LatentSpace.load, or pass it as the model of any command)")
    return 0


def _train_latent(args) -> int:
    config = LatentConfig.preset(args.preset)
    changes = {}
    if args.epochs is not None:
        if len(args.epochs) > 2 or min(args.epochs) < 0:
            raise ValueError(f"--epochs takes one or two non-negative numbers (COARSE [FINE]), got {args.epochs}")
        changes.update(epochs_coarse=args.epochs[0], epochs_fine=args.epochs[-1])
    if args.batch_size is not None:
        changes["batch_size"] = args.batch_size
    if args.lr is not None:
        if args.lr <= 0:
            raise ValueError(f"--lr must be positive, got {args.lr}")
        changes["lr"] = args.lr
    if args.bf16:
        changes["bf16"] = True
    config = dataclasses.replace(config, **changes)
    if args.threads:
        torch.set_num_threads(args.threads)
    train_latent(args.data, args.out, config, stage=args.stage, resume=args.resume, seed=args.seed,
                 progress=not args.no_progress, device=args.device)
    if int(os.environ.get("RANK", 0)) == 0:
        print(f"latent space trained: {args.out}/{CHECKPOINT}")
    return 0
