"""MeshUDF step 6 (not in the paper): vertices moved to the UDF's minimum along their normal (notebook 01).

Marching cubes places a vertex where the pseudo-signed UDF crosses 0 by linear interpolation between two grid
values.  A network's UDF rarely reaches 0: with a floor f on both sides the crossing slides towards the edge
midpoint (t = (a + f) / (a + b + 2 f)), and a smooth sheet comes out as voxel-sized steps.  A line search for the
minimum does not care about the floor (a refinement in the spirit of the projection step of NDF, Chibane et al.
2020, which moves points by the predicted distance along the gradient).
"""
from __future__ import annotations

import numpy as np
import trimesh

from .grid import UDFFunction, normalize

#: Vertex projection: each vertex moves along its (smoothed) normal to the UDF's minimum, searched over
#: +- ``PROJECT_SPAN_VOXELS`` voxels with ``PROJECT_SAMPLES`` samples and a V-shaped fit around the best one.
PROJECT_SPAN_VOXELS = 1.0
PROJECT_SAMPLES = 9
#: Neighbour-averaging passes over the vertex normals used as search directions.
PROJECT_NORMAL_SMOOTHING = 3


def search_normals(mesh: trimesh.Trimesh, passes: int = PROJECT_NORMAL_SMOOTHING) -> np.ndarray:
    """Unit vertex normals (V, 3) averaged with their neighbours' ``passes`` times, each neighbour flipped to agree
    first.

    Marching cubes on pseudo-signs can flip the winding between patches; the search along a normal is
    symmetric, so only the line matters, and aligning before averaging keeps flipped patches from cancelling.
    """
    n = np.asarray(mesh.vertex_normals, dtype=np.float64).copy()
    e = np.asarray(mesh.edges_unique)
    for _ in range(passes):
        s = np.sign(np.einsum("ij,ij->i", n[e[:, 0]], n[e[:, 1]]))[:, None]
        acc = n.copy()
        np.add.at(acc, e[:, 0], s * n[e[:, 1]])
        np.add.at(acc, e[:, 1], s * n[e[:, 0]])
        n = normalize(acc)
    return n


def project_vertices(f: UDFFunction, mesh: trimesh.Trimesh, h: float) -> tuple[trimesh.Trimesh, int, float]:
    """Move every vertex along its normal to the UDF's minimum within +- ``PROJECT_SPAN_VOXELS`` voxels.

    ``PROJECT_SAMPLES`` samples along the normal; the minimum sample and its neighbours are fitted by a V (exact for
    an exact UDF); a minimum at either end of the range leaves the vertex where it is (nothing to find within one
    voxel: an open boundary or a second sheet).  Topology is unchanged.

    Args:
        f: the wrapped UDF.
        mesh: (V vertices, F faces); h: voxel size.

    Returns:
        mesh: the projected mesh (same faces; ``mesh`` itself when it has no vertex).
        n_projected: vertices moved.
        mean_projection_voxels: their mean displacement, in voxels (0 when none moved).
    """
    v = np.asarray(mesh.vertices, dtype=np.float64)
    if len(v) == 0:
        return mesh, 0, 0.0
    n = search_normals(mesh, PROJECT_NORMAL_SMOOTHING)
    k = PROJECT_SAMPLES
    ts = np.linspace(-PROJECT_SPAN_VOXELS * h, PROJECT_SPAN_VOXELS * h, k)
    step = ts[1] - ts[0]
    u = f.values((v[:, None, :] + ts[None, :, None] * n[:, None, :]).reshape(-1, 3)).reshape(len(v), k)
    i = u.argmin(1)
    inside = (i > 0) & (i < k - 1)
    r = np.arange(len(v))
    ic = np.clip(i, 1, k - 2)
    a, b, c = u[r, ic - 1], u[r, ic], u[r, ic + 1]
    rise = np.maximum(a, c) - b
    off = np.where(rise > 0, (a - c) / (2.0 * np.where(rise > 0, rise, 1.0)), 0.0).clip(-0.5, 0.5)
    t = np.where(inside, ts[ic] + off * step, 0.0)
    n_projected = int(inside.sum())
    mean_voxels = float(np.abs(t[inside]).mean() / h) if inside.any() else 0.0
    return trimesh.Trimesh(v + t[:, None] * n, mesh.faces, process=False), n_projected, mean_voxels
