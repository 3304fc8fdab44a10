"""Benchmark: exact UDF queries/s of `wordrobe_lite.geometry.udf.unsigned_distance` vs trimesh, and ground-truth time.

    python bench/udf.py [--queries 20000] [--repeats 3] [--preset default]

Measured in one run on the same mesh and the SAME query set (a shuffled DrapeNet mix of surface, near and
uniform queries) for every method, each warmed up first and timed best of ``--repeats``:
point-cloud-utils (AABB tree, C++, what the library uses) and trimesh's ``proximity.closest_point`` (the
baseline).  The distances of every method are checked against each other first: they must agree to
``TOLERANCE`` x the mesh's largest bounding-box side; queries where they differ more are refereed by a
brute-force distance over every triangle, where point-cloud-utils must be exact to that tolerance and trimesh
within its own near-tie rule (two candidate faces whose squared distances differ by less than
``trimesh.tol.merge`` are told apart by face normal, not distance); anything else stops the run with an
error.  Only then are queries/s and their ratio printed.  Last, the wall time to build one garment's full
ground truth (coarse mesh + both sample sets + point cloud) with the chosen DataConfig preset.  Nothing is
asserted on timings.
"""
from __future__ import annotations

import argparse
import time

import numpy as np

#: Largest accepted distance difference between methods, relative to the mesh's largest bounding-box side.
TOLERANCE = 1e-6


def _best(fn, repeats: int):
    """``(best seconds, result)`` of ``repeats`` timed calls of ``fn`` (the caller warms it up)."""
    best, out = float("inf"), None
    for _ in range(max(1, int(repeats))):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def exact_distance(mesh, points) -> np.ndarray:
    """Distance from each point to its closest point over EVERY triangle of ``mesh`` (brute force, float64)."""
    from trimesh.triangles import closest_point

    tris = np.asarray(mesh.triangles, dtype=np.float64)
    out = np.empty(len(points))
    for i, p in enumerate(np.asarray(points, dtype=np.float64)):
        c = closest_point(tris, np.repeat(p[None], len(tris), axis=0))
        out[i] = np.sqrt(((c - p) ** 2).sum(axis=1).min())
    return out


def _garment():
    """A generated garment when the generator is available, else a real test garment, else a sphere cap."""
    import trimesh

    try:
        from wordrobe_lite import garments

        g = garments.build_garment(garments.SEEN[0], 0)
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
    ap.add_argument("--queries", type=int, default=20_000, help="queries, the same set for every method")
    ap.add_argument("--repeats", type=int, default=3, help="timed runs per method (best of)")
    ap.add_argument("--warmup", type=int, default=1_000, help="queries of each method's untimed warm-up call")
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
    from wordrobe_lite.geometry.frame import to_network
    from wordrobe_lite.geometry.udf import unsigned_distance

    name, mesh = _garment()
    net = trimesh.Trimesh(to_network(mesh.vertices), mesh.faces, process=False)
    rng = np.random.default_rng(0)
    n = int(args.queries)
    q = udf.sample_udf(net, {"n_surface": n // 2 + 1, "n_near": (n // 6 + 1,) * 3, "n_uniform": n // 4 + 1}, rng)
    pts = np.ascontiguousarray(q["queries"][rng.permutation(len(q["queries"]))][:n], dtype=np.float64)

    methods = {
        "unsigned_distance (point-cloud-utils)": lambda p: unsigned_distance(net, p)[0],
        "trimesh.proximity.closest_point": lambda p: trimesh.proximity.closest_point(net, p)[1],
    }
    times, dists = {}, {}
    for label, fn in methods.items():
        fn(pts[: args.warmup])  # warm-up: imports, tree / cache construction, first calls
        times[label], d = _best(lambda: fn(pts), args.repeats)
        dists[label] = np.asarray(d, dtype=np.float64).reshape(-1)

    size = float(np.ptp(net.vertices, axis=0).max())
    tol = TOLERANCE * size
    ref, base = list(methods)
    print(f"mesh: {name}, {len(mesh.faces)} faces, largest side {size:.3f} (network units); "
          f"{len(pts)} queries, the same for every method, warmed up, best of {args.repeats}")
    for label in methods:
        if dists[label].shape != (len(pts),) or not np.all(np.isfinite(dists[label])):
            raise AssertionError(f"{label} returned {dists[label].shape} distances (or non-finite ones) for "
                                 f"{len(pts)} queries")
    diff = np.abs(dists[ref] - dists[base])
    split = np.flatnonzero(diff > tol)
    print(f"  max |{ref.split()[0]} - trimesh| = {diff.max():.2e} ({diff.max() / size:.1e} of the mesh size); "
          f"{len(split)} queries differ by more than {TOLERANCE:g} x mesh size")
    if len(split):
        # referee: brute-force exact distance over every triangle (independent of both methods' search structures)
        if len(split) > max(10, len(pts) // 100):
            raise AssertionError(f"the methods disagree on {len(split)} of {len(pts)} queries; no speed ratio printed")
        exact = exact_distance(net, pts[split])
        err = {label: np.abs(dists[label][split] - exact) for label in methods}
        for label in methods:
            print(f"  on those, |{label.split()[0]} - brute force| max {err[label].max():.2e}")
        # trimesh breaks near-ties between its two best candidate faces when their SQUARED distances differ by
        # less than trimesh.tol.merge, by face normal rather than distance; that is the only deviation accepted
        tie = dists[base][split] ** 2 - exact ** 2 <= trimesh.tol.merge * (1 + 1e-6)
        if err[ref].max() > tol or not tie.all():
            raise AssertionError(f"the methods disagree beyond their tolerances on {len(split)} queries (max errors "
                                 f"{err[ref].max():.2e} / {err[base].max():.2e}); no speed ratio printed")
        print(f"  {ref.split()[0]} is exact there; trimesh's differences are its near-tie rule (squared distances "
              f"within trimesh.tol.merge = {trimesh.tol.merge:g}; it picks a face by normal)")
    print(f"  agreement OK: distances within {TOLERANCE:g} x mesh size "
          f"(trimesh: except {len(split)} near-ties within its own tolerance)")
    qps = {label: len(pts) / t for label, t in times.items()}
    for label in methods:
        print(f"{label:<38} {len(pts):>8} queries in {times[label]:7.3f} s = {qps[label]:12,.0f} q/s")
    print(f"speed-up {ref.split()[0]} / trimesh: {qps[ref] / qps[base]:.1f}x (same queries, both warmed up)")

    cfg = DataConfig.preset(args.preset)
    t = time.perf_counter()
    arrays, coarse = udf.ground_truth(mesh, cfg, np.random.default_rng(0))
    t_gt = time.perf_counter() - t
    n = len(arrays["fine_queries"]) + len(arrays["coarse_queries"])
    print(f"full ground truth of one garment ({args.preset}: {n} queries, coarse {len(coarse.faces)} faces): "
          f"{t_gt:.2f} s")


if __name__ == "__main__":
    main()
