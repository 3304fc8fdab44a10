"""Benchmark: coarse-to-fine (MeshUDF) against dense UDF evaluation, measured in one run.

For an analytic open hemisphere (exact UDF and gradients, numpy) and for the real shipped decoder (the mean
garment of `LatentSpace.pretrained`: ``udf_function(latent_mean)`` at the model's level, autograd gradients,
called the way `LatentSpace.decode` calls `extract_mesh`), at 128^3 and 256^3: function evaluations, wall
time, the ratios, and the largest distance between the two meshes in voxels (vertices of one to the surface of
the other, both ways).  Run by hand:

    python bench/meshing.py                      # 128 and 256 (the decoder's dense 256^3 takes many minutes)
    python bench/meshing.py --quick              # 128 only
    python bench/meshing.py --resolutions 64 --model runs/latent    # another trained model

Every ratio is between numbers of this run; nothing is asserted on timings.
"""
from __future__ import annotations

import argparse
import time

import numpy as np


def hemisphere(radius: float = 0.6):
    """Open lower hemisphere: exact UDF and gradient (numpy)."""

    def both(p):
        n = np.linalg.norm(p, axis=1)
        rho = np.hypot(p[:, 0], p[:, 1])
        d_s = np.abs(n - radius)
        g_s = p / np.maximum(n, 1e-12)[:, None] * np.where(n >= radius, 1.0, -1.0)[:, None]
        radial = np.stack([p[:, 0], p[:, 1], np.zeros(len(p))], 1) / np.maximum(rho, 1e-12)[:, None]
        d_r = np.hypot(rho - radius, p[:, 2])
        g_r = radial * (rho - radius)[:, None] + np.array([0.0, 0.0, 1.0]) * p[:, 2:3]
        g_r /= np.maximum(np.linalg.norm(g_r, axis=1, keepdims=True), 1e-12)
        low = p[:, 2] <= 0
        return np.where(low, d_s, d_r), np.where(low[:, None], g_s, g_r)

    return (lambda p: both(p)[0]), (lambda p: both(p)[1])


def shipped_decoder(model: str = "pretrained"):
    """``(udf_fn, udf_clip, description)`` of the mean garment of the shipped (or a given) latent space."""
    from wordrobe_lite.latent import LatentSpace

    space = LatentSpace.pretrained() if model == "pretrained" else LatentSpace.load(model)
    cfg = space.config
    if cfg.decoder == "grid":
        arch = f"grid decoder {cfg.grid_res[0]}^3/{cfg.grid_res[1]}^3, MLP width {cfg.grid_width}"
    else:
        arch = f"CBN decoder {cfg.decoder_blocks} x {cfg.decoder_width}"
    name = "shipped" if model == "pretrained" else str(model)
    return (space.udf_function(space.latent_mean), space.model.udf_clip,
            f"{name} model ({arch}), latent_mean, level {space.level}")


def mesh_distance_voxels(a, b, h: float) -> float:
    """Largest distance from the vertices of each mesh to the other's surface, in voxels."""
    import point_cloud_utils as pcu

    def one_way(x, y):
        d, _, _ = pcu.closest_points_on_mesh(np.ascontiguousarray(x.vertices, dtype=np.float64),
                                             np.ascontiguousarray(y.vertices, dtype=np.float64),
                                             np.ascontiguousarray(y.faces, dtype=np.int32))
        return float(np.abs(d).max())

    return max(one_way(a, b), one_way(b, a)) / h


def run(name, udf, grad, resolution, udf_clip=None):
    from wordrobe_lite.meshing import MeshingConfig, extract_mesh

    rows = {}
    for mode in ("coarse_to_fine", "dense"):
        t = time.perf_counter()
        config = MeshingConfig(coarse_to_fine=(mode != "dense"), keep_grids=False)
        mesh, info = extract_mesh(udf, resolution=resolution, grad_fn=grad, config=config, progress=False,
                                  return_info=True, udf_clip=udf_clip)
        rows[mode] = (mesh, info, time.perf_counter() - t)
    (mc, ic, tc), (md, idn, td) = rows["coarse_to_fine"], rows["dense"]
    dist = mesh_distance_voxels(mc, md, ic.voxel_size)
    print(f"{name:>8} {resolution:>4}^3 | c2f from {ic.levels[0]}^3: {ic.evaluations:>10,d} evals "
          f"({100 * ic.evaluated_fraction:5.2f}% of grid) "
          f"{tc:7.2f} s | dense: {idn.evaluations:>11,d} evals {td:7.2f} s | "
          f"evals x{idn.evaluations / ic.evaluations:5.1f}  time x{td / tc:5.2f} | "
          f"faces {len(mc.faces)} / {len(md.faces)}  max dist {dist:.3f} voxel")
    print(f"{'':>15} all UDF values c2f {ic.total_values:,d} / dense {idn.total_values:,d} "
          f"(x{idn.total_values / ic.total_values:.1f}); gradients at {ic.grad_points:,d} points in both")
    return dist


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="128^3 only")
    parser.add_argument("--resolutions", type=int, nargs="+", default=None, help="grid resolutions (default 128 256)")
    parser.add_argument("--model", default="pretrained", help="latent space: 'pretrained' or a run folder")
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args(argv)
    import torch

    from wordrobe_lite.meshing import REFINE_VOXELS, extract_mesh

    torch.set_num_threads(args.threads)
    resolutions = args.resolutions or ((128,) if args.quick else (128, 256))
    udf, grad = hemisphere()
    net, clip, desc = shipped_decoder(args.model)

    extract_mesh(udf, resolution=32, grad_fn=grad, progress=False)  # warm-up: imports, first calls
    extract_mesh(net, resolution=32, progress=False, udf_clip=clip)
    print(f"coarse-to-fine (refine cells with UDF < {REFINE_VOXELS:.2f} voxels) vs dense; {args.threads} thread(s)")
    print(f"decoder: {desc}; autograd gradients; udf_clip {clip} (start level as in LatentSpace.decode)")
    worst = 0.0
    for res in resolutions:
        worst = max(worst, run("analytic", udf, grad, res))
        worst = max(worst, run("decoder", net, None, res, udf_clip=clip))
    print(f"largest c2f/dense mesh distance: {worst:.3f} voxel ({'OK' if worst < 0.5 else 'ABOVE'} half a voxel)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
