"""Projection of a generated composite image into the UV texture (notebook 04, WordRobe §3.3).

For every texel: the face it lies in (UV rasterisation), its 3D point (barycentric interpolation), the views
of the composite that see it (depth test against the composite's exact position map, facing weight from the
normal), and a bilinear sample of the generated image in each.  Where several views see a point (near the
silhouette between front and back) the samples are blended with view-angle weights ``|n . v|^2``, so the
front/back boundary has no hard seam; views that only graze a point (down to ``GRAZING_COS``) still count
with their tiny weight, so the sides of a garment, tangential to both views, are painted by a soft blend
instead of being left to inpainting.  ``|n . v|`` with a depth test makes it independent of the mesh's
winding.  Everything is vectorised over texels.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import distance_transform_edt

from ..geometry.mesh import face_normals
from .inpaint import merge_by_position
from .raster import rasterize

MIN_COS = 0.08      # a view sees a point *well* when it faces the camera at least this much (about 85 degrees)
GRAZING_COS = 0.005  # below MIN_COS down to this, a view still contributes, with its small weight |n . v|^2
SLACK_PX = 1.5       # a point projecting just outside the silhouette may use the nearest garment pixel


@dataclass
class TexelMap:
    """The surface behind each texel of an (R, R) texture.

    ``face`` (R, R) int32 (-1 outside charts), ``inside`` (R, R) bool, ``index`` (N,) flat indices of the
    inside texels, ``bary`` (N, 3), ``points`` (N, 3) world coordinates, ``normals`` (N, 3) face normals.
    Row 0 of the texture is v = 1 (image convention of OBJ/glTF texture files).
    """

    resolution: int
    face: np.ndarray
    inside: np.ndarray
    index: np.ndarray
    bary: np.ndarray
    points: np.ndarray
    normals: np.ndarray


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Unit vertex normals, shared by vertices at the same position (UV seam copies), robust to winding.

    The normal axis is the principal eigenvector of the area-weighted sum of ``n n^T`` over the incident
    faces, so faces wound inconsistently (inward-facing patches) reinforce instead of cancelling; its sign
    follows the plain area-weighted normal sum where that is not zero.  Visibility only uses ``|n . v|``.
    """
    groups = merge_by_position(vertices)
    fn = np.cross(vertices[faces[:, 1]] - vertices[faces[:, 0]], vertices[faces[:, 2]] - vertices[faces[:, 0]])
    area = np.linalg.norm(fn, axis=1)
    unit = fn / np.maximum(area, 1e-20)[:, None]
    ng = int(groups.max()) + 1
    acc = np.zeros((ng, 3))
    cov = np.zeros((ng, 9))
    outer = (area[:, None, None] * unit[:, :, None] * unit[:, None, :]).reshape(-1, 9)
    for c in range(3):
        np.add.at(acc, groups[faces[:, c]], fn)
        np.add.at(cov, groups[faces[:, c]], outer)
    _, vecs = np.linalg.eigh(cov.reshape(-1, 3, 3))
    n = vecs[:, :, -1]
    n *= np.where(np.einsum("nc,nc->n", n, acc) < 0, -1.0, 1.0)[:, None]
    return n[groups]


def uv_to_pixel(uv: np.ndarray, resolution: int) -> np.ndarray:
    """UV (v up) to continuous texture pixel coordinates (x = column, y = row, row 0 at v = 1)."""
    return np.stack([uv[:, 0] * resolution, (1.0 - uv[:, 1]) * resolution], axis=1)


def texel_map(atlas, resolution: int) -> TexelMap:
    """Rasterise the atlas' UV triangles: which face and 3D point lies behind every texel."""
    r = int(resolution)
    xy = uv_to_pixel(atlas.uv, r)[atlas.faces]
    face, bary = rasterize(xy, (r, r))
    inside = face >= 0
    index = np.flatnonzero(inside)
    f = face.reshape(-1)[index]
    b = bary.reshape(-1, 3)[index]
    pts = np.einsum("nk,nkc->nc", b, atlas.vertices[atlas.faces[f]])
    nrm = face_normals(atlas.vertices, atlas.faces)[f]
    return TexelMap(r, face, inside, index, b, pts, nrm)


def sample_bilinear(image: np.ndarray, rows: np.ndarray, cols: np.ndarray, bounds=None) -> np.ndarray:
    """Bilinear samples of an (H, W, C) image at continuous (row, col) (pixel centres at integers).

    ``bounds = (r0, r1, c0, c1)`` clamps the 2x2 footprint to a sub-rectangle (one tile of a composite).
    """
    h, w = image.shape[:2]
    r0, r1, c0, c1 = bounds if bounds is not None else (0, h, 0, w)
    rows = np.clip(rows, r0, r1 - 1)
    cols = np.clip(cols, c0, c1 - 1)
    i0 = np.clip(np.floor(rows).astype(np.int64), r0, r1 - 1)
    j0 = np.clip(np.floor(cols).astype(np.int64), c0, c1 - 1)
    i1, j1 = np.minimum(i0 + 1, r1 - 1), np.minimum(j0 + 1, c1 - 1)
    # weights in the image's float type (float32 for colours): half the memory traffic of float64
    dt = image.dtype if np.issubdtype(image.dtype, np.floating) else np.float64
    fr, fc = (rows - i0).astype(dt)[:, None], (cols - j0).astype(dt)[:, None]
    top = image[i0, j0] + fc * (image[i0, j1] - image[i0, j0])
    bottom = image[i1, j0] + fc * (image[i1, j1] - image[i1, j0])
    return top + fr * (bottom - top)


def _nearest_garment_pixel(composite):
    """Per pixel of the composite: (row, col) of the nearest pixel of the same tile that sees the garment,
    and the distance to it in pixels (0 on the garment)."""
    h, w = composite.size
    ii = np.zeros((h, w), np.int64)
    jj = np.zeros((h, w), np.int64)
    dist = np.full((h, w), np.inf, np.float32)
    for k, tile in enumerate(composite.tiles):
        r0, c0 = tile.origin
        th, tw = tile.shape
        sl = (slice(r0, r0 + th), slice(c0, c0 + tw))
        m = composite.view[sl] == k
        if not m.any():
            continue
        d, (ti, tj) = distance_transform_edt(~m, return_indices=True)
        ii[sl], jj[sl], dist[sl] = ti + r0, tj + c0, d
    return ii, jj, dist


def project(composite, image, points, normals, depth_tol_px: float = 1.0, min_cos: float = GRAZING_COS):
    """Per-view colours, visibility weights of surface points in a generated composite image.

    Returns ``colors`` (N, T, 3) float32 in [0, 255] and ``weights`` (N, T) (``|n . v|^2`` where tile T sees
    the point, else 0) for the T tiles of the composite.  A tile sees a point when the point passes the
    depth test against the tile's position map (tolerance growing with the grazing angle) and faces the
    camera by at least ``min_cos`` (|n . v|: independent of the mesh's winding).  Grazing views count with
    their small weight, so where front and back both graze the silhouette their samples blend softly
    instead of leaving a band for the inpainting; a point projecting up to `SLACK_PX` outside the
    silhouette is tested against the nearest garment pixel.
    """
    near_i, near_j, near_d = _nearest_garment_pixel(composite)
    # background pixels take their nearest garment pixel's colour, so bilinear samples never read background
    img = np.asarray(image, dtype=np.float32)[near_i, near_j]
    n, t_count = len(points), len(composite.tiles)
    colors = np.zeros((n, t_count, 3), np.float32)
    weights = np.zeros((n, t_count), np.float32)
    for k, (row, col, vis, cos) in enumerate(_tile_visibility(composite, points, normals, depth_tol_px, min_cos,
                                                              (near_i, near_j, near_d))):
        tile = composite.tiles[k]
        r0, c0 = tile.origin
        th, tw = tile.shape
        weights[:, k] = np.where(vis, cos**2, 0.0)
        if vis.any():
            colors[vis, k] = sample_bilinear(img, row[vis], col[vis], (r0, r0 + th, c0, c0 + tw))
    return colors, weights


def visibility(composite, points, normals, depth_tol_px: float = 1.0, min_cos: float = GRAZING_COS) -> np.ndarray:
    """``|n . v|`` (N, T) where tile T of the composite sees the point (see `project`), else 0."""
    out = np.zeros((len(points), len(composite.tiles)), np.float32)
    for k, (_, _, vis, cos) in enumerate(_tile_visibility(composite, points, normals, depth_tol_px, min_cos)):
        out[:, k] = np.where(vis, cos, 0.0)
    return out


def _tile_visibility(composite, points, normals, depth_tol_px, min_cos, nearest=None):
    """Per tile: (row, col, visible, |cos|) of the points; the depth test of `project`."""
    pts = np.asarray(points, dtype=np.float64)
    nrm = np.asarray(normals, dtype=np.float64)
    near_i, near_j, near_d = _nearest_garment_pixel(composite) if nearest is None else nearest
    h, w = composite.size
    # one gather per point: the flat index of the nearest garment pixel, -1 beyond the slack
    near = np.where(near_d <= SLACK_PX, near_i * w + near_j, -1).reshape(-1)
    pos = composite.positions.reshape(-1, 3)
    for k, tile in enumerate(composite.tiles):
        toward = np.array(tile.toward)
        row, col, t = tile.world_to_pixel(pts)
        r0, c0 = tile.origin
        th, tw = tile.shape
        ii = np.rint(row).astype(np.int64)
        jj = np.rint(col).astype(np.int64)
        inb = (ii >= r0) & (ii < r0 + th) & (jj >= c0) & (jj < c0 + tw)
        pix = near[np.clip(ii, r0, r0 + th - 1) * w + np.clip(jj, c0, c0 + tw - 1)]
        covered = inb & (pix >= 0)
        t_map = pos @ toward.astype(np.float32)          # height of the visible surface at every pixel
        t_vis = t_map[np.maximum(pix, 0)]
        cos = np.abs(nrm @ toward)
        tan = np.sqrt(np.maximum(1 - cos**2, 0)) / np.maximum(cos, 0.1)
        tol = tile.pixel_size * (depth_tol_px + 1.5 * np.minimum(tan, 6.0))
        vis = covered & (t >= t_vis - tol) & (cos >= min_cos)
        yield row, col, vis, cos


def blend(colors: np.ndarray, weights: np.ndarray):
    """View-angle weighted blend: ``(color (N, 3), seen (N,) bool, best_view (N,) int, -1 unseen)``.

    ``seen`` means some view contributes (grazing views included); ``weights.max(1) >= MIN_COS**2`` tells
    which points a view saw well."""
    wsum = weights.sum(axis=1)
    seen = wsum > 0
    col = (colors * weights[..., None]).sum(axis=1) / np.maximum(wsum, 1e-12)[:, None]
    best = np.where(seen, weights.argmax(axis=1), -1)
    return col.astype(np.float32), seen, best.astype(np.int8)
