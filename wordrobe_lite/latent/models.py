"""Networks of the garment latent space: a DGCNN point-cloud encoder and two UDF decoders (notebook 01).

Architecture after DrapeNet (De Luigi et al., CVPR 2023), which WordRobe (Srivastava et al., ECCV 2024) reuses:

* `DGCNNEncoder`: EdgeConv layers (Wang et al., "Dynamic Graph CNN", 2019) on a *static* kNN graph over xyz,
  edge feature ``[x_j - x_i, x_i] -> Linear -> BatchNorm -> LeakyReLU(0.2) -> max over the k neighbours``,
  widths 64, 64, 128, 256, concatenated, a per-point linear map to the latent, then a global max pool.
* `UDFDecoder`: NeRF positional encoding (Mildenhall et al., 2020) of the query, a residual MLP whose
  normalisation is conditional BatchNorm on the latent (`CBatchNorm`, as in Occupancy Networks), and a logit;
  ``udf = (1 - sigmoid(logit)) * udf_clip``, so the predicted UDF lies in ``[0, udf_clip]`` by construction.
* `GridUDFDecoder` (``LatentConfig.decoder = "grid"``): the latent decoded once per garment into a small 3D
  feature grid; each query costs a trilinear lookup and a tiny MLP (same ``(queries, z) -> logit`` contract).
* `GarmentUDF`: encoder + coarse decoder + fine decoder (both CBN or both grid), built from a `LatentConfig`.
  **The fine decoder is a residual in logit space**:
  ``fine_logit = coarse_logit + D_fine(x, z)`` and ``udf_fine = (1 - sigmoid(fine_logit)) * udf_clip``.
  Adding in logit space (rather than adding UDF values) keeps the fine UDF inside ``[0, udf_clip]`` whatever
  D_fine outputs, keeps the BCE loss on logits well defined, and, because the last layer of D_fine starts at
  zero, makes the fine prediction start exactly at the coarse one.

BatchNorm everywhere uses batch statistics in ``model.train()`` and running statistics in ``model.eval()``;
decode garments (one at a time, with query batches of any size) in eval mode, where the output of a query
does not depend on the other queries of the batch.  All tensors are in network units (see
`wordrobe_lite.geometry.frame`).
"""
from __future__ import annotations

import math

import numpy as np
import torch
import torch.nn.functional as F
from scipy.spatial import cKDTree
from torch import nn


def knn(xyz: torch.Tensor, k: int, chunk: int = 2048, method: str = "auto") -> torch.Tensor:
    """Indices ``(B, N, k)`` of the k nearest points of each point (itself included), nearest first.

    ``method``: ``"kdtree"`` (scipy's cKDTree, exact distances; the CPU default: ~30x faster than the dense
    distance matrix at N = 1024), ``"dense"`` (``|q|^2 - 2 q.x + |x|^2`` and topk, rows in chunks so that
    ``N = 20k`` points do not need an ``N x N`` matrix at once; the default on a GPU), or ``"auto"``.
    The graph carries no gradient.
    """
    if xyz.ndim != 3 or xyz.shape[-1] != 3:
        raise ValueError(f"expected points of shape (B, N, 3), got {tuple(xyz.shape)}")
    n = xyz.shape[1]
    if k > n:
        raise ValueError(f"k = {k} neighbours but only {n} points per cloud; lower k or sample more points")
    if method not in ("auto", "kdtree", "dense"):
        raise ValueError(f"unknown knn method {method!r}; choose 'auto', 'kdtree' or 'dense'")
    if method == "kdtree" or (method == "auto" and xyz.device.type == "cpu"):
        pts = xyz.detach().cpu().double().numpy()
        out = [cKDTree(c).query(c, k=k)[1].reshape(n, k) for c in pts]
        return torch.from_numpy(np.stack(out)).to(device=xyz.device, dtype=torch.long)
    xyz = xyz.detach().float()
    sq = (xyz * xyz).sum(-1)  # (B, N)
    out = []
    for s in range(0, n, chunk):
        q = xyz[:, s:s + chunk]
        d = sq[:, s:s + chunk, None] - 2.0 * q @ xyz.transpose(1, 2) + sq[:, None, :]
        out.append(d.topk(k, dim=-1, largest=False, sorted=True).indices)
    return torch.cat(out, dim=1)


class Graph:
    """The static kNN graph of a batch of clouds, shared by every EdgeConv layer of one forward pass.

    ``idx (B, N, k)`` neighbour indices; ``flat (B N k,)`` the same as rows of the flattened ``(B N, C)``
    features; ``deg (B N,)`` in-degrees; ``adj``: the sparse ``(B N) x (B N)`` adjacency (row i has a 1 at each
    neighbour of i), built on first use, so that ``sum_k x[idx[i, k]] = (adj @ x)[i]`` is one sparse product
    whose backward is another (instead of a gather of all ``B N k`` edges and its scatter).
    """

    def __init__(self, idx: torch.Tensor):
        self.idx = idx
        b, n, k = idx.shape
        offset = torch.arange(b, device=idx.device).view(b, 1, 1) * n
        self.flat = (idx + offset).reshape(-1)
        self.deg = torch.bincount(self.flat, minlength=b * n)
        self._adj = None

    def adj(self, dtype) -> torch.Tensor:
        if self._adj is None or self._adj.dtype != dtype:
            b, n, k = self.idx.shape
            cols = self.flat.view(b * n, k).sort(dim=1).values.reshape(-1)   # coalesced order: rows, then columns
            rows = torch.arange(b * n, device=cols.device).repeat_interleave(k)
            self._adj = torch.sparse_coo_tensor(torch.stack([rows, cols]), torch.ones(cols.numel(), dtype=dtype,
                                                device=cols.device), (b * n, b * n), is_coalesced=True,
                                                check_invariants=False)
        return self._adj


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
    def _edge_stats(neigh: torch.Tensor, centre: torch.Tensor, graph: Graph):
        """Biased mean and variance over all edges of ``e = neigh[j] + centre[i]``, edges never formed: the
        in-degree-weighted sums of ``neigh`` and ``neigh^2`` and the cross term ``sum_i c_i . (adj @ neigh)_i``."""
        b, n, c = neigh.shape
        k = graph.idx.shape[-1]
        nf, cf = neigh.reshape(b * n, c), centre.reshape(b * n, c)
        # shifted by constants (the per-channel means of neigh and centre, without gradient): the variance is
        # shift-invariant, and E[e^2] - E[e]^2 loses far fewer digits to cancellation in fp32 around 0
        s_n, s_c = nf.detach().mean(0), cf.detach().mean(0)
        nf, cf = nf - s_n, cf - s_c
        deg = graph.deg.to(neigh.dtype)
        n_edges = b * n * k
        mean = (deg @ nf + k * cf.sum(0)) / n_edges
        nsum = torch.sparse.mm(graph.adj(neigh.dtype), nf)                   # sum_k n_idx(i,k)
        sq = (deg @ (nf * nf) + 2.0 * (cf * nsum).sum(0) + k * (cf * cf).sum(0)) / n_edges
        return mean + s_n + s_c, (sq - mean * mean).clamp_min(0.0), n_edges

    @staticmethod
    def _extreme_neighbour(neigh: torch.Tensor, graph: Graph, largest: bool) -> torch.Tensor:
        """``(B, N, C)`` point index of the neighbour with the largest (smallest) ``neigh`` per channel.

        The gathered edges of a block of points are read as a channels-last ``(points, C, k, 1)`` image, whose
        max pool with indices is a vectorised kernel (several times faster on CPU than ``max`` over a middle
        dimension); blocks of ~2.5 MB of edges stay in cache (the whole ``(B, N, k, C)`` tensor would not).
        """
        b, n, c = neigh.shape
        k = graph.idx.shape[-1]
        rows = max(128, 2 ** 16 // c)
        with torch.no_grad():
            nf = neigh.reshape(b * n, c) if largest else -neigh.reshape(b * n, c)
            arg = torch.empty(b * n, c, dtype=torch.long, device=neigh.device)
            for s in range(0, b * n, rows):
                g = torch.index_select(nf, 0, graph.flat[s * k:(s + rows) * k]).view(-1, k, 1, c)
                arg[s:s + rows] = F.max_pool2d(g.permute(0, 3, 1, 2), (k, 1), return_indices=True)[1].view(-1, c)
            return torch.gather(graph.idx, 2, arg.view(b, n, c))

    def forward(self, x: torch.Tensor, graph) -> torch.Tensor:
        """``x (B, N, C_in)``, ``graph`` a `Graph` (or its ``(B, N, k)`` indices) -> ``(B, N, C_out)``."""
        graph = graph if isinstance(graph, Graph) else Graph(graph)
        w1, w2 = self.linear.weight[:, : self.in_dim], self.linear.weight[:, self.in_dim:]
        proj = x @ torch.cat([w1, w2 - w1], dim=0).t()                   # (B, N, 2 C_out)
        if proj.dtype in (torch.bfloat16, torch.float16):  # autocast: statistics and max in fp32
            proj = proj.float()
        neigh, centre = proj.split(self.out_dim, dim=-1)
        neigh, centre = neigh.contiguous(), centre.contiguous()
        bn = self.bn
        if self.training or not bn.track_running_stats:
            with torch.autocast(neigh.device.type, enabled=False):   # statistics in fp32 under autocast too
                mean, var, n_edges = self._edge_stats(neigh, centre, graph)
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
        nbr = self._extreme_neighbour(neigh, graph, largest=True)
        negative = scale.detach() < 0
        if bool(negative.any()):
            nbr = torch.where(negative, self._extreme_neighbour(neigh, graph, largest=False), nbr)
        ext = torch.gather(neigh, 1, nbr)
        return F.leaky_relu(torch.addcmul(shift, ext + centre, scale), 0.2)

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
                 latent_norm: bool = False, head: int = 0):
        super().__init__()
        self.k = int(k)
        dims = (3,) + tuple(int(w) for w in widths)
        self.convs = nn.ModuleList(EdgeConv(a, b) for a, b in zip(dims[:-1], dims[1:]))
        self.to_latent = nn.Linear(sum(dims[1:]), latent_dim)
        # Optional residual MLP head of width ``head`` (not in DrapeNet): per-point features -> Linear ->
        # LeakyReLU -> max pool -> MLP, added to the pooled code.  The paper's readout makes each code dimension
        # the max over points of ONE linear function of the point features; the head makes it a learnt function
        # of many pooled features (the shipped encoder underfit its inversion task without it:
        # results/latent_diagnosis.md, "Why do unseen categories fail?").  Its last layer starts at zero, so adding it to a trained
        # encoder changes nothing until it is trained (the cycle stage, `CycleConfig.head`).
        self.head_in = self.head_out = None
        if int(head) > 0:
            self.head_in = nn.Linear(sum(dims[1:]), int(head))
            self.head_out = nn.Sequential(nn.Linear(int(head), int(head)), nn.LeakyReLU(0.2),
                                          nn.Linear(int(head), latent_dim))
            nn.init.zeros_(self.head_out[-1].weight)
            nn.init.zeros_(self.head_out[-1].bias)
        # Optional BatchNorm (no affine) on the pooled code.  The max pool leaves a large common offset and a
        # small spread between garments (std ~0.3 per dimension here); normalised codes let the CBN decoders
        # tell garments apart much sooner (a short CPU training otherwise decodes the "mean garment").  Not
        # in DrapeNet; L_latent then mainly decorrelates the dimensions.
        self.latent_norm = nn.BatchNorm1d(latent_dim, affine=False) if latent_norm else None

    def forward(self, points: torch.Tensor) -> torch.Tensor:
        graph = Graph(knn(points, self.k))  # static graph: built once on xyz, shared by all layers
        feats, x = [], points
        for conv in self.convs:
            x = conv(x, graph)
            feats.append(x)
        z = _per_point_linear(self.to_latent, feats).amax(dim=1)
        if self.head_in is not None:
            z = z + self.head_out(F.leaky_relu(_per_point_linear(self.head_in, feats), 0.2).amax(dim=1))
        if self.latent_norm is not None and (z.shape[0] > 1 or not self.training):
            z = self.latent_norm(z.float())
        return z


def _per_point_linear(linear: nn.Linear, feats: list) -> torch.Tensor:
    """``linear`` of the concatenated per-point features ``feats``, as one product per layer (no (B, N, sum of
    widths) copy)."""
    w, cols = linear.weight, 0
    h = linear.bias
    for f in feats:
        h = h + f @ w[:, cols:cols + f.shape[-1]].t()
        cols += f.shape[-1]
    return h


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


def _check_decoder_inputs(queries: torch.Tensor, z: torch.Tensor) -> None:
    if queries.ndim != 3 or queries.shape[-1] != 3 or z.ndim != 2 or z.shape[0] != queries.shape[0]:
        raise ValueError(f"expected queries (B, Q, 3) and latents (B, L), got {tuple(queries.shape)} "
                         f"and {tuple(z.shape)}")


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

    def folded(self, z: torch.Tensor):
        """``queries (1, Q, 3) -> logits (1, Q)`` for one latent ``z (1, L)`` in eval mode, as a plain GEMM chain.

        With z fixed and running statistics, every (conditional) BatchNorm is a per-channel affine map
        ``a * h + c``.  The one inside each residual block (after ``fc1``) is folded into ``fc1``'s weights; the
        one before ``fc1`` acts on the residual stream, which the skip connection needs unscaled, so it stays
        one fused ``addcmul``; the output one is folded into ``fc_out``.  Agrees with `forward` to float
        rounding (tests); several times faster on a CPU (``bench/decode.py``).
        """
        if self.training:
            raise RuntimeError("folded decoding needs eval mode (running BatchNorm statistics): call model.eval()")

        def affine(norm):
            bn = norm.bn
            a = norm.gamma(z)[0] * torch.rsqrt(bn.running_var + bn.eps)
            return a, norm.beta(z)[0] - a * bn.running_mean

        w_in, b_in = self.fc_in.weight.t().contiguous(), self.fc_in.bias
        blocks = []
        for blk in self.blocks:
            a1, c1 = affine(blk.norm1)
            a2, c2 = affine(blk.norm2)
            w1 = (blk.fc1.weight * a2[:, None]).t().contiguous()        # norm2 folded into fc1
            b1 = blk.fc1.bias * a2 + c2
            blocks.append((a1, c1, w1, b1, blk.fc2.weight.t().contiguous(), blk.fc2.bias))
        ao, co = affine(self.norm_out)
        w_out = self.fc_out.weight[0]

        def fn(queries: torch.Tensor) -> torch.Tensor:
            x = self.encoding(queries[0])
            h = torch.addmm(b_in, x, w_in)
            for a1, c1, w1, b1, w2, b2 in blocks:
                r = torch.relu(torch.addmm(b1, torch.relu(torch.addcmul(c1, h, a1)), w1))
                h = torch.addmm(h + b2, r, w2)
            out = torch.relu(torch.addcmul(co, h, ao)) @ w_out + self.fc_out.bias
            return out.unsqueeze(0)

        return fn

    def forward(self, queries: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        _check_decoder_inputs(queries, z)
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

    def __init__(self, config):
        """The networks of a `wordrobe_lite.config.LatentConfig`: its architecture fields ``latent_dim``, ``k``,
        ``encoder_widths``, ``latent_norm``, ``encoder_head``, ``decoder`` ("cbn" or "grid"), ``decoder_width``,
        ``decoder_blocks``, ``n_freqs``, ``udf_clip`` and, for grid decoders, ``grid_res``, ``grid_channels``,
        ``grid_width``, ``grid_freqs``."""
        super().__init__()
        latent_dim = int(config.latent_dim)
        self.latent_dim, self.udf_clip = latent_dim, float(config.udf_clip)
        self.encoder = DGCNNEncoder(latent_dim, config.k, tuple(config.encoder_widths),
                                    bool(getattr(config, "latent_norm", False)), int(getattr(config, "encoder_head", 0)))
        decoder = getattr(config, "decoder", "cbn")
        self.decoder_kind = decoder
        if decoder == "cbn":
            width, blocks, n_freqs = config.decoder_width, config.decoder_blocks, config.n_freqs
            self.coarse = UDFDecoder(latent_dim, width, blocks, n_freqs)
            self.fine = UDFDecoder(latent_dim, width, blocks, n_freqs, zero_output=True)
        elif decoder == "grid":
            res = tuple(config.grid_res)
            ch = config.grid_channels
            ch = (ch, ch) if isinstance(ch, int) else tuple(ch)
            g = {"width": config.grid_width, "n_freqs": config.grid_freqs}
            self.coarse = GridUDFDecoder(latent_dim, res[0], ch[0], **g)
            self.fine = GridUDFDecoder(latent_dim, res[1], ch[1], zero_output=True, **g)
        else:
            raise ValueError(f"decoder must be 'cbn' or 'grid', got {decoder!r}")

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

    def logit_function(self, z: torch.Tensor, level: str = "fine"):
        """``queries (1, Q, 3) -> logits (1, Q)`` for ONE fixed latent ``z (1, L)``, for decoding in eval mode.

        Grid decoders decode their feature grids once here (not once per chunk of queries).
        """
        if level not in ("coarse", "fine"):
            raise ValueError(f"level must be 'coarse' or 'fine', got {level!r}")
        if self.decoder_kind != "grid":
            if self.training:
                return lambda q: self.logits(z, q, level)
            fns = [self.coarse.folded(z)] + ([self.fine.folded(z)] if level == "fine" else [])
            return lambda q: sum(f(q) for f in fns)
        decs = [self.coarse] + ([self.fine] if level == "fine" else [])
        grids = [d.feature_blocks(z) for d in decs]
        return lambda q: sum(d.query(g, q) for d, g in zip(decs, grids))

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


# ------------------------------------------------------------------------------------------- grid decoder
_CORNERS = torch.tensor([[dx, dy, dz] for dx in (0, 1) for dy in (0, 1) for dz in (0, 1)])


def trilinear(grid: torch.Tensor, queries: torch.Tensor) -> torch.Tensor:
    """Features ``(B, Q, C)`` of ``grid (B, C, R, R, R)`` (axes x, y, z; nodes on [-1, 1], ends included) at
    ``queries (B, Q, 3)``, trilinearly interpolated and clamped to the cube.

    ``grid`` may also be in the *blocked* layout ``(B, R/2, R/2, R/2, 2, 2, 2, C)`` that a voxel shuffle
    produces before its interleaving copy (`GridUDFDecoder.feature_blocks`): node ``(X, Y, Z)`` is then block
    ``(X//2, Y//2, Z//2)``, entry ``(X%2, Y%2, Z%2)``; only the gather's row arithmetic changes.

    Written with one gather instead of ``F.grid_sample`` because training needs the *second* derivative (the
    gradient loss differentiates d udf / d query once more), which ``grid_sample`` does not implement in 3D.
    """
    blocked = grid.ndim == 8
    if blocked:
        b, c, r = grid.shape[0], grid.shape[-1], 2 * grid.shape[1]
    else:
        b, c, r = grid.shape[0], grid.shape[1], grid.shape[2]
    u = ((queries.float() + 1.0) * 0.5 * (r - 1)).clamp(0.0, r - 1 - 1e-4)
    i0 = u.detach().floor()
    t = u - i0                                            # (B, Q, 3), differentiable in the query
    corners = _CORNERS.to(grid.device)                    # (8, 3)
    node = i0.long().unsqueeze(2) + corners               # (B, Q, 8, 3)
    base = (torch.arange(b, device=grid.device) * (r ** 3)).view(b, 1, 1)
    if blocked:
        hi, lo = node // 2, node % 2
        h = r // 2
        idx = (((hi[..., 0] * h + hi[..., 1]) * h + hi[..., 2]) * 8
               + (lo[..., 0] * 4 + lo[..., 1] * 2 + lo[..., 2]) + base)
        flat = grid.reshape(b * r ** 3, c)
    else:
        idx = (node[..., 0] * r + node[..., 1]) * r + node[..., 2] + base
        flat = grid.permute(0, 2, 3, 4, 1).reshape(b * r ** 3, c)
    f = torch.index_select(flat, 0, idx.reshape(-1)).view(b, -1, 8, c)
    tc = t.unsqueeze(2)                                   # (B, Q, 1, 3)
    w = torch.where(corners.bool(), tc, 1.0 - tc).prod(-1)  # (B, Q, 8)
    return (w.unsqueeze(-1) * f).sum(2)


class GridUDFDecoder(nn.Module):
    """A CPU-efficient UDF decoder: the latent is decoded ONCE per garment into a small 3D feature grid; each
    query then costs a trilinear lookup and a tiny MLP (same ``(queries, z) -> logit`` contract as `UDFDecoder`).

    After the feature-grid decoders of Convolutional Occupancy Networks (Peng et al., ECCV 2020) and IF-Net /
    NDF (Chibane et al., 2020), but driven by the global garment code alone.  ``z -> Linear -> 4^3 grid``, then
    transposed convolutions (kernel 4, stride 2) up to 16^3, then "voxel shuffle" upsamplings (kernel 2, stride
    2: one GEMM each, cheap on a CPU) up to ``grid_res``.  Per query it costs ~100x fewer FLOPs than the CBN
    MLP, which is what makes a useful training budget fit on a 2-core CPU (notebook 01).
    """

    def __init__(self, latent_dim: int = 32, grid_res: int = 32, channels: int = 16, width: int = 64,
                 n_freqs: int = 4, zero_output: bool = False):
        super().__init__()
        if grid_res < 16 or grid_res & (grid_res - 1):
            raise ValueError(f"grid_res must be a power of two >= 16, got {grid_res}")
        self.grid_res, self.channels = int(grid_res), int(channels)
        n_shuffle = int(math.log2(grid_res // 16))
        conv_w = [128, 64, 32]                                        # 4^3, 8^3, 16^3
        shuf_w = [max(channels, 32 // 2 ** (i + 1)) for i in range(n_shuffle)]
        if n_shuffle:
            shuf_w[-1] = channels
        else:
            conv_w[-1] = channels
        self.conv_widths = conv_w
        self.fc = nn.Linear(latent_dim, conv_w[0] * 64)
        self.ups = nn.ModuleList(nn.ConvTranspose3d(a, b, 4, stride=2, padding=1)
                                 for a, b in zip(conv_w[:-1], conv_w[1:]))
        self.shuffles = nn.ModuleList(nn.Linear(a, 8 * b) for a, b in zip([conv_w[-1]] + shuf_w[:-1], shuf_w))
        self.encoding = PositionalEncoding(n_freqs)
        self.mlp = nn.Sequential(nn.Linear(channels + self.encoding.out_dim, width), nn.ReLU(),
                                 nn.Linear(width, width), nn.ReLU())
        self.fc_out = nn.Linear(width, 1)
        if zero_output:
            nn.init.zeros_(self.fc_out.weight)
            nn.init.zeros_(self.fc_out.bias)

    def _conv_grid(self, z: torch.Tensor) -> torch.Tensor:
        """``(B, C, 16, 16, 16)``: the code through the linear map and the transposed convolutions."""
        h = self.fc(z).view(z.shape[0], self.conv_widths[0], 4, 4, 4)
        for up in self.ups:
            h = up(F.leaky_relu(h, 0.2))
        return h

    def feature_blocks(self, z: torch.Tensor) -> torch.Tensor:
        """The feature grids of latents ``z (B, L)`` as `trilinear` reads them fastest (decode once, query many
        times): the blocked layout ``(B, R/2, R/2, R/2, 2, 2, 2, C)`` of the last voxel shuffle, or
        ``(B, C, R, R, R)`` when there is none.  `feature_grid` is the same grid in the plain layout.

        The voxel shuffles work channels-last (``(B, R, R, R, C)``): each is one GEMM; the grid of the last one
        is never interleaved (a copy of the largest tensor of the decoder, forwards and backwards)."""
        b = z.shape[0]
        h = self._conv_grid(z)
        if not self.shuffles:
            return h
        h = h.permute(0, 2, 3, 4, 1)                                            # (B, R, R, R, C)
        for i, lin in enumerate(self.shuffles):  # (B, R, R, R, C) -> (B, 2R, 2R, 2R, C'): a voxel per 2x2x2 block
            r, c2 = h.shape[1], lin.out_features // 8
            h = lin(F.leaky_relu(h, 0.2)).view(b, r, r, r, 2, 2, 2, c2)       # blocked
            if i < len(self.shuffles) - 1:
                h = h.permute(0, 1, 4, 2, 5, 3, 6, 7).reshape(b, 2 * r, 2 * r, 2 * r, c2)
        return h

    def feature_grid(self, z: torch.Tensor) -> torch.Tensor:
        """``(B, C, R, R, R)`` feature grids of latents ``z (B, L)`` (`feature_blocks`, interleaved)."""
        h = self.feature_blocks(z)
        if h.ndim == 5:
            return h
        b, r, c = h.shape[0], 2 * h.shape[1], h.shape[-1]
        return h.permute(0, 7, 1, 4, 2, 5, 3, 6).reshape(b, c, r, r, r)

    def query(self, grid: torch.Tensor, queries: torch.Tensor) -> torch.Tensor:
        """Logits ``(B, Q)`` at ``queries (B, Q, 3)`` from precomputed feature grids (either layout)."""
        return self._head(trilinear(grid, queries), queries)

    def _head(self, feats: torch.Tensor, queries: torch.Tensor) -> torch.Tensor:
        """Logits ``(B, Q)`` from the features ``(B, Q, C)`` at ``queries`` and their positional encoding."""
        h = self.mlp(torch.cat([feats, self.encoding(queries.float())], dim=-1))
        return self.fc_out(h).squeeze(-1)

    def local_features(self, z: torch.Tensor, queries: torch.Tensor) -> torch.Tensor:
        """The trilinear features ``(B, Q, C)`` at ``queries (B, Q, 3)`` that `trilinear` reads from
        `feature_grid`, computed at the grid nodes the queries touch only.

        A voxel shuffle gives each node its features from its parent alone (one linear map of the parent's
        features), so a node at ``grid_res`` depends on one ancestor per coarser level up to the 16^3 grid of the
        transposed convolutions.  Few queries (a code fit's batch) then need a few thousand nodes instead of the
        whole grid: at 128^3 a fitting step is several times cheaper, forwards and backwards.  Equal to
        ``trilinear(feature_grid(z), queries)`` up to float rounding."""
        b, q = queries.shape[0], queries.shape[1]
        h = self._conv_grid(z)
        r = self.grid_res
        u = ((queries.float() + 1.0) * 0.5 * (r - 1)).clamp(0.0, r - 1 - 1e-4)
        i0 = u.detach().floor()
        t = u - i0
        corners = _CORNERS.to(z.device)
        node = (i0.long().unsqueeze(2) + corners).reshape(-1, 3)                      # (B*Q*8, 3)
        batch = torch.arange(b, device=z.device).repeat_interleave(q * 8)
        levels = []                        # from the finest: (unique nodes (N, 3), their batch, index of each input)
        res = r
        for _ in range(len(self.shuffles) + 1):
            key = ((batch * res + node[:, 0]) * res + node[:, 1]) * res + node[:, 2]
            uniq, inverse = torch.unique(key, return_inverse=True)
            zz, yy = uniq % res, (uniq // res) % res
            xx, bb = (uniq // res ** 2) % res, uniq // res ** 3
            levels.append((torch.stack([xx, yy, zz], 1), bb, inverse))
            node, batch, res = levels[-1][0] // 2, bb, res // 2
        coords, bb, _ = levels[-1]                                                  # the 16^3 grid's nodes
        feats = h.permute(0, 2, 3, 4, 1)[bb, coords[:, 0], coords[:, 1], coords[:, 2]]
        for i, lin in enumerate(self.shuffles):                  # down the levels: parent -> its 8 children
            coords, _, _ = levels[-2 - i]
            parent = levels[-1 - i][2]
            out = lin(F.leaky_relu(feats, 0.2)).view(feats.shape[0], 8, -1)
            sub = (coords[:, 0] % 2) * 4 + (coords[:, 1] % 2) * 2 + coords[:, 2] % 2
            feats = out[parent, sub]
        f = feats[levels[0][2]].view(b, q, 8, -1)
        w = torch.where(corners.bool(), t.unsqueeze(2), 1.0 - t.unsqueeze(2)).prod(-1)
        return (w.unsqueeze(-1) * f).sum(2)

    def forward(self, queries: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        _check_decoder_inputs(queries, z)
        if not self.training and self.shuffles and 64 * queries.shape[0] * queries.shape[1] < self.grid_res ** 3:
            return self._head(self.local_features(z, queries), queries)   # few queries: the nodes they touch
        return self.query(self.feature_blocks(z), queries)
