"""MeshUDF step 3: pseudo-signs on the corners of the candidate cubes, from gradient directions (notebook 01).

Follows MeshUDF (Guillard et al., ECCV 2022): two corners whose gradients point away from each other along an edge
lie on opposite sides of the surface, parallel gradients mean the same side.  ``pseudo_signs_bfs`` shares one sign
per grid vertex between the cubes and propagates it breadth-first with weighted votes (unsure vertices
postponed); ``pseudo_signs_per_cube`` is the paper's per-cube baseline (each cube signs its corners from its first
corner, independently: cracks between cubes).
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from .grid import CUBE_CORNERS, UDFFunction, cells_to_vertices

#: Vote strengths (sum of signed neighbours' agreement weights) tried in turn by the
#: breadth-first pseudo-sign propagation: unsure vertices are postponed to later levels.
VOTE_LEVELS = (1.5, 0.9, 0.6, 0.3, 0.0)
#: An edge whose end UDFs sum to more than this many voxels is not crossed by the surface
#: (exact UDFs are 1-Lipschitz: > 1 suffices; the margin tolerates networks' UDF bias).
FAR_EDGE_VOXELS = 1.5
#: Vote weight of that rule (gradient relations inside a smooth sheet weigh about 1).
FAR_EDGE_WEIGHT = 0.5
#: Vertices closer than this many voxels to the surface may have no usable gradient (the
#: UDF is not differentiable on the surface): their two neighbours along each axis are
#: also linked directly ("bridge" edges of length 2).
ON_SURFACE_VOXELS = 0.05


@dataclass
class CandidateGraph:
    """The corners of the candidate cubes with their UDF and gradient, and the grid edges between them.

    ``vertices`` (V,) are flat indices into the vertex grid of ``shape`` (X, Y, Z), ``lookup`` (X*Y*Z,) maps a flat
    index to its position in ``vertices`` (-1 elsewhere), ``udf`` (V,) float64 and ``grads`` (V, 3) unit gradients
    (pointing away from the surface); ``u``, ``v``, ``axis`` (E,) are the axis-aligned edges of the candidate cubes
    (positions in ``vertices``, axis 0-2).
    """

    shape: tuple[int, int, int]
    vertices: np.ndarray
    lookup: np.ndarray
    udf: np.ndarray
    grads: np.ndarray
    u: np.ndarray
    v: np.ndarray
    axis: np.ndarray


def candidate_graph(f: UDFFunction, vals: np.ndarray, cand: np.ndarray, origin, h: float,
                    stacklevel: int = 1) -> CandidateGraph:
    """Gradients at the corners of the candidate cubes and the edges between them.

    A ``grad_fn`` that points towards the surface (along an edge u -> v, ``udf_v - udf_u`` has, on average, the
    opposite sign of the gradients' component) is flipped, with a warning.

    Args:
        f: the wrapped UDF (gradients: its ``grad_fn``, autograd or finite differences).
        vals: (X, Y, Z) UDF grid.
        cand: (X-1, Y-1, Z-1) bool candidate cubes.
        origin: (3,) position of vertex (0, 0, 0); h: voxel size.
        stacklevel: stack level of the warnings counted from the caller (1: the caller's line, 2: its caller's).

    Returns:
        :class:`CandidateGraph`.
    """
    vshape = vals.shape
    vidx = np.flatnonzero(cells_to_vertices(cand))
    pts = origin + h * np.stack(np.unravel_index(vidx, vshape), 1)
    grads = f.grads(pts, h, stacklevel=stacklevel + 2)
    udf_c = vals.reshape(-1)[vidx].astype(np.float64)
    lookup = np.full(vals.size, -1, np.int64)
    lookup[vidx] = np.arange(len(vidx))
    eu, ev, eax = candidate_edges(cand, vshape)
    lu, lv = lookup[eu], lookup[ev]
    # convention check: along an edge u->v, udf_v - udf_u has the sign of g . e on average
    diff = udf_c[lv] - udf_c[lu]
    agree = np.mean(np.sign(diff) * np.sign(grads[lu, eax] + grads[lv, eax]))
    if agree < -0.2:
        warnings.warn("grad_fn seems to point towards the surface; extract_mesh expects grad udf "
                      "(pointing away from it) and flips it", stacklevel=stacklevel + 1)
        grads = -grads
    return CandidateGraph(vshape, vidx, lookup, udf_c, grads, lu, lv, eax)


def candidate_edges(cand: np.ndarray, vshape):
    """Axis-aligned grid edges that belong to at least one candidate cube.

    Returns (u, v, axis) arrays (E,) of flat vertex indices in the vertex grid of ``vshape``.
    """
    us, vs, axes = [], [], []
    strides = np.array([vshape[1] * vshape[2], vshape[2], 1])
    pad = np.pad(cand, 1)
    for ax in range(3):
        others = [a for a in range(3) if a != ax]
        # edge (i,j,k)->(i,j,k)+e_ax with i along ax ranging over cells, others over vertices
        eshape = list(vshape)
        eshape[ax] -= 1
        m = np.zeros(eshape, bool)
        for d0 in (0, 1):
            for d1 in (0, 1):
                sl = [slice(1, 1 + cand.shape[ax])] * 3
                sl[ax] = slice(1, 1 + cand.shape[ax])
                for o, d in zip(others, (d0, d1)):
                    sl[o] = slice(1 - d, 1 - d + vshape[o])
                m |= pad[tuple(sl)]
        idx = np.stack(np.nonzero(m), 1)
        u = idx @ strides
        us.append(u)
        vs.append(u + strides[ax])
        axes.append(np.full(len(u), ax, np.int8))
    return np.concatenate(us), np.concatenate(vs), np.concatenate(axes)


# --------------------------------------------------------------------------------------
# shared pseudo-signs, breadth-first voting


def pseudo_signs_bfs(graph: CandidateGraph, h: float) -> tuple[np.ndarray, int]:
    """Pseudo-signs shared by all cubes: breadth-first voting over the candidate edges (and bridges).

    Args:
        graph: the candidate corners and edges (:func:`candidate_graph`).
        h: voxel size.

    Returns:
        signs: (X, Y, Z) int8 grid, +1/-1 at the candidate vertices, 0 elsewhere.
        n_postponed: vertices signed only after being postponed.
    """
    udf_c, grads, lookup, vidx = graph.udf, graph.grads, graph.lookup, graph.vertices
    on_surface = udf_c < ON_SURFACE_VOXELS * h
    bu, bv, bax = _bridges(vidx, lookup, on_surface, graph.shape)
    length = np.concatenate([np.ones(len(graph.u)), np.full(len(bu), 2.0)])
    lu, lv = np.concatenate([graph.u, bu]), np.concatenate([graph.v, bv])
    eax = np.concatenate([graph.axis, bax])
    rel, w = _edge_relations(udf_c[lu], udf_c[lv], grads[lu], grads[lv], eax.astype(np.int64), h, length)
    indptr, nbr, vote = _csr(len(vidx), lu, lv, rel * w)
    sign, n_postponed = propagate_signs(len(vidx), indptr, nbr, vote, udf_c, avoid_seed=on_surface)
    signs_grid = np.zeros(graph.shape, np.int8)
    signs_grid.reshape(-1)[vidx] = sign
    return signs_grid, n_postponed


def _edge_relations(udf_u, udf_v, g_u, g_v, axis, h, length):
    """Pairwise vote for an edge u -> v (+ same side, - opposite sides) and its weight.

    MeshUDF rules: if the UDF increases from each end towards the other (the directions
    towards the surface point away from each other along the edge) no surface lies between
    them: same side.  Otherwise the dot product of the gradients votes.  An exact UDF is
    1-Lipschitz, so an edge with udf_u + udf_v > h cannot be crossed either: same side
    (applied above ``FAR_EDGE_VOXELS`` h, a margin for network UDFs that overshoot).
    ``length`` is the edge length in voxels (2 for the bridges over on-surface vertices).
    """
    ar = np.arange(len(axis))
    gu_e = g_u[ar, axis]
    gv_e = g_v[ar, axis]
    dot = np.einsum("ij,ij->i", g_u, g_v)
    rel = np.where(dot >= 0, 1.0, -1.0)
    w = np.abs(dot)
    apart = (gu_e > 0) & (gv_e < 0)
    far = (udf_u + udf_v) > FAR_EDGE_VOXELS * h * length
    rel[apart | far] = 1.0
    w[apart] = 1.0
    # the far rule holds around open boundaries too, where a path can reach the other side
    # of a sheet without crossing it: alone it votes with reduced strength so that the
    # gradient relations inside sheets decide first
    only_far = far & ~apart
    w[only_far] = np.maximum(FAR_EDGE_WEIGHT, np.where(dot[only_far] > 0, dot[only_far], 0.0))
    return rel, w


def _bridges(vidx, lookup, on_surface, vshape):
    """Edges (local ids) joining the two axis neighbours of every on-surface vertex."""
    strides = np.array([vshape[1] * vshape[2], vshape[2], 1])
    vn = vidx[on_surface]
    coords = np.unravel_index(vn, vshape)
    us, vs, axes = [], [], []
    for ax in range(3):
        ok = (coords[ax] > 0) & (coords[ax] < vshape[ax] - 1)
        a, b = lookup[vn[ok] - strides[ax]], lookup[vn[ok] + strides[ax]]
        ok = (a >= 0) & (b >= 0)
        us.append(a[ok])
        vs.append(b[ok])
        axes.append(np.full(int(ok.sum()), ax, np.int8))
    return np.concatenate(us), np.concatenate(vs), np.concatenate(axes)


def _csr(n: int, a: np.ndarray, b: np.ndarray, data: np.ndarray):
    src = np.concatenate([a, b])
    dst = np.concatenate([b, a])
    dat = np.concatenate([data, data])
    order = np.argsort(src, kind="stable")
    src, dst, dat = src[order], dst[order], dat[order]
    indptr = np.zeros(n + 1, np.int64)
    np.cumsum(np.bincount(src, minlength=n), out=indptr[1:])
    return indptr, dst, dat


def _gather(indptr, items):
    """Positions in the CSR arrays of all edges of ``items`` and the owner of each."""
    starts, counts = indptr[items], indptr[items + 1] - indptr[items]
    total = int(counts.sum())
    owner = np.repeat(np.arange(len(items)), counts)
    offs = np.arange(total) - np.repeat(np.cumsum(counts) - counts, counts)
    return np.repeat(starts, counts) + offs, owner


def propagate_signs(n: int, indptr, nbr, vote, order_key: np.ndarray, avoid_seed: np.ndarray | None = None):
    """Breadth-first pseudo-sign propagation over the candidate-cube edge graph.

    Each wave assigns the unsigned vertices adjacent to signed ones from the weighted votes
    of all their signed neighbours (vectorised over the wave).  Unsure vertices (weak or
    conflicting votes) are postponed: a wave only assigns votes of strength
    ``VOTE_LEVELS[0]``; when none is that sure, the next level is tried, and after any
    assignment the strict level applies again.  Confident relations (inside a smooth
    sheet) thus flood first and weak ones (around open boundaries, where a path can
    reach the other side of the sheet without crossing it) decide last.  A new seed
    starts each connected component: the strongest-voting vertex, never one of ``avoid_seed``
    (vertices on the surface, whose gradient carries no side) while others are left.  At the
    last level, vertices that received any vote go first; a vertex whose votes are all zero
    (no information, e.g. on a surface lying exactly on grid nodes) is signed only when no
    informed vertex is left, so it cannot flood both sides of a sheet with one sign.

    Args:
        n: number of vertices.
        indptr, nbr, vote: the graph in CSR form, (n+1,), (2E,) neighbours and (2E,) signed vote weights.
        order_key: (n,) tie-break of the seed order (smallest first).
        avoid_seed: optional (n,) bool, vertices not to start a component from.

    Returns:
        sign: (n,) int8 +1/-1; n_postponed: vertices signed after being postponed.
    """
    sign = np.zeros(n, np.int8)
    postponed_total = 0
    strength = np.bincount(np.repeat(np.arange(n), np.diff(indptr)), weights=np.abs(vote), minlength=n)
    avoid = np.zeros(n, bool) if avoid_seed is None else np.asarray(avoid_seed, bool)
    seeds = np.lexsort((order_key, -strength, avoid))
    seed_ptr = 0
    while True:
        while seed_ptr < n and sign[seeds[seed_ptr]] != 0:
            seed_ptr += 1
        if seed_ptr >= n:
            break
        seed = seeds[seed_ptr]
        sign[seed] = 1
        frontier = np.array([seed])
        pending = np.zeros(0, np.int64)
        level = 0
        while True:
            pos, _ = _gather(indptr, frontier)
            cand = np.unique(np.concatenate([nbr[pos], pending]))
            cand = cand[sign[cand] == 0]
            if len(cand) == 0:
                break
            pos, owner = _gather(indptr, cand)
            votes = np.bincount(owner, weights=sign[nbr[pos]] * vote[pos], minlength=len(cand))
            sure = np.abs(votes) >= VOTE_LEVELS[level]
            if level == len(VOTE_LEVELS) - 1:
                informed = votes != 0
                sure = informed if informed.any() else np.ones_like(sure)
            if not sure.any():
                level += 1
                frontier, pending = frontier[:0], cand
                continue
            if level > 0:
                postponed_total += int(sure.sum())
            new = cand[sure]
            sign[new] = np.where(votes[sure] >= 0, 1, -1)
            frontier, pending, level = new, cand[~sure], 0
    return sign, postponed_total


# --------------------------------------------------------------------------------------
# per-cube baseline


def pseudo_signs_per_cube(graph: CandidateGraph, cand: np.ndarray):
    """The MeshUDF per-cube baseline: each cube signs its 8 corners from its first corner, sign_i = sign(g_0 . g_i).

    Args:
        graph: the candidate corners (:func:`candidate_graph`).
        cand: (X-1, Y-1, Z-1) bool candidate cubes.

    Returns:
        cubes: (C, 3) cell indices of the candidate cubes.
        corners: (C, 8) flat vertex indices of their corners (order of ``CUBE_CORNERS``).
        signs: (C, 8) int8 +1/-1, each cube's own signs of its corners.
        signs_grid: (X, Y, Z) int8, the signs drawn on the grid (a vertex shows the cube of the last parity class
            that signs it; 0 off the candidate vertices).
    """
    cubes = np.stack(np.nonzero(cand), 1)
    corners = np.ravel_multi_index(tuple((cubes[:, None, :] + CUBE_CORNERS[None]).transpose(2, 0, 1)), graph.shape)
    g = graph.grads[graph.lookup[corners]]
    signs = np.where(np.einsum("cj,ckj->ck", g[:, 0], g) >= 0, 1, -1).astype(np.int8)
    signs_grid = np.zeros(graph.shape, np.int8)
    for sel in parity_classes(cubes):
        signs_grid.reshape(-1)[corners[sel].reshape(-1)] = signs[sel].reshape(-1)
    return cubes, corners, signs, signs_grid


def parity_classes(cubes: np.ndarray) -> list[np.ndarray]:
    """Masks (C,) of the non-empty parity classes of ``cubes`` (C, 3), in the order of ``CUBE_CORNERS``: cubes of
    one class share no vertices, so each class can carry its own corner signs."""
    masks = [np.all(cubes % 2 == par, axis=1) for par in CUBE_CORNERS]
    return [m for m in masks if m.any()]
