"""``wordrobe train latent`` and the latent-space tools ``reconstruct``, ``sample`` and ``interpolate``.

``train`` is a group so that other trainers can join it: `train_subparsers` returns its subcommand table
(created on first use), e.g. ``train_subparsers(subparsers).add_parser("mapping", ...)``.
"""
from __future__ import annotations


def _group_subparsers(subparsers, name: str, help: str):
    """The subcommand table of the ``wordrobe NAME`` group, creating the ``NAME`` command on first use."""
    parser = subparsers.choices.get(name)
    if parser is None:
        parser = subparsers.add_parser(name, help=help)
        parser.set_defaults(**{f"_{name}_sub": parser.add_subparsers(dest=f"{name}_command", metavar="MODEL",
                                                                     required=True)})
    return parser.get_default(f"_{name}_sub")


def train_subparsers(subparsers):
    """The ``wordrobe train`` group's subcommand table, creating the ``train`` command on first use."""
    return _group_subparsers(subparsers, "train", "train the networks (latent space, ...)")


def evaluate_subparsers(subparsers):
    """The ``wordrobe evaluate`` group's subcommand table, creating the ``evaluate`` command on first use."""
    return _group_subparsers(subparsers, "evaluate", "evaluate trained networks (latent space, ...)")


def add_parser(subparsers) -> None:
    """Register ``wordrobe train latent``, ``evaluate latent``, ``reconstruct``, ``sample``, ``interpolate``."""
    sub = train_subparsers(subparsers)
    p = sub.add_parser(
        "latent", help="train the garment latent space (DGCNN encoder + coarse/fine UDF decoders)",
        description="Two-stage DrapeNet/WordRobe training on a dataset from `wordrobe data make`: stage 'coarse' "
                    "(encoder + coarse decoder), then stage 'fine' (residual fine decoder, stage 1 frozen). "
                    "Writes checkpoint.pt, metrics.jsonl and loss_curve.png into --out after every epoch. "
                    "Scale out with `torchrun --nproc_per_node N -m wordrobe_lite.cli train latent ...`.")
    p.add_argument("--data", required=True, help="dataset folder (index.json + garments)")
    p.add_argument("--out", required=True, help="run folder for checkpoint.pt, metrics.jsonl, loss_curve.png")
    p.add_argument("--preset", default="default", choices=("tiny", "default", "paper"),
                   help="LatentConfig preset: tiny (CI, seconds), default (laptop CPU), paper (GPU)")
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
    e.add_argument("--resolution", type=int, default=96, help="meshing grid cells along the cube side")
    e.add_argument("--pairs", type=int, default=8, help="random garment pairs for delta area/volume")
    e.add_argument("--per-category", type=int, default=None, help="at most this many garments per category")
    e.add_argument("--samples", type=int, default=20_000, help="surface points per mesh for CD/P2S")
    e.add_argument("--level", choices=("coarse", "fine"), default=None, help="decoder (default: fine when trained)")
    e.add_argument("--seed", type=int, default=0, help="seed (point sampling, pairs, alpha)")
    e.add_argument("--method", choices=("mesh", "points"), default="mesh",
                   help="mesh: MeshUDF meshes (the paper's protocol); points: NDF-style projected points "
                        "(seconds per garment, CD/P2S only)")
    e.add_argument("--bf16", action="store_true", help="decode under bfloat16 autocast (faster; recorded in the JSON)")
    e.add_argument("--threads", type=int, help="torch CPU threads")
    e.add_argument("--no-progress", action="store_true", help="no progress bar")
    e.set_defaults(func=_evaluate_latent)

    frames = ("auto", "canonical", "korosteleva", "makehuman", "smpl")

    def common(q, out_help):
        q.add_argument("--model", default=None,
                       help="run folder of `wordrobe train latent`, its checkpoint.pt or a model file "
                            "(default: the shipped pretrained model)")
        q.add_argument("--out", required=True, help=out_help)
        q.add_argument("--resolution", type=int, default=128, help="meshing grid cells along the cube side")
        q.add_argument("--level", choices=("coarse", "fine"), default=None,
                       help="decoder (default: fine when trained)")
        q.add_argument("--seed", type=int, default=0, help="seed (point sampling / latent sampling)")
        q.add_argument("--bf16", action="store_true",
                       help="decode under bfloat16 autocast (about 2.5x faster on CPUs with bf16 matmul)")
        q.add_argument("--no-preview", action="store_true", help="do not render the preview PNG")

    def mesh_options(q):
        q.add_argument("--frame", choices=frames, default="auto", help="source frame preset of the input meshes")
        q.add_argument("--units", choices=("auto", "m", "dm", "cm"), default="auto", help="source units")
        q.add_argument("--category", default=None, help="garment category (default: guessed from the name)")

    r = subparsers.add_parser("reconstruct", help="encode a garment mesh and decode it with the latent space",
                              description="Align a garment mesh to the canonical frame, encode it and decode "
                                          "the latent into an open mesh (MeshUDF), written as OBJ in the input's own frame "
                                          "and units (so it overlays the input), plus OUT.png (input | "
                                          "reconstruction).")
    r.add_argument("mesh", help="garment mesh file (OBJ/PLY/GLB/OFF/STL) or Korosteleva sample folder")
    common(r, "OBJ file to write")
    mesh_options(r)
    r.set_defaults(func=_reconstruct)

    s = subparsers.add_parser("sample", help="decode new garments sampled from the latent space",
                              description="Sample latents from the Gaussian of the training garments' latents "
                                          "and decode each into DIR/sample_XXX.obj (canonical metres), plus DIR/latents.npz "
                                          "and DIR/preview.png.")
    s.add_argument("--n", type=int, default=4, help="how many garments")
    s.add_argument("--temperature", type=float, default=1.0, help="spread of the sampling (1 = the data's)")
    common(s, "folder to write the OBJ files into")
    s.set_defaults(func=_sample)

    i = subparsers.add_parser("interpolate", help="decode garments along the line between two garments' latents",
                              description="Encode two garment meshes and decode K latents on the straight line "
                                          "between them into DIR/step_XXX.obj (canonical metres), plus DIR/latents.npz and "
                                          "DIR/preview.png.")
    i.add_argument("a", help="first garment mesh")
    i.add_argument("b", help="second garment mesh")
    i.add_argument("--steps", type=int, default=5, help="number of garments, both ends included")
    common(i, "folder to write the OBJ files into")
    mesh_options(i)
    i.set_defaults(func=_interpolate)


def _train_latent(args) -> int:
    import dataclasses

    from ..config import LatentConfig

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
        import torch

        torch.set_num_threads(args.threads)
    from ..latent.train import CHECKPOINT, train_latent

    train_latent(args.data, args.out, config, stage=args.stage, resume=args.resume, seed=args.seed,
                 progress=not args.no_progress, device=args.device)
    import os

    if int(os.environ.get("RANK", 0)) == 0:
        print(f"latent space trained: {args.out}/{CHECKPOINT}")
    return 0


def _evaluate_latent(args) -> int:
    from pathlib import Path

    if args.threads:
        import torch

        torch.set_num_threads(args.threads)
    from ..latent.evaluate import evaluate_latent, write_result

    if args.json is not None and Path(args.json).suffix.lower() != ".json":
        raise ValueError(f"--json must name a .json file, got {args.json}")
    res = evaluate_latent(args.model, args.data, split=args.split, resolution=args.resolution, n_pairs=args.pairs,
                          seed=args.seed, per_category=args.per_category, n_samples=args.samples,
                          level=args.level, progress=not args.no_progress, method=args.method, bf16=args.bf16)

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


def _space(args):
    from ..latent.space import LatentSpace

    space = LatentSpace.pretrained() if args.model is None else LatentSpace.load(args.model)
    space.bf16 = bool(getattr(args, "bf16", False))
    return space


def _load_mesh(path, args, with_report: bool = False):
    from ..garments.io import prepare_mesh

    mesh, _, report = prepare_mesh(path, frame=args.frame, units=args.units, category=args.category)
    return (mesh, report) if with_report else mesh


def _decode(space, z, path, args):
    mesh = space.decode(z, resolution=args.resolution, level=args.level)
    if len(mesh.faces) == 0:
        raise ValueError(f"the decoded surface for {path} is empty (the UDF never gets close to 0): the model in "
                         f"{args.model or 'pretrained'} is undertrained; train longer or try another --resolution")
    return mesh


def _write_decoded(space, z, path, args):
    """Decode ``z`` and write it as OBJ in canonical metres; returns the mesh."""
    from ..fileio import write_obj

    mesh = _decode(space, z, path, args)
    write_obj(path, mesh, header=f"wordrobe_lite decoded garment, canonical metres (model {args.model or 'pretrained'})")
    print(f"wrote {path} ({len(mesh.faces)} faces)")
    return mesh


def _preview(items, path, args) -> None:
    """A labelled front/side picture of ``(label, mesh in canonical metres)`` items (skipped by --no-preview)."""
    if args.no_preview:
        return
    from ..viz.render import gallery

    print(f"wrote {gallery(items, path, size=192, ncols=min(len(items), 6))}")


def _write_latents(folder, z) -> None:
    import numpy as np

    from ..fileio import write_npz

    write_npz(folder / "latents.npz", {"latents": np.asarray(z, dtype=np.float32)})


def _reconstruct(args) -> int:
    from pathlib import Path

    out = Path(args.out)
    if out.suffix.lower() != ".obj":
        raise ValueError(f"--out must name an .obj file, got {out}")
    space = _space(args)
    mesh, report = _load_mesh(args.mesh, args, with_report=True)
    rec = _decode(space, space.encode(mesh, seed=args.seed), out, args)
    from ..fileio import write_obj
    from ..garments.io import from_canonical

    # written in the input's own frame and units, so that it overlays the input mesh
    back = rec.copy()
    back.vertices = from_canonical(rec.vertices, report)
    write_obj(out, back, header=f"wordrobe_lite reconstruction of {Path(args.mesh).name} in its own frame "
                                f"({report['frame']}, {report['units']}; model {args.model or 'pretrained'})")
    print(f"wrote {out} ({len(rec.faces)} faces, frame {report['frame']}, units {report['units']})")
    _preview([("input", mesh), ("reconstruction", rec)], out.with_suffix(".png"), args)
    return 0


def _sample(args) -> int:
    from pathlib import Path

    space = _space(args)
    zs = space.sample(args.n, seed=args.seed, temperature=args.temperature)
    out = Path(args.out)
    items = [(f"sample {j}", _write_decoded(space, z, out / f"sample_{j:03d}.obj", args)) for j, z in enumerate(zs)]
    _write_latents(out, zs)
    _preview(items, out / "preview.png", args)
    return 0


def _interpolate(args) -> int:
    from pathlib import Path

    space = _space(args)
    za = space.encode(_load_mesh(args.a, args), seed=args.seed)
    zb = space.encode(_load_mesh(args.b, args), seed=args.seed)
    zs = space.interpolate(za, zb, args.steps)
    out = Path(args.out)
    items = [(f"alpha {j / (len(zs) - 1):.2f}", _write_decoded(space, z, out / f"step_{j:03d}.obj", args))
             for j, z in enumerate(zs)]
    _write_latents(out, zs)
    _preview(items, out / "preview.png", args)
    return 0
