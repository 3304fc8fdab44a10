"""Do the edits do what the words say, and leave the rest alone?  Two methods side by side (notebook 03).

* **clip**: WordRobe's CLIP arithmetic (§3.4, `wordrobe_lite.text.edit.edit_latent`: mix the garment's embedding
  with the feature prompt's, map it, change the top-k latent dimensions), with the feature prompt of each edit;
* **directions**: latent attribute directions fitted on the procedural generator's design parameters
  (`wordrobe_lite.latent.directions`, the shipped ``wordrobe_lite/assets/edit_directions.npz``).

For each of the eight edits, ``--per-edit`` fresh procedural garments (seeds from ``--seed``, never used by the bank
of the directions nor by the mapping's training) of the categories the edit applies to, encoded with the latent
model (`LatentSpace.encode`), edited by both methods and decoded at ``--resolution``.  Each edit is compared with
the *decoded original*, so the numbers measure the edit and not the reconstruction:

* **longer / shorter**: the hem (2nd percentile of y, `prompt_suite.geometry_measures`) moves down / up by more
  than one voxel.  Garments whose hem has no room for one step of the directions (0.15 m) inside their category's
  range are skipped (a floor-length skirt cannot get longer).  Rest: the cloth 0.1 m above both hems;
* **looser / tighter**: the girth where the ease acts (`wordrobe_lite.latent.directions.ease_measure`, the measure
  the ease steps are calibrated with on the bank) moves out / in by more than one voxel: the front-to-back extent
  (95th - 5th percentile of z) of the cloth within 0.25 m of the body axis between the waist and the chest (tops) or
  in the 0.15 m above the hem (skirts and dresses: flare); for trousers and jumpsuits the width across both legs
  (97.5th - 2.5th percentile of x) between the hem and the knee (the 0.12 m above the hem for shorts), since the
  generator's ``leg_ease`` puts the extra room outwards (the legs stay apart) and the latent model decodes the
  legs' depth with a floor (module docstring of the directions).  The same room rule as for the hem, with the
  nominal step (``ease_share`` of the range; the calibrated multiple scales the latent step, not what it means).
  Rest: how far the hem and the sleeve reach move (mm, mean);
* **add / remove the sleeves**: the sleeve reach (99th percentile of |x| above the waist, T-pose) ends above / below
  0.30 m (the shoulder is at 0.20 m) having moved by more than one voxel.  Rest: the torso (|x| < 0.18 m, below
  the neck);
* **add / remove the hood**: the cloth above the neck (99.5th percentile of y minus the neck height) ends above /
  below 0.20 m, having moved by more than one voxel.  Rest: the cloth below the shoulders.

Part edits count only garments whose decoded original is in the starting state (the latent model decodes some
sleeveless hooded jackets without their hood: those cannot lose it); the skipped ones are reported.  "Rest" is the
symmetric mean nearest-neighbour distance (mm) between the two decoded meshes' surface points inside the rest region;
"edit" is the mean |change| of the edit's own measure (mm).

    python experiments/edit_eval.py [--per-edit 20] [--resolution 64] [--threads 1]
        [--json results/text_editing.json] [--md results/text_editing.md]
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import torch
from scipy.spatial import cKDTree

from wordrobe_lite.fileio import atomic_write_bytes, write_json
from wordrobe_lite.garments import build_garment
from wordrobe_lite.garments.frame import frame
from wordrobe_lite.garments.params import param_space
from wordrobe_lite.geometry.frame import NET_SCALE
from wordrobe_lite.latent.directions import (
    GROUP_PARAMS,
    PART_PRESENT,
    ease_measure,
    group_of,
    load_directions,
    part_measure,
)
from wordrobe_lite.text.edit import edit_latent, garment_embedding
from wordrobe_lite.text.garment import Text2Garment
from wordrobe_lite.text.prompt_suite import geometry_measures

REPO = Path(__file__).resolve().parents[1]
FR = frame()
LENGTH_CATS = ("skirt_2_panels", "skirt_4_panels", "skirt_8_panels", "dress", "dress_sleeveless", "tee", "jacket",
               "pants_straight_sides", "wb_pants_straight", "jumpsuit")
SUITE = {
    "longer": {"cats": LENGTH_CATS, "measure": "hem", "sign": -1, "clip": "longer"},
    "shorter": {"cats": LENGTH_CATS, "measure": "hem", "sign": +1, "clip": "shorter"},
    "looser": {"cats": LENGTH_CATS, "measure": "girth", "sign": +1, "clip": "loose"},
    "tighter": {"cats": LENGTH_CATS, "measure": "girth", "sign": -1, "clip": "tight"},
    "add sleeves": {"cats": ("tee_sleeveless", "jacket_sleeveless", "dress_sleeveless", "jumpsuit_sleeveless",
                             "jacket_hood_sleeveless"), "measure": "sleeves", "sign": +1, "clip": "with long sleeves"},
    "remove the sleeves": {"cats": ("tee", "jacket", "dress", "jumpsuit", "jacket_hood"), "measure": "sleeves",
                           "sign": -1, "clip": "sleeveless"},
    "add a hood": {"cats": ("tee", "jacket", "jacket_sleeveless"), "measure": "hood", "sign": +1, "clip": "with a hood"},
    "remove the hood": {"cats": ("tee_hood", "jacket_hood", "jacket_hood_sleeveless"), "measure": "hood", "sign": -1,
                        "clip": "without a hood"},
}


def measure(mesh, kind: str, group: str) -> float | None:
    if len(mesh.vertices) == 0:
        return None
    if kind in ("sleeves", "hood"):
        return part_measure(mesh, kind, FR)
    return geometry_measures(mesh)["hem_height"] if kind == "hem" else ease_measure(mesh, group, FR)


def chamfer_mm(a, b, keep, n: int = 20_000, seed: int = 0) -> float | None:
    """Symmetric mean nearest-neighbour distance (mm) between the meshes' surface points where ``keep(points)``."""
    if len(a.faces) == 0 or len(b.faces) == 0:
        return None
    pa, pb = (np.asarray(m.sample(n, seed=seed), np.float64) for m in (a, b))
    pa, pb = pa[keep(pa)], pb[keep(pb)]
    if len(pa) < 50 or len(pb) < 50:
        return None
    return float(500 * (cKDTree(pb).query(pa)[0].mean() + cKDTree(pa).query(pb)[0].mean()))


def rest_mm(base, mesh, kind: str, group: str) -> float | None:
    """How far the garment moved outside the edited region (module docstring)."""
    if kind == "hem":
        top = max(geometry_measures(base)["hem_height"], geometry_measures(mesh)["hem_height"]) + 0.1
        return chamfer_mm(base, mesh, lambda p: p[:, 1] > top)
    if kind == "sleeves":
        return chamfer_mm(base, mesh, lambda p: (np.abs(p[:, 0]) < 0.18) & (p[:, 1] < FR.neck_y - 0.05))
    if kind == "hood":
        return chamfer_mm(base, mesh, lambda p: p[:, 1] < FR.shoulder_y - 0.05)
    if len(mesh.vertices) == 0:
        return None
    a, b = geometry_measures(base), geometry_measures(mesh)
    return float(500 * (abs(a["hem_height"] - b["hem_height"]) + abs(part_measure(base, "sleeves", FR)
                                                                      - part_measure(mesh, "sleeves", FR))))


def has_room(category: str, params: dict, kind: str, sign: int, config: dict) -> bool:
    """Whether one step of the directions keeps the parameter inside its category's range."""
    name = GROUP_PARAMS[group_of(category)][0 if kind == "hem" else 1]
    spec = param_space(category)[name]
    lo, hi = spec["low"], spec["high"]
    if kind == "hem":
        step = config["hem_step"]
        return params[name] - step >= lo if sign < 0 else params[name] + step <= hi
    step = config["ease_share"] * (hi - lo)
    return params[name] + step <= hi if sign > 0 else params[name] - step >= lo


def right(kind: str, sign: int, m0, m1, voxel: float) -> bool:
    if m0 is None or m1 is None or sign * (m1 - m0) <= voxel:
        return False
    if kind in ("sleeves", "hood"):
        return (m1 > PART_PRESENT[kind]) == (sign > 0)
    return True


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--per-edit", type=int, default=20)
    ap.add_argument("--resolution", type=int, default=64)
    ap.add_argument("--k", type=int, default=7)
    ap.add_argument("--w", type=float, default=0.5)
    ap.add_argument("--seed", type=int, default=960000, help="first garment seed (fresh: the bank and the mapping "
                                                              "use garment_seed(0, category, i))")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--json", default=str(REPO / "results" / "text_editing.json"))
    ap.add_argument("--md", default=str(REPO / "results" / "text_editing.md"))
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    t2g = Text2Garment.load()
    space = t2g.space
    dirs = load_directions(None, t2g.latent_id)
    voxel = 2.0 / args.resolution / NET_SCALE  # one MeshUDF voxel in metres
    rows, skipped = [], {}
    t0 = time.time()
    for e_i, (edit, spec) in enumerate(SUITE.items()):
        kind, sign = spec["measure"], spec["sign"]
        seed, n = args.seed + 1000 * e_i, 0
        skipped[edit] = 0
        while n < args.per_edit:
            cat = spec["cats"][(seed - args.seed) % len(spec["cats"])]
            seed += 1
            g = build_garment(cat, seed)
            group = group_of(cat)
            if kind in ("hem", "girth") and not has_room(cat, g.params, kind, sign, dirs.config):
                continue
            z = space.encode(g.mesh, seed=seed)
            base = space.decode(z, resolution=args.resolution)
            m0 = measure(base, kind, group)
            if kind in ("sleeves", "hood") and (m0 is None or (m0 > PART_PRESENT[kind]) == (sign > 0)):
                skipped[edit] += 1
                continue
            n += 1
            psi = garment_embedding(t2g.embedder, g.mesh, t2g.mapping.config.image_size, seed=seed)
            for method in ("directions", "clip"):
                try:
                    if method == "directions":
                        z1, error = dirs.edit(z, edit).z, None
                    else:
                        z1, error = edit_latent(t2g, z, psi, spec["clip"], w=args.w, k=args.k).z, None
                except ValueError as exc:        # the directions refuse an edit they read as not applying
                    z1, error = z, str(exc)
                mesh = space.decode(z1, resolution=args.resolution)
                m1 = measure(mesh, kind, group)
                row = {"edit": edit, "method": method, "category": cat, "seed": seed, "before": m0, "after": m1,
                       "delta_m": None if m0 is None or m1 is None else float(m1 - m0),
                       "right": right(kind, sign, m0, m1, voxel), "error": error,
                       "rest_mm": rest_mm(base, mesh, kind, group), "latent_change": float(np.linalg.norm(z1 - z))}
                rows.append(row)
                print(f"[{time.time() - t0:5.0f}s] {edit:18s} {method:10s} {cat:22s} {seed} "
                      f"{m0 if m0 is None else round(m0, 3)} -> {m1 if m1 is None else round(m1, 3)} "
                      f"right={row['right']} rest={row['rest_mm'] if row['rest_mm'] is None else round(row['rest_mm'], 1)}"
                      f"{' ERROR ' + error[:60] if error else ''}", flush=True)
    summary = []
    for edit, spec in SUITE.items():
        for method in ("directions", "clip"):
            rs = [r for r in rows if r["edit"] == edit and r["method"] == method]
            rest = [r["rest_mm"] for r in rs if r["rest_mm"] is not None]
            deltas = [r["delta_m"] for r in rs if r["delta_m"] is not None]
            summary.append({"edit": edit, "method": method, "measure": spec["measure"],
                            "prompt": edit if method == "directions" else spec["clip"], "n": len(rs),
                            "skipped": skipped[edit], "right": float(np.mean([r["right"] for r in rs])),
                            "mean_delta_m": float(np.mean(deltas)) if deltas else None,
                            "edit_mm": float(1000 * np.mean(np.abs(deltas))) if deltas else None,
                            "rest_mm": float(np.mean(rest)) if rest else None,
                            "refused": int(sum(r["error"] is not None for r in rs))})
    cmd = "python experiments/edit_eval.py " + " ".join(argv if argv is not None else sys.argv[1:])
    out = {"command": cmd.strip(), "resolution": args.resolution, "w": args.w, "k": args.k, "voxel_m": voxel,
           "seconds": round(time.time() - t0), "mapping": t2g.mapping.identity(),
           "directions": {"identity": dirs.identity, "config": dirs.config}, "summary": summary, "rows": rows}
    write_json(args.json, out)
    lines = ["# Editing with words: does the garment move the intended way?", "",
             (f"`{out['command']}`: {args.per_edit} fresh procedural garments per edit (seeds from {args.seed}, never "
             f"in the directions' bank nor the mapping's training), encoded, edited by both methods and decoded "
             f"(MeshUDF at {args.resolution}). *clip*: the paper's CLIP arithmetic (w {args.w}, k {args.k}) with the "
             "feature prompt shown; *directions*: latent attribute directions fitted on the generator's design "
             "parameters (`wordrobe_lite.latent.directions`). A 'right' edit moves its measure the intended way "
             f"by more than one voxel ({1000 * voxel:.0f} mm), and an added or removed part must end present "
             "(sleeves reaching past 0.30 m, a hood 0.20 m above the neck) or absent. 'edit' is the mean |change| of "
             "the measure, 'rest' how far the garment moved outside the edited region (symmetric mean "
             "nearest-neighbour distance; for looser/tighter: how far the hem and sleeve reach moved); both mm. "
             "Looser/tighter measure the girth where the ease acts (`ease_measure`; for trousers and jumpsuits the "
             "width across both legs below the knee). The measures and regions are in the script's docstring."), "",
             "| edit (measure) | method | feature prompt | garments | right | mean change (mm) | edit (mm) | rest (mm) |",
             "|---|---|---|---:|---:|---:|---:|---:|"]
    for s in summary:
        md = "" if s["mean_delta_m"] is None else f"{1000 * s['mean_delta_m']:+.0f}"
        ed = "" if s["edit_mm"] is None else f"{s['edit_mm']:.0f}"
        rest = "" if s["rest_mm"] is None else f"{s['rest_mm']:.1f}"
        lines.append(f"| {s['edit']} ({s['measure']}) | {s['method']} | {s['prompt']} | {s['n']} | "
                     f"{100 * s['right']:.0f} % | {md} | {ed} | {rest} |")
    skipped_txt = ", ".join(f"{e}: {k}" for e, k in skipped.items() if k)
    if skipped_txt:
        lines += ["", (f"Garments skipped because their decoded original was already in the edit's end state: "
                      f"{skipped_txt}.")]
    lines += ["", f"{out['seconds']} s on {args.threads} thread(s)."]
    atomic_write_bytes(args.md, ("\n".join(lines) + "\n").encode())
    print("\n".join(lines))


if __name__ == "__main__":
    main()
