"""Geometry metrics: chamfer distance, point-to-surface, area, hole-filled volume and the interpolation study's
deltas (introduced in notebook 01: reconstruction quality; notebook 02: interpolation smoothness).

Units: every distance is in the units of the meshes passed in.  WordRobe/DrapeNet report
reconstruction errors in network units (the garment frame of
``wordrobe_lite.geometry.frame.to_network``: metres * 1/0.95, centred at the pelvis), so
convert canonical-metre meshes with ``to_network`` before comparing with the paper; the
chamfer distance is then usually printed times ``CD_REPORT_SCALE`` (the "x 10^-4" columns).

Chamfer convention (DeepSDF / DrapeNet style): with point sets A, B sampled uniformly by area,
``CD = mean_a min_b |a-b|^2 + mean_b min_a |a-b|^2`` -- the *sum* of the two mean *squared*
nearest-neighbour distances.  ``squared=False`` gives the same with unsquared distances.
"""
from __future__ import annotations

import warnings

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from .mesh import check_mesh, sample_surface
from .topology import boundary_loops, face_components
from .udf import unsigned_distance

#: Points sampled on each mesh for the chamfer distance.
CHAMFER_SAMPLES = 50_000
#: Points sampled on the predicted mesh for point-to-surface distance.
P2S_SAMPLES = 50_000
#: Chamfer values are usually reported multiplied by this (the paper's "x 10^-4").
CD_REPORT_SCALE = 1e4

__all__ = [
    "CHAMFER_SAMPLES", "P2S_SAMPLES", "CD_REPORT_SCALE",
    "chamfer_points", "chamfer_distance", "point_to_surface",
    "surface_area", "closed_volume", "relative_to_blend", "delta_area", "delta_volume",
]


def _check_mesh(mesh, name: str):
    check_mesh(mesh, name, purpose="measure", area=True)
    return mesh


def _check_n(n) -> int:
    if int(n) < 1:
        raise ValueError(f"number of samples must be >= 1, got {n}")
    return int(n)


def chamfer_points(pa: np.ndarray, pb: np.ndarray, squared: bool = True) -> float:
    """The chamfer distance of two point sets (module docstring): ``mean_a min_b d + mean_b min_a d`` (squared)."""
    dab = cKDTree(pb).query(pa)[0]
    dba = cKDTree(pa).query(pb)[0]
    if squared:
        return float(np.mean(dab**2) + np.mean(dba**2))
    return float(np.mean(dab) + np.mean(dba))


def chamfer_distance(mesh_a: trimesh.Trimesh, mesh_b: trimesh.Trimesh, n: int = CHAMFER_SAMPLES,
                     seed: int = 0, squared: bool = True) -> float:
    """Symmetric chamfer distance between two meshes (module docstring gives the convention).

    ``n`` points are sampled on each mesh with the same ``seed`` (so a mesh against itself
    gives exactly 0; different triangulations of one surface give the sampling noise
    floor, about ``1 / (pi n)`` per unit area in each direction).  Introduced in notebook 02
    (reconstruction quality).
    """
    pa = sample_surface(_check_mesh(mesh_a, "mesh_a"), _check_n(n), seed)[0]
    pb = sample_surface(_check_mesh(mesh_b, "mesh_b"), _check_n(n), seed)[0]
    return chamfer_points(pa, pb, squared)


def point_to_surface(mesh_pred: trimesh.Trimesh, mesh_gt: trimesh.Trimesh, n: int = P2S_SAMPLES,
                     seed: int = 0) -> float:
    """Mean distance from ``n`` points sampled on ``mesh_pred`` to the exact surface of ``mesh_gt``."""
    p = sample_surface(_check_mesh(mesh_pred, "mesh_pred"), _check_n(n), seed)[0]
    d, _ = unsigned_distance(_check_mesh(mesh_gt, "mesh_gt"), p)
    return float(np.mean(d))


# --------------------------------------------------------------------------------------
# area / volume, interpolation study


def surface_area(mesh: trimesh.Trimesh) -> float:
    """Total area of the mesh's faces (0 for an empty mesh)."""
    return float(mesh.area) if len(mesh.faces) else 0.0


def closed_volume(mesh: trimesh.Trimesh) -> float:
    """Volume enclosed by an open mesh after capping *every* boundary loop.

    Each loop is closed by a fan of triangles around the loop's centroid, wound opposite to
    the loop (so the capped surface is consistently oriented); the volume is then the
    divergence-theorem sum over faces.  Faces are first given consistent winding per
    connected component (``trimesh.repair.fix_winding``); each component's signed volume is
    taken in absolute value and the components are summed (nested components are not
    subtracted).  If capping leaves unmatched edges (non-manifold or non-orientable input)
    a warning says the result is approximate.  Planar loops give exact flat caps.
    """
    if len(mesh.faces) == 0:
        return 0.0
    m = trimesh.Trimesh(np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces), process=True)
    trimesh.repair.fix_winding(m)
    verts = [m.vertices]
    faces = [m.faces]
    nv = len(m.vertices)
    labels = face_components(m, "edge")
    face_of_vertex = np.full(nv, -1)
    face_of_vertex[m.faces.ravel()] = np.repeat(labels, 3)
    cap_labels = []
    for loop in boundary_loops(m):
        if len(loop) < 3:
            continue
        c = m.vertices[loop].mean(0)
        verts.append(c[None])
        nxt = np.roll(loop, -1)
        faces.append(np.stack([nxt, loop, np.full(len(loop), nv)], 1))
        cap_labels.append(np.full(len(loop), face_of_vertex[loop[0]]))
        nv += 1
    V = np.vstack(verts)
    F = np.vstack(faces)
    lab = np.concatenate([labels] + cap_labels)
    # closure check: every directed edge must meet its reverse exactly once
    e = F[:, [[0, 1], [1, 2], [2, 0]]].reshape(-1, 2)
    key = e[:, 0] * (len(V) + 1) + e[:, 1]
    rkey = e[:, 1] * (len(V) + 1) + e[:, 0]
    if not np.array_equal(np.sort(key), np.sort(rkey)):
        warnings.warn("closed_volume: the mesh is not a consistently oriented manifold even after capping its "
                      "boundary loops; the volume is approximate", stacklevel=2)
    tri = V[F]
    signed = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])) / 6.0
    return float(np.abs(np.bincount(lab, weights=signed)).sum())


def relative_to_blend(value: float, va: float, vb: float, alpha: float) -> float:
    """``|value - ref| / ref`` with ``ref = (1 - alpha) va + alpha vb`` (the interpolation study's deltas)."""
    if not 0.0 <= float(alpha) <= 1.0:
        raise ValueError(f"alpha must be in [0, 1], got {alpha}")
    ref = (1.0 - alpha) * va + alpha * vb
    if ref <= 0:
        raise ValueError("the endpoints' linear blend is 0 (empty endpoint meshes?); cannot normalise")
    return float(abs(value - ref) / ref)


def delta_area(mesh_alpha: trimesh.Trimesh, mesh_a: trimesh.Trimesh, mesh_b: trimesh.Trimesh, alpha: float) -> float:
    """Interpolation study (WordRobe): |A(alpha) - ((1-alpha) A_a + alpha A_b)| / ((1-alpha) A_a + alpha A_b).

    A fraction (multiply by 100 for percent).  Smooth latent spaces give small values.
    """
    return relative_to_blend(surface_area(mesh_alpha), surface_area(mesh_a), surface_area(mesh_b), alpha)


def delta_volume(mesh_alpha: trimesh.Trimesh, mesh_a: trimesh.Trimesh, mesh_b: trimesh.Trimesh, alpha: float) -> float:
    """Like :func:`delta_area` with the hole-filled volume (:func:`closed_volume`)."""
    return relative_to_blend(closed_volume(mesh_alpha), closed_volume(mesh_a), closed_volume(mesh_b), alpha)
