"""``wordrobe train mapping``, ``wordrobe text2garment``, ``wordrobe image2garment`` and ``wordrobe edit``
(notebook 03_text_to_garment).

``train mapping`` joins the ``train`` group (`train.train_subparsers`).  The two generation commands check their
input (prompt, image, output folder) before any model is loaded, load the mapping before the embedder (so that a
missing or mismatched mapping fails in a second, not after the text tower has loaded), and write their folder all
at once (`wordrobe_lite.text.garment.write_outputs`).
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import torch

from .. import __version__, fileio
from ..config import (
    FRAME_PRESETS,
    MAPPING_LOSSES,
    MAPPING_SUPERVISIONS,
    POSE_MODES,
    MappingConfig,
)
from ..garments.io import prepare_mesh
from ..latent.directions import parse_edit, phrase_list
from ..latent.fit import FIT_STEPS, fit_code
from ..meshing.cleanup import finish_garment
from ..prompts import check_prompt
from ..text.edit import check_settings, edit_latent, garment_embedding
from ..text.embedders.images import load_image
from ..text.garment import (
    Text2Garment,
    check_out,
    read_latent,
    shaded_view,
    write_outputs,
)
from ..text.map_net import latent_identity
from ..text.map_train import open_models, pairs_for_mapping, read_checkpoint, train_from_models
from ..text.mapping import export_asset, load_mapping
from ..data.dataset import open_dataset
from ..text.pairs import dataset_garments, procedural_garments
from ..text.prior import BANK_FIT_STEPS, BANK_PER_CATEGORY, fitted_bank
from .directions import open_directions, open_space
from .train import train_subparsers

EMBEDDERS = ("minilm-lit", "clip")


def add_generation_arguments(p) -> None:
    """The options every command that makes a garment from the shipped models shares (text2garment, image2garment,
    edit, compose): the output folder, the meshing resolution and which models to load."""
    p.add_argument("--out", required=True, help="output folder (written all at once)")
    p.add_argument("--resolution", type=int, default=128, help="meshing grid cells along the cube side")
    p.add_argument("--mapping", default=None, help="mapping model file or run folder of `wordrobe train mapping` "
                                                  "(default: the shipped wordrobe_lite/assets/mapping_default.pt)")
    p.add_argument("--embedder", default=None, choices=EMBEDDERS,
                   help="embedder backend (default: the one the mapping was trained with)")
    p.add_argument("--embedder-weights", default=None, help="weights of the embedder (default: the shipped ones)")
    p.add_argument("--latent", default=None, help="latent model (default: the one the mapping was trained "
                                                 "against; 'pretrained' is the shipped one)")
    p.add_argument("--overwrite", action="store_true", help="replace a non-empty --out folder")
    p.add_argument("--threads", type=int, help="torch CPU threads")


def add_parser(subparsers) -> None:
    """Register ``wordrobe train mapping``, ``wordrobe text2garment``, ``wordrobe image2garment`` and ``wordrobe edit``."""
    p = train_subparsers(subparsers).add_parser(
        "mapping", help="train MLP_map: embedding -> garment latent (weakly supervised, WordRobe §3.2)",
        description="Render garments of all 19 categories from random views, textured from the template prompt "
                    "'a garment made of {MATERIAL}, with {COLOR} colors', embed the renders (no text) and train "
                    "MLP_map from those image embeddings to the garments' latents (held-out garments give the "
                    "MSE test). Renders and embeddings are cached in --pairs; checkpoint.pt, metrics.jsonl and "
                    "loss_curve.png go to --out every few steps.")
    p.add_argument("--latent", default="pretrained", help="latent model: a run folder of `wordrobe train latent`, "
                                                         "a model file, or 'pretrained' (the shipped one)")
    p.add_argument("--data", default=None, help="dataset folder of `wordrobe data make` whose garments to use "
                                               "(default: procedural garments generated from --seed)")
    p.add_argument("--out", required=True, help="run folder for checkpoint.pt, metrics.jsonl, loss_curve.png")
    p.add_argument("--embedder", default="minilm-lit", choices=EMBEDDERS, help="embedder backend")
    p.add_argument("--embedder-weights", default=None,
                   help="minilm-lit: model file or run folder (default: the shipped weights); clip: model folder")
    p.add_argument("--loss", default=None, choices=MAPPING_LOSSES, help="training loss (default: the preset's, l1)")
    p.add_argument("--supervision", default=None, choices=MAPPING_SUPERVISIONS,
                   help="weak: render embeddings (the paper); text: caption embeddings; mixed: both "
                        "(default: the preset's, weak)")
    p.add_argument("--preset", default="default", choices=MappingConfig.preset_names(),
                   help="MappingConfig preset: tiny (CI, seconds), default (the shipped mapping), paper (GPU)")
    p.add_argument("--seed", type=int, default=0, help="random seed (garments, views, textures, batches, weights)")
    p.add_argument("--texture", default=None, choices=("procedural", "controlnet"),
                   help="texture generator of the renders (default: the preset's, procedural; controlnet needs "
                        "local Stable Diffusion + depth ControlNet weights and minutes per render on a CPU)")
    p.add_argument("--steps", type=int, help="training steps (default: the preset's)")
    p.add_argument("--resume", action="store_true", help="continue the interrupted run in --out exactly")
    p.add_argument("--pairs", default=None, help="folder caching the renders and embeddings "
                                                "(default: $WORDROBE_CACHE/mapping_pairs/<settings>)")
    p.add_argument("--bank-fit-steps", type=int, default=BANK_FIT_STEPS, metavar="STEPS",
                   help="fitting steps of each code of the exported prior bank (0: the encoder's codes)")
    p.add_argument("--bank-per-category", type=int, default=BANK_PER_CATEGORY, metavar="N",
                   help="training garments per category in the exported prior bank")
    p.add_argument("--export", default=None, metavar="FILE.pt",
                   help="also write the finished run as a small model file here")
    p.add_argument("--threads", type=int, help="torch CPU threads")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(func=_train_mapping)

    for name, what in (("text2garment", "PROMPT"), ("image2garment", "IMAGE")):
        if name == "text2garment":
            g = subparsers.add_parser(
                name, help="a garment mesh from a text prompt",
                description="Embed the prompt with the text tower, map it to a garment latent with MLP_map and "
                            "decode it (MeshUDF). Writes garment.obj (canonical metres), preview.png and "
                            "garment.json (latent, embedder/mapping/latent-model identities, prompt) into --out.")
            g.add_argument("prompt", metavar=what, help='garment description, e.g. "a sleeveless knee-length dress"')
        else:
            g = subparsers.add_parser(
                name, help="a garment mesh from a sketch or photo",
                description="Embed the picture (PNG/JPG, any size, white or transparent background) with the image "
                            "tower, map it to a garment latent with MLP_map and decode it. Writes garment.obj, "
                            "preview.png (picture | front | side | back) and garment.json into --out.")
            g.add_argument("image", metavar=what, help="sketch or photo file")
        add_generation_arguments(g)
        g.set_defaults(func=_text2garment if name == "text2garment" else _image2garment)


    e = subparsers.add_parser(
        "edit", help="edit a garment with words (latent attribute directions, or CLIP arithmetic as in WordRobe §3.4)",
        description="Two methods. directions (default when the phrase is one of the eight direction edits: longer, "
                    "shorter, looser, tighter, add sleeves, remove the sleeves, add a hood, remove the hood, and "
                    "their paraphrases such as 'make it longer', 'sleeveless', 'with a hood'): a step along a latent "
                    "direction fitted on the generator's design parameters (wordrobe_lite.latent.directions; "
                    "--amount scales the step; an edit that does not apply to the garment is refused). clip (any "
                    "other feature prompt, or --method clip): psi_edit = w psi + (1 - w) psi_feature; phi_mod = "
                    "MLP_map(psi_edit); only the k latent dimensions where phi_mod differs most from the garment's "
                    "latent change (by --amount of the difference). "
                    "The garment is a latent.npz (or the folder) written by text2garment / image2garment / edit, or "
                    "a mesh (OBJ, PLY, GLB ...; encoded and fitted, --refine, and rendered for its embedding). Writes garment.obj, "
                    "preview.png (before | after: front, side, back), garment.json (with the method and the step) "
                    "and latent.npz into --out.")
    e.add_argument("garment", help="latent.npz, an output folder of text2garment, or a garment mesh file")
    e.add_argument("feature_prompt", metavar="FEATURE_PROMPT",
                   help='what to change, e.g. "longer", "add a hood", "sleeveless" or "ankle-length"')
    e.add_argument("--method", choices=("auto", "directions", "clip"), default="auto",
                   help="auto: directions when the phrase is a direction edit, clip otherwise")
    e.add_argument("--directions", default=None, metavar="FILE.npz",
                   help="directions file of `wordrobe train directions` (default: the shipped "
                        "wordrobe_lite/assets/edit_directions.npz)")
    e.add_argument("--w", type=float, default=0.5, help="clip: weight of the garment's own embedding in the mix (0..1)")
    e.add_argument("--k", type=int, default=7, help="clip: latent dimensions changed (1..latent size)")
    e.add_argument("--amount", type=float, default=1.0, help="directions: multiple of the edit's step; clip: share of "
                                                             "the way to the mapped target on those dimensions (-3..3)")
    e.add_argument("--seed", type=int, default=0, help="seed of the point sets and renders of a mesh input")
    e.add_argument("--frame", choices=FRAME_PRESETS, default="auto", help="mesh input: source frame preset")
    e.add_argument("--units", choices=("auto", "m", "dm", "cm"), default="auto", help="mesh input: source units")
    e.add_argument("--pose", choices=POSE_MODES, default="auto",
                   help="mesh input: auto raises the sleeves of an A-pose top to the T-pose, keep leaves them")
    e.add_argument("--refine", type=int, default=FIT_STEPS, metavar="STEPS",
                   help=f"mesh input: fit the encoder's code to the mesh by this many steps first (default {FIT_STEPS}, "
                        "as `wordrobe reconstruct`; 0 = the encoder alone)")
    add_generation_arguments(e)
    e.set_defaults(func=_edit)


def _edit(args) -> int:
    if args.resolution < 8:
        raise ValueError(f"--resolution must be at least 8, got {args.resolution}")
    check_out(args.out, args.overwrite)
    feature = check_prompt(args.feature_prompt)
    check_settings(args.w, args.k, args.amount, max(int(args.k), 1))      # the latent size is checked below
    direction_edit = parse_edit(feature)
    if args.method == "directions" and direction_edit is None:
        raise ValueError(f"{feature!r} is not one of the direction edits; --method directions takes: "
                         f"{phrase_list()}; other feature prompts need --method clip (or auto)")
    use_directions = args.method == "directions" or (args.method == "auto" and direction_edit is not None)
    src = Path(args.garment)
    if not src.exists():
        raise FileNotFoundError(f"{src} does not exist; pass a latent.npz, an output folder of text2garment or a mesh")
    is_latent = src.is_dir() or src.suffix.lower() == ".npz"
    saved = read_latent(src) if is_latent else None      # unreadable inputs fail before any model loads
    mesh_in = None
    if not is_latent:
        mesh_in, _, _ = prepare_mesh(src, frame=args.frame, units=args.units, pose=args.pose)
        if args.refine < 0:
            raise ValueError(f"--refine takes a number of steps >= 0, got {args.refine}")
    _threads(args.threads)
    if use_directions:
        return _edit_directions(args, feature, src, saved, mesh_in)
    t2g = Text2Garment.load(args.mapping, args.embedder, args.embedder_weights, args.latent)
    L = int(t2g.space.config.latent_dim)
    check_settings(args.w, args.k, args.amount, L)
    if saved is not None:
        z = read_latent(src, L)["latent"]
        psi = saved["psi"]
        base = t2g.decode(z, args.resolution)
        if psi is None:  # a latent without its embedding: embed renders of its decoded garment
            psi = garment_embedding(t2g.embedder, base, t2g.mapping.config.image_size, seed=args.seed)
    else:
        z = fit_code(t2g.space, mesh_in, steps=args.refine, seed=args.seed, progress=True).code
        psi = garment_embedding(t2g.embedder, mesh_in, t2g.mapping.config.image_size, seed=args.seed)
        base = mesh_in
    ed = edit_latent(t2g, z, psi, feature, w=args.w, k=args.k, amount=args.amount)
    mesh = finish_garment(t2g.decode(ed.z, args.resolution))[0]
    edit_record = {"method": "clip", **ed.record(), "step_norm": float(np.linalg.norm(ed.z - z))}
    record = t2g.record(ed.z, kind="edit", source=str(src.resolve()), source_latent=[float(x) for x in z],
                        edit=edit_record, resolution=int(args.resolution))
    out = write_outputs(args.out, mesh, record, f"{src.name} + {feature!r} (w {args.w}, k {args.k})",
                        picture=shaded_view(base, 0.0), overwrite=args.overwrite,
                        arrays={"latent": ed.z, "psi": ed.psi_edit})
    print(f"wrote {out}/garment.obj ({len(mesh.faces)} faces), preview.png, garment.json and latent.npz; changed "
          f"latent dimensions {', '.join(str(int(d)) for d in ed.dims)}")
    return 0


def _edit_directions(args, feature: str, src: Path, saved, mesh_in) -> int:
    """``wordrobe edit`` by a latent attribute direction (`wordrobe_lite.latent.directions`): only the latent model
    and the directions are loaded (no mapping, no embedder)."""
    space = open_space(args.latent)
    dirs = open_directions(space, args.directions)
    L = int(space.config.latent_dim)
    if saved is not None:
        z = read_latent(src, L)["latent"]
        meta = (src if src.is_dir() else src.parent) / "garment.json"
        made = (fileio.read_json(meta).get("latent_model") or {}).get("digest") if meta.is_file() else None
        if made is not None and made != latent_identity(space)["digest"]:
            raise ValueError(f"{src} was made with the latent model {made}, the directions are for "
                             f"{latent_identity(space)['digest']}: pass --latent with the garment's latent model "
                             "(and --directions fitted on it), or --method clip")
        base = space.decode(z, resolution=int(args.resolution))
    else:
        z = fit_code(space, mesh_in, steps=args.refine, seed=args.seed, progress=True).code
        base = mesh_in
    ed = dirs.edit(z, feature, amount=args.amount)       # refuses an edit that does not apply, saying why
    mesh = space.decode(ed.z, resolution=int(args.resolution))
    if len(mesh.faces) == 0:
        raise ValueError("the edited surface is empty (the UDF never gets close to 0): try a smaller --amount or "
                         "another --resolution")
    mesh = finish_garment(mesh)[0]
    record = {"latent": [float(x) for x in ed.z], "latent_model": latent_identity(space),
              "package_version": __version__, "kind": "edit", "source": str(src.resolve()),
              "source_latent": [float(x) for x in z], "edit": ed.record(), "resolution": int(args.resolution)}
    out = write_outputs(args.out, mesh, record, f"{src.name} + {ed.edit!r} (directions, amount {args.amount:g})",
                        picture=shaded_view(base, 0.0), overwrite=args.overwrite, arrays={"latent": ed.z})
    print(f"wrote {out}/garment.obj ({len(mesh.faces)} faces), preview.png, garment.json and latent.npz; "
          f"{ed.edit!r} read the garment as a {ed.category.replace('_', ' ')} and stepped {np.linalg.norm(ed.step):.2f} "
          "in the latent space")
    return 0


def _threads(n) -> None:
    if n:
        torch.set_num_threads(int(n))


def _train_mapping(args) -> int:
    config = MappingConfig.preset(args.preset)
    changes = {k: v for k, v in (("loss", args.loss), ("supervision", args.supervision), ("steps", args.steps),
                                 ("texture_backend", args.texture)) if v is not None}
    config = dataclasses.replace(config, **changes)
    _threads(args.threads)
    path = train_from_models(args.out, latent=args.latent, embedder=args.embedder,
                             embedder_weights=args.embedder_weights, config=config, seed=args.seed,
                             data_dir=args.data, pairs_dir=args.pairs, resume=args.resume,
                             progress=not args.no_progress)
    r = read_checkpoint(path)["result"]
    print(f"mapping trained ({config.supervision}, {config.loss}, {r['steps']} steps, {r['train_s']:.0f} s): "
          f"held-out MSE {r['mse_image']:.4f} on renders, {r['mse_text']:.4f} on captions, "
          f"{r['mse_const']:.4f} for the mean latent; {path}")
    if args.export:
        # the retrieval prior's bank: training garments of the same (cached) pairs, their codes fitted (cached too)
        space, emb = open_models(args.latent, args.embedder, args.embedder_weights)
        m = load_mapping(path)
        pairs = pairs_for_mapping(m, emb, space, args.pairs)
        refs = {r.id: r for rs in (dataset_garments(args.data, m.config, args.seed) if args.data else
                                   procedural_garments(m.config, args.seed)).values() for r in rs}
        cache = Path(pairs.info["dir"]) / "bank_fit" / f"{latent_identity(space)['digest']}-s{args.bank_fit_steps}"
        bank = fitted_bank(pairs, refs, space, steps=args.bank_fit_steps, per_category=args.bank_per_category,
                           cache=cache, dataset=open_dataset(args.data) if args.data else None,
                           progress=not args.no_progress)
        print(f"wrote {export_asset(path, args.export, bank=bank)} (prior bank: {len(bank)} garments)")
    return 0


def _generate(args, kind: str) -> int:
    if args.resolution < 8:
        raise ValueError(f"--resolution must be at least 8, got {args.resolution}")
    check_out(args.out, args.overwrite)
    if kind == "text":
        prompt = check_prompt(args.prompt)
        picture = None
    else:
        picture = load_image(args.image)                # unreadable / 1x1 / 16k x 16k refused here
    _threads(args.threads)
    t2g = Text2Garment.load(args.mapping, args.embedder, args.embedder_weights, args.latent)
    decoded = None
    if kind == "text":
        code, psi, reading = t2g.prompt_code(prompt)
        check = t2g.checked_decode(code.z, reading.shape_prompt, args.resolution)   # mended as generate does
        z, decoded = check.z, check.mesh
        for w in [*reading.warnings, *check.messages]:
            print(f"warning: {w}")
        record = t2g.record(z, kind="text2garment", prompt=prompt, resolution=int(args.resolution),
                            prior=code.record(t2g.mapping.bank) if t2g.mapping.bank is not None else None,
                            check=check.record())
        title = prompt
    else:
        psi = t2g.embed_picture(picture)
        code = t2g.mapping.image_code(psi)
        z = code.z
        record = t2g.record(z, kind="image2garment", image=str(Path(args.image).resolve()),
                            resolution=int(args.resolution),
                            prior=code.record(t2g.mapping.bank) if t2g.mapping.bank is not None else None)
        title = Path(args.image).name
    decoded = t2g.decode(z, args.resolution) if decoded is None else decoded
    mesh = finish_garment(decoded)[0]                         # specks, pinholes, fairing (as generate does)
    out = write_outputs(args.out, mesh, record, title, picture=picture, overwrite=args.overwrite,
                        arrays={"latent": z, "psi": psi})
    print(f"wrote {out}/garment.obj ({len(mesh.faces)} faces), preview.png, garment.json and latent.npz")
    return 0


def _text2garment(args) -> int:
    return _generate(args, "text")


def _image2garment(args) -> int:
    return _generate(args, "image")
