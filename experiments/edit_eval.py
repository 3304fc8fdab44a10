"""Does CLIP-arithmetic editing do what the words say, and leave the rest alone?  (WordRobe §3.4; notebook 03)

For fresh procedural garments (seeds never used in training) of the edited kinds:

* **"longer"** on skirts and dresses: the edit is right when the decoded hem (2nd percentile of y,
  `prompt_suite.geometry_measures`) moves DOWN by more than one voxel; the rest is the part above the hip line;
* **"sleeveless"** on t-shirts: right when the sleeve reach (99th percentile of |x|) shrinks by more than one voxel;
  the rest is the torso (|x| < 0.18 m).

Each edit is compared with the *decoded original* (both at ``--resolution``), so the numbers measure the edit and
not the reconstruction.  "Rest change" is the symmetric mean nearest-neighbour distance (mm) between the two decoded
meshes' surface points inside the rest region.  Every feature prompt is run with top-k (``--k``) and with all
dimensions (k = L: plain ``MLP_map(ψ_edit)``), which shows what the top-k restriction buys.

    python experiments/edit_eval.py [--per-category 3] [--resolution 96] [--threads 2]
        [--json results/text_editing.json] [--md results/text_editing.md]
"""
from __future__ import annotations

import argparse
import itertools
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]

EDITS = {
    "longer": {"categories": ("skirt_2_panels", "skirt_4_panels", "skirt_8_panels", "dress", "dress_sleeveless"),
               "measure": "hem_height", "sign": -1, "prompts": ("longer", "ankle-length")},
    "sleeveless": {"categories": ("tee",), "measure": "sleeve_reach", "sign": -1,
                   "prompts": ("sleeveless", "a sleeveless top")},
}


def rest_change_mm(a, b, edit: str, n: int = 20_000, seed: int = 0) -> float | None:
    """Symmetric mean nearest-neighbour distance (mm) between meshes ``a`` and ``b`` inside the rest region."""
    from scipy.spatial import cKDTree

    from wordrobe_lite.garments.frame import frame

    fr = frame()

    def pts(m):
        p = np.asarray(m.sample(n, seed=seed) if hasattr(m, "sample") else m, np.float64)
        keep = p[:, 1] > fr.hip_y if edit == "longer" else np.abs(p[:, 0]) < 0.18
        return p[keep]

    pa, pb = pts(a), pts(b)
    if len(pa) < 50 or len(pb) < 50:
        return None
    d = 0.5 * (cKDTree(pb).query(pa)[0].mean() + cKDTree(pa).query(pb)[0].mean())
    return float(1000 * d)


def main(argv=None) -> None:
    import torch

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--per-category", type=int, default=3)
    ap.add_argument("--resolution", type=int, default=96)
    ap.add_argument("--k", type=int, default=7)
    ap.add_argument("--w", type=float, nargs="+", default=[0.5, 0.3])
    ap.add_argument("--seed", type=int, default=9000, help="first garment seed (fresh: training uses small seeds)")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--json", default=str(REPO / "results" / "text_editing.json"))
    ap.add_argument("--md", default=str(REPO / "results" / "text_editing.md"))
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    from wordrobe_lite.fileio import atomic_write_bytes, write_json
    from wordrobe_lite.geometry.frame import NET_SCALE
    from wordrobe_lite.garments import build_garment
    from wordrobe_lite.text.edit import edit_latent, garment_embedding
    from wordrobe_lite.text.garment import Text2Garment
    from wordrobe_lite.text.prompt_suite import geometry_measures

    t2g = Text2Garment.load()
    L = int(t2g.space.config.latent_dim)
    voxel = 2.0 / args.resolution / NET_SCALE  # one MeshUDF voxel in metres
    rows = []
    t0 = time.time()
    for edit, spec in EDITS.items():
        for cat in spec["categories"]:
            for i in range(args.per_category):
                seed = args.seed + i
                g = build_garment(cat, seed)
                z = t2g.space.encode(g.mesh, seed=seed)
                psi = garment_embedding(t2g.embedder, g.mesh, t2g.mapping.config.image_size, seed=seed)
                base = t2g.space.decode(z, resolution=args.resolution)
                m0 = geometry_measures(base)[spec["measure"]]
                for prompt, w, k in itertools.product(spec["prompts"], args.w, (args.k, L)):
                        e = edit_latent(t2g, z, psi, prompt, w=w, k=k)
                        mesh = t2g.space.decode(e.z, resolution=args.resolution)
                        m1 = geometry_measures(mesh)[spec["measure"]]
                        delta = None if m0 is None or m1 is None else float(m1 - m0)
                        row = {"edit": edit, "category": cat, "seed": seed, "prompt": prompt, "w": w, "k": k,
                               "delta_m": delta, "right": bool(delta is not None and spec["sign"] * delta > voxel),
                               "rest_mm": rest_change_mm(base, mesh, edit) if len(mesh.faces) else None,
                               "latent_change": float(np.linalg.norm(e.z - z))}
                        rows.append(row)
                        print(f"[{time.time() - t0:5.0f}s] {edit:10s} {cat:16s} {seed} {prompt!r:20s} w={w} k={k:2d} "
                              f"delta={delta if delta is None else round(delta, 3)} right={row['right']} "
                              f"rest={row['rest_mm'] if row['rest_mm'] is None else round(row['rest_mm'], 1)} mm",
                              flush=True)
    summary = []
    for edit, spec in EDITS.items():
        for prompt, w, k in itertools.product(spec["prompts"], args.w, (args.k, L)):
                rs = [r for r in rows if r["edit"] == edit and r["prompt"] == prompt and r["w"] == w and r["k"] == k]
                rest = [r["rest_mm"] for r in rs if r["rest_mm"] is not None]
                deltas = [r["delta_m"] for r in rs if r["delta_m"] is not None]
                summary.append({"edit": edit, "prompt": prompt, "w": w, "k": k, "n": len(rs),
                                "right": float(np.mean([r["right"] for r in rs])),
                                "mean_delta_m": float(np.mean(deltas)) if deltas else None,
                                "rest_mm": float(np.mean(rest)) if rest else None})
    cmd = "python experiments/edit_eval.py " + " ".join(argv if argv is not None else __import__("sys").argv[1:])
    out = {"command": cmd.strip(), "resolution": args.resolution, "w": args.w, "k": args.k, "voxel_m": voxel,
           "mapping": t2g.mapping.identity(), "summary": summary, "rows": rows}
    write_json(args.json, out)
    lines = ["# CLIP-arithmetic editing: does the garment move the intended way?", "",
             f"`{out['command']}` (fresh garments, seeds from {args.seed}; {args.per_category} per category; MeshUDF "
             f"at {args.resolution}). A 'right' edit moves the measure the intended way by more than "
             f"one voxel ({1000 * voxel:.0f} mm); 'rest' is how far the unedited region moved (mm, symmetric mean "
             "nearest-neighbour distance between the decoded original and the edited garment).", "",
             "| edit | feature prompt | w | k | garments | right | mean change of the measure (mm) | rest (mm) |",
             "|---|---|---:|---:|---:|---:|---:|---:|"]
    for s in summary:
        md = "" if s["mean_delta_m"] is None else f"{1000 * s['mean_delta_m']:+.0f}"
        rest = "" if s["rest_mm"] is None else f"{s['rest_mm']:.1f}"
        lines.append(f"| {s['edit']} ({EDITS[s['edit']]['measure']}) | {s['prompt']} | {s['w']} | {s['k']} | {s['n']} | "
                     f"{100 * s['right']:.0f} % | {md} | {rest} |")
    atomic_write_bytes(args.md, ("\n".join(lines) + "\n").encode())
    print("\n".join(lines))


if __name__ == "__main__":
    main()
