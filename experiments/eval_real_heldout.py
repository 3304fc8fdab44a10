"""Reconstruct the held-out real garments (`wordrobe_lite.garments.real`) and 7 fresh procedural garments of the
unseen categories with the shipped model, and write ``results/real_heldout.md`` + ``.json`` and
``docs/real_heldout.png``.

    nice python experiments/eval_real_heldout.py [--work DIR] [--frames canonical auto] [--only NAME ...]

Each garment is written as an OBJ into ``--work`` and reconstructed exactly as a user would, with
``wordrobe reconstruct IN.obj --out OUT.obj --frame F --no-preview`` (default settings otherwise: shipped model,
resolution 128, 100 fitting steps with the similarity alignment, the finish of
`meshing.cleanup.finish_garment`, units and category from the file name, arm pose auto), once per frame
preset: ``canonical`` (right for these files: they are stored in the canonical frame, A-pose) and ``auto``
(bounding-box landmarks); ``F-raw`` (e.g. ``auto-raw``) adds ``--align none --raw``.  The reconstruction comes back in the input's frame, so it is compared with the
input directly, in canonical metres:

* chamfer (L1): 20k surface samples on each mesh; ``acc`` = mean distance from the reconstruction's samples to
  the input's, ``comp`` = input to reconstruction, ``chamfer`` = their mean (mm);
* boundary loops and pieces (edge-connected parts with at least 1 % of the faces) of input and reconstruction,
  both welded by position first;
* kind and sleeve class of input and reconstruction by a coarse shape rule (`shape_class`): top, dress, jumpsuit,
  skirt, shorts, trousers; sleeves none / short / long by how far the mesh reaches sideways.

Reconstructions already in ``--work`` are reused (delete the folder to redo them).  Observations written by
hand below the "## Observations" heading of an existing ``results/real_heldout.md`` are kept.
"""
from __future__ import annotations

import argparse
import contextlib
import io
import json
import re
import sys
import time
from pathlib import Path

import numpy as np
import torch
from PIL import Image, ImageDraw
from scipy.spatial import cKDTree

from wordrobe_lite.cli import main as wordrobe
from wordrobe_lite.fileio import atomic_write_bytes, read_json, write_json, write_obj, write_png
from wordrobe_lite.garments import UNSEEN, build_garment
from wordrobe_lite.garments.real import heldout_real_garments
from wordrobe_lite.geometry.mesh import clean, load_mesh, sample_surface
from wordrobe_lite.geometry.topology import boundary_loops, major_parts
from wordrobe_lite.results import kept_observations
from wordrobe_lite.viz.render import render_views

REPO = Path(__file__).resolve().parents[1]
SAMPLES = 20_000
FRESH_SEED = 910_000  # seeds 910_001.. for the 7 unseen categories: never used by a training set


# ----------------------------------------------------------------------------------------------- measures
def chamfer_l1(rec, gt, n: int = SAMPLES, seed: int = 0) -> dict:
    """Mean L1 surface distances (mm) between two meshes, ``n`` samples each way."""
    pr = sample_surface(rec, n, seed)[0]
    pg = sample_surface(gt, n, seed)[0]
    acc = float(cKDTree(pg).query(pr)[0].mean())
    comp = float(cKDTree(pr).query(pg)[0].mean())
    return {"chamfer_mm": 500.0 * (acc + comp), "acc_mm": 1000.0 * acc, "comp_mm": 1000.0 * comp}


def shape_class(mesh, tpose: bool = False) -> tuple[str, str]:
    """(kind, sleeve) of a garment in the canonical frame (A-pose or T-pose) by its shape.

    Legs: no surface within 3 cm of the body's mid-plane (x = 0) in the lowest 30 % of the height (two
    separate legs), or a crotch (more than 2 % of the surface of the lower 60 % within 3 cm of the body axis).
    Upper-body garments reach above y = 1.15 m: with legs a jumpsuit, else a dress (long coats too) when they end
    below 0.78 m, else a top.  Bottoms: with legs trousers (hem below 0.45 m) or shorts, else a skirt.
    Sleeves (upper-body garments): the mesh reaches at most 0.23 m sideways (none), 0.44 m (short) or further
    (long) in the A-pose of the real set; 0.26 m and 0.62 m in the T-pose (``tpose``) of procedural garments.
    """
    p = sample_surface(mesh, 20_000, 0)[0]
    lo, hi = p[:, 1].min(), p[:, 1].max()
    band = p[(p[:, 1] > lo + 0.02) & (p[:, 1] < lo + 0.3 * (hi - lo))]
    lower = p[p[:, 1] < lo + 0.6 * (hi - lo)]
    mid = np.abs(band[:, 0]) < 0.03
    crotch = (np.abs(lower[:, 0]) < 0.03) & (np.abs(lower[:, 2] - np.median(lower[:, 2])) < 0.05)
    legs = bool(mid.mean() < 0.02 or crotch.mean() > 0.02)
    if hi > 1.15:
        kind = "jumpsuit" if legs else "dress" if lo < 0.78 else "top"
    else:
        kind = ("trousers" if lo < 0.45 else "shorts") if legs else "skirt"
    reach = float(np.abs(p[:, 0]).max())
    t_none, t_short = (0.26, 0.62) if tpose else (0.23, 0.44)
    sleeve = "none" if hi <= 1.15 or reach < t_none else "short" if reach < t_short else "long"
    return kind, sleeve


def topology(mesh) -> dict:
    m = clean(mesh, digits=6)
    return {"loops": len(boundary_loops(m)), "pieces": int(major_parts(m, 0.01))}


# ----------------------------------------------------------------------------------------------- run
def reconstruct(src: Path, out: Path, frame: str) -> dict:
    """``wordrobe reconstruct src --out out --frame frame --no-preview`` (reused if ``out`` exists); a ``frame``
    of the form ``F-raw`` adds ``--align none --raw`` (the garment taken where ``--frame F`` puts it, the mesh as
    MeshUDF gives it: what `wordrobe reconstruct` did before the alignment and the finish)."""
    log = out.with_suffix(".log")
    if out.is_file() and log.is_file():
        return read_json(log)
    t0 = time.time()
    buf = io.StringIO()
    preset, _, raw = frame.partition("-")
    extra = ["--align", "none", "--raw"] if raw == "raw" else []
    with contextlib.redirect_stdout(buf):
        rc = wordrobe(["reconstruct", str(src), "--out", str(out), "--frame", preset, "--no-preview", *extra])
    info = {"rc": rc, "seconds": round(time.time() - t0, 1), "stdout": buf.getvalue().strip().splitlines()}
    atomic_write_bytes(log, json.dumps(info).encode())
    return info


def evaluate(name: str, gt, meta: dict, work: Path, frames, cached: bool = False, tpose: bool = False) -> dict:
    src = work / f"{name}.obj"
    if not src.is_file():
        write_obj(src, gt, header=f"{name} (canonical metres)")
    gt = load_mesh(src)
    kind_in, sleeve_in = shape_class(gt, tpose)
    row = {"name": name, "kind": meta.get("kind"), "sleeve": meta.get("sleeve"), "garment": meta.get("garment"),
           "input": {**topology(gt), "faces": int(len(gt.faces)), "class": [kind_in, sleeve_in]}}
    for frame in frames:
        out = work / f"{name}__rec_{frame}.obj"
        if cached and not (out.is_file() and out.with_suffix(".log").is_file()):
            continue
        info = reconstruct(src, out, frame)
        rec = load_mesh(out)
        kind, sleeve = shape_class(rec, tpose)
        arm = re.search(r"sleeves (\d+) deg below horizontal", " ".join(info["stdout"]))
        legs = re.search(r"legs stand ([\d.]+) deg out, the body's ([\d.]+): fitted with the legs turned",
                         " ".join(info["stdout"]))
        row[frame] = {**chamfer_l1(rec, gt), **topology(rec), "faces": int(len(rec.faces)),
                      "class": [kind, sleeve], "same_kind": kind == kind_in, "same_sleeve": sleeve == sleeve_in,
                      "arms_raised_from_deg": int(arm.group(1)) if arm else None,
                      "legs_turned_from_deg": float(legs.group(1)) if legs else None, "seconds": info["seconds"],
                      "fit_rounds": sum("fit round" in ln for ln in info["stdout"]),
                      "y_range_m": [round(float(rec.vertices[:, 1].min()), 3),
                                    round(float(rec.vertices[:, 1].max()), 3)]}
        print(f"{name:32s} {frame:9s} CD {row[frame]['chamfer_mm']:6.1f} mm  loops {row[frame]['loops']:2d} "
              f"(in {row['input']['loops']:2d})  {kind}/{sleeve} (in {kind_in}/{sleeve_in})  {info['seconds']} s",
              flush=True)
    return row


# ----------------------------------------------------------------------------------------------- report
def summary(rows, frames) -> dict:
    out = {}
    for frame in frames:
        rs = [r for r in rows if frame in r]
        if not rs:
            continue
        out[frame] = {"n": len(rs), "chamfer_mm_mean": float(np.mean([r[frame]["chamfer_mm"] for r in rs])),
                      "chamfer_mm_median": float(np.median([r[frame]["chamfer_mm"] for r in rs])),
                      "same_kind": int(sum(r[frame]["same_kind"] for r in rs)),
                      "same_sleeve": int(sum(r[frame]["same_sleeve"] for r in rs)),
                      "same_loops": int(sum(r[frame]["loops"] == r["input"]["loops"] for r in rs))}
    return out


def _pose_cell(e: dict) -> str:
    """What the import and the fit did to the pose: sleeves raised to the T-pose, legs fitted at the body's stance."""
    out = []
    if e.get("arms_raised_from_deg"):
        out.append(f"arms raised from {e['arms_raised_from_deg']} deg")
    if e.get("legs_turned_from_deg"):
        out.append(f"legs fitted at the body's stance (from {e['legs_turned_from_deg']:.1f} deg)")
    return "; ".join(out) or "as given"


def table(rows, frames) -> list[str]:
    head = "| garment | kind / sleeve | loops in | " + " | ".join(
        f"{f}: CD mm (acc/comp) | loops | pieces | class | pose" for f in frames) + " |"
    lines = [head, "|" + "---|" * (3 + 5 * len(frames))]
    yn = {True: "", False: " **x**"}
    for r in rows:
        cells = [f"{r['name']} ({r['garment']})", f"{r['kind']} / {r['sleeve']}",
                 f"{r['input']['loops']} ({r['input']['pieces']} pc)"]
        for f in frames:
            if f not in r:
                cells += ["(not run)", "", "", "", ""]
                continue
            e = r[f]
            cells += [f"{e['chamfer_mm']:.1f} ({e['acc_mm']:.1f}/{e['comp_mm']:.1f})", str(e["loops"]),
                      str(e["pieces"]), f"{e['class'][0]}{yn[e['same_kind']]} / {e['class'][1]}{yn[e['same_sleeve']]}",
                      _pose_cell(e)]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def write_report(real, fresh, frames, md: Path, js: Path, png_rel: str) -> None:
    result = {"samples_each_way": SAMPLES, "frames": list(frames),
              "summary": {"real": summary(real, frames), "procedural_unseen": summary(fresh, ("canonical",))},
              "real": real, "procedural_unseen": fresh,
              "command": "nice python experiments/eval_real_heldout.py " + " ".join(sys.argv[1:])}
    write_json(js, result)
    notes = kept_observations(md)            # read before the page is rewritten
    s = result["summary"]
    lines = ["# Reconstruction of held-out real garments", "",
             f"{len(real)} real garments of the MakeHuman clothes libraries (`wordrobe_lite.garments.real`, never "
             "trained on; A-pose, canonical metres) and 7 fresh procedural garments of the unseen categories "
             f"(seeds {FRESH_SEED + 1}..{FRESH_SEED + 7}), each reconstructed by `wordrobe reconstruct IN.obj --out "
             "OUT.obj --frame F` with the shipped model and default settings (resolution 128, 100 fitting steps "
             "with the similarity alignment onto the model's body, the finish of `meshing.cleanup.finish_garment`, "
             "category guessed from the file name, arm pose auto).  `canonical` is the right frame for these files; "
             "`auto` places the garment by its bounding box; `auto-raw` is `auto` with `--align none --raw`: no "
             "alignment, the mesh as MeshUDF gives it.  CD: mean L1 surface distance, 20k samples each way, "
             "mm, (acc: reconstruction -> input, comp: input -> reconstruction) / 2.  Loops: boundary loops after "
             "welding; pieces: parts with at least 1 % of the area.  Arms raised: the importer found A-pose sleeves and "
             "raised them to the T-pose before encoding (and lowered them again in the output).  Class: kind / "
             "sleeves of the reconstruction by a shape rule (`shape_class`), **x** where it differs from the "
             "input's.  Picture: "
             f"`{png_rel}`.  Made by `experiments/eval_real_heldout.py`.", "", "## Summary", "",
             "| set | frame | n | CD mean (mm) | CD median (mm) | same kind | same sleeves | same loops |",
             "|---|---|---|---|---|---|---|---|"]
    for label, key in (("real", "real"), ("procedural unseen", "procedural_unseen")):
        for f, e in s[key].items():
            lines.append(f"| {label} | {f} | {e['n']} | {e['chamfer_mm_mean']:.1f} | {e['chamfer_mm_median']:.1f} | "
                         f"{e['same_kind']}/{e['n']} | {e['same_sleeve']}/{e['n']} | {e['same_loops']}/{e['n']} |")
    lines += ["", "## Real garments", ""] + table(real, frames)
    lines += ["", "## Procedural garments, unseen categories (canonical frame)", ""] + table(fresh, ("canonical",))
    lines += ["", notes]
    atomic_write_bytes(md, ("\n".join(lines) + "\n").encode())


# front-view windows (m) and cell sizes (h, w): every cell of a strip at one scale, so heights compare
EXTENT, CELL = (-0.6, 0.6, 0.0, 1.66), (249, 180)               # real garments, A-pose
EXTENT_T, CELL_T = (-0.9, 0.9, 0.0, 1.66), (166, 180)           # procedural garments, T-pose
GUIDES = {"waist": 1.07, "neck": 1.47}  # canonical landmarks (garments.frame), drawn as faint lines


def picture(real, fresh, frames, work: Path, out: Path) -> None:
    """Front views at one scale: input | reconstruction per frame, real garments first, then procedural ones."""
    label_h = 30
    per_row = 4

    def strip(rows, fr, extent, size):
        h, w = size
        n = 1 + len(fr)
        nrows = (len(rows) + per_row - 1) // per_row
        img = Image.new("RGB", (per_row * n * w + (per_row - 1) * 8, nrows * (h + label_h)), (255, 255, 255))
        draw = ImageDraw.Draw(img)
        for k, r in enumerate(rows):
            rr, cc = divmod(k, per_row)
            x0, y0 = cc * (n * w + 8), rr * (h + label_h)
            meshes = [("input", load_mesh(work / f"{r['name']}.obj"))]
            meshes += [(f, load_mesh(work / f"{r['name']}__rec_{f}.obj")) for f in fr if f in r]
            draw.text((x0 + 3, y0 + 2), f"{r['name'][:40]}", fill=(0, 0, 0))
            for j, (lab, m) in enumerate(meshes):
                view = render_views(m, views=("front",), size=(h, w), extent=extent)[0]
                cell = Image.fromarray(view)
                cd = ImageDraw.Draw(cell)
                for yv in GUIDES.values():
                    py = int(round((extent[3] - yv) / (extent[3] - extent[2]) * h))
                    cd.line([(0, py), (6, py)], fill=(200, 60, 60))
                    cd.line([(w - 7, py), (w - 1, py)], fill=(200, 60, 60))
                img.paste(cell, (x0 + j * w, y0 + label_h))
                text = lab if lab == "input" else f"{lab} {r[lab]['chamfer_mm']:.0f}mm {'/'.join(r[lab]['class'])}"
                draw.text((x0 + j * w + 3, y0 + 15), text, fill=(90, 90, 90) if lab == "input" else (0, 0, 160))
        return img

    parts = [strip(real, frames, EXTENT, CELL), strip(fresh, ("canonical",), EXTENT_T, CELL_T)]
    width = max(p.width for p in parts)
    canvas = Image.new("RGB", (width, sum(p.height for p in parts) + 24), (255, 255, 255))
    canvas.paste(parts[0], (0, 0))
    ImageDraw.Draw(canvas).text((3, parts[0].height + 6), "procedural garments of the unseen categories "
                                "(fresh seeds, T-pose)", fill=(0, 0, 0))
    canvas.paste(parts[1], (0, parts[0].height + 24))
    write_png(out, canvas)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", default="/tmp/wordrobe_real_heldout", help="inputs and reconstructions (reused)")
    ap.add_argument("--frames", nargs="+", default=["canonical", "auto"])
    ap.add_argument("--only", nargs="*", default=None, help="only these garment names (no report written)")
    ap.add_argument("--no-fresh", action="store_true", help="skip the procedural garments")
    ap.add_argument("--cached", action="store_true",
                    help="reconstruct nothing: report the reconstructions already in --work")
    ap.add_argument("--md", default=str(REPO / "results" / "real_heldout.md"))
    ap.add_argument("--json", default=str(REPO / "results" / "real_heldout.json"))
    ap.add_argument("--png", default=str(REPO / "docs" / "real_heldout.png"))
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    real = [evaluate(n, m, meta, work, args.frames, args.cached) for n, m, meta in heldout_real_garments()
            if not args.only or n in args.only]
    real = [r for r in real if any(f in r for f in args.frames)]
    fresh = []
    if not args.no_fresh:
        for k, cat in enumerate(UNSEEN, start=1):
            name = f"procedural_{cat}"
            if args.only and name not in args.only:
                continue
            gt = None if (work / f"{name}.obj").is_file() else build_garment(cat, FRESH_SEED + k).mesh
            meta = {"kind": cat, "sleeve": "-", "garment": f"seed {FRESH_SEED + k}"}
            row = evaluate(name, gt, meta, work, ("canonical",), args.cached, tpose=True)
            if "canonical" in row:
                fresh.append(row)
    if args.only:
        return
    md, png = Path(args.md), Path(args.png)
    picture(real, fresh, args.frames, work, png)
    write_report(real, fresh, args.frames, md, Path(args.json), png.relative_to(REPO).as_posix()
                 if png.is_relative_to(REPO) else str(png))
    print(f"wrote {md}, {args.json}, {png}")


if __name__ == "__main__":
    main()
