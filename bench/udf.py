"""Benchmark: exact UDF queries/s of `wordrobe_lite.data.udf.unsigned_distance` vs trimesh, and ground-truth time.

    python bench/udf.py [--queries 200000] [--baseline 5000] [--preset default]

Measured in one run on the same mesh: point-cloud-utils (AABB tree, C++) vs trimesh's
``proximity.closest_point`` (the baseline, on a small subset since it is slow), their ratio, a check that both
give the same distances, and the wall time to build one garment's full ground truth (coarse mesh + both
sample sets + point cloud) with the chosen DataConfig preset.
"""
from __future__ import annotations

import argparse
import time

import numpy as np


def _garment():
    """A generated garment when the generator is available, else a real test garment, else a sphere cap."""
    import trimesh

    try:
        from wordrobe_lite import garments

        g = garments.generate(garments.SEEN[0], 0)
        return f"generated {g.category}", g.mesh
    except (ImportError, AttributeError):
        pass
    from pathlib import Path

    real = Path(__file__).resolve().parents[2] / "shared" / "real_garments" / "mh_male_tshirt.obj"
    if real.is_file():
        from wordrobe_lite.garments.io import prepare_mesh

        mesh, _, _ = prepare_mesh(real, frame="makehuman")
        return "real mh_male_tshirt", mesh
    s = trimesh.creation.icosphere(subdivisions=4, radius=0.3)
    s.update_faces(s.triangles_center[:, 1] > 0)
    s.remove_unreferenced_vertices()
    s.apply_translation([0, 1.1, 0])
    return "sphere cap", s


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--queries", type=int, default=200_000, help="queries for unsigned_distance")
    ap.add_argument("--baseline", type=int, default=5_000, help="queries for the trimesh baseline")
    ap.add_argument("--preset", default="default", choices=("tiny", "default", "paper"))
    args = ap.parse_args(argv)
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:
        pass
    import trimesh

    from wordrobe_lite.data import udf
    from wordrobe_lite.config import DataConfig
    from wordrobe_lite.garments.frame import to_network

    name, mesh = _garment()
    net = trimesh.Trimesh(to_network(mesh.vertices), mesh.faces, process=False)
    rng = np.random.default_rng(0)
    q = udf.sample_udf(net, {"n_surface": args.queries // 2, "n_near": (args.queries // 6,) * 3, "n_uniform": args.queries // 4}, rng)
    pts = q["queries"][rng.permutation(len(q["queries"]))][: args.queries]

    udf.unsigned_distance(net, pts[:1000])  # warm up
    t = time.perf_counter()
    d, _ = udf.unsigned_distance(net, pts)
    t_pcu = time.perf_counter() - t
    sub = pts[: args.baseline]
    t = time.perf_counter()
    _, d_tm, _ = trimesh.proximity.closest_point(net, sub)
    t_tm = time.perf_counter() - t
    qps_pcu, qps_tm = len(pts) / t_pcu, len(sub) / t_tm
    print(f"mesh: {name}, {len(mesh.faces)} faces")
    print(f"unsigned_distance (point-cloud-utils): {len(pts):>8} queries in {t_pcu:7.3f} s = {qps_pcu:12,.0f} q/s")
    print(f"trimesh.proximity.closest_point:       {len(sub):>8} queries in {t_tm:7.3f} s = {qps_tm:12,.0f} q/s")
    print(f"speed-up: {qps_pcu / qps_tm:.1f}x   max |distance difference| on the subset: "
          f"{np.abs(d[: len(sub)] - d_tm).max():.2e}")

    cfg = DataConfig.preset(args.preset)
    t = time.perf_counter()
    arrays, coarse = udf.ground_truth(mesh, cfg, np.random.default_rng(0))
    t_gt = time.perf_counter() - t
    n = len(arrays["fine_queries"]) + len(arrays["coarse_queries"])
    print(f"full ground truth of one garment ({args.preset}: {n} queries, coarse {len(coarse.faces)} faces): "
          f"{t_gt:.2f} s")


if __name__ == "__main__":
    main()
