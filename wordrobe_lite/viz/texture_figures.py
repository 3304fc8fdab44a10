"""The figures of the texturing lesson (notebook 04): per-texel values laid out as UV images, and one projection
+ inpainting recipe run with chosen visibility settings, to compare recipes side by side.

`to_uv` is pure (tested); `project_and_fill` calls the library's projection, blend and inpainting as
`wordrobe_lite.texture.pipeline.texture_mesh` does, with the visibility threshold and hole radius as arguments.
"""
from __future__ import annotations

import numpy as np

from ..texture.inpaint import inpaint_texture
from ..texture.project import blend, project, vertex_normals


def to_uv(values, texels, resolution: int, fill) -> np.ndarray:
    """An image ``(resolution, resolution, ...)`` with ``values`` (one row per texel of ``texels``, a
    `wordrobe_lite.texture.project.texel_map`) at their texels and ``fill`` elsewhere."""
    values = np.asarray(values)
    out = np.full((resolution * resolution,) + values.shape[1:], fill, dtype=float)
    out[texels.index] = values
    return out.reshape((resolution, resolution) + values.shape[1:])


def project_and_fill(comp, image, texels, atlas, resolution: int, min_cos: float, hole_radius=None):
    """``(texture uint8, seen share of chart texels)``: the painted composite ``image`` projected onto the texels
    with visibility threshold ``min_cos``, then inpainted (``hole_radius`` as in `inpaint_texture`)."""
    vn = vertex_normals(atlas.vertices, atlas.faces)
    c, s, _ = blend(*project(comp, image, texels.points, texels.normals, min_cos=min_cos))
    vcol, vseen, _ = blend(*project(comp, image, atlas.vertices, vn, min_cos=min_cos))
    s_uv = to_uv(s.astype(float), texels, resolution, 0.0) > 0
    tex = inpaint_texture(to_uv(c, texels, resolution, 0.0), s_uv, texels, atlas, vcol, vseen,
                          hole_radius=hole_radius)
    return np.clip(np.rint(tex), 0, 255).astype(np.uint8), s_uv[texels.inside].mean()
