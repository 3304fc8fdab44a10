"""Reconstruct the real garments of ``../shared/real_garments`` with a latent model (the paper's Table 1
CLOTH3D analogue: garments made by people, in A-pose, never seen in training) and write
``results/latent_default_real.json`` plus a figure (input | reconstruction) under ``docs/``.

    python experiments/evaluate_real.py [--model pretrained|RUN] [--dir ../shared/real_garments]
        [--resolution 128] [--json results/latent_default_real.json] [--png docs/latent_real.png]

Each mesh is aligned to the canonical frame (``wordrobe_lite.garments.io.prepare_mesh``, frame, units and arm
pose detected: the A-pose tops get their sleeves raised to the T-pose, ``arm_angle_deg``), encoded, decoded with
MeshUDF and compared in network units: CD (squared) and P2S (reconstruction -> input), next to two fixed
baselines: the decoded mean training code and a constant open cylinder.  With ``--refine N`` (default 100) each
code is also fitted to its garment (`latent.fit.fit_and_decode`: N steps, more while the mesh has pieces the
garment lacks) and decoded again: ``refined_cd`` / ``refined_p2s``.
"""
from __future__ import annotations

import argparse
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def cylinder(radius: float = 0.2, y0: float = 0.5, y1: float = 1.4, n: int = 48, m: int = 24):
    """The constant open cylinder baseline (canonical metres): radius 0.2 m, y from 0.5 to 1.4 m."""
    import numpy as np
    import trimesh

    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    ys = np.linspace(y0, y1, m)
    v = np.array([[radius * np.cos(a), y, radius * np.sin(a)] for y in ys for a in t])
    f = []
    for j in range(m - 1):
        for i in range(n):
            a, b, c, d = j * n + i, j * n + (i + 1) % n, (j + 1) * n + i, (j + 1) * n + (i + 1) % n
            f += [[a, c, b], [b, c, d]]
    return trimesh.Trimesh(v, np.array(f), process=False)


def main(argv=None) -> None:
    import torch

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default="pretrained")
    ap.add_argument("--dir", default=str(REPO.parent / "shared" / "real_garments"))
    ap.add_argument("--resolution", type=int, default=128)
    ap.add_argument("--samples", type=int, default=10_000)
    ap.add_argument("--json", default=str(REPO / "results" / "latent_default_real.json"))
    ap.add_argument("--png", default=str(REPO / "docs" / "latent_real.png"))
    ap.add_argument("--fresh-png", default=str(REPO / "docs" / "latent_fresh.png"),
                    help="also draw fresh procedural garments (new seeds; unseen and seen categories) and their "
                         "reconstructions here ('' to skip)")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--refine", type=int, default=100,
                    help="also fit each code by this many steps (LatentSpace.fit) and report refined_cd/p2s (0: skip)")
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    from wordrobe_lite.fileio import write_json
    from wordrobe_lite.garments.io import prepare_mesh
    from wordrobe_lite.geometry.mesh import to_network_mesh
    from wordrobe_lite.geometry.metrics import chamfer_distance, point_to_surface
    from wordrobe_lite.latent import LatentSpace
    from wordrobe_lite.latent.evaluate import reconstruction_errors
    from wordrobe_lite.viz.render import gallery

    space = LatentSpace.pretrained() if args.model == "pretrained" else LatentSpace.load(args.model)
    files = sorted(Path(args.dir).glob("*.obj"))
    if not files:
        raise SystemExit(f"no .obj files in {args.dir}")
    mean_mesh = space.decode(space.latent_mean, resolution=args.resolution)
    cyl = cylinder()
    rows, items = [], []
    for i, path in enumerate(files):
        gt, cat, report = prepare_mesh(path)
        row, rec, _ = reconstruction_errors(space, gt, resolution=args.resolution, seed=i, n_samples=args.samples)
        gt_n = to_network_mesh(gt)
        for name, m in (("mean", mean_mesh), ("cylinder", cyl)):
            mn = to_network_mesh(m)
            row[f"{name}_cd"] = chamfer_distance(mn, gt_n, n=args.samples, seed=i)
            row[f"{name}_p2s"] = point_to_surface(mn, gt_n, n=args.samples, seed=i)
        items += [(f"{path.stem} input", gt), ("encoder", rec)]
        if args.refine:
            fitted, rec_f, _ = reconstruction_errors(space, gt, resolution=args.resolution, seed=i,
                                                     n_samples=args.samples, refine=args.refine)
            row.update(refined_cd=fitted["cd"], refined_p2s=fitted["p2s"])
            items.append((f"fitted ({args.refine} steps)", rec_f))
        rows.append({"file": path.name, "category_guess": cat, "frame": report.get("frame"),
                     "arm_angle_deg": report.get("arm_angle_deg"), **row})
        print(f"{path.name:28s} CD {row['cd'] * 1e4:7.1f}e-4 P2S {row['p2s']:.4f} | mean garment CD "
              f"{row['mean_cd'] * 1e4:7.1f}e-4 P2S {row['mean_p2s']:.4f} | cylinder CD {row['cylinder_cd'] * 1e4:7.1f}e-4"
              + (f" | fitted CD {row['refined_cd'] * 1e4:7.1f}e-4 P2S {row['refined_p2s']:.4f}" if args.refine else ""),
              flush=True)

    def mean(k):
        return float(sum(r[k] for r in rows) / len(rows))

    keys = ("cd", "p2s", "mean_cd", "mean_p2s", "cylinder_cd", "cylinder_p2s")
    result = {"format": "wordrobe_lite.latent_real_eval", "version": 1, "model": args.model,
              "resolution": args.resolution, "n_samples": args.samples, "units": "network (CD squared)",
              "refine": args.refine,
              "overall": {k: mean(k) for k in keys + (("refined_cd", "refined_p2s") if args.refine else ())},
              "garments": rows,
              "command": "python experiments/evaluate_real.py --model pretrained --resolution %d --refine %d"
                         % (args.resolution, args.refine)}
    write_json(args.json, result)
    gallery(items, args.png, views=("front", "side"), size=160, ncols=6 if args.refine else 4)
    print("overall", result["overall"])
    if args.fresh_png:
        from wordrobe_lite.garments import build_garment

        fresh = [("tee_hood", 900_001), ("dress", 900_002), ("jumpsuit", 900_006), ("jacket_sleeveless", 900_007),
                 ("tee", 900_003), ("pants_straight_sides", 900_004), ("skirt_4_panels", 900_005),
                 ("dress_sleeveless", 900_008)]
        items = []
        for cat, seed in fresh:
            gt = build_garment(cat, seed).mesh
            items += [(f"{cat} (new seed)", gt), ("encoder", space.reconstruct(gt, resolution=args.resolution))]
            if args.refine:
                items.append((f"fitted ({args.refine} steps)", space.reconstruct(gt, resolution=args.resolution,
                                                                               refine=args.refine)))
        gallery(items, args.fresh_png, views=("front", "side"), size=160, ncols=6 if args.refine else 4)


if __name__ == "__main__":
    main()
