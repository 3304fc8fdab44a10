"""Benchmark of the procedural garment generator: garments per second per category, on one core.

    python bench/garments.py              # 3 seeds per category
    python bench/garments.py --seeds 10   # more seeds, steadier numbers

Prints, per category, garments/s (wall clock and CPU time), the face count range and the boundary-loop
count, then the overall rate against the target of 2 garments/s.  Threads are pinned to one before numpy is
imported, so the numbers are single-core.
"""
from __future__ import annotations

import argparse
import os
import time

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

TARGET = 2.0   # garments per second


def main() -> int:
    from wordrobe_lite import garments
    from wordrobe_lite.geometry import topology

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3, help="garments per category (default 3)")
    ap.add_argument("--arm-angle", type=float, default=0.0, help="arm angle in degrees (0 = T-pose)")
    args = ap.parse_args()
    garments.build_garment("tee", 0)                      # warm-up: imports of scikit-image, trimesh, scipy
    print(f"{'category':24s} {'garm/s':>7s} {'cpu g/s':>8s} {'faces':>13s} loops")
    total_wall = total_cpu = 0.0
    n = 0
    for c in garments.CATEGORIES:
        w0, c0 = time.perf_counter(), time.process_time()
        made = [garments.build_garment(c, seed, arm_angle_deg=args.arm_angle) for seed in range(args.seeds)]
        wall, cpu = time.perf_counter() - w0, time.process_time() - c0
        faces = [len(g.mesh.faces) for g in made]
        loops = {len(topology.boundary_loops(g.mesh)) for g in made}
        total_wall += wall
        total_cpu += cpu
        n += args.seeds
        print(f"{c:24s} {args.seeds / wall:7.2f} {args.seeds / cpu:8.2f} {min(faces):6d}-{max(faces):6d} "
              f"{sorted(loops)}")
    rate, cpu_rate = n / total_wall, n / total_cpu
    print(f"{'overall':24s} {rate:7.2f} {cpu_rate:8.2f}   ({n} garments; target {TARGET:.1f} garments/s: "
          f"{'met' if cpu_rate >= TARGET else 'NOT met'}, ratio {cpu_rate / TARGET:.2f}x on CPU time)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
