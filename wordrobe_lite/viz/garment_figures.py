"""The figures of the garment lesson (notebook 00): renders placed in metric image coordinates, parameter strips,
the openings a category must have, and UDF slices with a mesh's cross-section.

`project`, `expected_loops` and `slice_grid` are pure (tested); `render_in`, `parameter_strip` and `cross_section`
draw on matplotlib axes. Every number comes from the package; these only show it.
"""
from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import trimesh
from matplotlib.collections import LineCollection

from .. import garments
from ..garments.params import FEATURES
from . import render
from .notebook import coloured

#: vertex colours of notebook 00's renders: seen garments, unseen garments, the body proxy
GARMENT_RGB, UNSEEN_RGB, BODY_RGB = (40, 85, 185), (215, 95, 20), (238, 212, 190)


def render_in(ax, mesh, view, extent, px_per_m: float, **kw) -> np.ndarray:
    """Render ``mesh`` orthographically over the image-plane window ``extent`` = (u0, u1, v0, v1) in metres and
    draw it there, so that lines drawn afterwards at ``project(points, view)`` land on the image."""
    umin, umax, vmin, vmax = extent
    size = (max(int((vmax - vmin) * px_per_m), 8), max(int((umax - umin) * px_per_m), 8))
    img = render.render_views(mesh, views=(view,), size=size, extent=extent, **kw)[0]
    ax.imshow(img, extent=extent, origin="upper")
    return img


def project(points, view):
    """Orthographic image-plane coordinates ``(u, v)`` (u right, v up) of 3D points for a render view."""
    right, up, _ = render.view_basis(view)
    p = np.asarray(points)
    return p @ right, p @ up


def expected_loops(category: str) -> int:
    """The openings (boundary loops) a category's garments must have: a top or dress 4 (neckline, hem, two
    sleeves or armholes), a jacket 3 (its front opening joins neckline and hem), a skirt 2, trousers 3,
    a jumpsuit 5."""
    ft = FEATURES[category]
    if ft.kind == "skirt":
        return 2
    if ft.kind == "pants":
        return 3
    if ft.kind == "jumpsuit":
        return 5
    return 3 if ft.front_open else 4


def parameter_strip(category: str, name: str, values, seed: int, body, px_per_m: float, view="front",
                    window=(-0.85, 0.85, 0.05, 1.75)) -> list:
    """Render garments of ``category`` (one seed) on ``body`` with only the parameter ``name`` set to each of
    ``values``; returns the generated garments."""
    fig, axes = plt.subplots(1, len(values), figsize=(2.2 * len(values), 2.6), constrained_layout=True)
    out = []
    for ax, val in zip(np.atleast_1d(axes), values):
        g = garments.build_garment(category, seed, overrides={name: val})
        out.append(g)
        render_in(ax, trimesh.util.concatenate([body, coloured(g.mesh, GARMENT_RGB)]), view, window, px_per_m)
        ax.set_title(f"{name} = {val:.2f}", fontsize=9)
        ax.set_xticks([]), ax.set_yticks([])
    fig.suptitle(f"{category}: only `{name}` changes (seed {seed})")
    plt.show()
    return out


def _plane_axes(axis: int):
    return [2 if axis == 0 else 0, 1]  # horizontal: the other of x / z; vertical: y


def slice_grid(mesh_net, axis: int, offset: float = 0.0, pad: float = 0.15, px: int = 200):
    """Points of a vertical plane (axis 0: x = offset, seen from +X; axis 2: z = offset, seen from the front)
    covering the mesh's bounds + ``pad`` (network units), ``px`` pixels along the longer side.

    Returns ``(points (N, 3), image shape (rows: y), imshow extent, pixel size)``.
    """
    keep = _plane_axes(axis)
    lo_, hi_ = mesh_net.bounds[0][keep] - pad, mesh_net.bounds[1][keep] + pad
    step = (hi_ - lo_).max() / px
    a = np.arange(lo_[0], hi_[0] + step, step)
    b = np.arange(lo_[1], hi_[1] + step, step)
    A, B = np.meshgrid(a, b)  # rows: second kept axis (y), columns: first
    pts = np.zeros((A.size, 3))
    pts[:, keep[0]], pts[:, keep[1]], pts[:, axis] = A.ravel(), B.ravel(), offset
    return pts, A.shape, (a[0], a[-1], b[0], b[-1]), step


def cross_section(ax, mesh_net, axis: int, offset: float = 0.0, color="k", lw: float = 0.8) -> None:
    """Draw the mesh's intersection with the plane of `slice_grid` on ``ax``."""
    normal = np.eye(3)[axis]
    segs = trimesh.intersections.mesh_plane(mesh_net, normal, normal * offset)
    ax.add_collection(LineCollection(segs[:, :, _plane_axes(axis)], colors=color, linewidths=lw))
