"""Networks of the latent space: EdgeConv maths, encoder invariances, CBN decoders, train/eval BatchNorm."""
from __future__ import annotations

import dataclasses
import math

import pytest
import torch

from wordrobe_lite.config import LatentConfig
from wordrobe_lite.latent.models import (CBatchNorm, DGCNNEncoder, EdgeConv, GarmentUDF, PositionalEncoding,
                                         UDFDecoder, knn, logits_to_udf, udf_and_grad)


def _cloud(b=2, n=64, seed=0):
    g = torch.Generator().manual_seed(seed)
    return torch.rand(b, n, 3, generator=g) * 2 - 1


def test_knn_matches_brute_force_and_includes_self():
    x = _cloud(2, 50)
    idx = knn(x, 5, chunk=7)  # chunking must not change the answer
    d = torch.cdist(x, x)
    ref = d.topk(5, dim=-1, largest=False).indices
    assert torch.equal(torch.sort(idx, -1).values, torch.sort(ref, -1).values)
    assert (idx[..., 0] == torch.arange(50)).all()  # nearest point is the point itself
    with pytest.raises(ValueError, match="k = 60"):
        knn(x, 60)


def test_knn_kdtree_and_dense_distance_matrix_agree():
    """The CPU default (scipy's k-d tree) and the GPU default (distance matrix + topk) give one graph."""
    x = _cloud(3, 400, seed=1)
    tree, dense = knn(x, 10, method="kdtree"), knn(x, 10, method="dense", chunk=128)
    assert tree.shape == dense.shape == (3, 400, 10) and tree.dtype == torch.long
    assert torch.equal(torch.sort(tree, -1).values, torch.sort(dense, -1).values)
    d = torch.gather(torch.cdist(x, x), 2, tree)
    assert (d[..., 1:] >= d[..., :-1]).all()        # nearest first
    with pytest.raises(ValueError, match="knn method"):
        knn(x, 3, method="ball")


@pytest.mark.parametrize("train", [True, False])
@pytest.mark.parametrize("momentum", [0.1, None])
def test_edgeconv_linear_first_equals_naive_form(train, momentum):
    """The fast layer (projection first, BN folded after the max) == explicit edges through nn.BatchNorm1d."""
    import copy

    torch.manual_seed(0)
    conv = EdgeConv(5, 16).double()
    conv.bn.momentum = momentum
    with torch.no_grad():  # some channels with a negative BN scale take the min over neighbours
        conv.bn.weight.uniform_(-1.5, 1.5)
        conv.bn.bias.uniform_(-0.5, 0.5)
    conv.train(train)
    if not train:  # non-trivial running statistics
        conv.bn.running_mean.uniform_(-1, 1)
        conv.bn.running_var.uniform_(0.5, 2)
    ref_conv = copy.deepcopy(conv)
    x = torch.randn(2, 40, 5, dtype=torch.float64, requires_grad=True)
    idx = knn(x[..., :3], 6)
    for _ in range(2):  # twice: the running statistics must evolve alike
        fast = conv(x, idx)
        ref = ref_conv.forward_naive(x, idx)
    assert fast.shape == (2, 40, 16)
    torch.testing.assert_close(fast, ref, rtol=1e-10, atol=1e-10)
    for name in ("running_mean", "running_var", "num_batches_tracked"):
        torch.testing.assert_close(getattr(conv.bn, name), getattr(ref_conv.bn, name), rtol=1e-10, atol=1e-12)
    params = [x, conv.linear.weight, conv.bn.weight, conv.bn.bias]
    ref_params = [x, ref_conv.linear.weight, ref_conv.bn.weight, ref_conv.bn.bias]
    g_fast = torch.autograd.grad(fast.square().sum(), params)
    g_ref = torch.autograd.grad(ref.square().sum(), ref_params)
    for a, b in zip(g_fast, g_ref):
        torch.testing.assert_close(a, b, rtol=1e-8, atol=1e-9)


def test_edgeconv_batchnorm_is_over_edges_before_the_max():
    torch.manual_seed(0)
    conv = EdgeConv(3, 8).train()
    x = _cloud(2, 30)
    idx = knn(x, 4)
    conv(x, idx)
    # running mean after one step = 0.1 * mean of the edge features over all B*N*k edges
    w1, w2 = conv.linear.weight[:, :3], conv.linear.weight[:, 3:]
    from wordrobe_lite.latent.models import gather_neighbours

    edges = gather_neighbours(x, idx) @ w1.t() + (x @ (w2 - w1).t()).unsqueeze(2)
    torch.testing.assert_close(conv.bn.running_mean, 0.1 * edges.reshape(-1, 8).mean(0).detach())


def test_encoder_shape_and_point_order_invariance():
    torch.manual_seed(0)
    enc = DGCNNEncoder(latent_dim=32, k=8, widths=(16, 16, 32, 32)).eval()
    x = _cloud(3, 100)
    z = enc(x)
    assert z.shape == (3, 32) and torch.isfinite(z).all()
    perm = torch.randperm(100)
    torch.testing.assert_close(enc(x[:, perm]), z, rtol=1e-5, atol=1e-5)
    # the encoding of one garment does not depend on the others in eval mode
    torch.testing.assert_close(enc(x[1:2]), z[1:2], rtol=1e-5, atol=1e-5)


def test_positional_encoding_dims_and_values():
    pe = PositionalEncoding(10)
    assert pe.out_dim == 63
    x = torch.tensor([[0.3, -0.5, 1.0]])
    out = pe(x)
    assert out.shape == (1, 63)
    torch.testing.assert_close(out[0, :3], x[0])
    # frequency i of coordinate c sits at 3 + 10 c + i (sines) and 33 + 10 c + i (cosines)
    assert out[0, 3 + 0 + 2].item() == pytest.approx(math.sin(4 * math.pi * 0.3), abs=1e-5)
    assert out[0, 33 + 10 + 1].item() == pytest.approx(math.cos(2 * math.pi * -0.5), abs=1e-5)
    assert out[0, 3 + 20 + 0].item() == pytest.approx(math.sin(math.pi * 1.0), abs=1e-5)


def test_cbn_starts_as_plain_batchnorm_and_conditions_on_the_latent():
    torch.manual_seed(0)
    cbn = CBatchNorm(4, 6).train()
    h, z = torch.randn(2, 10, 6), torch.randn(2, 4)
    out = cbn(h, z)
    flat = h.reshape(20, 6)
    ref = (flat - flat.mean(0)) / torch.sqrt(flat.var(0, unbiased=False) + 1e-5)
    torch.testing.assert_close(out.reshape(20, 6), ref, rtol=1e-5, atol=1e-5)
    with torch.no_grad():
        cbn.gamma.weight.normal_()
    out2 = cbn(h, z)
    assert not torch.allclose(out2[0], out[0])  # gamma now depends on each garment's latent


def test_fine_residual_starts_at_the_coarse_udf_and_udf_stays_in_range():
    cfg = LatentConfig.tiny()
    torch.manual_seed(0)
    model = GarmentUDF(cfg).eval()
    z, q = torch.randn(2, cfg.latent_dim), _cloud(2, 200)
    torch.testing.assert_close(model.udf(z, q, "fine"), model.udf(z, q, "coarse"))
    u = logits_to_udf(torch.tensor([-1e4, -3.0, 0.0, 3.0, 1e4]))
    assert u[0] == pytest.approx(0.1) and u[2] == pytest.approx(0.05) and u[-1] == 0.0
    assert ((u >= 0) & (u <= 0.1)).all()
    with torch.no_grad():  # whatever the residual says, the fine UDF stays within [0, 0.1]
        model.fine.fc_out.bias.fill_(50.0)
    fine = model.udf(z, q, "fine")
    assert ((fine >= 0) & (fine <= 0.1)).all() and fine.max() < 1e-6
    with pytest.raises(ValueError, match="level"):
        model.udf(z, q, "medium")


def test_udf_gradient_matches_finite_differences():
    torch.manual_seed(0)
    cfg = dataclasses.replace(LatentConfig.tiny(), latent_dim=8, k=4, encoder_widths=(8, 8), decoder_width=32,
                              decoder_blocks=2, n_freqs=4, udf_clip=0.1, latent_norm=False, decoder="cbn", encoder_head=0)
    model = GarmentUDF(cfg).double().eval()
    with torch.no_grad():
        for p in model.fine.parameters():
            p.normal_(0, 0.3)
    z = torch.randn(1, 8, dtype=torch.float64)
    q = torch.rand(1, 5, 3, dtype=torch.float64) * 2 - 1
    _, u, g = udf_and_grad(model, z, q, "fine")
    eps = 1e-6
    for c in range(3):
        dq = torch.zeros_like(q)
        dq[..., c] = eps
        fd = (model.udf(z, q + dq) - model.udf(z, q - dq)) / (2 * eps)
        torch.testing.assert_close(g[..., c], fd, rtol=1e-5, atol=1e-8)


def test_eval_mode_decodes_queries_independently_of_the_batch():
    """Eval mode (running stats): one garment alone, in a batch, or in query chunks gives the same UDF."""
    cfg = LatentConfig.tiny()
    torch.manual_seed(0)
    dec = UDFDecoder(cfg.latent_dim, cfg.decoder_width, cfg.decoder_blocks, cfg.n_freqs)
    with torch.no_grad():
        for p in dec.parameters():
            p.add_(0.05 * torch.randn_like(p))
    z, q = torch.randn(3, cfg.latent_dim), _cloud(3, 300)
    # estimate the running statistics on training batches (cumulative average, as train.calibrate_batchnorm)
    dec.train()
    for m in dec.modules():
        if isinstance(m, torch.nn.BatchNorm1d):
            m.momentum = None
    with torch.no_grad():
        for _ in range(30):
            dec(_cloud(3, 300, seed=_ + 1), z)
    train_out = dec(q, z).detach()
    dec.eval()
    full = dec(q, z).detach()
    alone = dec(q[1:2], z[1:2])
    chunks = torch.cat([dec(q[1:2, s:s + 37], z[1:2]) for s in range(0, 300, 37)], dim=1)
    torch.testing.assert_close(alone, full[1:2])
    torch.testing.assert_close(chunks, full[1:2])
    # train mode mixes queries through batch statistics: one garment alone differs
    dec.train()
    assert not torch.allclose(dec(q[1:2], z[1:2]), train_out[1:2], atol=1e-4)
    # ...but with converged running statistics eval mode stays close to train mode on data like the training's
    err = float((full - train_out).abs().mean())
    assert err < 0.1 * float(train_out.std())
    # whereas untouched running statistics (mean 0, var 1) would be far off: the check has teeth
    for m in dec.modules():
        if isinstance(m, torch.nn.BatchNorm1d):
            m.reset_running_stats()
    dec.eval()
    with torch.no_grad():
        assert float((dec(q, z) - train_out).abs().mean()) > 3 * err


def test_latent_config_presets():
    tiny, default, paper = (LatentConfig.preset(n) for n in ("tiny", "default", "paper"))
    assert tiny.n_points < default.n_points < paper.n_points == 20_000
    assert (paper.decoder_blocks, paper.decoder_width, paper.k, paper.latent_dim) == (5, 512, 20, 32)
    assert (paper.epochs_coarse, paper.epochs_fine) == (20, 10)
    assert (paper.lambda_dist, paper.lambda_grad, paper.lambda_latent) == (1.0, 0.3, 0.2)  # WordRobe's weights
    # the CPU default: grid decoder, hard negatives, L_latent over a queue of earlier codes (results/latent_diagnosis.md)
    assert (default.decoder, tiny.decoder, paper.decoder) == ("grid", "grid", "cbn")
    assert (default.lambda_latent, default.latent_queue) == (0.05, 248) and default.hard_negatives > 0
    assert default.latent_consistency == 0.2   # L_consist: two point sets of one garment, one code
    assert (tiny.latent_queue, paper.latent_queue, paper.latent_consistency) == (0, 0, 0.0)   # the paper's term
    assert PositionalEncoding(default.n_freqs).out_dim == 63
    with pytest.raises(ValueError, match="tiny, default, paper"):
        LatentConfig.preset("huge")
