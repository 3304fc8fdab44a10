"""MeshUDF steps 2 and 4: candidate cubes, and marching cubes of the pseudo-signed UDF restricted to them
(notebook 01).

Follows MeshUDF (Guillard et al., ECCV 2022): a cube is a candidate when its mean corner UDF is below
``CANDIDATE_MEAN_VOXELS`` and its largest at most ``CANDIDATE_MAX_VOXELS`` voxels; marching cubes then runs on the
field +-u (the pseudo-signs of step 3 times the UDF) in those cubes only.
"""
from __future__ import annotations

import numpy as np
import trimesh
from skimage.measure import marching_cubes

from .grid import corner_views
from .signs import parity_classes

#: Candidate cube: mean corner UDF below this many voxels ...
CANDIDATE_MEAN_VOXELS = 1.05
#: ... and largest corner UDF at most this many voxels (MeshUDF thresholds).
CANDIDATE_MAX_VOXELS = 1.74


def candidate_cubes(vals: np.ndarray, h: float) -> np.ndarray:
    """The cubes close to the surface.

    Args:
        vals: (X, Y, Z) UDF grid; h: voxel size.

    Returns:
        (X-1, Y-1, Z-1) bool: mean corner UDF < ``CANDIDATE_MEAN_VOXELS`` h and largest <= ``CANDIDATE_MAX_VOXELS`` h.
    """
    corners = corner_views(vals)
    s = corners[0].astype(np.float32)
    m = corners[0].copy()
    for c in corners[1:]:
        s += c
        np.maximum(m, c, out=m)
    return (s / 8 < CANDIDATE_MEAN_VOXELS * h) & (m <= CANDIDATE_MAX_VOXELS * h)


def masked_marching_cubes(field: np.ndarray, cube_mask: np.ndarray, origin, h: float):
    """Marching cubes of the level 0 of ``field`` in the cubes of ``cube_mask`` only (scikit-image).

    Args:
        field: (X, Y, Z) float32 signed field; cube_mask: (X-1, Y-1, Z-1) bool.
        origin: (3,) position of vertex (0, 0, 0); h: voxel size.

    Returns:
        verts: (V, 3) float64 positions; faces: (F, 3) int64 (both empty when no surface is found).
    """
    # scikit-image processes the cell whose *upper* corner carries mask=True
    vmask = np.zeros(field.shape, bool)
    vmask[1:, 1:, 1:] = cube_mask
    try:
        verts, faces, _, _ = marching_cubes(field, level=0.0, spacing=(h, h, h), mask=vmask,
                                            allow_degenerate=False)
    except (ValueError, RuntimeError):  # "No surface found at the given iso value."
        return np.zeros((0, 3)), np.zeros((0, 3), np.int64)
    return verts.astype(np.float64) + origin, faces.astype(np.int64)


def signed_field(vals: np.ndarray, signs: np.ndarray, h: float) -> np.ndarray:
    """The pseudo-signed UDF +-u (X, Y, Z) float32: -u where ``signs`` < 0, u elsewhere (u at least 1e-6 h, so that a
    vertex on the surface still carries its sign)."""
    mag = np.maximum(vals, 1e-6 * h)
    return np.where(signs < 0, -mag, mag).astype(np.float32)


def march_shared_signs(vals: np.ndarray, signs: np.ndarray, cand: np.ndarray, origin, h: float):
    """Step 4 with one pseudo-sign per grid vertex (``pseudo_signs_bfs``).

    Args:
        vals: (X, Y, Z) UDF grid; signs: (X, Y, Z) int8 pseudo-signs; cand: (X-1, Y-1, Z-1) bool candidate cubes.
        origin: (3,) position of vertex (0, 0, 0); h: voxel size.

    Returns:
        verts: (V, 3) float64; faces: (F, 3) int64.
    """
    return masked_marching_cubes(signed_field(vals, signs, h), cand, origin, h)


def march_per_cube(vals: np.ndarray, cubes: np.ndarray, corners: np.ndarray, signs: np.ndarray, origin, h: float):
    """Step 4 with each cube's own corner signs (``pseudo_signs_per_cube``): one marching-cubes run per parity class
    of cubes (the cubes of a class share no vertices), the meshes stacked unwelded.

    Args:
        vals: (X, Y, Z) UDF grid.
        cubes: (C, 3) cell indices; corners: (C, 8) flat vertex indices; signs: (C, 8) int8 corner signs.
        origin: (3,) position of vertex (0, 0, 0); h: voxel size.

    Returns:
        verts: (V, 3) float64; faces: (F, 3) int64.
    """
    mag = np.maximum(vals, 1e-6 * h)
    vlist, flist, nv = [], [], 0
    for sel in parity_classes(cubes):
        fld = mag.copy()
        fld.reshape(-1)[corners[sel].reshape(-1)] *= signs[sel].reshape(-1)
        cm = np.zeros(tuple(s - 1 for s in vals.shape), bool)
        cm[tuple(cubes[sel].T)] = True
        v_, f_ = masked_marching_cubes(fld, cm, origin, h)
        vlist.append(v_)
        flist.append(f_ + nv)
        nv += len(v_)
    return np.vstack(vlist), np.vstack(flist)


def marching_cubes_step(info) -> trimesh.Trimesh:
    """Step 4 alone, from the grids of ``extract_mesh(..., return_info=True)`` (a :class:`MeshingInfo` with its
    grids): marching cubes of the pseudo-signed UDF restricted to the candidate cubes, before the face filter and
    the clean-up (network units)."""
    if info.udf is None or info.pseudo_signs is None or info.candidate_cubes is None:
        raise ValueError("info has no grids: call extract_mesh(..., return_info=True) with "
                         "MeshingConfig(keep_grids=True)")
    verts, faces = march_shared_signs(info.udf, info.pseudo_signs, info.candidate_cubes,
                                      np.asarray(info.origin, dtype=np.float64), info.voxel_size)
    return trimesh.Trimesh(verts, faces, process=False)
