"""The exact unsigned distance field of a triangle mesh and its gradient (introduced in notebook 00).

`unsigned_distance`: exact closest point on a triangle mesh (point-cloud-utils, an AABB tree in C++), distance and
unit gradient ``normalize(query - closest)``, in the mesh's own units.  The DrapeNet ground-truth sampling built on
it is `wordrobe_lite.data.udf`.
"""
from __future__ import annotations

import numpy as np
import point_cloud_utils as pcu

from .mesh import check_mesh, check_points, face_normals

_CHUNK = 100_000


def unsigned_distance(mesh, points, chunk: int = _CHUNK, return_faces: bool = False):
    """Exact unsigned distance and its gradient from ``points`` (N, 3) to a triangle ``mesh``.

    Returns ``dist`` (N,) and ``grad`` (N, 3), float64, in the mesh's own units.  ``grad`` is the unit vector
    ``(query - closest) / dist`` (it points away from the surface); for a query exactly on the surface the UDF
    is not differentiable and the face normal of the closest triangle is returned instead.  Queries are
    processed in chunks of ``chunk`` to bound memory.  With ``return_faces=True`` the index of each query's
    closest triangle (N,) comes back as a third array.  Introduced in notebook 00.
    """
    v, f = check_mesh(mesh, purpose="a UDF")
    p = check_points(points)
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
            g[on] = face_normals(v, f[fi[on]], degenerate=(0.0, 1.0, 0.0))  # any unit vector is a subgradient
        dist[start:start + len(q)] = d
        grad[start:start + len(q)] = g
        faces[start:start + len(q)] = fi
    return (dist, grad, faces) if return_faces else (dist, grad)
