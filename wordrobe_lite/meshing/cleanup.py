"""MeshUDF step 5, after the face filter: clean-up and boundary smoothing (notebook 01); and the finish a garment
gets before a user sees it.

The filtered marching-cubes mesh is welded, its tiny components are dropped and its tiny holes (left by sign
conflicts, e.g. where two sheets touch) filled; at the very end the open boundaries are Laplacian-smoothed along
themselves (the MeshUDF post-process, Guillard et al., ECCV 2022).

`finish_garment` is what `wordrobe generate` and `wordrobe reconstruct` do to a decoded mesh after that: specks
dropped, pinholes closed (a learnt UDF that does not quite reach zero leaves holes of a few centimetres; a
garment's openings are far longer), and the surface faired (`fair_surface`, Taubin's lambda|mu smoothing,
SIGGRAPH 1995, which removes the network's centimetre-scale bumps without shrinking the garment).
"""
from __future__ import annotations

import numpy as np
import trimesh

import scipy.sparse as sp

from ..geometry.mesh import clean, compact, face_areas
from ..geometry.surface import loop_lengths
from ..geometry.topology import boundary_edges, boundary_loops, face_components, fill_small_holes

#: Connected components with less area than this many voxel areas (h^2) are dropped.
MIN_COMPONENT_VOXELS = 8.0
#: Boundary loops with at most this many edges and a perimeter below ``SMALL_HOLE_VOXELS`` h
#: are filled (holes left by sign conflicts, e.g. where two sheets touch).
SMALL_HOLE_EDGES = 8
SMALL_HOLE_VOXELS = 6.0
#: Boundary smoothing: Laplacian step and number of iterations (boundary vertices only).
BOUNDARY_SMOOTH_LAMBDA = 0.3
BOUNDARY_SMOOTH_ITERATIONS = 5
#: `finish_garment`: components with less than this share of the surface area are dropped (MeshUDF specks) ...
MIN_COMPONENT_SHARE = 0.005
#: ... boundary loops shorter than this (metres) are pinholes and are closed: the shortest real opening of the
#: procedural training garments (a jumpsuit's sleeve end) is 0.35 m ...
HOLE_MAX_M = 0.3
#: A reconstruction knows its input's openings, so it may close longer loops, up to this (metres) and never one as
#: long as 0.8 of the input's shortest opening (`reconstruction_max_hole`): on seeds 960000..960018 it brought the
#: loops to the ground truth's on 11 garments instead of 9 (seeds 980000..: 11 either way).
RECONSTRUCTION_HOLE_MAX_M = 0.4
#: ... and the surface is faired by this many Taubin passes (lambda 0.5, mu -0.53).  On 19 fresh procedural
#: garments reconstructed at 128^3 (seeds 960000..960018) 10 passes raised the normal consistency with the ground
#: truth from 0.940 to 0.953 and left the chamfer distance as it was (8.81 -> 8.80 mm); 40 passes reach 0.956 and
#: 9.74 mm (10: 9.80 with the longer holes closed), and on seeds 980000.. 0.947 -> 0.951 and 10.91 -> 10.86 mm: the
#: network's bumps are a few edges wide, the folds of the cloth wider.  80 passes add 0.001.
FAIR_ITERATIONS = 40
#: A decimated mesh (`generation.prepare_geometry`: about 6,000 faces, edges 1.6x as long) is faired by fewer
#: passes: a pass smooths over about one edge, so 10 of them reach about as far as 40 on the full mesh.
DECIMATED_FAIR_ITERATIONS = 10
FAIR_LAMBDA, FAIR_MU = 0.5, -0.53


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


def fair_surface(mesh: trimesh.Trimesh, iterations: int = FAIR_ITERATIONS, lam: float = FAIR_LAMBDA,
                 mu: float = FAIR_MU) -> trimesh.Trimesh:
    """Taubin's lambda|mu smoothing (Taubin, SIGGRAPH 1995): each pass moves every vertex ``lam`` of the way to the
    mean of its neighbours, then ``mu`` (< 0) of the way back, which removes bumps a few edges wide without the
    shrinking of plain Laplacian smoothing.  Boundary vertices average their boundary neighbours only, so an
    opening is smoothed along itself and keeps its place.  Same faces; ``iterations`` <= 0 returns ``mesh``.
    """
    if iterations <= 0 or len(mesh.faces) == 0:
        return mesh
    v = np.asarray(mesh.vertices, np.float64).copy()
    f = np.asarray(mesh.faces, np.int64)
    n = len(v)
    edges = np.unique(np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1), axis=0)
    be = boundary_edges(mesh)
    on = np.zeros(n, bool)
    on[be.ravel()] = True

    def adjacency(e):
        return sp.coo_matrix((np.ones(2 * len(e)), (np.r_[e[:, 0], e[:, 1]], np.r_[e[:, 1], e[:, 0]])),
                             shape=(n, n)).tocsr()

    nb = sp.diags((~on).astype(float)) @ adjacency(edges)
    if len(be):
        nb = nb + sp.diags(on.astype(float)) @ adjacency(be)
    deg = np.asarray(nb.sum(axis=1)).ravel()
    mean = sp.diags(1.0 / np.maximum(deg, 1.0)) @ nb
    moves = deg > 0
    for _ in range(int(iterations)):
        for step in (lam, mu):
            v[moves] += step * (mean @ v - v)[moves]
    return trimesh.Trimesh(v, f, process=False)


def finish_garment(mesh, max_hole: float = HOLE_MAX_M, min_share: float = MIN_COMPONENT_SHARE,
                   fair_iterations: int = FAIR_ITERATIONS) -> tuple[trimesh.Trimesh, dict]:
    """A decoded garment (canonical metres) as a user gets it: vertices merged, degenerate faces and components
    under ``min_share`` of the area dropped, boundary loops shorter than ``max_hole`` closed, the surface faired
    (`fair_surface`; a mesh to be decimated is better faired after the decimation, which leaves slivers and tiny
    holes in a faired mesh: ``fair_iterations=0``, as `generation.prepare_geometry` does).  Returns ``(mesh, info)`` with the components dropped, their area and the holes closed."""
    m = clean(mesh, height=1e-10)
    v, f = np.asarray(m.vertices, np.float64), np.asarray(m.faces, np.int64)
    info = {"decoded_faces": int(len(mesh.faces)), "decoded_vertices": int(len(mesh.vertices))}
    if len(f) == 0:
        return m, {**info, "components_dropped": 0, "area_dropped_m2": 0.0, "holes_filled": 0}
    comp = face_components(f, "vertex", len(v))
    area = np.bincount(comp, face_areas(v, f))
    keep = area >= float(min_share) * area.sum()
    keep[np.argmax(area)] = True
    info["components_dropped"] = int((~keep).sum())
    info["area_dropped_m2"] = round(float(area[~keep].sum()), 6)
    if not keep.all():
        v, f = compact(v, f[keep[comp]])
    # the holes are judged on the surface as decoded: fairing shortens a ragged loop
    v, f, info["holes_filled"] = fill_small_holes(v, f, float(max_hole))
    return fair_surface(trimesh.Trimesh(v, f, process=False), fair_iterations), info


def reconstruction_max_hole(garment, share: float = 0.8) -> float:
    """The longest pinhole `finish_garment` may close in a reconstruction of ``garment``:
    `RECONSTRUCTION_HOLE_MAX_M`, or less than ``share`` of the garment's shortest opening when that is shorter (a
    small real opening is never closed)."""
    lengths = loop_lengths(garment)
    return min(RECONSTRUCTION_HOLE_MAX_M, share * min(lengths)) if lengths else HOLE_MAX_M
