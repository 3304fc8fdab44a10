"""How much does the encoder's point sampling move a garment's code, and does averaging codes help?

The DGCNN encoder sees ``config.n_points`` random surface points; a different sample gives a different code.
This script measures, on the test garments of a dataset:

* the spread of one garment's codes over ``--draws`` seeded samples (mean distance to their mean) against the
  distance between different garments' mean codes;
* reconstruction CD / P2S (MeshUDF at ``--resolution``, network units) from the code of ONE sample
  (`LatentSpace.encode(samples=1)`, the paper's protocol) and from the mean code of ``K`` samples, for each ``--average K``.

    python experiments/encoder_noise.py --data data/default32 [--model pretrained|RUN] [--per-category 4]
        [--average 1 4 16] [--json results/encoder_noise.json]
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]


def main(argv=None) -> None:
    import torch

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", required=True)
    ap.add_argument("--model", default="pretrained")
    ap.add_argument("--per-category", type=int, default=4)
    ap.add_argument("--splits", nargs="+", default=["unseen", "seen"])
    ap.add_argument("--average", type=int, nargs="*", default=[1, 4, 16],
                    help="decode the mean code of this many point sets (none: only the code spread)")
    ap.add_argument("--draws", type=int, default=16)
    ap.add_argument("--resolution", type=int, default=128)
    ap.add_argument("--samples", type=int, default=10_000)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--json", default=str(REPO / "results" / "encoder_noise.json"))
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    from wordrobe_lite.data.dataset import open_dataset
    from wordrobe_lite.fileio import write_json
    from wordrobe_lite.geometry.mesh import sample_surface, to_network_mesh
    from wordrobe_lite.geometry.metrics import chamfer_distance, point_to_surface
    from wordrobe_lite.latent import LatentSpace
    from wordrobe_lite.latent.evaluate import split_entries

    space = LatentSpace.pretrained() if args.model == "pretrained" else LatentSpace.load(args.model)
    ds = open_dataset(args.data)
    n = space.config.n_points
    out = {"model": str(args.model), "data": str(args.data), "n_points": n, "draws": args.draws,
           "resolution": args.resolution, "splits": {}}
    for split in args.splits:
        entries = split_entries(ds, split, args.per_category)
        rows, codes = [], []
        for e in entries:
            t0 = time.time()
            gt = ds.mesh(e)
            gt_n = to_network_mesh(gt)
            pts = np.stack([sample_surface(gt_n, n, np.random.default_rng(s))[0] for s in range(args.draws)])
            z = space.encode_points(pts)                    # (draws, L)
            codes.append(z)
            row = {"id": e["id"], "category": e["category"],
                   "within": float(np.linalg.norm(z - z.mean(0), axis=1).mean())}
            for k in args.average:
                zk = z[:k].mean(0)
                rec = space.decode(zk, resolution=args.resolution)
                if len(rec.faces):
                    rn = to_network_mesh(rec)
                    row[f"cd_{k}"] = chamfer_distance(rn, gt_n, n=args.samples, seed=0)
                    row[f"p2s_{k}"] = point_to_surface(rn, gt_n, n=args.samples, seed=0)
                else:
                    row[f"cd_{k}"] = row[f"p2s_{k}"] = None
            rows.append(row)
            print(split, e["id"], {k: (round(v, 4) if isinstance(v, float) else v) for k, v in row.items()},
                  f"{time.time() - t0:.1f}s", flush=True)
        means = np.stack([c.mean(0) for c in codes])
        d = np.linalg.norm(means[:, None] - means[None], axis=-1)
        between = float(d[np.triu_indices(len(means), 1)].mean()) if len(means) > 1 else None
        summary = {"within": float(np.mean([r["within"] for r in rows])), "between": between}
        for k in args.average:
            for m in ("cd", "p2s"):
                vals = [r[f"{m}_{k}"] for r in rows if r[f"{m}_{k}"] is not None]
                summary[f"{m}_{k}"] = float(np.mean(vals)) if vals else None
        out["splits"][split] = {"summary": summary, "garments": rows}
        print(split, "SUMMARY", summary, flush=True)
    write_json(args.json, out)


if __name__ == "__main__":
    main()
