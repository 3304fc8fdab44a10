"""Losses of the garment latent space (DrapeNet, De Luigi et al. CVPR 2023; weights from WordRobe, ECCV 2024).

* `dist_loss`: BCE-with-logits of the predicted logit against ``label = 1 - clip(udf, 0, c) / c``
  (label 1 on the surface, 0 at the clip distance ``c = 0.1`` and beyond).
* `grad_loss`: squared error between the autograd gradient of the predicted UDF w.r.t. the query and the
  ground-truth gradient ``normalize(query - closest point)`` (both point *away* from the surface), only where
  ``0 < label < 1`` (off the surface, where the UDF is not differentiable, and inside the clip distance).
* `latent_loss`: ``|| cov(Z) - I ||_F^2`` over the batch of garment codes, which keeps the codes spread and
  decorrelated so that sampling and interpolating in the latent space stay on the data; either the paper's
  batch formula or an unbiased estimate of the population value (small batches bias the former).
Introduced in notebook 01.
"""
from __future__ import annotations

import torch
import torch.nn.functional as F


def udf_labels(udf: torch.Tensor, udf_clip: float = 0.1) -> torch.Tensor:
    """``1 - clip(udf, 0, udf_clip) / udf_clip``: 1 on the surface, 0 at and beyond the clip distance."""
    return 1.0 - udf.clamp(0.0, udf_clip) / udf_clip


def dist_loss(logits: torch.Tensor, gt_udf: torch.Tensor, udf_clip: float = 0.1) -> torch.Tensor:
    """Mean binary cross-entropy (with logits) of the predicted logits against the UDF labels."""
    return F.binary_cross_entropy_with_logits(logits.float(), udf_labels(gt_udf.float(), udf_clip))


def grad_loss(pred_grad: torch.Tensor, gt_grad: torch.Tensor, gt_udf: torch.Tensor,
              udf_clip: float = 0.1) -> torch.Tensor:
    """Mean over the queries with ``0 < label < 1`` of ``|| pred_grad - gt_grad ||^2`` (sum over xyz).

    Returns 0 (still differentiable) when no query lies strictly inside the band.
    """
    label = udf_labels(gt_udf.float(), udf_clip)
    mask = (label > 0) & (label < 1)
    sq = ((pred_grad.float() - gt_grad.float()) ** 2).sum(-1)
    n = mask.sum()
    if int(n) == 0:
        return sq.sum() * 0.0
    return (sq * mask).sum() / n


def latent_loss(z: torch.Tensor, estimator: str = "batch", queue: torch.Tensor | None = None) -> torch.Tensor:
    """``|| cov(Z) - I ||_F^2`` for latents ``Z (B, L)``, estimated from one batch (and a queue of earlier codes).

    * ``"batch"`` (the paper's formula): the squared Frobenius norm of the batch's unbiased covariance minus I.
      Needs two garments; a batch of one returns 0 (still differentiable).  With B - 1 < L its expectation is
      ``||Sigma - I||^2`` *plus* the estimator's variance (about ``(tr(Sigma)^2 + tr(Sigma^2)) / (B - 1)``), so on
      small batches it also rewards shrinking every code towards the mean, and the gradients of a batch push
      against correlations that only the batch's small size creates.
    * ``"unbiased"``: an unbiased estimate of the *population* ``||Sigma - I||^2 = tr(Sigma^2) - 2 tr(Sigma) + L``
      with ``tr(Sigma^2)`` from the U-statistic of Himeno & Yamada (2014, J. Multivariate Anal.), which averages
      ``((z_a - z_b) . (z_c - z_d))^2 / 4`` over all distinct a, b, c, d in closed form.  Its expected gradient
      is the gradient of the population objective, free of the small-batch bias; it needs B >= 4 and, being an
      estimate, can be negative on a batch.
    * ``queue (M, L)``: codes of earlier steps (no gradient) that join the batch: the batch formula over all
      ``B + M`` codes, whatever ``estimator`` says.  Gradients reach only the batch's codes.
    """
    if z.ndim != 2:
        raise ValueError(f"expected latents of shape (B, L), got {tuple(z.shape)}")
    if estimator not in ("batch", "unbiased"):
        raise ValueError(f"latent_loss estimator must be 'batch' or 'unbiased', got {estimator!r}")
    if queue is not None and len(queue):
        if queue.ndim != 2 or queue.shape[1] != z.shape[1]:
            raise ValueError(f"latent queue of shape {tuple(queue.shape)} does not match latents {tuple(z.shape)}")
        z, estimator = torch.cat([z.float(), queue.detach().float().to(z.device)]), "batch"
    b, l = z.shape
    if b < 2:
        return z.sum() * 0.0
    zc = z.float() - z.float().mean(0, keepdim=True)
    cov = zc.t() @ zc / (b - 1)
    if estimator == "batch":
        return ((cov - torch.eye(l, device=z.device)) ** 2).sum()
    if b < 4:
        raise ValueError(f"the unbiased latent_loss needs a batch of at least 4 garments, got {b}; raise "
                         "batch_size or use estimator='batch'")
    tr_s = torch.diagonal(cov).sum()
    q = (zc.pow(2).sum(1) ** 2).sum() / (b - 1)
    tr_sigma2 = (b - 1) / (b * (b - 2) * (b - 3)) * ((b - 1) * (b - 2) * (cov * cov).sum() + tr_s ** 2 - b * q)
    return tr_sigma2 - 2.0 * tr_s + l


def consistency_loss(z: torch.Tensor, z2: torch.Tensor) -> torch.Tensor:
    """``L_consist``: mean over garments and dimensions of ``(z - z2)^2``, the codes of two disjoint point sets of
    the same garments (B, L) each.

    Not in WordRobe: our addition (results/latent_diagnosis.md).  Without it the encoder's code of a garment moves
    with the points it happens to see about as far as codes of different garments lie apart, because L_latent asks
    for unit variance in every dimension and sampling noise is the cheapest variance there is; the decoders learn
    to ignore such dimensions, but a mapping from text cannot predict them and top-k edits pick them.  Penalising
    the difference asks the variance to come from the garment itself (the invariance idea of SimSiam/BYOL-style
    two-view training, with the covariance term of L_latent keeping the codes from collapsing).
    """
    if z.shape != z2.shape or z.ndim != 2:
        raise ValueError(f"consistency_loss takes two (B, L) latents of one shape, got {tuple(z.shape)} and "
                         f"{tuple(z2.shape)}")
    return (z.float() - z2.float()).pow(2).mean()
