"""Filling texels no view sees, along the surface rather than across the texture (notebook 04).

Front and back views leave a few regions unseen: thin bands where the surface turns tangential to both
views (projection already blends grazing samples softly, so these are narrow), the underside of sleeves,
the inside of the collar, folds.  Filling them in texture space would bleed colours between unrelated charts,
so they are filled over the surface, in two regimes:

* **near seen surface** (most unseen texels): each unseen texel takes a Gaussian-weighted blend of its
  k nearest *seen* texels in 3D (Euclidean, neighbours facing a very different way count less; the blend
  width adapts to the distance, so the fill continues the pattern next to it, e.g. stripes run on
  across a side band, and where front and back samples meet they blend over a short distance);
* **large holes** (far from anything seen): the harmonic interpolation of projected vertex colours
  (discrete Laplace equation on the vertex graph, vertices merged across UV seams), a smooth fill that
  cannot invent pattern but has no seam; the two regimes are cross-faded by distance.

Finally every texel outside the charts (the padding) copies its nearest chart texel, so bilinear/mipmapped
lookups at chart borders read the chart's own colour.  The result has no holes and no hard seam between what
the front and the back painted.
"""
from __future__ import annotations

import numpy as np
from scipy.ndimage import distance_transform_edt, maximum_filter, minimum_filter
from scipy.sparse import coo_matrix, diags
from scipy.sparse.csgraph import connected_components
from scipy.sparse.linalg import spsolve
from scipy.spatial import cKDTree


def merge_by_position(vertices: np.ndarray, decimals: int = 7) -> np.ndarray:
    """Group id per vertex, equal for vertices at the same position (UV seam duplicates)."""
    _, inv = np.unique(np.round(np.asarray(vertices, dtype=np.float64), decimals), axis=0, return_inverse=True)
    return inv.reshape(-1)


def harmonic_fill(values: np.ndarray, known: np.ndarray, faces: np.ndarray, groups: np.ndarray | None = None,
                  fallback=None) -> np.ndarray:
    """Harmonic interpolation of per-vertex ``values`` (V, C) from ``known`` (V,) vertices over the mesh graph.

    Vertices in a connected component without any known vertex get ``fallback`` (default: mean of known).
    """
    values = np.asarray(values, dtype=np.float64)
    nv = len(values)
    g = np.arange(nv) if groups is None else np.asarray(groups)
    ng = int(g.max()) + 1
    # per-group value: mean over known members
    kc = np.bincount(g, weights=known.astype(float), minlength=ng)
    gval = np.stack([np.bincount(g, weights=values[:, c] * known, minlength=ng) for c in range(values.shape[1])],
                    axis=1) / np.maximum(kc, 1)[:, None]
    gknown = kc > 0
    if fallback is None:
        fallback = gval[gknown].mean(axis=0) if gknown.any() else np.full(values.shape[1], 128.0)
    e = g[faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)]
    e = e[e[:, 0] != e[:, 1]]
    a = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(ng, ng)).tocsr()
    a = ((a + a.T) > 0).astype(np.float64)
    unk = np.flatnonzero(~gknown)
    out = gval.copy()
    if len(unk):
        _, comp = connected_components(a, directed=False)
        has_known = np.bincount(comp, weights=gknown.astype(float), minlength=comp.max() + 1) > 0
        solvable = unk[has_known[comp[unk]]]
        orphan = unk[~has_known[comp[unk]]]
        out[orphan] = fallback
        if len(solvable):
            lap = diags(np.asarray(a.sum(axis=1)).reshape(-1)) - a
            luu = lap[solvable][:, solvable].tocsc()
            kn = np.flatnonzero(gknown)
            rhs = -(lap[solvable][:, kn] @ gval[kn])
            sol = spsolve(luu, rhs)
            out[solvable] = np.asarray(sol).reshape(len(solvable), -1)
    return out[g]


def dilate_into_padding(texture: np.ndarray, inside: np.ndarray) -> np.ndarray:
    """Every texel outside the charts copies its nearest chart texel (per-chart dilation into the padding)."""
    if inside.all() or not inside.any():
        return texture
    _, (ii, jj) = distance_transform_edt(~inside, return_indices=True)
    return texture[ii, jj]


def nearest_fill(query_points, query_normals, points, normals, colors, k: int = 8, max_sources: int = 300_000,
                 seed: int = 0):
    """Colours for query points from their ``k`` nearest source points in 3D (a short, smooth blend).

    Weights ``exp(-(d / s)^2) * (0.05 + |n_q . n_s|)`` with ``s = 1.5 * max(d_1, median source spacing)``
    (``d_1`` the nearest distance): next to seen surface the fill copies it, further out it blends over a
    distance that grows with the gap.  |n . n| makes it independent of the mesh winding.  More than
    ``max_sources`` sources are subsampled (seeded).  Returns ``(colors (Q, C) float32, d_1 (Q,))``.
    """
    q = np.asarray(query_points, dtype=np.float64)
    src = np.asarray(points, dtype=np.float64)
    col = np.asarray(colors, dtype=np.float32)
    nrm = np.asarray(normals, dtype=np.float32)
    if len(src) == 0:
        raise ValueError("nearest_fill needs at least one source point")
    if len(src) > max_sources:
        keep = np.sort(np.random.default_rng(seed).choice(len(src), max_sources, replace=False))
        src, col, nrm = src[keep], col[keep], nrm[keep]
    k = int(min(k, len(src)))
    tree = cKDTree(src)
    d, idx = tree.query(q, k=k)
    if k == 1:
        d, idx = d[:, None], idx[:, None]
    spacing = float(np.median(tree.query(src[:: max(1, len(src) // 2000)], k=2)[0][:, 1]))
    s = 1.5 * np.maximum(d[:, :1], spacing)
    w = np.exp(-((d / s) ** 2)) * (0.05 + np.abs(np.einsum("qc,qkc->qk", np.asarray(query_normals, np.float32),
                                                             nrm[idx])))
    w /= np.maximum(w.sum(axis=1, keepdims=True), 1e-20)
    return np.einsum("qk,qkc->qc", w.astype(np.float32), col[idx]), d[:, 0]


def _near_gaps(seen: np.ndarray, texels, reach: int = 24, border: int = 2) -> np.ndarray:
    """Per inside texel: is it a candidate source for `nearest_fill`?  Seen texels within ``reach`` texels
    of an unseen one, and the ``border`` outermost texels of every chart (where the 3D neighbours across a
    UV seam live).  Farther seen texels can only be the nearest to an unseen texel inside a large hole, and
    large holes take the harmonic fill anyway; this keeps the search small."""
    unseen = texels.inside & ~seen
    near = maximum_filter(unseen, size=2 * reach + 1) if unseen.any() else unseen
    rim = texels.inside & ~minimum_filter(texels.inside, size=2 * border + 1)
    return (near | rim).reshape(-1)[texels.index]


def inpaint_texture(texture: np.ndarray, seen: np.ndarray, texels, atlas, vertex_colors: np.ndarray,
                    vertex_seen: np.ndarray, hole_radius: float | None = None, seed: int = 0) -> np.ndarray:
    """Fill unseen chart texels from nearby seen surface (large holes: harmonic), then the padding.

    ``texture`` (R, R, 3) float with valid colours where ``seen`` (R, R); ``texels`` a `project.TexelMap`;
    ``vertex_colors`` (V, 3) / ``vertex_seen`` (V,) the projection of the atlas vertices themselves.
    ``hole_radius`` (metres, default 3% of the bounding-box diagonal): texels farther than this from any
    seen texel are large holes and take the harmonic fill, with a cross-fade from 0.5x to 1x the radius.
    See the module docstring.  Returns the filled (R, R, 3) float32 texture.
    """
    out = np.asarray(texture, dtype=np.float32).copy()
    flat = out.reshape(-1, 3)
    seen_in = seen.reshape(-1)[texels.index]
    need = ~seen_in
    if need.any():
        q = np.flatnonzero(need)
        if seen_in.any():
            src = np.flatnonzero(seen_in & _near_gaps(seen, texels))
            fill, dist = nearest_fill(texels.points[q], texels.normals[q], texels.points[src], texels.normals[src],
                                      flat[texels.index[src]], seed=seed)
        else:
            fill, dist = np.zeros((len(q), 3), np.float32), np.full(len(q), np.inf)
        if hole_radius is None:
            hole_radius = 0.03 * float(np.linalg.norm(np.ptp(atlas.vertices, axis=0)))
        alpha = np.clip((dist - 0.5 * hole_radius) / max(0.5 * hole_radius, 1e-12), 0.0, 1.0)
        big = alpha > 0
        if big.any():
            groups = merge_by_position(atlas.vertices)
            vcol = harmonic_fill(vertex_colors, vertex_seen, atlas.faces, groups)
            qb = q[big]
            f = texels.face.reshape(-1)[texels.index[qb]]
            harm = (texels.bary[qb][:, :, None] * vcol[atlas.faces[f]]).sum(axis=1)
            a = alpha[big][:, None]
            fill[big] = (1 - a) * np.nan_to_num(fill[big]) + a * harm
        flat[texels.index[q]] = fill
    return dilate_into_padding(out, texels.inside)
