"""Benchmark of view-composited texturing against the multiview baseline, measured in one run.

    python bench/texture.py [--mesh PATH] [--resolution 1024] [--backend procedural] [--repeats 2]

Textures one ~20k-face garment with ``composite`` (WordRobe §3.3), ``composite4`` (2x2 views) and
``multiview`` (Text2Tex-style: 36 candidate views, next-best-view selection, K = 8 generated views, optional
refinement with --refine R) and prints wall time, generator calls, texel coverage before inpainting, seam
discontinuity and cross-view consistency side by side, plus the ratios of the baseline to the composite
measured in this run with the same backend: wall time, generator time, time outside the generator, generator
calls and generated pixels (the paper's about 13x against Text2Tex with Stable Diffusion + ControlNet on a GPU,
where the generator dominates, is quoted as the paper's figure only; with the fast procedural backend the wall
time ratio is smaller because projection costs count).  Every ratio printed is measured in this run.
Target: the procedural backend textures a 20k-face garment at 1024^2 in < 3 s end to end (composite).
"""
from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np


def _resize(mesh, target_faces: int):
    """Subdivide / decimate a mesh (without UVs) to about `target_faces` faces."""
    import fast_simplification
    import trimesh

    mesh = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
    while len(mesh.faces) < 0.8 * target_faces:
        mesh = mesh.subdivide()
    if len(mesh.faces) > 1.2 * target_faces:
        v, f = fast_simplification.simplify(np.asarray(mesh.vertices, np.float32), np.asarray(mesh.faces),
                                            target_reduction=1 - target_faces / len(mesh.faces))
        mesh = trimesh.Trimesh(v, f, process=False)
    return mesh


def _garment(path: str | None, target_faces: int = 20_000):
    """The mesh to benchmark: --mesh, else a generated tee, else a real garment, resized to ~20k faces."""
    from wordrobe_lite.texture.export import load_mesh

    if path:
        return load_mesh(path), path
    try:
        from wordrobe_lite.garments import build_garment

        return _resize(build_garment("tee", 0).mesh, target_faces), "generated tee (seed 0), resized, no UVs"
    except ImportError:
        pass
    shared = Path(os.environ.get("WORDROBE_SHARED", Path(__file__).resolve().parents[2] / "shared"))
    real = shared / "real_garments" / "mh_male_tshirt.obj"
    if real.is_file():
        return _resize(load_mesh(real), target_faces), f"{real.name} resized, no UVs"
    import trimesh

    return trimesh.creation.icosphere(subdivisions=5), "icosphere (no garment found)"


def side_band(mesh, prompt: str = "navy blue and white horizontal stripes cotton t-shirt", resolution: int = 512):
    """Texture quality on the garment's sides, where front and back views both graze the surface.

    With the procedural backend the truth is known: it paints a solid texture, so the colour at a texel's 3D
    point is ``albedo(point)``.  Returns the mean RGB error (0..255) over "side band" texels (normal within
    ~78 degrees of sideways: |n_z| < 0.2, |n_y| < 0.7), over the front/back texels for reference, and what an
    averaging fill would score there (the truth's mean colour).
    """
    from wordrobe_lite.texture.generators.procedural import ProceduralGenerator
    from wordrobe_lite.texture.generators.prompt import parse_prompt
    from wordrobe_lite.texture.pipeline import texture_mesh
    from wordrobe_lite.texture.project import texel_map

    res = texture_mesh(mesh, prompt, resolution=resolution, seed=0, progress=False)
    tm = texel_map(res.atlas, resolution)
    truth = ProceduralGenerator().albedo(tm.points.astype(np.float32), parse_prompt(prompt),
                                         np.random.default_rng(0), res.views[0][0].pixel_size) * 255
    got = res.texture.reshape(-1, 3)[tm.index].astype(float)
    err = np.abs(got - truth).mean(axis=1)
    band = (np.abs(tm.normals[:, 2]) < 0.2) & (np.abs(tm.normals[:, 1]) < 0.7)
    blur = np.abs(truth[band] - truth.mean(axis=0)).mean(axis=1).mean()
    return {"band_share": float(band.mean()), "band_error": float(err[band].mean()),
            "front_back_error": float(err[~band].mean()), "averaging_fill_error": float(blur),
            "seam": res.seam, "coverage": res.coverage, "coverage_well_seen": res.coverage_well_seen}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mesh", default=None)
    ap.add_argument("--resolution", type=int, default=1024)
    ap.add_argument("--backend", default="procedural")
    ap.add_argument("--prompt", default="red and navy plaid flannel")
    ap.add_argument("--faces", type=int, default=20_000, help="resize the default garment to this many faces")
    ap.add_argument("--repeats", type=int, default=2, help="best of N runs per method")
    ap.add_argument("--views", type=int, default=8, help="multiview steps K (generated views)")
    ap.add_argument("--refine", type=int, default=0, help="multiview refinement views R")
    args = ap.parse_args(argv)
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:
        pass
    from dataclasses import replace

    from wordrobe_lite.config import TextureConfig
    from wordrobe_lite.texture.pipeline import texture_mesh

    mesh, name = _garment(args.mesh, args.faces)
    print(f"garment: {name}, {len(mesh.faces)} faces; texture {args.resolution}^2; backend {args.backend}")
    texture_mesh(mesh, args.prompt, backend=args.backend, resolution=128, progress=False)  # warm imports
    cfg = replace(TextureConfig.default(), n_views=args.views, refine_views=args.refine)
    rows = {}
    for method in ("composite", "composite4", "multiview"):
        best = None
        for _ in range(max(1, args.repeats)):
            t0, c0 = time.perf_counter(), time.process_time()
            res = texture_mesh(mesh, args.prompt, backend=args.backend, method=method, config=cfg,
                               resolution=args.resolution, seed=0, progress=False)
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
            if best is None or wall < best[0]:
                best = (wall, res, cpu)
        rows[method] = best
    print(f"\n{'method':<11} {'wall s':>7} {'cpu s':>6} {'gen s':>6} {'calls':>5} {'coverage':>8} {'seam':>6} "
          f"{'interior':>8} {'xview':>6} {'charts':>6}")
    for method, (wall, r, cpu) in rows.items():
        print(f"{method:<11} {wall:7.2f} {cpu:6.2f} {r.timings['generate']:6.2f} {len(r.views):5d} {r.coverage:8.1%} "
              f"{r.seam['seam']:6.2f} {r.seam['interior']:8.2f} {r.consistency['value']:6.2f} "
              f"{r.atlas.n_charts:6d}")
    c, m = rows["composite"][0], rows["multiview"][0]
    plan = rows["multiview"][1].multiview
    print(f"\nmultiview: {plan['n_candidates']} candidate views, {len(plan['selected'])} chosen by next-best view "
          f"+ {len(plan['refined'])} refinement; chosen (az, el): "
          + " ".join(f"({a:g},{e:g})" for a, e in plan["selected"] + plan["refined"])
          + f"; view selection cost {rows['multiview'][1].timings.get('select', 0.0):.2f} s")
    sc, sm = rows["composite"][1].seam, rows["multiview"][1].seam
    print(f"seams: composite {sc['seam']:.2f} over {sc['n_seam_edges']} source-boundary edges vs multiview "
          f"{sm['seam']:.2f} over {sm['n_seam_edges']} (texture's own variation: {sc['interior']:.2f} / "
          f"{sm['interior']:.2f})")
    rc, rm = rows["composite"][1], rows["multiview"][1]

    def pixels(r):
        return sum(comp.depth.size for comp, _ in r.views) / 512**2

    gen_c, gen_m = rc.timings["generate"], rm.timings["generate"]
    print(f"measured in this run, multiview / composite (backend {args.backend}):")
    print(f"  wall time {m / c:.1f}x ({m:.2f} s / {c:.2f} s)")
    print(f"  generator time {gen_m / max(gen_c, 1e-9):.1f}x ({gen_m:.2f} s / {gen_c:.2f} s)")
    print(f"  time outside the generator {(m - gen_m) / max(c - gen_c, 1e-9):.1f}x "
          f"({m - gen_m:.2f} s / {c - gen_c:.2f} s)")
    print(f"  generator calls {len(rm.views) / len(rc.views):.1f}x ({len(rm.views)} / {len(rc.views)}), "
          f"generated pixels "
          f"{pixels(rm) / pixels(rc):.1f}x ({pixels(rm):.1f} / {pixels(rc):.1f} views of 512^2)")
    print("(paper's figure, not measured here: about 13x faster than Text2Tex with Stable Diffusion + ControlNet on "
          "a GPU, where the generator dominates; this run's generator-bound limit is its ratio of calls or of pixels)")
    stages = ", ".join(f"{k} {v:.2f}" for k, v in rows["composite"][1].timings.items())
    print(f"composite stages (s): {stages}")
    shared = Path(os.environ.get("WORDROBE_SHARED", Path(__file__).resolve().parents[2] / "shared"))
    real = shared / "real_garments" / "mh_male_tshirt.obj"
    if args.backend == "procedural" and real.is_file():
        from wordrobe_lite.texture.export import load_mesh

        sb = side_band(load_mesh(real))
        print(f"side band of {real.name} (striped, 512^2; {sb['band_share']:.1%} of texels): error vs the solid "
              f"texture {sb['band_error']:.1f} (front/back {sb['front_back_error']:.1f}, an averaging fill "
              f"{sb['averaging_fill_error']:.1f}); seam {sb['seam']['seam']:.2f} vs interior "
              f"{sb['seam']['interior']:.2f}; coverage {sb['coverage']:.1%} ({sb['coverage_well_seen']:.1%} well seen)")
    target = 3.0
    cpu_c = rows["composite"][2]
    at = f"this run: {args.resolution}^2, {len(mesh.faces)} faces"
    print(f"target composite < {target:.0f} s at 1024^2 for ~20k faces ({at}): "
          f"{'MET' if c < target else 'NOT MET'} ({c:.2f} s wall, {cpu_c:.2f} s CPU; wall time grows on a busy machine)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
