"""``wordrobe train directions``: the latent attribute directions of ``wordrobe edit`` (notebook 03_text_to_garment).

Builds the bank of procedural garments (all 19 categories, the mapping's own training garments, plus their sleeve
and hood twins), encodes it with the latent model as the mapping's latents are (`wordrobe_lite.text.pairs.
garment_latents`), fits the eight edits (`wordrobe_lite.latent.directions.fit_directions`) and writes the asset
atomically with the latent model's identity (`wordrobe_lite.text.map_net.latent_identity`).  The shipped asset is
re-derived by ``bash experiments/train_directions.sh``.  `open_directions` is what ``wordrobe edit`` uses to open
directions checked against the latent model in use.
"""
from __future__ import annotations

import dataclasses
import time

import torch

from ..latent.directions import (
    DEFAULT_ASSET,
    DirectionsConfig,
    build_bank,
    fit_directions,
    load_directions,
)
from ..latent.space import LatentSpace
from ..text.map_net import latent_identity
from ..text.pairs import garment_latents
from .train import train_subparsers


def add_parser(subparsers) -> None:
    """Register ``wordrobe train directions``."""
    p = train_subparsers(subparsers).add_parser(
        "directions", help="fit the latent attribute directions of `wordrobe edit` (longer, looser, add a hood, ...)",
        description="Encode procedural garments of all 19 categories (and their sleeve/hood twins) with the latent "
                    "model, fit continuous directions (hem, ease) by regression on their design parameters and part "
                    "directions (sleeves, hood) from matched twins, calibrate the part and ease steps on decoded "
                    "garments, and write the directions with the latent model's identity to --out (atomically). "
                    "Deterministic per --seed.")
    p.add_argument("--latent", default="pretrained", help="latent model: a run folder of `wordrobe train latent`, "
                                                         "a model file, or 'pretrained' (the shipped one)")
    p.add_argument("--out", default=str(DEFAULT_ASSET), help="directions file (.npz) to write")
    p.add_argument("--per-category", type=int, default=DirectionsConfig.per_category,
                   help="bank garments per category")
    p.add_argument("--seed", type=int, default=0, help="seed of the bank garments (garment_seed(SEED, category, i))")
    p.add_argument("--threads", type=int, help="torch CPU threads")
    p.set_defaults(func=_train_directions)


def open_space(latent) -> LatentSpace:
    """The latent model ``latent`` names: None or 'pretrained' (the shipped one), a run folder or a model file."""
    return LatentSpace.pretrained() if latent in (None, "pretrained") else LatentSpace.load(latent)


def open_directions(space, path=None):
    """The directions at ``path`` (default: the shipped ones), refused unless fitted on ``space``."""
    return load_directions(path, latent_identity(space))


def _train_directions(args) -> int:
    if args.per_category < 2:
        raise ValueError(f"--per-category must be at least 2, got {args.per_category}")
    if args.threads:
        torch.set_num_threads(int(args.threads))
    config = dataclasses.replace(DirectionsConfig(), per_category=int(args.per_category), seed=int(args.seed),
                                 twins_per_pair=min(DirectionsConfig.twins_per_pair, int(args.per_category)))
    space = open_space(args.latent)
    t0 = time.time()
    bank = build_bank(space, garment_latents, config)
    dirs = fit_directions(bank, latent_identity(space), config, space=space)
    path = dirs.save(args.out)
    scales = ", ".join(f"{a}->{b} x{s:g}" for (a, b, _), s in zip(dirs.pairs, dirs.part_scale))
    ease = ", ".join(f"{g} {n} x{s:g}" for (g, n), s in zip(dirs.cont, dirs.cont_scale) if n != "hem_y")
    print(f"edit directions fitted on {len(bank['codes'])} garments in {time.time() - t0:.0f} s (part steps: "
          f"{scales}; ease steps: {ease}); wrote {path}")
    return 0
