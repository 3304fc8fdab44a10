"""Exact unsigned distance fields and DrapeNet-style ground-truth sampling (introduced in notebook 00).

* `unsigned_distance`: exact closest point on a triangle mesh (point-cloud-utils, an AABB tree in C++),
  distance and unit gradient ``normalize(query - closest)``; the mesh's own units.
* `sample_udf`: the query distribution of DrapeNet (De Luigi et al., CVPR 2023): points on the surface
  (udf 0), Gaussian offsets around surface samples with sigma 0.003, 0.01 and 0.1, and uniform points in
  the cube [-1, 1]^3, UDF clipped at 0.1.  Everything in NETWORK units (`garments.frame.to_network`, one
  fixed transform: no per-garment rescaling).
* `coarse_mesh`: the coarse ground truth used by DrapeNet/WordRobe's first training stage: decimate, then
  Laplacian-smooth (Taubin's non-shrinking variant by default).
* `ground_truth`: all arrays of one garment's ``udf.npz`` (see ``wordrobe_lite.data.dataset``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Gaussian offset scales of the near-surface queries (network units), as DrapeNet.
SIGMAS = (0.003, 0.01, 0.1)
#: UDF values are clipped here (network units), as DrapeNet; the decoder predicts ``(1 - sigmoid) * UDF_CLIP``.
UDF_CLIP = 0.1
_CHUNK = 100_000


def _check_mesh(mesh) -> tuple[np.ndarray, np.ndarray]:
    v = np.asarray(getattr(mesh, "vertices", None), dtype=np.float64)
    f = np.asarray(getattr(mesh, "faces", None), dtype=np.int64)
    if v.ndim != 2 or v.shape[1] != 3 or len(v) == 0:
        raise ValueError("mesh has no vertices; pass a triangle mesh (trimesh.Trimesh) with vertices and faces")
    if f.ndim != 2 or f.shape[1] != 3 or len(f) == 0:
        raise ValueError("mesh has no triangle faces (is it a point cloud?); a UDF needs a triangle mesh")
    if not np.isfinite(v).all():
        raise ValueError("mesh has non-finite (NaN/inf) vertices; clean it before computing distances")
    if f.min() < 0 or f.max() >= len(v):
        raise ValueError(f"mesh faces index vertices outside [0, {len(v)})")
    return np.ascontiguousarray(v), np.ascontiguousarray(f)


def _check_points(points) -> np.ndarray:
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"points must have shape (N, 3), got {p.shape}")
    if not np.isfinite(p).all():
        raise ValueError("points contain NaN or inf; only finite query points have a distance")
    return np.ascontiguousarray(p)


def _face_normals(v: np.ndarray, f: np.ndarray, face_idx: np.ndarray) -> np.ndarray:
    tri = v[f[face_idx]]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    out = np.zeros_like(n)
    good = norm[:, 0] > 0
    out[good] = n[good] / norm[good]
    out[~good] = (0.0, 1.0, 0.0)  # degenerate triangle: any unit vector is a valid subgradient
    return out


def unsigned_distance(mesh, points, chunk: int = _CHUNK, return_faces: bool = False):
    """Exact unsigned distance and its gradient from ``points`` (N, 3) to a triangle ``mesh``.

    Returns ``dist`` (N,) and ``grad`` (N, 3), float64, in the mesh's own units.  ``grad`` is the unit vector
    ``(query - closest) / dist`` (it points away from the surface); for a query exactly on the surface the UDF
    is not differentiable and the face normal of the closest triangle is returned instead.  Queries are
    processed in chunks of ``chunk`` to bound memory.  With ``return_faces=True`` the index of each query's
    closest triangle (N,) comes back as a third array.  Introduced in notebook 00.
    """
    import point_cloud_utils as pcu

    v, f = _check_mesh(mesh)
    p = _check_points(points)
    n = len(p)
    dist = np.empty(n)
    grad = np.empty((n, 3))
    faces = np.empty(n, dtype=np.int64)
    scale = max(float(np.ptp(v, axis=0).max()), 1e-12)
    for start in range(0, n, max(int(chunk), 1)):
        q = p[start:start + chunk]
        # point-cloud-utils 0.34 squeezes a single query and then returns a wrong face for it: query two copies
        _, fi, bc = pcu.closest_points_on_mesh(np.repeat(q, 2, axis=0) if len(q) == 1 else q, v, f)
        fi = np.asarray(fi, dtype=np.int64).reshape(-1)[: len(q)]
        bc = np.asarray(bc, dtype=np.float64).reshape(-1, 3)[: len(q)]
        closest = np.einsum("nk,nkd->nd", bc, v[f[fi]])
        diff = q - closest
        d = np.linalg.norm(diff, axis=1)
        on = d <= 1e-12 * scale
        g = np.empty_like(diff)
        g[~on] = diff[~on] / d[~on, None]
        if on.any():
            g[on] = _face_normals(v, f, fi[on])
        dist[start:start + len(q)] = d
        grad[start:start + len(q)] = g
        faces[start:start + len(q)] = fi
    return (dist, grad, faces) if return_faces else (dist, grad)


def sample_surface(mesh, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """``n`` points uniformly distributed by area on ``mesh`` and their face normals (deterministic per ``rng``)."""
    v, f = _check_mesh(mesh)
    tri = v[f]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = np.linalg.norm(cross, axis=1)
    if not area.sum() > 0:
        raise ValueError("mesh has zero surface area; cannot sample points on it")
    face = rng.choice(len(f), size=int(n), p=area / area.sum())
    r1 = np.sqrt(rng.random(int(n)))
    r2 = rng.random(int(n))
    bc = np.stack([1.0 - r1, r1 * (1.0 - r2), r1 * r2], axis=1)
    pts = np.einsum("nk,nkd->nd", bc, tri[face])
    normals = _face_normals(v, f, face)
    return pts, normals


@dataclass(frozen=True)
class SampleCounts:
    """How many queries of each kind `sample_udf` draws."""

    n_surface: int = 20_000
    n_near: tuple = (20_000, 20_000, 10_000)   # per sigma in SIGMAS
    n_uniform: int = 10_000

    @classmethod
    def from_config(cls, config) -> "SampleCounts":
        """Counts of a `DataConfig` (or anything with ``n_surface``, ``n_near``, ``n_uniform``)."""
        return cls(int(config.n_surface), tuple(int(c) for c in config.n_near), int(config.n_uniform))

    @property
    def total(self) -> int:
        return self.n_surface + sum(self.n_near) + self.n_uniform


def sample_udf(mesh_net, counts, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """DrapeNet ground-truth queries for a mesh already in NETWORK units (see `garments.frame.to_network`).

    ``counts`` is a `SampleCounts`, a `DataConfig` or a dict with ``n_surface``, ``n_near`` (one count per
    sigma in `SIGMAS`) and ``n_uniform``.  Returns float64 ``queries`` (Q, 3), ``udf`` (Q,) clipped at
    `UDF_CLIP` and ``grad`` (Q, 3) unit vectors, in that order: surface queries (udf 0, grad = face normal),
    then the Gaussian offsets by increasing sigma, then the uniform queries in [-1, 1]^3.
    Introduced in notebook 00.
    """
    if isinstance(counts, dict):
        counts = SampleCounts(int(counts["n_surface"]), tuple(int(c) for c in counts["n_near"]),
                              int(counts["n_uniform"]))
    elif not isinstance(counts, SampleCounts):
        counts = SampleCounts.from_config(counts)
    if len(counts.n_near) != len(SIGMAS):
        raise ValueError(f"n_near needs one count per sigma {SIGMAS}, got {counts.n_near}")
    if min((counts.n_surface, counts.n_uniform, *counts.n_near)) < 0:
        raise ValueError(f"sample counts must be >= 0, got {counts}")
    surf, surf_n = sample_surface(mesh_net, counts.n_surface, rng)
    near = []
    for sigma, k in zip(SIGMAS, counts.n_near):
        base, _ = sample_surface(mesh_net, k, rng)
        near.append(base + rng.normal(scale=sigma, size=base.shape))
    uniform = rng.uniform(-1.0, 1.0, size=(counts.n_uniform, 3))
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
    import trimesh

    v, f = _check_mesh(mesh)
    if target_faces < 4:
        raise ValueError(f"target_faces must be >= 4, got {target_faces}")
    if method not in ("taubin", "laplacian"):
        raise ValueError(f"method must be 'taubin' or 'laplacian', got {method!r}")
    if len(f) > target_faces:
        import fast_simplification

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
    import trimesh

    from ..garments.frame import to_network

    if coarse is None:
        coarse = coarse_mesh(mesh, config.coarse_faces, config.coarse_smooth_iters)
    counts = SampleCounts.from_config(config)
    fine_net = trimesh.Trimesh(to_network(mesh.vertices), np.asarray(mesh.faces), process=False)
    coarse_net = trimesh.Trimesh(to_network(coarse.vertices), np.asarray(coarse.faces), process=False)
    pts, nrm = sample_surface(fine_net, config.n_points, rng)
    fine = sample_udf(fine_net, counts, rng)
    crs = sample_udf(coarse_net, counts, rng)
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
