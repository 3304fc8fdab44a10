"""Figures of the garment latent space (notebooks 01 and 02).

`level_slices` (pure, tested) and `draw_level_slices` show the coarse UDF, the fine UDF and the fine decoder's
logit residual on the side-view plane x = 0 (notebook 01, section 8); `plot_covariance` the covariance of the
training codes (notebook 01, section 10); `plot_part_difference` where a garment and its part twin differ
(notebook 01, section 7); `plot_latent_statistics` compares the code statistics of several models (notebook 02,
section 2); `CachedDecoder` and `front_view` decode each code once and render it in a fixed window (notebook 02).
"""
from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import torch

from ..geometry.frame import to_network
from ..geometry.mesh import to_network_mesh
from ..latent.models import logits_to_udf
from . import render

#: the network cube [-1, 1]^3 in canonical metres, seen from the front (x, y): a window shared by every tile
FRONT_EXTENT = (-0.95, 0.95, -0.05, 1.85)


def section_curves_x0(mesh_m):
    """Cross-section curves of a mesh (canonical metres) with the plane x = 0, in network units as (z, y) arrays."""
    sec = to_network_mesh(mesh_m).section(plane_origin=(0, 0, 0), plane_normal=(1, 0, 0))
    return [] if sec is None else [sec.vertices[ent.points][:, [2, 1]] for ent in sec.entities]


def level_slices(model, z, bounds_m, n: int = 200, margin: float = 0.12) -> dict:
    """The coarse and fine logits of ``model`` for code ``z`` on an ``n x n`` grid of the plane x = 0.

    The window is ``bounds_m`` (a mesh's bounds, canonical metres) in network units, grown by ``margin``.
    Returns ``logit_coarse``, ``logit_fine``, ``udf_coarse``, ``udf_fine`` (rows: y, columns: z) and ``extent``.
    """
    lo, hi = to_network(np.asarray(bounds_m)) + np.array([[-margin], [margin]])
    ys, zs = np.linspace(lo[1], hi[1], n), np.linspace(lo[2], hi[2], n)
    Y, Zg = np.meshgrid(ys, zs, indexing="ij")
    qs = torch.tensor(np.stack([np.zeros(Y.size), Y.ravel(), Zg.ravel()], 1), dtype=torch.float32)[None]
    zt = torch.as_tensor(np.asarray(z), dtype=torch.float32).reshape(1, -1)
    with torch.no_grad():
        lc, lf = (model.logits(zt, qs, lvl)[0].reshape(n, n).numpy() for lvl in ("coarse", "fine"))
    uc, uf = (logits_to_udf(torch.from_numpy(lg)).numpy() for lg in (lc, lf))
    return dict(logit_coarse=lc, logit_fine=lf, udf_coarse=uc, udf_fine=uf, extent=(zs[0], zs[-1], ys[0], ys[-1]))


def draw_level_slices(model, z, gt, gt_coarse, n: int = 200) -> dict:
    """Coarse UDF, fine UDF and logit residual on x = 0 with the sections of ``gt_coarse`` (dashed) and ``gt``."""
    s = level_slices(model, z, gt.bounds, n)
    res = s["logit_fine"] - s["logit_coarse"]
    r = np.abs(res).max()
    panels = [(s["udf_coarse"], "coarse UDF", dict(cmap="viridis", vmin=0, vmax=0.1)),
              (s["udf_fine"], "fine UDF (coarse + residual)", dict(cmap="viridis", vmin=0, vmax=0.1)),
              (res, "logit residual $D_{fine}$", dict(cmap="RdBu_r", vmin=-r, vmax=r))]
    fig, axs = plt.subplots(1, 3, figsize=(12, 4))
    for k, (ax, (img, title, kw)) in enumerate(zip(axs, panels)):
        im = ax.imshow(img, origin="lower", extent=s["extent"], **kw)
        for c in section_curves_x0(gt_coarse):
            ax.plot(c[:, 0], c[:, 1], color="k" if k == 2 else "w", ls="--", lw=1)
        for c in section_curves_x0(gt):
            ax.plot(c[:, 0], c[:, 1], color="orange", lw=1)
        ax.set(title=title, xlabel="z (front ->)", ylabel="y")
        plt.colorbar(im, ax=ax, shrink=0.8)
    plt.tight_layout()
    plt.show()
    return s


def plot_covariance(cov) -> None:
    """The covariance matrix of codes and its diagonal (variance per dimension)."""
    cov = np.asarray(cov)
    m = np.abs(cov).max()
    fig, ax = plt.subplots(1, 2, figsize=(8, 3.2))
    ax[0].imshow(cov, cmap="RdBu_r", vmin=-m, vmax=m)
    ax[0].set_title("covariance of the training codes")
    ax[1].bar(range(len(cov)), np.diag(cov))
    ax[1].set_title("variance per dimension")
    plt.tight_layout()
    plt.show()


def plot_part_difference(points, differs, twin_points, titles, xlim=(-1, 1), ylim=(0.7, 1.9)) -> None:
    """Front scatter of a garment's points (red where its twin differs) beside its twin's points."""
    fig, axs = plt.subplots(1, 2, figsize=(7, 3.2))
    for ax, p, col, title in zip(axs, (points, twin_points), (differs, None), titles):
        ax.scatter(p[:, 0], p[:, 1], s=0.5, c="tab:blue" if col is None else np.where(col, "tab:red", "0.7"))
        ax.set_title(title, fontsize=9)
        ax.set(aspect="equal", xlim=xlim, ylim=ylim)
    plt.tight_layout()
    plt.show()


def plot_latent_statistics(stats: dict, n_codes: int, label: str = "lambda_latent") -> None:
    """Covariance heatmaps (one per model), sorted per-dimension variances and eigenvalue spectra.

    ``stats``: ``{value: edit.latent_statistics(codes)}``; ``n_codes`` bounds the spectrum shown (rank n - 1).
    """
    fig, ax = plt.subplots(2, len(stats), figsize=(5 * len(stats), 8), squeeze=False)
    for k, (key, s) in enumerate(stats.items()):
        c = s.covariance
        m = np.abs(c).max()
        im = ax[0, k].imshow(c, cmap="RdBu_r", vmin=-m, vmax=m)
        ax[0, k].set_title(f"covariance, {label} = {key}\noff-diagonal energy {s.off_diagonal_energy:.2f}")
        fig.colorbar(im, ax=ax[0, k], fraction=0.046)
        ax[1, 0].plot(np.sort(s.variance)[::-1], "o-", label=f"{label} = {key}")
        ax[1, -1].semilogy(np.maximum(s.eigenvalues, 1e-8)[: n_codes - 1], "o-", label=f"{label} = {key}")
    ax[1, 0].set(title="per-dimension variance (sorted)", xlabel="rank of the dimension", ylabel="variance")
    ax[1, -1].set(title="covariance eigenvalues", xlabel="index", ylabel="eigenvalue")
    for a in ax[1]:
        a.legend()
    plt.tight_layout()
    plt.show()


class CachedDecoder:
    """``decode(z, resolution)`` of a `LatentSpace` that decodes each distinct code once (notebook 02).

    Several figures show the same garments; `wordrobe_lite.viz.widgets.interpolation_slider` takes it as its space.
    """

    def __init__(self, space, resolution: int, level=None):
        self.space, self.resolution, self.level, self.meshes = space, int(resolution), level, {}

    def decode(self, z, resolution=None):
        res = self.resolution if resolution is None else int(resolution)
        key = (np.round(np.asarray(z, dtype=np.float64), 9).tobytes(), res)
        if key not in self.meshes:
            self.meshes[key] = self.space.decode(z, resolution=res, level=self.level)
        return self.meshes[key]


def front_view(mesh, size: int, extent=FRONT_EXTENT) -> np.ndarray:
    """A front render of ``mesh`` in a fixed window, or a white tile when the mesh is empty."""
    if len(mesh.faces) == 0:
        return np.full((size, size, 3), 255, np.uint8)
    return render.render_views(mesh, views=("front",), size=size, extent=extent)[0]
