"""Fast decoding: folded CBN decoders and grid decoders give the same UDF as the plain modules."""
import dataclasses

import pytest
import torch
import torch.nn.functional as F

from wordrobe_lite.config import LatentConfig
from wordrobe_lite.latent.models import GarmentUDF, GridUDFDecoder, UDFDecoder, trilinear

torch.set_num_threads(1)


def _trained_like(model):
    """Non-trivial BatchNorm statistics and CBN conditioning (as after training), in eval mode."""
    torch.manual_seed(1)
    for m in model.modules():
        if isinstance(m, torch.nn.BatchNorm1d):
            m.running_mean.normal_(0, 0.5)
            m.running_var.uniform_(0.5, 2.0)
    with torch.no_grad():
        for name, p in model.named_parameters():
            if "gamma.weight" in name or "beta.weight" in name or "fc2" in name or "fc_out" in name:
                p.normal_(0, 0.1)
    return model.eval()


@pytest.mark.parametrize("level", ["coarse", "fine"])
def test_folded_cbn_matches_modules(level):
    cfg = dataclasses.replace(LatentConfig.tiny(), decoder="cbn")
    model = _trained_like(GarmentUDF(cfg))
    assert isinstance(model.coarse, UDFDecoder)
    z = torch.randn(1, cfg.latent_dim)
    q = torch.rand(1, 3000, 3) * 2 - 1
    with torch.no_grad():
        ref = model.logits(z, q, level)
        out = model.logit_function(z, level)(q)
    assert out.shape == ref.shape
    assert torch.allclose(out, ref, atol=1e-5, rtol=1e-5), float((out - ref).abs().max())


def test_folded_needs_eval_mode():
    model = GarmentUDF(dataclasses.replace(LatentConfig.tiny(), decoder="cbn")).train()
    with pytest.raises(RuntimeError, match="eval"):
        model.coarse.folded(torch.zeros(1, 32))


def test_trilinear_matches_grid_sample_and_has_second_derivative():
    torch.manual_seed(0)
    g = torch.randn(2, 5, 9, 9, 9, dtype=torch.float64)
    q = torch.rand(2, 200, 3, dtype=torch.float64) * 2 - 1
    ours = trilinear(g, q)
    # grid_sample indexes (x, y, z) -> (W, H, D): our grid axes are (x, y, z) = (D, H, W) reversed
    ref = F.grid_sample(g.permute(0, 1, 4, 3, 2), q.view(2, 200, 1, 1, 3), align_corners=True)
    assert torch.allclose(ours.double(), ref.view(2, 5, 200).transpose(1, 2), atol=1e-5)
    # the gradient loss needs d/dtheta of d out / d q: a second derivative through the lookup
    gg = g.float().requires_grad_(True)
    qq = q.float().requires_grad_(True)
    (dq,) = torch.autograd.grad(trilinear(gg, qq).sum(), qq, create_graph=True)
    (dg,) = torch.autograd.grad(dq.pow(2).sum(), gg)
    assert torch.isfinite(dg).all() and dg.abs().sum() > 0


def test_grid_decoder_blocked_layout_is_the_plain_grid():
    """The blocked layout the decoder queries (no interleaving copy) reads the same values as the plain grid."""
    cfg = dataclasses.replace(LatentConfig.tiny(), decoder="grid", grid_res=(16, 64))
    dec = GarmentUDF(cfg).fine
    z = torch.randn(2, cfg.latent_dim)
    q = torch.rand(2, 300, 3) * 2.2 - 1.1                 # some outside the cube: clamped alike
    blocks, grid = dec.feature_blocks(z), dec.feature_grid(z)
    assert blocks.shape == (2, 32, 32, 32, 2, 2, 2, dec.channels) and grid.shape == (2, dec.channels, 64, 64, 64)
    assert torch.equal(grid[:, :, 2 * 5 + 1, 2 * 7, 2 * 3 + 1], blocks[:, 5, 7, 3, 1, 0, 1])
    torch.testing.assert_close(trilinear(blocks, q), trilinear(grid, q), rtol=0, atol=0)
    torch.testing.assert_close(dec.query(blocks, q), dec.query(grid, q), rtol=0, atol=0)


def test_a_few_queries_read_only_the_nodes_they_touch_with_the_same_values_and_gradients():
    """A code fit queries a few thousand points per step; the decoder then evaluates the grid nodes they touch
    only, and must give what the whole grid gives, in the logits and in their gradient with respect to the code."""
    cfg = dataclasses.replace(LatentConfig.tiny(), decoder="grid", grid_res=(16, 64))
    dec = GarmentUDF(cfg).fine.eval()
    with torch.no_grad():
        dec.fc_out.weight.normal_(0, 0.1)
    z = torch.randn(2, cfg.latent_dim, requires_grad=True)
    q = torch.rand(2, 300, 3) * 2.2 - 1.1
    full = dec.query(dec.feature_blocks(z), q)
    (g_full,) = torch.autograd.grad(full.sum(), z)
    local = dec(q, z)                                     # eval mode, 2 x 300 queries against 64^3 nodes
    (g_local,) = torch.autograd.grad(local.sum(), z)
    torch.testing.assert_close(dec.local_features(z, q), trilinear(dec.feature_grid(z), q), rtol=0, atol=1e-6)
    torch.testing.assert_close(local, full, rtol=0, atol=1e-6)
    torch.testing.assert_close(g_local, g_full, rtol=1e-5, atol=1e-6)
    assert g_full.abs().sum() > 0


def test_grid_decoder_logit_function_matches_forward():
    cfg = dataclasses.replace(LatentConfig.tiny(), decoder="grid", grid_res=(16, 32))
    model = GarmentUDF(cfg)
    with torch.no_grad():
        for p in model.fine.fc_out.parameters():
            p.normal_(0, 0.1)
    model.eval()
    z = torch.randn(1, cfg.latent_dim)
    q = torch.rand(1, 500, 3) * 2 - 1
    with torch.no_grad():
        ref = model.logits(z, q, "fine")
        out = model.logit_function(z, "fine")(q)
    assert torch.allclose(out, ref, atol=1e-6)
    assert isinstance(model.coarse, GridUDFDecoder) and model.fine.grid_res == 32


def test_grid_decoder_rejects_bad_resolution():
    with pytest.raises(ValueError, match="power of two"):
        GridUDFDecoder(32, grid_res=24)
