"""How clean the surfaces of reconstructed and generated garments are (`wordrobe_lite.geometry.surface`).

    python experiments/surface_quality.py [--seed 970000] [--work DIR] [--resolution 128] [--threads 2]

*Reconstruction*: one fresh procedural garment of each of the 19 categories (seeds ``--seed + k``, never used by a
training set), reconstructed as ``wordrobe reconstruct`` does (encoder + 100 fitting steps with the similarity
alignment, MeshUDF at ``--resolution``, `meshing.cleanup.finish_garment`) and compared with its ground truth: boundary loops, total boundary length, normal consistency,
pieces, slits (long thin loops in one axis-aligned plane, such as the centre line x = 0).  *Generation*: the
garment geometry of `PROMPTS` through the product path (text embedding, prior, decode, clean-up as in
`generation.prepare_geometry`, no texture), which has no ground truth: pieces, openings against those of its
kind, slits, and the crotch height of garments with legs (the procedural trousers' legs meet at 0.66-0.69 m by
this measure).
Writes ``results/surface_quality.{md,json}`` and ``docs/surface_quality.png`` (observations written by hand under
``## Observations`` are kept).  Codes are cached in ``--work``
(delete it to refit); the meshing is always redone, so a change to the mesher is measured in about a minute.
"""
from __future__ import annotations

import argparse
import json
import shlex
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
#: (prompt, openings of its kind, has legs): everyday words of each kind.  A top or dress: neck, two sleeves or
#: armholes, hem (a hood's face opening takes the neck's place); trousers and shorts: waist and two legs; a
#: skirt: waist and hem; a jacket or cardigan opens down the front, so neck, hem and front are one loop; a
#: jumpsuit: neck, two sleeves or armholes, two legs.
PROMPTS = (
    ("a pair of jeans", 3, True), ("grey sweatpants", 3, True), ("black leggings", 3, True),
    ("wide palazzo pants", 3, True), ("denim shorts", 3, True), ("cargo shorts", 3, True),
    ("a pleated midi skirt", 2, False), ("a pencil skirt", 2, False), ("a wrap skirt", 2, False),
    ("a mini skirt", 2, False), ("a ball gown", 4, False), ("a maxi dress", 4, False),
    ("a short-sleeved dress", 4, False), ("a white t-shirt", 4, False), ("a tank top", 4, False),
    ("a hoodie", 4, False), ("a long-sleeved top", 4, False), ("a cardigan", 3, False), ("a blazer", 3, False),
    ("a hooded jacket", 3, False), ("a jumpsuit", 5, True), ("a onesie", 5, True),
    ("a sleeveless jumpsuit", 5, True), ("a sleeveless hooded jacket", 3, False),
)
#: Categories with legs, whose reconstruction's crotch height is compared with the ground truth's.
LEGS = ("pants", "jumpsuit")


def _fmt_slits(s: list) -> str:
    return "; ".join(",".join(f"{a}={c:+.3f}" for a, c in d["planes"].items()) + f" ({100 * d['length_m']:.0f} cm)"
                     for d in s) or "—"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seed", type=int, default=970_000)
    p.add_argument("--resolution", type=int, default=128)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--work", type=Path, default=REPO / "runs" / "surface_quality")
    p.add_argument("--results", type=Path, default=REPO / "results")
    p.add_argument("--figure", type=Path, default=REPO / "docs" / "surface_quality.png")
    p.add_argument("--skip", choices=("reconstruction", "generation"), action="append", default=[])
    args = p.parse_args(argv)

    import torch
    from tqdm.auto import tqdm

    from wordrobe_lite import fileio
    from wordrobe_lite.garments import CATEGORIES, build_garment
    from wordrobe_lite.generation import SIMPLIFY_FACES, load_models, prepare_geometry
    from wordrobe_lite.geometry.surface import crotch_height, surface_report
    import trimesh

    from wordrobe_lite.garments.pose import set_leg_angle
    from wordrobe_lite.latent.fit import Similarity, fit_garment
    from wordrobe_lite.latent.space import LatentSpace
    from wordrobe_lite.meshing.cleanup import finish_garment, reconstruction_max_hole
    from wordrobe_lite.results import kept_observations

    torch.set_num_threads(args.threads)
    work = args.work / f"s{args.seed}"
    work.mkdir(parents=True, exist_ok=True)
    codes_path = work / "fits.npz"  # per garment: the code, the similarity (4) and the leg stance (2)
    codes = dict(np.load(codes_path)) if codes_path.exists() else {}
    rec_rows, gen_rows, pictures = [], [], []
    if "reconstruction" not in args.skip:
        space = LatentSpace.pretrained()
        for k, cat in enumerate(tqdm(CATEGORIES, desc="reconstruct")):
            g = build_garment(cat, args.seed + k)
            key = f"{cat}_{args.seed + k}"
            if key not in codes:  # the code, the similarity and the leg stance of `wordrobe reconstruct`'s fit
                fit = fit_garment(space, g.mesh, resolution=args.resolution, seed=0, align=True)
                legs = fit.legs if fit.legs is not None and fit.legs["turned"] else None
                stance = [legs["read_deg"], legs["body_deg"]] if legs else [np.nan, np.nan]
                codes[key] = np.r_[fit.fitted.code, fit.fitted.align.scale, fit.fitted.align.shift, stance]
                fileio.write_npz(codes_path, codes)
            c = codes[key]
            z, sim, stance = c[:-6], Similarity(float(c[-6]), tuple(c[-5:-2])), c[-2:]
            raw = space.decode(z, resolution=args.resolution)
            v = sim.to_input(raw.vertices)
            if np.isfinite(stance).all():  # fitted at the body's leg stance: turned back to the garment's
                v = set_leg_angle(v, float(stance[1]), float(stance[0]))
            raw = trimesh.Trimesh(v, raw.faces, process=False)
            rec = finish_garment(raw, max_hole=reconstruction_max_hole(g.mesh))[0]
            raw_report = surface_report(raw, g.mesh)
            row = {"garment": key, **surface_report(rec, g.mesh),
                   "raw": {k: raw_report[k] for k in ("loops", "boundary_ratio", "normal_consistency", "pieces")}}
            if any(cat.startswith(x) or x in cat for x in LEGS):
                row["crotch_m"], row["crotch_ref_m"] = round(crotch_height(rec), 3), round(crotch_height(g.mesh), 3)
            rec_rows.append(row)
            pictures.append((key, g.mesh, rec))
    if "generation" not in args.skip:
        models = load_models()
        t2g = models.garment
        for prompt, openings, legs in tqdm(PROMPTS, desc="generate"):
            psi = t2g.embed_prompt(prompt)
            z = np.asarray(t2g.mapping.text_code(psi, None, prompt).z, np.float64)
            geo, info = prepare_geometry(t2g.decode(z, args.resolution), SIMPLIFY_FACES)
            row = {"prompt": prompt, "openings_of_kind": openings, "holes_filled": info["holes_filled"],
                   **surface_report(geo)}
            if legs:
                row["crotch_m"] = round(crotch_height(geo), 3)
            gen_rows.append(row)
            pictures.append((prompt, None, geo))

    command = "python experiments/surface_quality.py " + shlex.join(sys.argv[1:] if argv is None else argv)
    summary = {}
    if rec_rows:
        n = len(rec_rows)
        summary["reconstruction"] = {
            "garments": n, "loops_equal": sum(r["loops"] == r["loops_ref"] for r in rec_rows),
            "boundary_within_15pct": sum(abs(r["boundary_ratio"] - 1) <= 0.15 for r in rec_rows),
            "boundary_ratio_median": float(np.median([r["boundary_ratio"] for r in rec_rows])),
            "normal_consistency_mean": float(np.mean([r["normal_consistency"] for r in rec_rows])),
            "one_piece": sum(r["pieces"] == 1 for r in rec_rows), "with_slits": sum(bool(r["slits"]) for r in rec_rows),
            "raw_loops_equal": sum(r["raw"]["loops"] == r["loops_ref"] for r in rec_rows),
            "raw_boundary_within_15pct": sum(abs(r["raw"]["boundary_ratio"] - 1) <= 0.15 for r in rec_rows),
            "raw_normal_consistency_mean": float(np.mean([r["raw"]["normal_consistency"] for r in rec_rows]))}
    if gen_rows:
        summary["generation"] = {
            "garments": len(gen_rows), "one_piece": sum(r["pieces"] == 1 for r in gen_rows),
            "openings_of_kind": sum(r["loops"] == r["openings_of_kind"] for r in gen_rows),
            "with_slits": sum(bool(r["slits"]) for r in gen_rows),
            "crotch_below_0.6m": sum(r.get("crotch_m", 1.0) < 0.6 for r in gen_rows)}
    fileio.write_json(args.results / "surface_quality.json",
                      {"command": command.strip(), "summary": summary, "reconstruction": rec_rows,
                       "generation": gen_rows})
    lines = ["# Surface quality of reconstructed and generated garments", "",
             "Measured by `wordrobe_lite.geometry.surface` (canonical metres, meshes welded first). *Loops*: boundary "
             "loops (a garment's openings, plus any hole); *boundary*: their total length against the ground "
             "truth's (a ragged or wavy hem is longer); *NC*: mean |n . n_gt| at the nearest ground-truth sample; "
             "*pieces*: parts with over 1 % of the area; *slits*: loops at least 5 cm long and at most 2 cm wide "
             "along one axis (a cut in an axis-aligned plane, `x=+0.000` is the centre line); *crotch*: the lowest "
             "height with surface within 1 cm of x = 0 (a membrane between the legs lowers it).", "",
             f"Reproduce: `{command.strip()}`", ""]
    if rec_rows:
        s = summary["reconstruction"]
        lines += [f"## Reconstruction of fresh procedural garments (seeds {args.seed}..{args.seed + len(rec_rows) - 1}, "
                  f"encoder + fit, MeshUDF {args.resolution})", "",
                  f"Loops equal to the ground truth's: **{s['loops_equal']} of {s['garments']}**; total boundary within "
                  f"15 %: **{s['boundary_within_15pct']} of {s['garments']}** (median ratio "
                  f"{s['boundary_ratio_median']:.2f}); mean normal consistency **{s['normal_consistency_mean']:.3f}**; "
                  f"one piece: **{s['one_piece']} of {s['garments']}**; with slits: {s['with_slits']}.  The mesh as "
                  f"MeshUDF gives it, before `finish_garment` (`wordrobe reconstruct --raw`): loops equal "
                  f"{s['raw_loops_equal']} of {s['garments']}, boundary within 15 % {s['raw_boundary_within_15pct']}, "
                  f"normal consistency {s['raw_normal_consistency_mean']:.3f}.", "",
                  "| garment | loops (gt) | boundary m (gt) | ratio | NC | pieces | slits | crotch m (gt) |",
                  "|---|---:|---:|---:|---:|---:|---|---:|"]
        for r in rec_rows:
            crotch = f"{r['crotch_m']:.2f} ({r['crotch_ref_m']:.2f})" if "crotch_m" in r else "—"
            lines.append(f"| {r['garment']} | {r['loops']} ({r['loops_ref']}) | {r['boundary_m']:.2f} "
                         f"({r['boundary_ref_m']:.2f}) | {r['boundary_ratio']:.2f} | {r['normal_consistency']:.3f} | "
                         f"{r['pieces']} | {_fmt_slits(r['slits'])} | {crotch} |")
        lines.append("")
    if gen_rows:
        s = summary["generation"]
        lines += [f"## Generated garments ({len(gen_rows)} everyday prompts, shipped models, MeshUDF {args.resolution})", "",
                  f"One piece: **{s['one_piece']} of {s['garments']}**; the openings of their kind: "
                  f"**{s['openings_of_kind']} of {s['garments']}**; with slits: {s['with_slits']}; legs joined below "
                  f"0.6 m (the procedural trousers' legs meet at 0.66-0.69 m by this measure): "
                  f"{s['crotch_below_0.6m']}.", "",
                  "| prompt | openings (of its kind) | pinholes closed | boundary m | pieces | slits | crotch m |",
                  "|---|---:|---:|---:|---:|---|---:|"]
        for r in gen_rows:
            crotch = f"{r['crotch_m']:.2f}" if "crotch_m" in r else "—"
            lines.append(f"| {r['prompt']} | {r['loops']} ({r['openings_of_kind']}) | {r['holes_filled']} | "
                         f"{r['boundary_m']:.2f} | {r['pieces']} | {_fmt_slits(r['slits'])} | {crotch} |")
        lines.append("")
    lines += ["Picture: `docs/surface_quality.png` (front and back; ground truth left of each reconstruction).", ""]
    md = args.results / "surface_quality.md"
    lines += [kept_observations(md), ""]
    fileio.atomic_write_bytes(md, ("\n".join(lines)).encode())
    _figure(pictures, args.figure)
    print(json.dumps(summary, indent=1))
    return 0


def _figure(pictures, path: Path) -> None:
    """Front and back views of each (label, ground truth or None, mesh)."""
    from PIL import Image, ImageDraw

    from wordrobe_lite.fileio import write_png
    from wordrobe_lite.viz.render import render_views

    tiles = []
    for label, gt, mesh in pictures:
        shown = (gt, mesh) if gt is not None else (mesh,)
        lo = np.min([m.bounds[0] for m in shown], axis=0) - 0.03
        hi = np.max([m.bounds[1] for m in shown], axis=0) + 0.03
        # one square window for truth and reconstruction, front and back, centred on the body axis
        r, cy = max(abs(lo[0]), abs(hi[0]), 0.5 * (hi[1] - lo[1])), 0.5 * (lo[1] + hi[1])
        extent = (-r, r, cy - r, cy + r)
        views = [v for m in shown for v in render_views(m, size=160, views=("front", "back"), extent=extent)]
        row = np.concatenate(views, axis=1)
        img = Image.fromarray(row)
        ImageDraw.Draw(img).text((4, 4), label[:34], fill=(0, 0, 0))
        tiles.append(np.asarray(img))
    width = max(t.shape[1] for t in tiles)
    tiles = [np.pad(t, ((0, 0), (0, width - t.shape[1]), (0, 0)), constant_values=255) for t in tiles]
    cols = 3
    rows = [np.concatenate(tiles[i:i + cols] + [np.full_like(tiles[0], 255)] * (cols - len(tiles[i:i + cols])), axis=1)
            for i in range(0, len(tiles), cols)]
    write_png(path, np.concatenate(rows, axis=0))


if __name__ == "__main__":
    raise SystemExit(main())
