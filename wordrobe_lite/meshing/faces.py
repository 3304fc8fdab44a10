"""MeshUDF step 5: the face filter (notebook 01).

Follows MeshUDF (Guillard et al., ECCV 2022): a sign change also appears where the pseudo-signs flip *off* the
surface (beyond a hem), so the faces whose UDF at the vertices, edge midpoints or centroid is not close to 0 are
dropped.  A network's UDF rarely reaches 0 on the surface: the threshold is counted from the UDF's floor, the
median UDF at the marching-cubes vertices.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from .grid import UDFFunction

#: Default face filter: drop faces whose UDF at a vertex, an edge midpoint or the centroid
#: exceeds this many voxels (plus the UDF's floor, see ``keep_faces``).  0.5 keeps exact
#: UDFs' open boundaries within about half a voxel of the truth; larger values keep more
#: of noisy networks' surfaces (MeshUDF reports holes with too strict a filter).
FILTER_VOXELS = 0.5


def keep_faces(f: UDFFunction, verts: np.ndarray, faces: np.ndarray, h: float, filter_voxels: float = FILTER_VOXELS):
    """Which faces lie on the zero level set.

    Args:
        f: the wrapped UDF.
        verts: (V, 3) float64 vertices; faces: (F, 3) int64.
        h: voxel size.
        filter_voxels: the threshold above the floor, in voxels.

    Returns:
        keep: (F,) bool, the UDF at the face's vertices, edge midpoints and centroid is at most the threshold.
        n_evaluations: UDF evaluations made.
        threshold: ``filter_voxels * h`` + median UDF at the vertices.
    """
    if len(faces) == 0:
        return np.zeros(0, bool), 0, 0.0
    ud_v = f.values(verts)
    edges = np.sort(faces[:, [[0, 1], [1, 2], [2, 0]]].reshape(-1, 2), axis=1)
    uniq, inv = np.unique(edges, axis=0, return_inverse=True)
    ud_e = f.values(0.5 * (verts[uniq[:, 0]] + verts[uniq[:, 1]]))[inv.reshape(-1)].reshape(-1, 3)
    ud_c = f.values(verts[faces].mean(1))
    worst = np.maximum(np.maximum(ud_v[faces].max(1), ud_e.max(1)), ud_c)
    # networks' UDFs rarely reach 0 on the surface: the median UDF at the marching-cubes
    # vertices (almost 0 for an exact UDF) estimates that floor and is added to the threshold
    threshold = filter_voxels * h + float(np.median(ud_v))
    return worst <= threshold, len(verts) + len(uniq) + len(faces), threshold


def face_filter(udf_fn: Callable, mesh, voxel_size: float, filter_voxels: float = FILTER_VOXELS,
                batch_size: int = 65536) -> tuple[np.ndarray, float]:
    """Step 5's face filter alone, on a mesh (e.g. ``marching_cubes_step``'s).

    Args:
        udf_fn: callable (N, 3) -> (N,), numpy or torch.
        mesh: ``trimesh.Trimesh`` (V vertices, F faces).
        voxel_size: the grid's voxel size h.
        filter_voxels: the threshold above the UDF's floor, in voxels.
        batch_size: points per call of ``udf_fn``.

    Returns:
        keep: (F,) bool; threshold: ``filter_voxels * voxel_size`` + the median UDF at the vertices.
    """
    f = UDFFunction(udf_fn, None, batch_size, None)
    keep, _, threshold = keep_faces(f, np.asarray(mesh.vertices, dtype=np.float64),
                                    np.asarray(mesh.faces, dtype=np.int64), float(voxel_size), float(filter_voxels))
    return keep, threshold
