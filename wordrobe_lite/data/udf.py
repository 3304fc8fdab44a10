"""DrapeNet-style ground-truth sampling (introduced in notebook 00).

Surface sampling, mesh checks and normals come from `wordrobe_lite.geometry.mesh`, the exact UDF and its
gradient from `wordrobe_lite.geometry.udf`.

* `sample_udf`: the query distribution of DrapeNet (De Luigi et al., CVPR 2023): points on the surface
  (udf 0), Gaussian offsets around surface samples with sigma 0.003, 0.01 and 0.1, and uniform points in
  the cube [-1, 1]^3, UDF clipped at 0.1.  Everything in NETWORK units (`geometry.frame.to_network`, one
  fixed transform: no per-garment rescaling).
* `coarse_mesh`: the coarse ground truth used by DrapeNet/WordRobe's first training stage: decimate, then
  Laplacian-smooth (Taubin's non-shrinking variant by default).
* `ground_truth`: all arrays of one garment's ``udf.npz`` (see ``wordrobe_lite.data.dataset``).
"""
from __future__ import annotations

import fast_simplification
import numpy as np
import trimesh

from ..geometry.mesh import check_mesh, sample_surface, to_network_mesh
from ..geometry.udf import unsigned_distance

#: Gaussian offset scales of the near-surface queries (network units), as DrapeNet.
SIGMAS = (0.003, 0.01, 0.1)
#: UDF values are clipped here (network units), as DrapeNet; the decoder predicts ``(1 - sigmoid) * UDF_CLIP``.
UDF_CLIP = 0.1


def sample_udf(mesh_net, counts, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """DrapeNet ground-truth queries for a mesh already in NETWORK units (see `geometry.frame.to_network`).

    ``counts`` is a `DataConfig` (or anything with ``n_surface``, ``n_near`` (one count per sigma in `SIGMAS`) and
    ``n_uniform``) or a dict with those keys.  Returns float64 ``queries`` (Q, 3), ``udf`` (Q,) clipped at
    `UDF_CLIP` and ``grad`` (Q, 3) unit vectors, in that order: surface queries (udf 0, grad = face normal),
    then the Gaussian offsets by increasing sigma, then the uniform queries in [-1, 1]^3.
    Introduced in notebook 00.
    """
    get = counts.get if isinstance(counts, dict) else lambda k: getattr(counts, k)
    n_surface, n_near, n_uniform = int(get("n_surface")), tuple(int(c) for c in get("n_near")), int(get("n_uniform"))
    if len(n_near) != len(SIGMAS):
        raise ValueError(f"n_near needs one count per sigma {SIGMAS}, got {n_near}")
    if min((n_surface, n_uniform, *n_near)) < 0:
        raise ValueError(f"sample counts must be >= 0, got n_surface={n_surface}, n_near={n_near}, "
                         f"n_uniform={n_uniform}")
    surf, surf_n = sample_surface(mesh_net, n_surface, rng)
    near = []
    for sigma, k in zip(SIGMAS, n_near):
        base, _ = sample_surface(mesh_net, k, rng)
        near.append(base + rng.normal(scale=sigma, size=base.shape))
    uniform = rng.uniform(-1.0, 1.0, size=(n_uniform, 3))
    off = np.concatenate(near + [uniform])
    d, g = unsigned_distance(mesh_net, off)
    return {
        "queries": np.concatenate([surf, off]),
        "udf": np.minimum(np.concatenate([np.zeros(len(surf)), d]), UDF_CLIP),
        "grad": np.concatenate([surf_n, g]),
    }


def coarse_mesh(mesh, target_faces: int, iterations: int = 10, method: str = "taubin"):
    """The coarse ground-truth mesh: quadric decimation to at most ``target_faces`` (fast-simplification), then
    ``iterations`` of Laplacian smoothing (trimesh), as the coarse stage of DrapeNet/WordRobe.

    ``method="taubin"`` (default) is Laplacian smoothing with Taubin's alternating shrink/inflate steps
    (lambda 0.5, mu -0.53; Taubin, SIGGRAPH 1995): as smooth as plain Laplacian smoothing but without its
    shrinkage, which on garments (curvature radius ~0.15 m) would pull the coarse target several centimetres
    inside the fine one.  ``method="laplacian"`` is the plain umbrella operator (lambda 0.5).  When the mesh
    already has at most ``target_faces`` faces only the smoothing is applied.  Returns a new mesh.
    Introduced in notebook 00.
    """
    v, f = check_mesh(mesh, purpose="a coarse mesh")
    if target_faces < 4:
        raise ValueError(f"target_faces must be >= 4, got {target_faces}")
    if method not in ("taubin", "laplacian"):
        raise ValueError(f"method must be 'taubin' or 'laplacian', got {method!r}")
    if len(f) > target_faces:
        v, f = fast_simplification.simplify(v, f.astype(np.int32), target_count=int(target_faces))
    out = trimesh.Trimesh(np.asarray(v, dtype=np.float64), np.asarray(f, dtype=np.int64), process=False)
    out.remove_unreferenced_vertices()
    if iterations > 0:
        if method == "taubin":
            trimesh.smoothing.filter_taubin(out, lamb=0.5, nu=0.53, iterations=int(iterations))
        else:  # volume constraint off: garments are open surfaces, their "volume" is meaningless
            trimesh.smoothing.filter_laplacian(out, lamb=0.5, iterations=int(iterations), volume_constraint=False)
    return out


def ground_truth(mesh, config, rng: np.random.Generator, coarse=None) -> tuple[dict[str, np.ndarray], object]:
    """All arrays of a garment's ``udf.npz`` from its fine ``mesh`` in canonical metres, and the coarse mesh.

    ``config`` is a `DataConfig` (counts, ``n_points``, ``coarse_faces``, ``coarse_smooth_iters``).  Arrays are
    float32 in network units (``points``, ``normals``, ``fine_*``, ``coarse_*``) plus ``version``.  Pass
    ``coarse`` to reuse an already computed coarse mesh (canonical metres).
    """
    if coarse is None:
        coarse = coarse_mesh(mesh, config.coarse_faces, config.coarse_smooth_iters)
    fine_net, coarse_net = to_network_mesh(mesh), to_network_mesh(coarse)
    pts, nrm = sample_surface(fine_net, config.n_points, rng)
    fine = sample_udf(fine_net, config, rng)
    crs = sample_udf(coarse_net, config, rng)
    f32 = np.float32
    arrays = {
        "points": pts.astype(f32), "normals": nrm.astype(f32),
        "fine_queries": fine["queries"].astype(f32), "fine_udf": fine["udf"].astype(f32),
        "fine_grad": fine["grad"].astype(f32),
        "coarse_queries": crs["queries"].astype(f32), "coarse_udf": crs["udf"].astype(f32),
        "coarse_grad": crs["grad"].astype(f32),
        "version": np.array(1, dtype=np.int32),
    }
    return arrays, coarse
