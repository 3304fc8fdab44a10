"""Flattening garment panels into the plane: least-squares conformal maps and distortion figures (notebook 04).

A garment's UV layout should look like its sewing pattern: a few large panels, cut where a tailor cuts (the side
seams), each laid flat with little stretch.  `panel_labels` cuts a garment into a front and a back panel at its
silhouette seen along the view axis (where the composite's front and back views meet, so each panel is painted by
one view), and `lscm` flattens each panel with the least-squares conformal map of Lévy et al. (SIGGRAPH 2002):
the map whose Jacobian is closest to a similarity on every triangle, found by one sparse least-squares solve with
two vertices pinned.  Half-cylinders and cones, which is most of a garment, are developable, so their conformal
map is close to an isometry.  `distortion` measures what a user would see: how uniform the texel density is and
how stretched the triangles are.
"""
from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix, csr_matrix
from scipy.sparse.csgraph import connected_components
from scipy.sparse.linalg import factorized, spsolve


def _local_frames(v: np.ndarray, f: np.ndarray):
    """Each triangle in its own 2D frame: vertex 0 at the origin, vertex 1 on +x; returns (x (F,3), y (F,3), area)."""
    p0, p1, p2 = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    e1, e2 = p1 - p0, p2 - p0
    l1 = np.maximum(np.linalg.norm(e1, axis=1), 1e-20)
    ex = e1 / l1[:, None]
    n = np.cross(e1, e2)
    area2 = np.linalg.norm(n, axis=1)
    ey = np.cross(n / np.maximum(area2, 1e-30)[:, None], ex)
    x = np.stack([np.zeros(len(f)), l1, (e2 * ex).sum(1)], axis=1)
    y = np.stack([np.zeros(len(f)), np.zeros(len(f)), (e2 * ey).sum(1)], axis=1)
    return x, y, 0.5 * area2


def lscm(vertices: np.ndarray, faces: np.ndarray, pins: tuple[int, int] | None = None) -> np.ndarray:
    """Least-squares conformal map (Lévy et al. 2002) of one connected triangle patch.

    Args:
        vertices: (V, 3) positions; faces: (F, 3) indices of a connected patch (every vertex used).
        pins: two vertex indices held at (0, 0) and (d, 0), d their 3D distance; default the two vertices farthest
            apart along the patch's principal axis, so the result has roughly the patch's own scale.
    Returns:
        (V, 2) UVs with the orientation of the faces kept (counter-clockwise faces stay counter-clockwise).
    """
    v = np.asarray(vertices, np.float64)
    f = np.asarray(faces, np.int64)
    nv, nf = len(v), len(f)
    if pins is None:
        c = v - v.mean(0)
        axis = np.linalg.svd(c, full_matrices=False)[2][0]
        s = c @ axis
        pins = (int(np.argmin(s)), int(np.argmax(s)))
    if pins[0] == pins[1]:
        raise ValueError("lscm needs two distinct pinned vertices")
    x, y, area = _local_frames(v, f)
    w = 1.0 / np.sqrt(np.maximum(2.0 * area, 1e-30))
    # W_j = w_{j+2} - w_{j+1} in complex local coordinates (the rotated edge opposite vertex j)
    a = (np.roll(x, -2, axis=1) - np.roll(x, -1, axis=1)) * w[:, None]    # real part
    b = (np.roll(y, -2, axis=1) - np.roll(y, -1, axis=1)) * w[:, None]    # imaginary part
    rows = np.repeat(np.arange(nf), 3)
    cols = f.reshape(-1)
    # (a + ib)(u + iv) = (a u - b v) + i (b u + a v): two real rows per triangle over unknowns [u; v]
    r = np.concatenate([rows, rows, rows + nf, rows + nf])
    c = np.concatenate([cols, cols + nv, cols, cols + nv])
    d = np.concatenate([a.reshape(-1), -b.reshape(-1), b.reshape(-1), a.reshape(-1)])
    A = csr_matrix(coo_matrix((d, (r, c)), shape=(2 * nf, 2 * nv)))
    p0, p1 = pins
    dist = float(np.linalg.norm(v[p1] - v[p0]))
    fixed = np.array([p0, p1, p0 + nv, p1 + nv])
    fixed_val = np.array([0.0, dist, 0.0, 0.0])
    free = np.ones(2 * nv, bool)
    free[fixed] = False
    Af, Ap = A[:, free], A[:, fixed]
    rhs = -(Ap @ fixed_val)
    sol = spsolve((Af.T @ Af).tocsc(), Af.T @ rhs)
    out = np.empty(2 * nv)
    out[free] = sol
    out[fixed] = fixed_val
    uv = np.stack([out[:nv], out[nv:]], axis=1)
    return uv


def _gradient_operator(x: np.ndarray, y: np.ndarray, area: np.ndarray, faces: np.ndarray, nv: int):
    """Sparse (2F, V) operator giving each triangle's (d/dx, d/dy) of a per-vertex function in its local frame."""
    nf = len(faces)
    # grad phi_i = rot90(p_k - p_j) / (2A) for (i, j, k) cyclic; rot90(a, b) = (-b, a)
    ex = np.roll(x, -2, axis=1) - np.roll(x, -1, axis=1)
    ey = np.roll(y, -2, axis=1) - np.roll(y, -1, axis=1)
    inv = 1.0 / np.maximum(2.0 * area, 1e-30)
    gx, gy = -ey * inv[:, None], ex * inv[:, None]
    rows = np.concatenate([np.repeat(np.arange(nf), 3), np.repeat(np.arange(nf), 3) + nf])
    cols = np.concatenate([faces.reshape(-1), faces.reshape(-1)])
    return csr_matrix(coo_matrix((np.concatenate([gx.reshape(-1), gy.reshape(-1)]), (rows, cols)),
                                 shape=(2 * nf, nv)))


def arap(vertices: np.ndarray, faces: np.ndarray, uv: np.ndarray, iterations: int = 10) -> np.ndarray:
    """As-rigid-as-possible relaxation of a UV layout (the local/global method of Liu et al., SGP 2008).

    Starting from ``uv`` (e.g. `lscm`'s), alternately fits each triangle's closest rotation to its Jacobian (local
    step) and solves one sparse least-squares system for the UVs that best follow those rotations (global step,
    factorised once).  Conformal maps keep angles but let the area scale drift across a panel (sleeves and hems
    far from the middle shrink or grow); this brings the texel density back towards uniform.  Returns (V, 2).
    """
    v = np.asarray(vertices, np.float64)
    f = np.asarray(faces, np.int64)
    nv = len(v)
    x, y, area = _local_frames(v, f)
    keep = area > 1e-14
    D = _gradient_operator(x, y, np.where(keep, area, 1.0), f, nv)
    w = np.concatenate([area * keep, area * keep])
    M = (D.T @ D.multiply(w[:, None])).tocsc()
    # pin vertex 0 (translation); rotation and scale are set by the targets
    free = np.arange(1, nv)
    solve = factorized(M[free][:, free].tocsc())
    out = np.asarray(uv, np.float64).copy()
    nf = len(f)
    for _ in range(int(iterations)):
        g = D @ out                                            # (2F, 2): rows x then y, columns u, v
        J = np.stack([g[:nf].T, g[nf:].T], axis=2).transpose(1, 0, 2)   # (F, 2 [u,v], 2 [x,y])
        # the closest rotation to a 2x2 matrix in closed form (its polar decomposition's rotation)
        ang = np.arctan2(J[:, 1, 0] - J[:, 0, 1], J[:, 0, 0] + J[:, 1, 1])
        c, s_ = np.cos(ang), np.sin(ang)
        R = np.stack([np.stack([c, -s_], 1), np.stack([s_, c], 1)], 1)
        target = np.concatenate([R[:, :, 0], R[:, :, 1]])      # (2F, 2): d/dx and d/dy of (u, v)
        rhs = D.T @ (target * w[:, None])
        rhs = rhs - M[:, [0]] @ out[[0]]
        new = out.copy()
        for k in range(2):
            new[free, k] = solve(np.asarray(rhs[free, k]).ravel())
        out = new
    return out


def signed_uv_areas(uv: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Signed area of each UV triangle (positive: counter-clockwise)."""
    t = uv[faces]
    e1, e2 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
    return 0.5 * (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])


def distortion(vertices: np.ndarray, faces: np.ndarray, uv: np.ndarray, chart: np.ndarray | None = None) -> dict:
    """How a UV layout distorts the surface, weighted by 3D area.

    Returns ``density_p10``/``density_p90`` (texel density relative to the layout's mean: 1.0 everywhere for a
    uniform one; "within 20 %" means both inside 0.8..1.2), ``stretch_p95`` (ratio of the Jacobian's singular
    values: 1 for a similarity; 2 means one direction twice as stretched as the other), and ``flipped`` (share
    of the area on triangles whose UV orientation is reversed or degenerate; with ``chart`` (F,), reversed
    against the majority of their chart, since a packer may mirror a whole chart, which is harmless).
    """
    v = np.asarray(vertices, np.float64)
    f = np.asarray(faces, np.int64)
    x, y, area = _local_frames(v, f)
    t = np.asarray(uv, np.float64)[f]
    keep = area > 1e-14
    # Jacobian J maps local (x, y) to (u, v): columns from the two edges
    dx1, dx2 = x[:, 1], x[:, 2]
    dy2 = y[:, 2]
    du1, du2 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        jx = du1 / dx1[:, None]                                   # d(uv)/dx
        jy = (du2 - jx * dx2[:, None]) / dy2[:, None]             # d(uv)/dy
    J = np.stack([jx, jy], axis=2)[keep]
    w = area[keep] / area[keep].sum()
    # singular values of 2x2 matrices in closed form: s1 +- s2 = |conformal| +- |anticonformal part|
    a, b, c, d = J[:, 0, 0], J[:, 0, 1], J[:, 1, 0], J[:, 1, 1]
    q = 0.5 * np.hypot(a + d, c - b)
    r = 0.5 * np.hypot(a - d, c + b)
    s = np.stack([q + r, np.abs(q - r)], axis=1)
    det = a * d - b * c
    dens = np.abs(det)
    dens = dens / max(float((dens * w).sum()), 1e-30)

    def wq(vals, q):
        o = np.argsort(vals)
        cw = np.cumsum(w[o])
        return float(vals[o][min(np.searchsorted(cw, q), len(o) - 1)])

    stretch = s[:, 0] / np.maximum(s[:, 1], 1e-12)
    sign = np.sign(det)
    if chart is not None:
        ch = np.asarray(chart, np.int64)[keep]
        major = np.sign(np.bincount(ch, w * sign, int(ch.max()) + 1 if len(ch) else 0))
        sign = sign * np.where(major[ch] == 0, 1.0, major[ch])
    return {"density_p10": round(wq(dens, 0.10), 4), "density_p90": round(wq(dens, 0.90), 4),
            "stretch_p95": round(wq(stretch, 0.95), 4), "flipped": round(float(w[sign <= 0].sum()), 5)}


def face_adjacency(f: np.ndarray) -> np.ndarray:
    """(E, 2) pairs of faces sharing an edge (interior edges of a manifold mesh)."""
    e = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    fid = np.tile(np.arange(len(f)), 3)
    key = e[:, 0] * (int(f.max()) + 1) + e[:, 1]
    o = np.argsort(key, kind="stable")
    key, fid = key[o], fid[o]
    same = np.nonzero(key[1:] == key[:-1])[0]
    return np.stack([fid[same], fid[same + 1]], axis=1)


def panel_labels(vertices: np.ndarray, faces: np.ndarray, axis: int = 2, smooth_iters: int = 8,
                 min_share: float = 0.01) -> tuple[np.ndarray, int]:
    """Cut a garment into panels at its silhouette along ``axis`` (2 = Z: front and back, as the composite sees it).

    Faces are labelled front or back by the sign of their normal's ``axis`` component, the labels are smoothed by
    neighbour votes (faces nearly edge-on to the view follow their neighbours, so the cut runs along the side seam
    instead of zig-zagging), and connected patches smaller than ``min_share`` of the area are merged into the
    panel around them.  Returns ``(chart id per face, number of charts)``; each chart is one connected panel.
    """
    v = np.asarray(vertices, np.float64)
    f = np.asarray(faces, np.int64)
    nf = len(f)
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    area = 0.5 * np.linalg.norm(fn, axis=1)
    nz = fn[:, axis] / np.maximum(2 * area, 1e-30)
    label = (nz < 0).astype(np.int64)
    adj = face_adjacency(f)
    confident = np.abs(nz) > 0.5
    for _ in range(smooth_iters):
        votes = np.zeros((nf, 2))
        np.add.at(votes, (adj[:, 0], label[adj[:, 1]]), 1.0)
        np.add.at(votes, (adj[:, 1], label[adj[:, 0]]), 1.0)
        new = votes.argmax(axis=1)
        tie = votes[:, 0] == votes[:, 1]
        label = np.where(confident | tie, label, new)
    total = area.sum()
    for _ in range(8):
        same = adj[label[adj[:, 0]] == label[adj[:, 1]]]
        g = coo_matrix((np.ones(len(same)), (same[:, 0], same[:, 1])), shape=(nf, nf))
        n, comp = connected_components(g, directed=False)
        share = np.bincount(comp, area, n) / max(total, 1e-30)
        small = share[comp] < min_share
        if not small.any():
            return comp.astype(np.int32), int(n)
        # each small patch takes the label of its neighbours across its border (majority by shared edges)
        border = adj[(comp[adj[:, 0]] != comp[adj[:, 1]])]
        flip = np.zeros(n)
        for a, b in ((border[:, 0], border[:, 1]), (border[:, 1], border[:, 0])):
            m = small[a]
            np.add.at(flip, comp[a[m]], np.where(label[b[m]] != label[a[m]], 1.0, -1.0))
        change = small & (flip[comp] > 0)
        if not change.any():
            return comp.astype(np.int32), int(n)
        label = np.where(change, 1 - label, label)
    return comp.astype(np.int32), int(n)
