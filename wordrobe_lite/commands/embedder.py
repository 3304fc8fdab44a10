"""``wordrobe train embedder`` and ``wordrobe evaluate embedder``: the embedded CLIP-like embedder (notebook 03).

They join the ``train`` and ``evaluate`` groups (`train.train_subparsers`, `evaluate.evaluate_subparsers`).
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import shlex
import sys
from pathlib import Path

import torch

from ..config import EmbedderConfig
from ..paths import cache_dir
from ..text.embedders.lit import build_pool, data_settings, read_checkpoint, train_embedder
from ..text.embedders.minilm_lit import MiniLMLiT
from ..text.embedders.retrieval import evaluate_embedder, results_markdown, write_results
from .evaluate import evaluate_subparsers
from .train import train_subparsers


def add_parser(subparsers) -> None:
    """Register ``wordrobe train embedder`` and ``wordrobe evaluate embedder``."""
    p = train_subparsers(subparsers).add_parser(
        "embedder", help="train the image tower of the embedded embedder (LiT against a locked MiniLM text tower)",
        description="Render procedural garments (textured photos and sketches, random views and texture prompts), "
                    "caption them, and train a small CNN image tower with a symmetric InfoNCE loss against the "
                    "locked all-MiniLM-L6-v2 text tower (LiT). Writes checkpoint.pt, metrics.jsonl and "
                    "loss_curve.png into --out every few steps; the rendered data is cached in --data.")
    p.add_argument("--out", required=True, help="run folder for checkpoint.pt, metrics.jsonl, loss_curve.png")
    p.add_argument("--preset", default="default", choices=EmbedderConfig.preset_names(),
                   help="EmbedderConfig preset: tiny (CI, seconds), default (the shipped weights, ~20 min on "
                        "2 cores), paper (GPU)")
    p.add_argument("--seed", type=int, default=0, help="random seed (same seed, same data and weights)")
    p.add_argument("--resume", action="store_true", help="continue the interrupted run in --out exactly")
    p.add_argument("--data", default=None, help="folder caching the rendered training/evaluation data "
                                                "(default: OUT/data)")
    p.add_argument("--steps", type=int, help="training steps (default: the preset's)")
    p.add_argument("--threads", type=int, help="torch CPU threads")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(func=_train_embedder)

    e = evaluate_subparsers(subparsers).add_parser(
        "embedder", help="text<->image retrieval (R@1, R@5) and the modality gap of an embedder",
        description="Embed the held-out evaluation renders (garments never seen in training, fresh views and "
                    "texture prompts) and their captions, photos and sketches separately, and report text->image "
                    "and image->text recall at 1 and 5 with chance level, category top-1 and the modality gap, "
                    "with raw and with modality-centred embeddings.")
    e.add_argument("model", metavar="RUN", help="run folder of `wordrobe train embedder`, a model file, or "
                                                "'pretrained' (the shipped weights)")
    e.add_argument("--data", default=None, help="folder caching the evaluation renders (default: RUN/data for a "
                                                "run, else $WORDROBE_CACHE/embedder_data/...)")
    e.add_argument("--json", default=None, metavar="OUT.json", help="write the result as JSON here")
    e.add_argument("--md", default=None, metavar="OUT.md", help="write a markdown report here")
    e.add_argument("--threads", type=int, help="torch CPU threads")
    e.add_argument("--no-progress", action="store_true", help="no progress bar")
    e.set_defaults(func=_evaluate_embedder)


def _threads(n) -> None:
    if n:
        torch.set_num_threads(int(n))


def _train_embedder(args) -> int:
    config = EmbedderConfig.preset(args.preset)
    if args.steps is not None:
        config = dataclasses.replace(config, steps=args.steps)
    _threads(args.threads)
    path = train_embedder(args.out, config, seed=args.seed, resume=args.resume, progress=not args.no_progress,
                          data_dir=args.data)
    ckpt = read_checkpoint(path)
    last = ckpt["history"][-1] if ckpt["history"] else {}
    print(f"embedder trained: {path} ({ckpt['step']} steps, {ckpt['train_s'] / 60:.1f} min of training steps in all, "
          f"{ckpt['data_s'] / 60:.1f} min of rendering and captioning; final loss {last.get('loss', float('nan')):.3f})")
    return 0


def _evaluate_embedder(args) -> int:
    _threads(args.threads)
    for flag, suffix in ((args.json, ".json"), (args.md, ".md")):
        if flag is not None and Path(flag).suffix.lower() != suffix:
            raise ValueError(f"--{suffix[1:]} must name a {suffix} file, got {flag}")
    emb = MiniLMLiT.load(args.model)
    config, seed = emb.config, int(emb.seed or 0)
    data = args.data
    if data is None:
        if Path(args.model).is_dir():
            data = Path(args.model) / "data"
        else:
            key = hashlib.sha256(json.dumps(data_settings(config, seed), sort_keys=True).encode()).hexdigest()[:10]
            data = cache_dir("embedder_data", key)
    pool = build_pool(data, config, seed, "eval", progress=not args.no_progress)
    res = evaluate_embedder(emb, pool)
    command = "wordrobe " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv[1:] else None
    write_results(res, args.json, args.md, title="Embedder retrieval (held-out garments)", command=command)
    print(results_markdown(res, title="Embedder retrieval (held-out garments)"))
    return 0
