"""Lit, textured software renders of a UV-mapped mesh (notebook 04): `render_textured`, no GL.

The preview of `wordrobe generate` and the views of `texture.metrics.clip_score`; built on `raster.rasterize`
and the texel lookup of `project` (`sample_bilinear`, `vertex_normals`).
"""
from __future__ import annotations

import numpy as np

from .project import sample_bilinear, vertex_normals
from .raster import rasterize


def render_textured(vertices, faces, uv, texture, views=(("front", 0.0, 0.0), ("back", 180.0, 0.0)), size: int = 256,
                    supersample: int = 2, margin: float = 0.06) -> list[np.ndarray]:
    """Lit, textured orthographic views ((size, size, 3) uint8 on white) of a UV-mapped mesh, one per
    ``(label, azimuth, elevation)`` (azimuth 0 = front, 90 = the garment's left), all at one pixel size, with
    `raster.rasterize` (no GL): the preview of `wordrobe generate` and the views of `texture.metrics.clip_score`.

    Smooth normals (`texture.project.vertex_normals`, turned towards each camera), Lambert shading by a key light
    from the upper left and a fill from the lower right in the camera frame plus ambient (a surface facing the
    camera shows about 0.85 of its albedo, as `wordrobe_lite.viz.render` is calibrated), bilinear texture lookup
    and ``supersample``^2 samples per pixel (box filtered)."""
    v = np.asarray(vertices, np.float64)
    f = np.asarray(faces, np.int64)
    uv = np.asarray(uv, np.float64)
    tex = np.asarray(texture, np.float32)
    r_tex = tex.shape[0]
    vn = vertex_normals(v, f)
    s_px = int(size) * int(supersample)
    bases = []
    for _, az, el in views:
        a, e = np.radians(az), np.radians(el)
        d = np.array([np.sin(a) * np.cos(e), np.sin(e), np.cos(a) * np.cos(e)])
        right = np.cross([0.0, 1.0, 0.0], d)
        right /= np.linalg.norm(right)
        bases.append((right, np.cross(d, right), d))
    half = max(max(np.ptp(v @ r), np.ptp(v @ u)) for r, u, _ in bases) / 2 * (1 + margin)
    pix = 2 * half / s_px
    lights = [(np.array(d) / np.linalg.norm(d), k) for d, k in (((-0.6, 0.6, 0.53), 0.55), ((0.6, -0.2, 0.77), 0.25))]
    out = []
    for right, up, d in bases:
        pu, pv, pt = v @ right, v @ up, v @ d
        cu, cv = (pu.min() + pu.max()) / 2, (pv.min() + pv.max()) / 2
        xy = np.stack([(pu - cu + half) / pix, (cv + half - pv) / pix], axis=1)[f]
        fid, bary = rasterize(xy, (s_px, s_px), z=-pt[f])
        img = np.full((s_px, s_px, 3), 255.0, np.float32)
        m = fid >= 0
        if m.any():
            fm, bm = fid[m], bary[m]
            tuv = np.einsum("nk,nkc->nc", bm, uv[f[fm]])
            albedo = sample_bilinear(tex, (1.0 - tuv[:, 1]) * r_tex - 0.5, tuv[:, 0] * r_tex - 0.5)
            n = np.einsum("nk,nkc->nc", bm, vn[f[fm]])
            n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
            cam = np.stack([n @ right, n @ up, n @ d], axis=1)
            cam *= np.where(cam[:, 2:] < 0, -1.0, 1.0)
            shade = np.full(len(cam), 0.35)
            for ld, k in lights:
                shade += k * np.maximum(cam @ ld, 0.0)
            img[m] = albedo * shade[:, None].astype(np.float32)
        ss = int(supersample)
        img = img.reshape(size, ss, size, ss, 3).mean(axis=(1, 3))
        out.append(np.clip(np.rint(img), 0, 255).astype(np.uint8))
    return out
