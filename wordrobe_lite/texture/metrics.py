"""Texture quality metrics: coverage, seam discontinuity, cross-view consistency, CLIP score (notebooks 04, 05).

* **coverage**: share of chart texels that some view saw before inpainting;
* **seam discontinuity**: mean RGB distance (0..255 scale) between the two sides of mesh edges where the
  painting source changes (front/back/..., or inpainting), each side read from the final texture through its
  own face's UVs, so UV-chart seams that coincide with view seams count too.  ``interior`` is the same measure
  on edges inside one source region: the texture's own variation, for reference;
* **CLIP score** (`clip_score`): mean cosine between the prompt's text embedding and the embeddings of random
  renders of the textured mesh (ClipFace's protocol, WordRobe's Table 2);
* **cross-view consistency**: for surface points several views see, the mean RGB distance between what the
  views painted there (0 when the views agree).  Text2Tex-style multiview painting is judged by it in
  the WordRobe paper's comparison (Srivastava et al., ECCV 2024, §4).
"""
from __future__ import annotations

import numpy as np

from .inpaint import merge_by_position
from .preview import render_textured
from .project import sample_bilinear, uv_to_pixel


def coverage(seen: np.ndarray, inside: np.ndarray) -> float:
    """Fraction of chart texels (``inside``) that are ``seen``."""
    n = int(inside.sum())
    return float((seen & inside).sum() / n) if n else 0.0


def _edge_pairs(faces: np.ndarray, groups: np.ndarray):
    """Manifold interior edges as (face_a, face_b, local corner indices of the shared end points in each)."""
    g = groups[faces]                       # (F, 3)
    f = len(faces)
    loc = np.array([[0, 1], [1, 2], [2, 0]])
    ea = g[:, loc].reshape(-1, 2)           # (3F, 2) group ids
    fid = np.repeat(np.arange(f), 3)
    corners = np.tile(loc, (f, 1))
    key_sorted = np.sort(ea, axis=1)
    swap = ea[:, 0] > ea[:, 1]
    corners = np.where(swap[:, None], corners[:, ::-1], corners)  # corners ordered as (min group, max group)
    key = key_sorted[:, 0].astype(np.int64) * (int(groups.max()) + 1) + key_sorted[:, 1]
    order = np.argsort(key, kind="stable")
    ks = key[order]
    start = np.flatnonzero(np.r_[True, ks[1:] != ks[:-1]])
    counts = np.diff(np.r_[start, len(ks)])
    two = start[counts == 2]
    a, b = order[two], order[two + 1]
    keep = fid[a] != fid[b]
    a, b = a[keep], b[keep]
    return fid[a], fid[b], corners[a], corners[b]


def _side_points(faces, fa, ca):
    """Barycentrics of a point inside face fa near the middle of its edge with corners ca (per edge)."""
    n = len(fa)
    bary = np.full((n, 3), 0.02)
    rows = np.arange(n)
    bary[rows, ca[:, 0]] = 0.49
    bary[rows, ca[:, 1]] = 0.49
    return bary


def _sample_texture(texture, atlas, f, bary):
    r = texture.shape[0]
    uv = (bary[:, :, None] * atlas.uv[atlas.faces[f]]).sum(axis=1)
    p = uv_to_pixel(uv, r)
    return sample_bilinear(texture.astype(np.float32), p[:, 1] - 0.5, p[:, 0] - 0.5)


def seam_discontinuity(atlas, texture: np.ndarray, face_label: np.ndarray, max_edges: int = 200_000,
                       seed: int = 0) -> dict:
    """Colour jump across edges where the painting source (``face_label`` per atlas face) changes.

    Returns ``{"seam": mean RGB distance across source boundaries, "interior": same inside regions,
    "ratio": seam / interior, "n_seam_edges": count}`` (NaN where there is no such edge).
    """
    groups = merge_by_position(atlas.vertices)
    fa, fb, ca, cb = _edge_pairs(np.asarray(atlas.faces), groups)
    if len(fa) == 0:
        return {"seam": float("nan"), "interior": float("nan"), "ratio": float("nan"), "n_seam_edges": 0}
    lab = np.asarray(face_label)
    boundary = lab[fa] != lab[fb]
    rng = np.random.default_rng(seed)

    def measure(sel):
        idx = np.flatnonzero(sel)
        if len(idx) == 0:
            return float("nan"), 0
        if len(idx) > max_edges:
            idx = np.sort(rng.choice(idx, max_edges, replace=False))
        c1 = _sample_texture(texture, atlas, fa[idx], _side_points(atlas.faces, fa[idx], ca[idx]))
        c2 = _sample_texture(texture, atlas, fb[idx], _side_points(atlas.faces, fb[idx], cb[idx]))
        return float(np.linalg.norm(c1 - c2, axis=1).mean()), int(len(np.flatnonzero(sel)))

    seam, n_seam = measure(boundary)
    interior, _ = measure(~boundary)
    ratio = seam / interior if n_seam and interior > 0 else float("nan")
    return {"seam": seam, "interior": interior, "ratio": ratio, "n_seam_edges": n_seam}


def cross_view_consistency(colors: np.ndarray, weights: np.ndarray) -> dict:
    """Mean RGB distance between the colours different views give the same surface point.

    ``colors`` (N, K, 3), ``weights`` (N, K) from `project.project`.  Each pair of views that both see a
    point counts with weight ``w_a * w_b``, so grazing-angle samples (which smear across the silhouette) count
    little.  Returns ``{"value", "n_points"}`` over points seen by at least two views (NaN when none).
    """
    seen = weights > 0
    k = colors.shape[1]
    total, wtotal = 0.0, 0.0
    multi = seen.sum(axis=1) >= 2
    for a in range(k):
        for b in range(a + 1, k):
            both = seen[:, a] & seen[:, b]
            if both.any():
                d = np.linalg.norm(colors[both, a].astype(np.float64) - colors[both, b], axis=1)
                w = weights[both, a].astype(np.float64) * weights[both, b]
                total += float((d * w).sum())
                wtotal += float(w.sum())
    return {"value": total / wtotal if wtotal > 0 else float("nan"), "n_points": int(multi.sum())}


# ------------------------------------------------------------------------------------------ text-image agreement
#: Random views of the CLIP score: azimuth uniform over the circle, elevation uniform in this range (degrees).
CLIP_ELEVATIONS = (-15.0, 30.0)


def random_views(n: int, seed: int = 0) -> list[tuple[str, float, float]]:
    """``n`` random ``(label, azimuth, elevation)`` views (`CLIP_ELEVATIONS`), the same for the same seed."""
    if int(n) < 1:
        raise ValueError(f"need at least one view, got {n}")
    rng = np.random.default_rng(seed)
    az = rng.uniform(0.0, 360.0, int(n))
    el = rng.uniform(*CLIP_ELEVATIONS, int(n))
    return [(f"view{i}", float(a), float(e)) for i, (a, e) in enumerate(zip(az, el))]


def clip_score(embedder, mesh, texture: np.ndarray, prompt: str, n_views: int = 4, seed: int = 0,
               size: int | None = None) -> dict:
    """Text-texture agreement as in ClipFace (Aneja et al., CVPR 2023), WordRobe's Table 2 protocol.

    ``mesh``: a UV-mapped trimesh (``mesh.visual.uv``), ``texture``: its (R, R, 3) uint8 texture.  Renders
    ``n_views`` random views (`random_views`, lit, textured, on white: `preview.render_textured`), embeds them and the
    prompt with ``embedder`` (any `wordrobe_lite.text.embedders.base.Embedder`: the embedded MiniLM-LiT or real CLIP) and
    returns ``{"score": mean cosine, "per_view": [...], "views": [...]}`` (embeddings are unit vectors, so the cosine
    is their dot product).  ``size``: render size in pixels (default: the embedder's input size).
    """
    uv = getattr(getattr(mesh, "visual", None), "uv", None)
    if uv is None or len(uv) != len(mesh.vertices):
        raise ValueError("clip_score needs a UV-mapped mesh (mesh.visual.uv, one UV per vertex): texture it first "
                         "(wordrobe_lite.texture.pipeline.texture_mesh)")
    if not isinstance(prompt, str) or not prompt.strip():
        raise ValueError("clip_score needs a non-empty prompt")
    views = random_views(n_views, seed)
    px = int(size or getattr(embedder, "image_size", 224))
    images = render_textured(mesh.vertices, mesh.faces, uv, texture, views=views, size=px)
    img = np.asarray(embedder.embed_image(images), np.float64)
    txt = np.asarray(embedder.embed_text([prompt]), np.float64)[0]
    per_view = img @ txt
    return {"score": float(per_view.mean()), "per_view": [float(x) for x in per_view],
            "views": [[a, e] for _, a, e in views]}
