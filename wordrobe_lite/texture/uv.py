"""UV atlases: reuse a mesh's own UVs when they are sound, otherwise unwrap with xatlas (notebook 04).

"Sound" means: one UV per vertex, all finite and inside [0, 1], few degenerate UV triangles, and no overlaps
(the summed UV triangle area is at most the unit square, and a rasterised coverage count finds almost no
texel claimed by two triangles).  Mirrored sleeves that share UV space, typical of game assets, fail the
overlap check and get a fresh atlas: a view-composited texture must give every surface point its own texel.

Meshes straight out of marching cubes fragment into hundreds of charts when unwrapped raw, so before xatlas
the mesh is cleaned (vertices merged, degenerate and duplicate faces dropped) and xatlas is asked for larger
charts (a higher ``max_cost`` and more iterations).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh
import xatlas
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from ..geometry.mesh import clean
from ..geometry.topology import face_components
from .flatten import arap, lscm, panel_labels, signed_uv_areas
from .raster import coverage_count


@dataclass
class Atlas:
    """A mesh ready for texturing: its vertices/faces (possibly split along UV seams) and UVs.

    ``uv`` (V, 2) in [0, 1] with v up (OBJ convention), ``chart`` (F,) chart id per face, ``n_charts``,
    ``reused`` True when the input UVs were kept, ``reason`` why they were (not), ``source_vertex`` (V,)
    index of each vertex in the input mesh (or the cleaned mesh when rebuilt).
    """

    vertices: np.ndarray
    faces: np.ndarray
    uv: np.ndarray
    chart: np.ndarray
    n_charts: int
    reused: bool
    reason: str
    source_vertex: np.ndarray

    def mesh(self, visual=None):
        """The atlas as a ``trimesh.Trimesh`` (not processed, so the UV seams are kept)."""
        return trimesh.Trimesh(self.vertices, self.faces, visual=visual, process=False)


def uv_triangle_areas(uv: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Signed area of each UV triangle."""
    t = uv[faces]
    e1, e2 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
    return 0.5 * (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])


def check_uvs(uv, faces, n_vertices: int, resolution: int = 512, vertices=None) -> tuple[bool, str, dict]:
    """Are these UVs usable as a texture atlas?  Returns ``(ok, reason, stats)``; see the module docstring.

    With ``vertices`` a UV triangle counts as degenerate when its UV area is < 1e-3 of what its 3D area
    predicts (so tiny but well-mapped faces pass); without, when its UV area is < 1e-12.
    """
    stats: dict = {}
    if uv is None:
        return False, "the mesh has no UVs", stats
    uv = np.asarray(uv, dtype=np.float64)
    if uv.ndim != 2 or uv.shape != (n_vertices, 2):
        return False, f"UV array has shape {uv.shape}, expected ({n_vertices}, 2)", stats
    if not np.isfinite(uv).all():
        return False, "UVs contain NaN/inf", stats
    tol = 1e-4
    if uv.min() < -tol or uv.max() > 1 + tol:
        return False, f"UVs leave [0, 1] (range {uv.min():.3f} .. {uv.max():.3f}; tiled UVs)", stats
    area = np.abs(uv_triangle_areas(uv, faces))
    if vertices is not None:
        p = np.asarray(vertices, dtype=np.float64)[faces]
        a3 = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
        scale = area.sum() / max(a3.sum(), 1e-30)
        degenerate = float(np.mean((a3 > 1e-14) & (area < 1e-3 * scale * a3)))
    else:
        degenerate = float(np.mean(area < 1e-12))
    total = float(area.sum())
    stats.update(uv_area=total, degenerate_fraction=degenerate)
    if degenerate > 0.01:
        return False, f"{degenerate:.1%} of UV triangles are degenerate", stats
    if total > 1.0 + 1e-3:
        return False, f"UV triangles cover {total:.2f} > 1 unit square: charts overlap", stats
    xy = np.stack([uv[:, 0] * resolution, (1 - uv[:, 1]) * resolution], axis=1)[faces]
    count = coverage_count(xy, (resolution, resolution))
    covered = int((count >= 1).sum())
    overlap = float((count > 1).sum() / max(covered, 1))
    stats.update(overlap_fraction=overlap, covered_fraction=covered / resolution**2)
    if covered == 0:
        return False, "UV triangles cover no texel", stats
    if overlap > 0.01:
        return False, f"{overlap:.1%} of covered texels are claimed by several UV triangles (overlap)", stats
    return True, "mesh UVs are inside [0, 1], non-degenerate and do not overlap", stats


def _charts_from_faces(faces: np.ndarray, n_vertices: int) -> np.ndarray:
    """Connected components of faces sharing a (UV-split) vertex."""
    return face_components(faces, "vertex", n_vertices).astype(np.int32)


def clean_mesh(mesh):
    """Merge duplicate vertices, drop degenerate/duplicate faces and unused vertices (a copy, no UVs)."""
    return clean(mesh, height=1e-10)


def mesh_uvs(mesh):
    """The mesh's own per-vertex UVs or None."""
    uv = getattr(getattr(mesh, "visual", None), "uv", None)
    return None if uv is None else np.asarray(uv, dtype=np.float64)


#: Rounds of as-rigid-as-possible relaxation after the conformal map of each garment panel (`panel_atlas`).
ARAP_ITERATIONS = 8
#: UV unwraps of `make_atlas`: "auto" = garment panels, then projection charts, then xatlas.
UNWRAPS = ("auto", "panels", "projection", "xatlas")

_AXES = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], dtype=np.float64)


def _axis_basis(d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(b1, b2) spanning the plane orthogonal to d with b1 x b2 = d (projection keeps orientation)."""
    helper = np.array([0.0, 1.0, 0.0]) if abs(d[1]) < 0.9 else np.array([0.0, 0.0, 1.0])
    b1 = np.cross(helper, d)
    b1 /= np.linalg.norm(b1)
    return b1, np.cross(d, b1)


def _shelf_pack(sizes: np.ndarray, pad: float, width: float):
    """Place rectangles (w, h) on shelves of a strip of `width`; returns offsets (n, 2) and the height used."""
    order = np.argsort(-sizes[:, 1], kind="stable")
    offsets = np.zeros_like(sizes)
    x = y = shelf = 0.0
    for i in order:
        w, h = sizes[i]
        if x > 0 and x + w + pad > width:
            y += shelf + pad
            x, shelf = 0.0, 0.0
        offsets[i] = (x + pad, y + pad)
        x += w + pad
        shelf = max(shelf, h)
    return offsets, y + shelf + 2 * pad


def _rotate_to_principal_axes(uv: np.ndarray, vchart: np.ndarray, n_charts: int) -> np.ndarray:
    """Rotate each chart (vertices labelled by ``vchart``) to its principal axes (a rotation keeps orientation)."""
    cnt = np.bincount(vchart, minlength=n_charts).astype(np.float64)
    mean = np.stack([np.bincount(vchart, uv[:, k], n_charts) for k in range(2)], axis=1) / cnt[:, None]
    d = uv - mean[vchart]
    cxx = np.bincount(vchart, d[:, 0] ** 2, n_charts)
    cyy = np.bincount(vchart, d[:, 1] ** 2, n_charts)
    cxy = np.bincount(vchart, d[:, 0] * d[:, 1], n_charts)
    ang = 0.5 * np.arctan2(2 * cxy, cxx - cyy)
    c, s_ = np.cos(ang)[vchart], np.sin(ang)[vchart]
    return np.stack([c * d[:, 0] + s_ * d[:, 1], -s_ * d[:, 0] + c * d[:, 1]], axis=1)


def _shelf_pack_charts(uv: np.ndarray, vchart: np.ndarray, n_charts: int, resolution: int,
                       padding: int) -> np.ndarray:
    """Shelf-pack the charts at one common texel density into the unit square, ``padding`` texels apart."""
    lo = np.full((n_charts, 2), np.inf)
    hi = np.full((n_charts, 2), -np.inf)
    np.minimum.at(lo, vchart, uv)
    np.maximum.at(hi, vchart, uv)
    sizes = hi - lo
    uv = uv - lo[vchart]
    # find the strip width giving the smallest square; padding is in texels of the final square
    side = np.sqrt((sizes[:, 0] * sizes[:, 1]).sum()) * 1.3
    best = None
    for _ in range(2):
        pad = padding * side / resolution
        base = np.sqrt(((sizes[:, 0] + pad) * (sizes[:, 1] + pad)).sum())
        for k in np.linspace(0.8, 1.6, 9):
            width = max(base * k, sizes[:, 0].max() + 2 * pad)
            offs, height = _shelf_pack(sizes, pad, width)
            sq = max(width, height)
            if best is None or sq < best[0]:
                best = (sq, offs)
        side = best[0]
        best = None if _ == 0 else best
    side, offs = best
    return (uv + offs[vchart]) / side


def projection_atlas(mesh, resolution: int = 1024, padding: int = 4, smooth_iters: int = 4,
                     pack: str = "shelf") -> Atlas:
    """A fast atlas for garments: charts of faces facing one of the six axis directions, projected flat.

    Faces are labelled by the axis (+-X, +-Y, +-Z) their normal is closest to, the labels are smoothed by a
    few rounds of neighbour voting (so marching-cubes noise does not splinter charts), every connected
    patch of one label becomes a chart, projected orthographically onto its axis plane (orientation kept:
    no flips), rotated to its principal axes and shelf-packed at one common texel density.  Vectorised
    except the packing loop over charts; an order of magnitude faster than xatlas on garment meshes,
    at the price of more charts and some stretch (at most 1.7x) on faces at 45 degrees to the axes.

    ``pack="xatlas"`` repacks those charts with xatlas' raster packer (`xatlas_pack`: charts nest into each
    other's empty corners; about 0.05 s for 6k faces), which fills 10-60% more of the square than the shelves
    on generated garments (T-shaped charts of tees leave large empty bounding boxes), but mirrors some charts
    (harmless for a colour texture, which is looked up per texel from its 3D point).
    """
    if pack not in ("shelf", "xatlas"):
        raise ValueError(f"unknown pack {pack!r}; use shelf or xatlas")
    m = clean_mesh(mesh)
    v, f = np.asarray(m.vertices), np.asarray(m.faces, dtype=np.int64)
    nf, nv = len(f), len(v)
    if nf == 0:
        raise ValueError("every face of the mesh is degenerate; nothing to unwrap")
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    fn /= np.maximum(np.linalg.norm(fn, axis=1, keepdims=True), 1e-20)
    dots = fn @ _AXES.T
    label = dots.argmax(axis=1)
    adj = np.asarray(m.face_adjacency, dtype=np.int64).reshape(-1, 2)
    rows = np.arange(nf)
    for _ in range(smooth_iters):
        votes = np.zeros((nf, 6))
        np.add.at(votes, (adj[:, 0], label[adj[:, 1]]), 1.0)
        np.add.at(votes, (adj[:, 1], label[adj[:, 0]]), 1.0)
        votes[rows, label] += 0.5
        cand = votes.argmax(axis=1)
        label = np.where(dots[rows, cand] > 0.3, cand, label)
    same = adj[label[adj[:, 0]] == label[adj[:, 1]]]
    graph = coo_matrix((np.ones(len(same)), (same[:, 0], same[:, 1])), shape=(nf, nf))
    n_charts, chart = connected_components(graph, directed=False)
    # one vertex per (chart, mesh vertex)
    keys = chart[:, None].astype(np.int64) * nv + f
    uniq, inv = np.unique(keys.reshape(-1), return_inverse=True)
    faces = inv.reshape(-1, 3).astype(np.int64)
    src = uniq % nv
    vchart = uniq // nv
    chart_label = np.zeros(n_charts, dtype=np.int64)
    chart_label[chart] = label
    bases = np.array([_axis_basis(d) for d in _AXES])          # (6, 2, 3)
    b = bases[chart_label[vchart]]                              # (V', 2, 3)
    uv = np.einsum("nij,nj->ni", b, v[src])
    # rotate each chart to its principal axes (a rotation keeps the orientation)
    uv = _rotate_to_principal_axes(uv, vchart, n_charts)
    return _packed_atlas(v, src, faces, uv, chart, vchart, n_charts, resolution, padding, pack, "projection charts")


def panel_atlas(mesh, resolution: int = 1024, padding: int = 4, pack: str = "shelf") -> Atlas:
    """A garment's atlas like its sewing pattern: front and back panels, cut at the silhouette and laid flat.

    `flatten.panel_labels` cuts the cleaned mesh at its side seams (the silhouette seen from the front, where the
    composite's two views meet), `flatten.lscm` flattens each panel conformally, and each panel is turned upright
    (its 3D +Y up the texture; the back seen from behind, so it is not mirrored) and packed at one texel density.
    A tee or a dress gets 2-4 charts, trousers and skirts 2; ``distortion`` in the report measures the result.
    Raises ValueError when a panel folds over (then `make_atlas` falls back to the projection charts).
    """
    if pack not in ("shelf", "xatlas"):
        raise ValueError(f"unknown pack {pack!r}; use shelf or xatlas")
    return _packed_atlas(*_panel_layout(mesh), resolution, padding, pack, "garment panels")


def _panel_layout(mesh):
    """`panel_atlas`'s flat panels before packing: ``(v, src, faces, uv, chart, vchart, n_charts)``."""
    m = clean_mesh(mesh)
    v, f = np.asarray(m.vertices), np.asarray(m.faces, dtype=np.int64)
    if len(f) == 0:
        raise ValueError("every face of the mesh is degenerate; nothing to unwrap")
    chart, n_charts = panel_labels(v, f)
    faces, src, vchart, uv, bad = _flatten_charts(v, f, chart, n_charts)
    for axis in (0, 1):
        if not bad.any():
            break
        # a panel that folds over itself (a hood's inside over the chest, a lapel): cut it again, at its
        # silhouette seen from the side (then from above), and flatten the parts
        chart, n_charts = _split_charts(v, f, chart, bad, axis)
        faces, src, vchart, uv, bad = _flatten_charts(v, f, chart, n_charts)
    flipped = signed_uv_areas(uv, faces) <= 0
    if flipped.mean() > 0.005:
        raise ValueError(f"{flipped.mean():.1%} of the panels' triangles fold over")
    return v, src, faces, uv, chart, vchart, n_charts


def _packed_atlas(v, src, faces, uv, chart, vchart, n_charts, resolution, padding, pack, what) -> Atlas:
    """Charts laid out flat (``uv`` in chart units) packed into the unit square by shelves, then by xatlas' packer
    with ``pack="xatlas"``; ``what`` names the unwrap in ``Atlas.reason``."""
    uv = _shelf_pack_charts(uv, vchart, n_charts, resolution, padding)
    if pack == "xatlas":
        vmap, faces, uv = xatlas_pack(uv, faces, resolution, padding)
        src = src[vmap]
        chart = _charts_from_faces(faces, len(vmap))
        return Atlas(v[src], faces, uv, chart, int(chart.max()) + 1, False, f"{what}, xatlas packing", src)
    return Atlas(v[src], faces, uv, np.asarray(chart, np.int32), int(n_charts), False, what, src)


def _flatten_panel(p: np.ndarray, local: np.ndarray) -> np.ndarray:
    """One chart's UVs: the conformal map, relaxed towards uniform density, turned upright (see `panel_atlas`)."""
    flat = lscm(p, local)
    if signed_uv_areas(flat, local).sum() < 0:   # a pinned flip: mirror back
        flat[:, 0] = -flat[:, 0]
    relaxed = arap(p, local, flat, iterations=ARAP_ITERATIONS)
    if (signed_uv_areas(relaxed, local) <= 0).mean() <= max((signed_uv_areas(flat, local) <= 0).mean(), 0.002):
        flat = relaxed
    # upright: the rotation that best takes the panel's UVs to its (x, y) seen from its own side
    fn = np.cross(p[local[:, 1]] - p[local[:, 0]], p[local[:, 2]] - p[local[:, 0]])
    back = fn[:, 2].sum() < 0
    target = np.stack([-p[:, 0] if back else p[:, 0], p[:, 1]], axis=1)
    a, b = flat - flat.mean(0), target - target.mean(0)
    ang = np.arctan2((a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]).sum(), (a * b).sum())
    rot = np.array([[np.cos(ang), -np.sin(ang)], [np.sin(ang), np.cos(ang)]])
    return a @ rot.T


def _self_overlap(uv: np.ndarray, faces: np.ndarray, resolution: int = 512) -> float:
    """Share of a chart's covered texels claimed by several of its triangles (the chart folds over itself)."""
    lo, hi = uv.min(0), uv.max(0)
    xy = (uv - lo) / max(float((hi - lo).max()), 1e-12) * (resolution - 1)
    count = coverage_count(xy[faces], (resolution, resolution))
    return float((count > 1).sum() / max(int((count >= 1).sum()), 1))


def _flatten_charts(v, f, chart, n_charts):
    """Split the mesh at the chart borders and flatten every chart; returns ``(faces, src, vchart, uv, bad)`` with
    ``bad`` (n_charts,) True where a chart folds over or overlaps itself."""
    nv = len(v)
    keys = chart[:, None].astype(np.int64) * nv + f
    uniq, inv = np.unique(keys.reshape(-1), return_inverse=True)
    faces = inv.reshape(-1, 3).astype(np.int64)
    src = uniq % nv
    vchart = (uniq // nv).astype(np.int64)
    uv = np.zeros((len(src), 2))
    bad = np.zeros(n_charts, bool)
    for c in range(n_charts):
        fc = faces[chart == c]
        if len(fc) == 0:
            continue
        used = np.unique(fc)
        local = np.searchsorted(used, fc)
        flat = _flatten_panel(v[src[used]], local)
        uv[used] = flat
        bad[c] = (signed_uv_areas(flat, local) <= 0).mean() > 0.005 or _self_overlap(flat, local) > 0.005
    return faces, src, vchart, uv, bad


def _split_charts(v, f, chart, bad, axis: int = 0):
    """The ``bad`` charts cut again at their silhouette along ``axis`` (`flatten.panel_labels`; 0: seen from the
    side, a front panel into its left and right halves); the others keep theirs.  Returns ``(chart, n_charts)``."""
    out = chart.astype(np.int64).copy()
    n = int(chart.max()) + 1
    for c in np.nonzero(bad)[0]:
        sel = np.nonzero(chart == c)[0]
        sub, k = panel_labels(v, f[sel], axis=axis)
        out[sel] = np.where(sub == 0, c, n + sub - 1)
        n += k - 1
    _, dense = np.unique(out, return_inverse=True)
    return dense.astype(np.int32), int(dense.max()) + 1

def xatlas_pack(uv: np.ndarray, faces: np.ndarray, resolution: int = 1024, padding: int = 4):
    """Repack the UV charts (islands of faces sharing UV vertices) of a non-overlapping layout with xatlas'
    packer at ``resolution`` texels and ``padding`` texels between charts; returns ``(vmap, faces, uv)`` with
    ``vmap`` the input vertex of each output vertex (faces keep their order)."""
    atlas = xatlas.Atlas()
    atlas.add_uv_mesh(np.ascontiguousarray(uv, dtype=np.float32), np.ascontiguousarray(faces, dtype=np.uint32))
    po = xatlas.PackOptions()
    po.padding = int(padding)
    po.resolution = int(resolution)
    po.bilinear = True
    po.bruteForce = False
    atlas.generate(xatlas.ChartOptions(), po)
    vmap, idx, out = atlas.get_mesh(0)
    return vmap.astype(np.int64), idx.astype(np.int64).reshape(-1, 3), out.astype(np.float64)


def make_atlas(mesh, resolution: int = 1024, padding: int = 4, reuse: bool = True, unwrap: str = "auto",
               max_cost: float = 2.0, max_iterations: int = 1, pack: str = "shelf") -> Atlas:
    """UV atlas of a mesh (notebook 04): its own UVs when `check_uvs` accepts them, else a fresh unwrap.

    ``unwrap``: "auto" tries the garment's sewing-pattern-like `panel_atlas`, then the fast `projection_atlas`,
    then xatlas, each time the previous layout fails `check_uvs`; "panels", "projection" or "xatlas" force one.  ``padding`` texels between charts; xatlas gets
    ``max_cost``/``max_iterations`` (higher: fewer, larger charts, slower).  ``pack`` ("shelf" or "xatlas")
    packs the projection charts (`projection_atlas`).
    """
    v = np.asarray(mesh.vertices, dtype=np.float64)
    f = np.asarray(mesh.faces, dtype=np.int64)
    if len(f) == 0:
        raise ValueError("the mesh has no faces; nothing to unwrap")
    if unwrap not in UNWRAPS:
        raise ValueError(f"unknown unwrap {unwrap!r}; use one of {', '.join(UNWRAPS)}")
    if pack not in ("shelf", "xatlas"):
        raise ValueError(f"unknown pack {pack!r}; use shelf or xatlas")
    reason = "reuse disabled"
    if reuse:
        ok, reason, _ = check_uvs(mesh_uvs(mesh), f, len(v), resolution=min(resolution, 512), vertices=v)
        if ok:
            chart = _charts_from_faces(f, len(v))
            return Atlas(v, f, mesh_uvs(mesh), chart, int(chart.max()) + 1, True, reason,
                         np.arange(len(v)))
    if unwrap in ("auto", "panels"):
        try:
            layout = _panel_layout(mesh)
            packs = [pack] if pack == "shelf" else [pack, "shelf"]
        except ValueError as exc:  # a panel folds over: no packing helps
            packs, ok, why = [], False, str(exc)
        # xatlas' packer can overlap a panel with a few folded triangles; the shelves keep the panels apart
        for attempt in packs:
            atlas = _packed_atlas(*layout, resolution, padding, attempt, "garment panels")
            ok, why, _ = check_uvs(atlas.uv, atlas.faces, len(atlas.vertices), resolution=min(resolution, 512),
                                   vertices=atlas.vertices)
            if ok:
                break
        if ok:
            atlas.reason = f"{atlas.reason} ({reason})"
            return atlas
        if unwrap == "panels":
            raise ValueError(f"the garment-panel atlas failed: {why}; use unwrap='auto' or 'xatlas'")
        reason = f"{reason}; garment panels rejected: {why}"
    if unwrap in ("auto", "projection"):
        atlas = projection_atlas(mesh, resolution=resolution, padding=padding, pack=pack)
        ok, why, _ = check_uvs(atlas.uv, atlas.faces, len(atlas.vertices), resolution=min(resolution, 512),
                               vertices=atlas.vertices)
        if ok or unwrap == "projection":
            atlas.reason = f"{atlas.reason} ({reason})"
            return atlas
        reason = f"{reason}; projection charts rejected: {why}"
    return _xatlas_atlas(mesh, resolution, padding, max_cost, max_iterations, reason)


def _xatlas_atlas(mesh, resolution, padding, max_cost, max_iterations, reason) -> Atlas:
    """Cleaned mesh unwrapped by xatlas (chart generation + packing with padding)."""
    clean = clean_mesh(mesh)
    if len(clean.faces) == 0:
        raise ValueError("every face of the mesh is degenerate; nothing to unwrap")
    atlas = xatlas.Atlas()
    atlas.add_mesh(np.ascontiguousarray(clean.vertices, dtype=np.float32),
                   np.ascontiguousarray(clean.faces, dtype=np.uint32))
    co = xatlas.ChartOptions()
    co.max_cost = float(max_cost)
    co.max_iterations = int(max_iterations)
    po = xatlas.PackOptions()
    po.padding = int(padding)
    po.resolution = int(resolution)
    po.bilinear = True
    po.bruteForce = False
    atlas.generate(co, po)
    vmap, idx, uvs = atlas.get_mesh(0)
    vmap = vmap.astype(np.int64)
    faces = idx.astype(np.int64).reshape(-1, 3)
    chart = _charts_from_faces(faces, len(vmap))
    return Atlas(np.asarray(clean.vertices)[vmap], faces, uvs.astype(np.float64), chart, int(chart.max()) + 1,
                 False, f"xatlas unwrap ({reason})", vmap)
