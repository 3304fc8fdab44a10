"""The latent-space tools ``wordrobe reconstruct``, ``sample`` and ``interpolate`` (notebook 01).

Training and evaluation are the groups of `wordrobe_lite.commands.train` and `wordrobe_lite.commands.evaluate`.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..config import FRAME_PRESETS, POSE_MODES
from ..fileio import write_npz, write_obj
from ..garments.io import from_canonical, prepare_mesh
from ..latent.edit import interpolation_path
from ..latent.fit import FIT_STEPS, fit_code, fit_garment
from ..latent.space import LatentSpace
from ..meshing.cleanup import finish_garment, reconstruction_max_hole
from ..viz.render import gallery


def add_parser(subparsers) -> None:
    """Register ``wordrobe reconstruct``, ``sample`` and ``interpolate``."""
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
        q.add_argument("--raw", action="store_true",
                       help="write the decoded meshes as MeshUDF gives them: no specks dropped, no pinholes closed, "
                            "not faired (meshing.cleanup.finish_garment)")

    def refine_option(q):
        q.add_argument("--refine", type=int, default=FIT_STEPS, metavar="STEPS",
                       help=f"fit the encoder's code to each input by this many steps of gradient descent through "
                            f"the frozen decoders before decoding (default {FIT_STEPS}: about 4-5 s per garment on 2 "
                            "cores; the fitted code is used only if its decoded surface is closer to the input than "
                            "the encoder's); 0 = the encoder alone, the paper's protocol (faster, but garments unlike "
                            "the training set can come back with a part they do not have or without one they have)")

    def mesh_options(q):
        q.add_argument("--frame", choices=FRAME_PRESETS, default="auto", help="source frame preset of the input meshes")
        q.add_argument("--units", choices=("auto", "m", "dm", "cm"), default="auto", help="source units")
        q.add_argument("--category", default=None, help="garment category (default: guessed from the name)")
        q.add_argument("--pose", choices=POSE_MODES, default="auto",
                       help="pose of the input: auto raises the sleeves of an A-pose top to the T-pose the "
                            "latent space knows (and lowers them again in the output), and reconstruct also tries "
                            "trousers standing with their feet apart at the body's stance, fitting the stance "
                            "closer to the input; keep leaves both")

    r = subparsers.add_parser("reconstruct", help="encode a garment mesh and decode it with the latent space",
                              description="Align a garment mesh to the canonical frame, encode it, fit the code "
                                          "and a similarity onto the model's body to it (--refine, --align) and "
                                          "decode the latent into an open mesh (MeshUDF; specks dropped, pinholes "
                                          "closed and the surface faired unless --raw), written as OBJ in the "
                                          "input's own frame "
                                          "and units (so it overlays the input), plus OUT.png (input | "
                                          "reconstruction).")
    r.add_argument("mesh", help="garment mesh file (OBJ/PLY/GLB/OFF/STL) or Korosteleva sample folder")
    common(r, "OBJ file to write")
    mesh_options(r)
    refine_option(r)
    r.add_argument("--align", choices=("similarity", "none"), default="similarity",
                   help="similarity (default): the fit also finds one scale and a shift that carry the garment onto "
                        "the model's body (a garment made for another body or placed a few cm off), and the "
                        "reconstruction is carried back; none: the garment is taken where --frame puts it")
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
                              description="Encode two garment meshes (fitting their codes, --refine) and decode K latents on "
                                          "the straight line "
                                          "between them into DIR/step_XXX.obj (canonical metres), plus DIR/latents.npz and "
                                          "DIR/preview.png.")
    i.add_argument("a", help="first garment mesh")
    i.add_argument("b", help="second garment mesh")
    i.add_argument("--steps", type=int, default=5, help="number of garments, both ends included")
    common(i, "folder to write the OBJ files into")
    mesh_options(i)
    refine_option(i)
    i.set_defaults(func=_interpolate)


def _space(args):
    space = LatentSpace.pretrained() if args.model is None else LatentSpace.load(args.model)
    space.bf16 = bool(getattr(args, "bf16", False))
    return space


def _load_mesh(path, args, with_report: bool = False):
    mesh, _, report = prepare_mesh(path, frame=args.frame, units=args.units, category=args.category, pose=args.pose)
    if report.get("arm_angle_deg"):
        print(f"{path}: sleeves {report['arm_angle_deg']:.0f} deg below horizontal (an A-pose): raised to the T-pose "
              "of the latent space (--pose keep leaves them)")
    return (mesh, report) if with_report else mesh


def _decode(space, z, path, args):
    return _nonempty(space.decode(z, resolution=args.resolution, level=args.level), path, args)


def _nonempty(mesh, path, args):
    if len(mesh.faces) == 0:
        raise ValueError(f"the decoded surface for {path} is empty (the UDF never gets close to 0): the model in "
                         f"{args.model or 'pretrained'} is undertrained; train longer or try another --resolution")
    return mesh


def _write_decoded(space, z, path, args):
    """Decode ``z`` (finished unless ``--raw``) and write it as OBJ in canonical metres; returns the mesh."""
    mesh = _decode(space, z, path, args)
    if not args.raw:
        mesh = finish_garment(mesh)[0]
    write_obj(path, mesh, header=f"wordrobe_lite decoded garment, canonical metres (model {args.model or 'pretrained'})")
    print(f"wrote {path} ({len(mesh.faces)} faces)")
    return mesh


def _preview(items, path, args) -> None:
    """A labelled front/side picture of ``(label, mesh in canonical metres)`` items (skipped by --no-preview)."""
    if args.no_preview:
        return
    print(f"wrote {gallery(items, path, size=192, ncols=min(len(items), 6))}")


def _write_latents(folder, z) -> None:
    write_npz(folder / "latents.npz", {"latents": np.asarray(z, dtype=np.float32)})


def _code(space, mesh, args, name: str = ""):
    """The code of ``mesh``: the encoder's, fitted by ``args.refine`` steps (`latent.fit.fit_code`) unless 0."""
    if args.refine < 0:
        raise ValueError(f"--refine takes a number of steps >= 0, got {args.refine}")
    if not args.refine:
        return space.encode(mesh, seed=args.seed)
    res = fit_code(space, mesh, steps=args.refine, seed=args.seed, level=args.level, progress=True)
    _print_check(res.check, name)
    return res.code


def _print_check(check, name: str = "", start: str = "encoder's"):
    if check:
        which = "fitted" if check["kept"] == "fitted" else start
        print(f"surface check{' of ' + name if name else ''} (chamfer to the input, network units squared): "
              f"{start} code {check['start']:.2e}, fitted code {check['fitted']:.2e}; keeping the {which} code")


def _reconstruct(args) -> int:
    out = Path(args.out)
    if out.suffix.lower() != ".obj":
        raise ValueError(f"--out must name an .obj file, got {out}")
    mesh, report = _load_mesh(args.mesh, args, with_report=True)  # a mesh that is no garment fails before the model loads
    space = _space(args)
    if args.refine > 0:  # fit, and fit on while the mesh has more pieces than the input (latent.fit.fit_and_decode)
        garment = fit_garment(space, mesh, steps=args.refine, resolution=args.resolution, seed=args.seed,
                              level=args.level, progress=True, align=args.align == "similarity",
                              legs=args.pose == "auto")
        fitted = garment.fitted
        for k, r in enumerate(fitted.rounds):
            _print_check(r["check"], start="encoder's" if k == 0 else "previous")
            if k or r["parts"] > fitted.want:
                print(f"fit round {k + 1}: the decoded mesh has {r['parts']} piece(s), the input {fitted.want}"
                      + ("" if r["kept"] else "; not taken"))
        _nonempty(fitted.mesh, out, args)
        if not fitted.align.is_identity():
            a = fitted.align.record()
            print(f"aligned to the model's body: scale {a['scale']:.3f}, shift "
                  f"({', '.join(f'{100 * x:+.1f}' for x in a['shift_m'])}) cm (--align none keeps the garment as "
                  "placed)")
        if garment.legs is not None:
            g = garment.legs
            print(f"legs stand {g['read_deg']:.1f} deg out, the body's {g['body_deg']:.1f}: "
                  + ("fitted with the legs turned to the body's stance and turned back"
                     if g["turned"] else "fitted as they stand") + f" (the encoder's code {g['chamfer_mm']['as_given']:.1f} "
                  f"mm from the input as they stand, {g['chamfer_mm']['turned']:.1f} mm turned; --pose keep tries only "
                  "the first)")
        rec = garment.mesh
    else:
        rec = _decode(space, _code(space, mesh, args), out, args)
    if not args.raw:  # specks dropped, pinholes closed (never one as long as the input's shortest opening), faired
        rec, info = finish_garment(rec, max_hole=reconstruction_max_hole(mesh))
        if info["holes_filled"]:
            print(f"closed {info['holes_filled']} pinhole(s) of the decoded surface (--raw keeps them)")
    # written in the input's own frame and units, so that it overlays the input mesh
    back = rec.copy()
    back.vertices = from_canonical(rec.vertices, report)
    write_obj(out, back, header=f"wordrobe_lite reconstruction of {Path(args.mesh).name} in its own frame "
                                f"({report['frame']}, {report['units']}; model {args.model or 'pretrained'})")
    print(f"wrote {out} ({len(rec.faces)} faces, frame {report['frame']}, units {report['units']}"
          + (f", arms lowered again to {report['arm_angle_deg']:.0f} deg" if report.get("arm_angle_deg") else "") + ")")
    _preview([("input", mesh), ("reconstruction", rec)], out.with_suffix(".png"), args)
    return 0


def _sample(args) -> int:
    space = _space(args)
    zs = space.sample(args.n, seed=args.seed, temperature=args.temperature)
    out = Path(args.out)
    items = [(f"sample {j}", _write_decoded(space, z, out / f"sample_{j:03d}.obj", args)) for j, z in enumerate(zs)]
    _write_latents(out, zs)
    _preview(items, out / "preview.png", args)
    return 0


def _interpolate(args) -> int:
    space = _space(args)
    za = _code(space, _load_mesh(args.a, args), args, Path(args.a).name)
    zb = _code(space, _load_mesh(args.b, args), args, Path(args.b).name)
    zs = interpolation_path(za, zb, args.steps)
    out = Path(args.out)
    items = [(f"alpha {j / (len(zs) - 1):.2f}", _write_decoded(space, z, out / f"step_{j:03d}.obj", args))
             for j, z in enumerate(zs)]
    _write_latents(out, zs)
    _preview(items, out / "preview.png", args)
    return 0
