"""The figures of MeshUDF's steps (notebook 01, section 9): an exact open test surface and slices of the grids.

`Bowl` is the exact UDF and gradient of an open hemisphere (the analytic surface the meshing lesson starts
with); `plane_slice` and `refined_cells` cut the grids of ``extract_mesh(..., return_info=True)`` (pure, tested);
`draw_meshing` draws the three panels (UDF and gradients, candidate cubes and pseudo-signs, cells evaluated at the
finest level); `network_grad` gives a trained model's UDF gradient as a numpy callable for the arrows.
"""
from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import torch

from ..latent.models import udf_and_grad
from ..meshing import refine_threshold


class Bowl:
    """The open hemisphere ``|p - centre| = radius, y <= centre_y`` (rim in a plane of constant y).

    ``udf(p)`` is its exact unsigned distance (N,), ``grad(p)`` the gradient (N, 3), pointing away from the surface.
    """

    def __init__(self, radius: float = 0.6, centre=(0.0, 0.0, 0.0)):
        self.radius, self.centre = float(radius), np.asarray(centre, dtype=np.float64)

    def distance_and_grad(self, p):
        """``(udf (N,), grad (N, 3))`` at the points ``p (N, 3)``."""
        R = self.radius
        p = np.asarray(p, dtype=np.float64) - self.centre
        n = np.linalg.norm(p, axis=1, keepdims=True)
        g_sphere = p / np.maximum(n, 1e-12) * np.where(n >= R, 1.0, -1.0)
        rim = p * [1, 0, 1] * R / np.maximum(np.hypot(p[:, :1], p[:, 2:]), 1e-12)  # nearest rim point
        to_rim = p - rim
        on_bowl = p[:, 1:2] <= 0  # below the rim plane the nearest point is on the sphere
        d = np.where(on_bowl[:, 0], np.abs(n[:, 0] - R), np.linalg.norm(to_rim, axis=1))
        g = np.where(on_bowl, g_sphere, to_rim / np.maximum(np.linalg.norm(to_rim, axis=1, keepdims=True), 1e-12))
        return d, g

    def udf(self, p):
        """Exact unsigned distance (N,)."""
        return self.distance_and_grad(p)[0]

    def grad(self, p):
        """Gradient of the distance (N, 3), pointing away from the surface."""
        return self.distance_and_grad(p)[1]

    @property
    def area(self) -> float:
        """Exact area of the hemisphere."""
        return 2 * np.pi * self.radius**2


def plane_slice(info, axis: int, value: float, horiz: int, vert: int, cubes=None) -> dict:
    """2-D cut (rows: ``vert``, columns: ``horiz``) of ``info``'s grids at the vertex plane nearest ``value``.

    Returns ``udf`` and ``signs`` (vertex grids), ``cells`` (the candidate cubes, or ``cubes``, touching the plane),
    ``pts`` (the vertices' positions) and the imshow extents ``ext_v`` (vertices) and ``ext_c`` (cells).
    """
    h, o = info.voxel_size, info.origin
    cubes = info.candidate_cubes if cubes is None else cubes
    i = int(round((value - o[axis]) / h))
    rest = [d for d in range(3) if d != axis]

    def cut(a, j):
        s = np.take(a, int(np.clip(j, 0, a.shape[axis] - 1)), axis=axis)
        return s if rest == [vert, horiz] else s.T

    cells = cut(cubes, i) | cut(cubes, i - 1)  # cubes on either side of the plane
    ax_v = [o[d] + h * np.arange(info.shape[d]) for d in (horiz, vert)]
    pts = np.zeros((len(ax_v[1]), len(ax_v[0]), 3))
    pts[..., horiz], pts[..., vert] = np.meshgrid(*ax_v)
    pts[..., axis] = o[axis] + h * i
    return dict(udf=cut(info.udf, i), signs=cut(info.pseudo_signs, i), cells=cells, pts=pts,
                ext_v=(ax_v[0][0] - h / 2, ax_v[0][-1] + h / 2, ax_v[1][0] - h / 2, ax_v[1][-1] + h / 2),
                ext_c=(ax_v[0][0], ax_v[0][-1], ax_v[1][0], ax_v[1][-1]))


def refined_cells(info) -> np.ndarray:
    """Bool grid over cells: where the last level evaluated the UDF (all cells when there was one level).

    A cell of the last level is evaluated when the smallest corner UDF of its coarse cell is below the refine
    threshold of the last-but-one level (`wordrobe_lite.meshing.refine_threshold`).
    """
    if len(info.levels) == 1:
        return np.ones_like(info.candidate_cubes)
    cu = info.udf[::2, ::2, ::2]
    cmin = np.min([cu[a:cu.shape[0] - 1 + a, b:cu.shape[1] - 1 + b, c:cu.shape[2] - 1 + c]
                   for a in (0, 1) for b in (0, 1) for c in (0, 1)], axis=0)
    coarse = cmin < refine_threshold(2 * info.voxel_size)
    return np.repeat(np.repeat(np.repeat(coarse, 2, 0), 2, 1), 2, 2)


def evaluations_line(info) -> str:
    """``"UDF evaluations per level: 32^3: n of d (p%), ..."`` for ``info``."""
    dense = [(r + 1) ** 3 for r in info.levels]
    return "UDF evaluations per level: " + ", ".join(
        f"{r}^3: {n} of {d} ({n / d:.0%})" for r, n, d in zip(info.levels, info.evaluations_per_level, dense))


def network_grad(space, z):
    """``points (N, 3) -> UDF gradient (N, 3)`` (numpy) of ``space``'s model for the code ``z`` (autograd)."""
    zt = torch.as_tensor(np.asarray(z), dtype=torch.float32).reshape(1, -1)

    def grad(p):
        q = torch.as_tensor(np.asarray(p), dtype=torch.float32)[None]
        return udf_and_grad(space.model, zt, q, space.level)[2][0].numpy()

    return grad


def draw_meshing(info, mesh, grad_fn, axis: int, value: float, horiz: int, vert: int, lims, vmax: float = 0.1):
    """Three panels on the plane ``axis = value``: the UDF with gradient arrows where ``u < 2h``; candidate cubes,
    pseudo-signs and ``mesh``'s cross-section; the cells evaluated at the finest level. Prints the evaluations
    per level. ``lims``: ``((x0, x1), (y0, y1))`` of the panels."""
    s, h = plane_slice(info, axis, value, horiz, vert), info.voxel_size
    p = s["pts"][s["udf"] < 2 * h]
    g = grad_fn(p.reshape(-1, 3))
    g = g / np.maximum(np.linalg.norm(g, axis=1, keepdims=True), 1e-12)  # directions (what the signs use)
    sec = mesh.section(plane_origin=s["pts"][0, 0], plane_normal=np.eye(3)[axis])
    curves = [] if sec is None else [sec.vertices[ent.points] for ent in sec.entities]
    fig, axs = plt.subplots(1, 3, figsize=(15, 4.6))
    im = axs[0].imshow(s["udf"], origin="lower", extent=s["ext_v"], cmap="viridis", vmin=0, vmax=vmax)
    plt.colorbar(im, ax=axs[0], shrink=0.8)
    axs[0].quiver(p[:, horiz], p[:, vert], g[:, horiz], g[:, vert], color="w", angles="xy", pivot="tail",
                  scale=1 / (0.8 * h), scale_units="xy", width=0.004)
    axs[0].set_title(r"UDF $u$ and $\nabla u$ where $u < 2h$")
    axs[1].imshow(s["cells"], origin="lower", extent=s["ext_c"], cmap="Greys", vmin=0, vmax=2)
    for sign, col in ((1, "red"), (-1, "blue")):
        q = s["pts"][s["signs"] == sign]
        axs[1].scatter(q[:, horiz], q[:, vert], s=6, c=col, label=f"pseudo-sign {sign:+d}")
    for q in curves:
        axs[1].plot(q[:, horiz], q[:, vert], "k", lw=1.5)
    axs[1].legend(loc="lower right", fontsize=7)
    axs[1].set_title("candidate cubes, pseudo-signs, mesh")
    refined = plane_slice(info, axis, value, horiz, vert, cubes=refined_cells(info))["cells"]
    axs[2].imshow(refined, origin="lower", extent=s["ext_c"], cmap="cividis", vmin=0, vmax=1)
    for q in curves:
        axs[2].plot(q[:, horiz], q[:, vert], "w", lw=1)
    axs[2].set_title(f"cells evaluated at {info.levels[-1]}$^3$ (yellow)")
    for ax in axs:
        ax.set(xlim=lims[0], ylim=lims[1], xlabel="xyz"[horiz], ylabel="xyz"[vert], aspect="equal")
    plt.tight_layout()
    plt.show()
    print(evaluations_line(info))
