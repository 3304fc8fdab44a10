"""A vectorised barycentric triangle rasteriser in numpy (notebook 04).

Used twice by the texturing pipeline: in image space to render exact orthographic position/normal/face-id
maps of the composite (no GPU, no anti-aliasing that would blend face ids), and in UV space to find, for every
texel, the face it lies in and its barycentric coordinates.

Pixel ``(row i, col j)`` has its centre at ``(x, y) = (j + 0.5, i + 0.5)`` in the continuous pixel coordinates
the triangles are given in.  A pixel belongs to a triangle when all three barycentrics are >= ``-eps``
(shared edges are claimed by both neighbours; the z-test or the lowest face index decides).
"""
from __future__ import annotations

import numpy as np

_CHUNK = 4_000_000  # candidate (face, pixel) pairs processed at once: bounds memory to ~ a few hundred MB


def _candidates(xy: np.ndarray, shape: tuple[int, int]):
    """Per-face pixel bounding boxes clipped to the image: (j0, i0, nx, ny)."""
    h, w = shape
    mn, mx = xy.min(axis=1), xy.max(axis=1)
    j0 = np.clip(np.ceil(mn[:, 0] - 0.5), 0, w).astype(np.int64)
    j1 = np.clip(np.floor(mx[:, 0] - 0.5), -1, w - 1).astype(np.int64)
    i0 = np.clip(np.ceil(mn[:, 1] - 0.5), 0, h).astype(np.int64)
    i1 = np.clip(np.floor(mx[:, 1] - 0.5), -1, h - 1).astype(np.int64)
    nx = np.maximum(j1 - j0 + 1, 0)
    ny = np.maximum(i1 - i0 + 1, 0)
    return j0, i0, nx, ny


def _affine(xy: np.ndarray):
    """Coefficients so that barycentrics (l1, l2) = A @ (x, y, 1); degenerate faces flagged."""
    a, b, c = xy[:, 0], xy[:, 1], xy[:, 2]
    e1, e2 = b - a, c - a
    den = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    ok = np.abs(den) > 1e-12
    inv = np.where(ok, 1.0 / np.where(ok, den, 1.0), 0.0)
    # l1 = ((p - a) x e2) / den, l2 = (e1 x (p - a)) / den
    l1 = np.stack([e2[:, 1] * inv, -e2[:, 0] * inv, (-a[:, 0] * e2[:, 1] + a[:, 1] * e2[:, 0]) * inv], axis=1)
    l2 = np.stack([-e1[:, 1] * inv, e1[:, 0] * inv, (a[:, 0] * e1[:, 1] - a[:, 1] * e1[:, 0]) * inv], axis=1)
    return l1, l2, ok


def _iter_chunks(xy, shape, eps):
    """Yield (face, pixel_id, barycentrics) of every inside candidate, chunk by chunk."""
    h, w = shape
    j0, i0, nx, ny = _candidates(xy, shape)
    l1c, l2c, ok = _affine(xy)
    coef = np.concatenate([l1c, l2c], axis=1)              # (F, 6): one gather per chunk instead of six
    box = np.stack([j0, i0, np.maximum(nx, 1)], axis=1)     # (F, 3)
    n = nx * ny
    faces = np.nonzero((n > 0) & ok)[0]
    if len(faces) == 0:
        return
    csum = np.cumsum(n[faces])
    start = 0
    while start < len(faces):
        base = csum[start - 1] if start else 0
        stop = int(np.searchsorted(csum, base + _CHUNK, side="right"))
        stop = max(stop, start + 1)
        fs = faces[start:stop]
        counts = n[fs]
        f = np.repeat(fs, counts)
        offs = np.repeat(np.cumsum(counts) - counts, counts)
        k = np.arange(len(f), dtype=np.int64) - offs
        bx = box[f]
        di, dj = np.divmod(k, bx[:, 2])
        jj = bx[:, 0] + dj
        ii = bx[:, 1] + di
        px, py = jj + 0.5, ii + 0.5
        c = coef[f]
        b1 = c[:, 0] * px + c[:, 1] * py + c[:, 2]
        b2 = c[:, 3] * px + c[:, 4] * py + c[:, 5]
        b0 = 1.0 - b1 - b2
        inside = (b0 >= -eps) & (b1 >= -eps) & (b2 >= -eps)
        bary = np.stack([b0[inside], b1[inside], b2[inside]], axis=1)
        yield f[inside], ii[inside] * w + jj[inside], bary
        start = stop


def rasterize(xy, shape, z=None, eps: float = 1e-7):
    """Rasterise triangles given in continuous pixel coordinates.

    ``xy`` (F, 3, 2) float: x = column, y = row (pixel centres at +0.5).  ``z`` (F, 3) optional depth; the
    smallest interpolated z wins per pixel (without it the lowest face index wins).  Returns
    ``face`` (H, W) int32 (-1 where empty) and ``bary`` (H, W, 3) float64 barycentrics of that face.
    """
    xy = np.asarray(xy, dtype=np.float64)
    h, w = int(shape[0]), int(shape[1])
    best_key = np.full(h * w, np.inf)
    face = np.full(h * w, -1, dtype=np.int64)
    bary = np.zeros((h * w, 3))
    zz = None if z is None else np.asarray(z, dtype=np.float64)
    if zz is not None:
        zlo, zhi = float(zz.min()), float(zz.max())
        zscale = (2**30 - 1) / max(zhi - zlo, 1e-30)
    if zz is None:
        # lowest face index wins; faces come in increasing order, so an unsorted minimum per pixel suffices
        first = np.full(h * w, np.iinfo(np.int64).max, dtype=np.int64)
        for f, pid, b in _iter_chunks(xy, (h, w), eps):
            np.minimum.at(first, pid, f)
            win = first[pid] == f
            bary[pid[win]] = b[win]
        face = np.where(first == np.iinfo(np.int64).max, -1, first)
        return face.reshape(h, w).astype(np.int32), bary.reshape(h, w, 3)
    for f, pid, b in _iter_chunks(xy, (h, w), eps):
        key = np.einsum("ij,ij->i", b, zz[f])
        qkey = np.clip((key - zlo) * zscale, 0, 2**30 - 1).astype(np.int64)
        # one int64 sort by (pixel, quantised key) instead of a lexsort; stable, so ties keep face order
        order = np.argsort((pid.astype(np.int64) << 31) | qkey, kind="stable")
        pid_s = pid[order]
        first = np.ones(len(order), dtype=bool)
        first[1:] = pid_s[1:] != pid_s[:-1]
        sel = order[first]
        p, kk = pid[sel], key[sel]
        better = kk < best_key[p]
        p, sel = p[better], sel[better]
        best_key[p] = key[sel]
        face[p] = f[sel]
        bary[p] = b[sel]
    return face.reshape(h, w).astype(np.int32), bary.reshape(h, w, 3)


def coverage_count(xy, shape, eps: float = -1e-6) -> np.ndarray:
    """How many triangles cover each pixel centre (strictly inside by default), (H, W) int32.

    A sound UV layout covers every texel at most once; counts > 1 reveal overlapping charts.
    """
    xy = np.asarray(xy, dtype=np.float64)
    h, w = int(shape[0]), int(shape[1])
    count = np.zeros(h * w, dtype=np.int64)
    for _, pid, _ in _iter_chunks(xy, (h, w), eps):
        count += np.bincount(pid, minlength=h * w)
    return count.reshape(h, w).astype(np.int32)
