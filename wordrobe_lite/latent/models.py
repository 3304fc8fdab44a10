"""Networks of the garment latent space: a DGCNN point-cloud encoder and two CBN UDF decoders (notebook 01).

Architecture after DrapeNet (De Luigi et al., CVPR 2023), which WordRobe (Srivastava et al., CVPR 2024) reuses:

* `DGCNNEncoder`: EdgeConv layers (Wang et al., "Dynamic Graph CNN", 2019) on a *static* kNN graph over xyz,
  edge feature ``[x_j - x_i, x_i] -> Linear -> BatchNorm -> LeakyReLU(0.2) -> max over the k neighbours``,
  widths 64, 64, 128, 256, concatenated, a per-point linear map to the latent, then a global max pool.
* `UDFDecoder`: NeRF positional encoding (Mildenhall et al., 2020) of the query, a residual MLP whose
  normalisation is conditional BatchNorm on the latent (`CBatchNorm`, as in Occupancy Networks), and a logit;
  ``udf = (1 - sigmoid(logit)) * udf_clip``, so the predicted UDF lies in ``[0, udf_clip]`` by construction.
* `GarmentUDF`: encoder + coarse decoder + fine decoder.  **The fine decoder is a residual in logit space**:
  ``fine_logit = coarse_logit + D_fine(x, z)`` and ``udf_fine = (1 - sigmoid(fine_logit)) * udf_clip``.
  Adding in logit space (rather than adding UDF values) keeps the fine UDF inside ``[0, udf_clip]`` whatever
  D_fine outputs, keeps the BCE loss on logits well defined, and, because the last layer of D_fine starts at
  zero, makes the fine prediction start exactly at the coarse one.

BatchNorm everywhere uses batch statistics in ``model.train()`` and running statistics in ``model.eval()``;
decode garments (one at a time, with query batches of any size) in eval mode, where the output of a query
does not depend on the other queries of the batch.  All tensors are in network units (see
`wordrobe_lite.garments.frame`).
"""
from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn


def knn(xyz: torch.Tensor, k: int, chunk: int = 2048) -> torch.Tensor:
    """Indices ``(B, N, k)`` of the k nearest points of each point (itself included), by Euclidean distance.

    Rows are processed in chunks so that ``N = 20k`` points do not need an ``N x N`` distance matrix at once.
    """
    if xyz.ndim != 3 or xyz.shape[-1] != 3:
        raise ValueError(f"expected points of shape (B, N, 3), got {tuple(xyz.shape)}")
    n = xyz.shape[1]
    if k > n:
        raise ValueError(f"k = {k} neighbours but only {n} points per cloud; lower k or sample more points")
    xyz = xyz.detach().float()
    sq = (xyz * xyz).sum(-1)  # (B, N)
    out = []
    for s in range(0, n, chunk):
        q = xyz[:, s:s + chunk]
        d = sq[:, s:s + chunk, None] - 2.0 * q @ xyz.transpose(1, 2) + sq[:, None, :]
        out.append(d.topk(k, dim=-1, largest=False).indices)
    return torch.cat(out, dim=1)


def gather_neighbours(x: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
    """``x[b, idx[b, i, j]]`` for features ``x (B, N, C)`` and indices ``idx (B, N, k)``: ``(B, N, k, C)``."""
    b, n, c = x.shape
    offset = torch.arange(b, device=x.device).view(b, 1, 1) * n
    # index_select: its backward (index_add_) is several times faster on CPU than that of x[idx]
    flat = torch.index_select(x.reshape(b * n, c), 0, (idx + offset).reshape(-1))
    return flat.view(b, n, idx.shape[-1], c)


class EdgeConv(nn.Module):
    """One EdgeConv layer: ``max_j LeakyReLU(BN(W [x_j - x_i, x_i]))`` over the kNN graph.

    Computed *linear first*: with ``W = [W1 | W2]``, ``W [x_j - x_i, x_i] = W1 x_j + (W2 - W1) x_i = n_j + c_i``,
    so both terms are projected once per point (``N`` products instead of ``N k``) and only ``n = W1 x`` is
    gathered over neighbours.  BatchNorm statistics are those of all edges (points x neighbours) before the
    max, as in DGCNN, but the ``(B, N, k, C)`` edge tensor is never normalised: BN is a per-channel affine map
    ``a e + b`` and LeakyReLU is increasing, so ``max_k LReLU(a e_k + b) = LReLU(a max_k e_k + b)`` when
    ``a >= 0`` (``min_k`` when ``a < 0``), and the edge mean/variance follow from per-point sums
    (in-degree-weighted sums of ``n`` and ``n^2``, and ``sum_i c_i . sum_k n_idx(i,k)``).  The running
    statistics are updated exactly as ``nn.BatchNorm1d`` does; `forward_naive` evaluates the textbook form
    (explicit edge features through ``self.bn``) and tests check that both agree, values and gradients.
    """

    def __init__(self, in_dim: int, out_dim: int):
        super().__init__()
        self.in_dim, self.out_dim = in_dim, out_dim
        self.linear = nn.Linear(2 * in_dim, out_dim, bias=False)  # bias is redundant before BatchNorm
        self.bn = nn.BatchNorm1d(out_dim)

    @staticmethod
    def _edge_stats(neigh: torch.Tensor, centre: torch.Tensor, idx: torch.Tensor, g: torch.Tensor):
        """Biased mean and variance over all edges of ``e = g + centre`` (``g = neigh[idx]``), ``e`` unformed."""
        b, n, c = neigh.shape
        k = idx.shape[-1]
        offset = torch.arange(b, device=idx.device).view(b, 1, 1) * n
        deg = torch.bincount((idx + offset).reshape(-1), minlength=b * n).to(neigh.dtype)  # in-degree
        nf, cf = neigh.reshape(b * n, c), centre.reshape(b * n, c)
        n_edges = b * n * k
        mean = (deg @ nf + k * cf.sum(0)) / n_edges
        nsum = g.sum(2).reshape(b * n, c)                                      # sum_k n_idx(i,k)
        sq = (deg @ (nf * nf) + 2.0 * (cf * nsum).sum(0) + k * (cf * cf).sum(0)) / n_edges
        return mean, (sq - mean * mean).clamp_min(0.0), n_edges

    def forward(self, x: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
        w1, w2 = self.linear.weight[:, : self.in_dim], self.linear.weight[:, self.in_dim:]
        proj = x @ torch.cat([w1, w2 - w1], dim=0).t()                   # (B, N, 2 C_out)
        if proj.dtype in (torch.bfloat16, torch.float16):  # autocast: statistics and max in fp32
            proj = proj.float()
        neigh, centre = proj.split(self.out_dim, dim=-1)
        neigh, centre = neigh.contiguous(), centre.contiguous()
        bn = self.bn
        g = gather_neighbours(neigh, idx)                                    # (B, N, k, C)
        if self.training or not bn.track_running_stats:
            mean, var, n_edges = self._edge_stats(neigh, centre, idx, g)
            if self.training and bn.track_running_stats:
                with torch.no_grad():
                    bn.num_batches_tracked += 1
                    m = 1.0 / float(bn.num_batches_tracked) if bn.momentum is None else bn.momentum
                    bn.running_mean.mul_(1 - m).add_(m * mean.detach())
                    bn.running_var.mul_(1 - m).add_(m * var.detach() * n_edges / max(n_edges - 1, 1))
        else:
            mean, var = bn.running_mean, bn.running_var
        scale = torch.rsqrt(var + bn.eps)
        if bn.affine:
            scale = scale * bn.weight
        shift = -mean * scale + (bn.bias if bn.affine else 0.0)
        # the extreme neighbour per channel is found without autograd and then gathered from ``neigh``: the
        # backward is a scatter into (B, N, C) instead of amax's tie-splitting pass over the (B, N, k, C) edges
        with torch.no_grad():
            arg = g.max(dim=2).indices  # (much faster on CPU than argmax over a middle dimension)
            if bool((scale < 0).any()):
                arg = torch.where(scale >= 0, arg, g.min(dim=2).indices)
            nbr = torch.gather(idx, 2, arg)                                  # (B, N, C) point indices
        ext = torch.gather(neigh, 1, nbr)
        return F.leaky_relu((ext + centre) * scale + shift, 0.2)

    def forward_naive(self, x: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
        """The same layer on explicit edge features ``[x_j - x_i, x_i]`` through ``self.bn`` (reference)."""
        xj = gather_neighbours(x, idx)
        xi = x.unsqueeze(2).expand_as(xj)
        e = self.linear(torch.cat([xj - xi, xi], dim=-1))
        b, n, k, c = e.shape
        e = self.bn(e.reshape(b * n * k, c)).view(b, n, k, c)
        return F.leaky_relu(e, 0.2).amax(dim=2)


class DGCNNEncoder(nn.Module):
    """Point cloud ``(B, N, 3)`` -> latent ``(B, latent_dim)`` (DrapeNet's DGCNN with a static graph)."""

    def __init__(self, latent_dim: int = 32, k: int = 20, widths: tuple = (64, 64, 128, 256),
                 latent_norm: bool = False):
        super().__init__()
        self.k = int(k)
        dims = (3,) + tuple(int(w) for w in widths)
        self.convs = nn.ModuleList(EdgeConv(a, b) for a, b in zip(dims[:-1], dims[1:]))
        self.to_latent = nn.Linear(sum(dims[1:]), latent_dim)
        # Optional BatchNorm (no affine) on the pooled code.  The max pool leaves a large common offset and a
        # small spread between garments (std ~0.3 per dimension here); normalised codes let the CBN decoders
        # tell garments apart much sooner (a short CPU training otherwise decodes the "mean garment").  Not
        # in DrapeNet; L_latent then mainly decorrelates the dimensions.
        self.latent_norm = nn.BatchNorm1d(latent_dim, affine=False) if latent_norm else None

    def forward(self, points: torch.Tensor) -> torch.Tensor:
        idx = knn(points, self.k)  # static graph: built once on xyz, shared by all layers
        feats, x = [], points
        for conv in self.convs:
            x = conv(x, idx)
            feats.append(x)
        z = self.to_latent(torch.cat(feats, dim=-1)).amax(dim=1)
        if self.latent_norm is not None and (z.shape[0] > 1 or not self.training):
            z = self.latent_norm(z.float())
        return z


class PositionalEncoding(nn.Module):
    """NeRF encoding ``[x, sin(2^i pi x), cos(2^i pi x)]`` for i < n_freqs: ``3 + 6 n_freqs`` features."""

    def __init__(self, n_freqs: int = 10):
        super().__init__()
        self.n_freqs = int(n_freqs)
        self.register_buffer("freqs", (2.0 ** torch.arange(self.n_freqs)) * math.pi, persistent=False)

    @property
    def out_dim(self) -> int:
        return 3 + 6 * self.n_freqs

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        xf = (x.unsqueeze(-1) * self.freqs).flatten(-2)  # (..., 3 F)
        return torch.cat([x, torch.sin(xf), torch.cos(xf)], dim=-1)


class CBatchNorm(nn.Module):
    """Conditional BatchNorm: ``gamma(z) * BN(h) + beta(z)``, BN without affine, gamma/beta linear in z.

    Initialised to the identity conditioning (gamma = 1, beta = 0), as in Occupancy Networks / DrapeNet.
    Statistics are shared by all queries of all garments of the batch (rows of ``h (B, Q, C)``).
    """

    def __init__(self, latent_dim: int, width: int):
        super().__init__()
        self.bn = nn.BatchNorm1d(width, affine=False)
        self.gamma = nn.Linear(latent_dim, width)
        self.beta = nn.Linear(latent_dim, width)
        nn.init.zeros_(self.gamma.weight)
        nn.init.ones_(self.gamma.bias)
        nn.init.zeros_(self.beta.weight)
        nn.init.zeros_(self.beta.bias)

    def forward(self, h: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        b, q, c = h.shape
        hn = self.bn(h.reshape(b * q, c)).view(b, q, c)
        return hn * self.gamma(z).unsqueeze(1) + self.beta(z).unsqueeze(1)


class CBNResBlock(nn.Module):
    """``h + Linear2(ReLU(CBN2(Linear1(ReLU(CBN1(h, z))), z)))`` with Linear2 zero-initialised."""

    def __init__(self, latent_dim: int, width: int):
        super().__init__()
        self.norm1, self.fc1 = CBatchNorm(latent_dim, width), nn.Linear(width, width)
        self.norm2, self.fc2 = CBatchNorm(latent_dim, width), nn.Linear(width, width)
        nn.init.zeros_(self.fc2.weight)
        nn.init.zeros_(self.fc2.bias)

    def forward(self, h: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        r = self.fc1(F.relu(self.norm1(h, z)))
        return h + self.fc2(F.relu(self.norm2(r, z)))


class UDFDecoder(nn.Module):
    """Queries ``(B, Q, 3)`` and latents ``(B, L)`` -> logits ``(B, Q)`` (positional encoding + CBN ResNet).

    ``zero_output=True`` zero-initialises the output layer (the fine residual decoder starts at 0).
    """

    def __init__(self, latent_dim: int = 32, width: int = 512, n_blocks: int = 5, n_freqs: int = 10,
                 zero_output: bool = False):
        super().__init__()
        self.encoding = PositionalEncoding(n_freqs)
        self.fc_in = nn.Linear(self.encoding.out_dim, width)
        self.blocks = nn.ModuleList(CBNResBlock(latent_dim, width) for _ in range(n_blocks))
        self.norm_out = CBatchNorm(latent_dim, width)
        self.fc_out = nn.Linear(width, 1)
        if zero_output:
            nn.init.zeros_(self.fc_out.weight)
            nn.init.zeros_(self.fc_out.bias)

    def forward(self, queries: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        if queries.ndim != 3 or queries.shape[-1] != 3 or z.ndim != 2 or z.shape[0] != queries.shape[0]:
            raise ValueError(f"expected queries (B, Q, 3) and latents (B, L), got {tuple(queries.shape)} "
                             f"and {tuple(z.shape)}")
        h = self.fc_in(self.encoding(queries))
        for block in self.blocks:
            h = block(h, z)
        return self.fc_out(F.relu(self.norm_out(h, z))).squeeze(-1)


def logits_to_udf(logits: torch.Tensor, udf_clip: float = 0.1) -> torch.Tensor:
    """``(1 - sigmoid(logit)) * udf_clip``: logit +inf is on the surface, -inf at (or beyond) the clip."""
    return torch.sigmoid(-logits) * udf_clip


class GarmentUDF(nn.Module):
    """The garment autoencoder: ``encoder`` (points -> z), ``coarse`` and ``fine`` decoders ((x, z) -> logit).

    ``level="coarse"`` gives D_coarse's UDF; ``level="fine"`` gives the fine UDF whose logit is
    ``coarse_logit + fine_residual`` (see the module docstring for why the residual lives in logit space).
    """

    def __init__(self, latent_dim: int = 32, k: int = 20, encoder_widths: tuple = (64, 64, 128, 256),
                 decoder_width: int = 512, decoder_blocks: int = 5, n_freqs: int = 10, udf_clip: float = 0.1,
                 latent_norm: bool = False):
        super().__init__()
        self.latent_dim, self.udf_clip = int(latent_dim), float(udf_clip)
        self.encoder = DGCNNEncoder(latent_dim, k, encoder_widths, latent_norm)
        self.coarse = UDFDecoder(latent_dim, decoder_width, decoder_blocks, n_freqs)
        self.fine = UDFDecoder(latent_dim, decoder_width, decoder_blocks, n_freqs, zero_output=True)

    @classmethod
    def from_config(cls, config) -> "GarmentUDF":
        """Build from a `wordrobe_lite.config.LatentConfig`."""
        return cls(config.latent_dim, config.k, tuple(config.encoder_widths), config.decoder_width,
                   config.decoder_blocks, config.n_freqs, config.udf_clip, bool(getattr(config, "latent_norm", False)))

    def encode(self, points: torch.Tensor) -> torch.Tensor:
        """Point clouds ``(B, N, 3)`` in network units -> latents ``(B, latent_dim)``."""
        return self.encoder(points)

    def logits(self, z: torch.Tensor, queries: torch.Tensor, level: str = "fine") -> torch.Tensor:
        """Logits ``(B, Q)`` of the coarse or fine UDF at ``queries (B, Q, 3)``."""
        if level not in ("coarse", "fine"):
            raise ValueError(f"level must be 'coarse' or 'fine', got {level!r}")
        out = self.coarse(queries, z)
        if level == "fine":
            out = out + self.fine(queries, z)
        return out

    def udf(self, z: torch.Tensor, queries: torch.Tensor, level: str = "fine") -> torch.Tensor:
        """Predicted UDF ``(B, Q)`` in network units, in ``[0, udf_clip]``."""
        return logits_to_udf(self.logits(z, queries, level), self.udf_clip)

    def forward(self, points: torch.Tensor, queries: torch.Tensor, level: str = "fine") -> torch.Tensor:
        return self.udf(self.encode(points), queries, level)


def udf_and_grad(model: GarmentUDF, z: torch.Tensor, queries: torch.Tensor, level: str = "fine",
                 create_graph: bool = False) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """``(logits (B,Q), udf (B,Q), grad (B,Q,3))``: the UDF and its autograd gradient w.r.t. the queries.

    The gradient points away from the surface (like the ground truth ``normalize(query - closest)``).
    Use ``create_graph=True`` when the gradient enters a loss (double backward).
    """
    with torch.enable_grad():
        q = queries.detach().requires_grad_(True)
        logits = model.logits(z, q, level)
        udf = logits_to_udf(logits.float(), model.udf_clip)
        (grad,) = torch.autograd.grad(udf.sum(), q, create_graph=create_graph)
    return logits, udf, grad
