"""MeshUDF step 5, after the face filter: clean-up and boundary smoothing (notebook 01).

The filtered marching-cubes mesh is welded, its tiny components are dropped and its tiny holes (left by sign
conflicts, e.g. where two sheets touch) filled; at the very end the open boundaries are Laplacian-smoothed along
themselves (the MeshUDF post-process, Guillard et al., ECCV 2022).
"""
from __future__ import annotations

import numpy as np
import trimesh

from ..geometry.mesh import clean
from ..geometry.topology import boundary_edges, boundary_loops, face_components

#: Connected components with less area than this many voxel areas (h^2) are dropped.
MIN_COMPONENT_VOXELS = 8.0
#: Boundary loops with at most this many edges and a perimeter below ``SMALL_HOLE_VOXELS`` h
#: are filled (holes left by sign conflicts, e.g. where two sheets touch).
SMALL_HOLE_EDGES = 8
SMALL_HOLE_VOXELS = 6.0
#: Boundary smoothing: Laplacian step and number of iterations (boundary vertices only).
BOUNDARY_SMOOTH_LAMBDA = 0.3
BOUNDARY_SMOOTH_ITERATIONS = 5


def clean_mesh(mesh: trimesh.Trimesh, h: float) -> tuple[trimesh.Trimesh, int, int]:
    """Weld, drop small components, fill small holes.

    Args:
        mesh: the filtered marching-cubes mesh; h: voxel size.

    Returns:
        mesh: the cleaned mesh.
        n_removed: faces removed (degenerate, merged, or in components below ``MIN_COMPONENT_VOXELS`` h^2).
        n_holes_filled: boundary loops of at most ``SMALL_HOLE_EDGES`` edges and ``SMALL_HOLE_VOXELS`` h, capped.
    """
    n0 = len(mesh.faces)
    # merge (near-)coincident vertices first: merging can make faces degenerate
    mesh = clean(mesh, height=1e-9 * h, digits=int(max(0, -np.floor(np.log10(h * 1e-4)))))
    if len(mesh.faces):
        labels = face_components(mesh, "edge")
        area = np.bincount(labels, weights=mesh.area_faces)
        keep = area[labels] >= MIN_COMPONENT_VOXELS * h * h
        mesh.update_faces(keep)
        mesh.remove_unreferenced_vertices()
    n_removed = n0 - len(mesh.faces)
    # fill tiny holes (a few missing faces inside the surface), fan from the first vertex
    new, n_holes = [], 0
    for loop in boundary_loops(mesh):
        if len(loop) > SMALL_HOLE_EDGES:
            continue
        p = mesh.vertices[loop]
        if np.linalg.norm(p - np.roll(p, -1, 0), axis=1).sum() >= SMALL_HOLE_VOXELS * h:
            continue
        # loops follow face orientation, so the cap runs the other way
        new += [[loop[0], loop[i + 1], loop[i]] for i in range(1, len(loop) - 1)]
        n_holes += 1
    if new:
        mesh = trimesh.Trimesh(mesh.vertices, np.vstack([mesh.faces, np.array(new)]), process=False)
    return mesh, n_removed, n_holes


def smooth_boundary(mesh: trimesh.Trimesh, lam: float = BOUNDARY_SMOOTH_LAMBDA,
                    iterations: int = BOUNDARY_SMOOTH_ITERATIONS) -> trimesh.Trimesh:
    """Laplacian smoothing of the boundary vertices along the boundary only (MeshUDF post-process).

    Args:
        mesh: (V vertices, F faces); lam: step towards the mean of the boundary neighbours; iterations: passes.

    Returns:
        A new mesh with the same faces (``mesh`` itself when it has no boundary or ``iterations`` <= 0).
    """
    be = boundary_edges(mesh)
    if len(be) == 0 or iterations <= 0:
        return mesh
    v = mesh.vertices.copy()
    n = len(v)
    deg = np.bincount(be.ravel(), minlength=n).astype(float)
    on = deg > 0
    for _ in range(iterations):
        acc = np.zeros_like(v)
        np.add.at(acc, be[:, 0], v[be[:, 1]])
        np.add.at(acc, be[:, 1], v[be[:, 0]])
        avg = acc[on] / deg[on, None]
        v[on] += lam * (avg - v[on])
    return trimesh.Trimesh(v, mesh.faces, process=False)
