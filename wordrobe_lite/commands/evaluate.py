"""``wordrobe evaluate``: the evaluation group (``evaluate latent``: WordRobe Tables 1 and 4, notebook 01).

Like ``train``, a group that other evaluations can join (`evaluate_subparsers`).
"""
from __future__ import annotations

from pathlib import Path

import torch

from ..latent.evaluate import evaluate_latent, write_result
from . import group_subparsers


def evaluate_subparsers(subparsers):
    """The ``wordrobe evaluate`` group's subcommand table, creating the ``evaluate`` command on first use."""
    return group_subparsers(subparsers, "evaluate", "evaluate trained networks (latent space, ...)")


def add_parser(subparsers) -> None:
    """Register ``wordrobe evaluate latent``."""
    e = evaluate_subparsers(subparsers).add_parser(
        "latent", help="reconstruction (CD, P2S) and interpolation (delta area/volume) numbers of a latent space",
        description="Encode and decode the test garments of a dataset split and report the chamfer distance "
                    "and point-to-surface distance (network units) per category and overall, and the "
                    "delta area / delta volume of decoded garments at random alpha between random pairs "
                    "(WordRobe Tables 1 and 4).")
    e.add_argument("model", metavar="RUN", help="run folder of `wordrobe train latent`, its checkpoint.pt, a model "
                                                "file, or 'pretrained' (the shipped model)")
    e.add_argument("--data", required=True, help="dataset folder (index.json + garments)")
    e.add_argument("--split", default="unseen", choices=("unseen", "seen", "all"),
                   help="unseen-category garments, held-out seen-category garments, or both")
    e.add_argument("--json", default=None, metavar="OUT.json", help="write the full result as JSON here")
    e.add_argument("--resolution", type=int, default=128, help="meshing grid cells along the cube side")
    e.add_argument("--pairs", type=int, default=8, help="random garment pairs for delta area/volume")
    e.add_argument("--per-category", type=int, default=None, help="at most this many garments per category")
    e.add_argument("--samples", type=int, default=20_000, help="surface points per mesh for CD/P2S")
    e.add_argument("--level", choices=("coarse", "fine"), default=None, help="decoder (default: fine when trained)")
    e.add_argument("--seed", type=int, default=0, help="seed (point sampling, pairs, alpha)")
    e.add_argument("--method", choices=("mesh", "points"), default="mesh",
                   help="mesh: MeshUDF meshes (the paper's protocol); points: NDF-style projected points "
                        "(seconds per garment, CD/P2S only)")
    e.add_argument("--bf16", action="store_true", help="decode under bfloat16 autocast (faster; recorded in the JSON)")
    e.add_argument("--refine", type=int, default=0, metavar="STEPS",
                   help="fit each garment's code by this many gradient steps through the frozen decoders "
                        "(LatentSpace.fit, with its surface check: the encoder's code is kept where the fitted one decodes "
                        "farther from the garment) before decoding; 0 = the encoder alone (the paper's protocol)")
    e.add_argument("--threads", type=int, help="torch CPU threads")
    e.add_argument("--no-progress", action="store_true", help="no progress bar")
    e.set_defaults(func=_evaluate_latent)


def _evaluate_latent(args) -> int:
    if args.threads:
        torch.set_num_threads(args.threads)
    if args.json is not None and Path(args.json).suffix.lower() != ".json":
        raise ValueError(f"--json must name a .json file, got {args.json}")
    res = evaluate_latent(args.model, args.data, split=args.split, resolution=args.resolution, n_pairs=args.pairs,
                          seed=args.seed, per_category=args.per_category, n_samples=args.samples,
                          level=args.level, progress=not args.no_progress, method=args.method, bf16=args.bf16,
                          refine=args.refine)

    def fmt(v, scale=1.0):
        return "   n/a" if v is None else f"{v * scale:8.3f}"

    print(f"{'category':26s} {'n':>3s} {'CDx1e4':>8s} {'P2Sx1e2':>8s}")
    for cat, r in res["per_category"].items():
        print(f"{cat:26s} {r['n']:3d} {fmt(r['cd'], 1e4)} {fmt(r['p2s'], 1e2)}")
    o, it = res["overall"], res["interpolation"]
    print(f"{'overall':26s} {o['n']:3d} {fmt(o['cd'], 1e4)} {fmt(o['p2s'], 1e2)}"
          + (f"  ({o['n_empty']} empty decodes left out)" if o["n_empty"] else ""))
    mg = res.get("mean_garment") or {}
    if mg.get("cd") is not None:
        print(f"{'mean garment (baseline)':26s} {o['n']:3d} {fmt(mg['cd'], 1e4)} {fmt(mg['p2s'], 1e2)}")
    print(f"interpolation ({it['n_pairs']} pairs): delta area {fmt(it['delta_area'], 100)} %, "
          f"delta volume {fmt(it['delta_vol'], 100)} %")
    if args.json is not None:
        print(f"wrote {write_result(res, args.json)}")
    return 0
