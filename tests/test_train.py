"""Losses against hand-computed values; two-stage training, checkpoints, exact resume, errors, torchrun path."""
from __future__ import annotations

import dataclasses
import json
import math

import numpy as np

import pytest
import torch

from wordrobe_lite.config import LatentConfig
from wordrobe_lite.latent.losses import dist_loss, grad_loss, latent_loss, udf_labels


TINY = LatentConfig.tiny()


@pytest.fixture(scope="module")
def data_dir(fakes, tmp_path_factory):
    return fakes.make_fake_dataset(tmp_path_factory.mktemp("fake_data"))


def _state(model):
    return {k: v.clone() for k, v in model.state_dict().items()}


def _assert_same_state(a, b):
    assert a.keys() == b.keys()
    for k in a:
        assert torch.equal(a[k], b[k]), k


# ----------------------------------------------------------------------------------------------- losses
def test_dist_loss_hand_computed():
    logits = torch.tensor([0.0, 2.0, -1.0])
    udf = torch.tensor([0.0, 0.05, 0.3])  # labels 1, 0.5, 0 (clipped)
    torch.testing.assert_close(udf_labels(udf), torch.tensor([1.0, 0.5, 0.0]))
    sp = lambda x: math.log1p(math.exp(x))  # noqa: E731  softplus; BCE(l, y) = softplus(l) - y l
    expected = ((sp(0.0) - 0.0) + (sp(2.0) - 0.5 * 2.0) + (sp(-1.0) - 0.0)) / 3
    assert dist_loss(logits, udf).item() == pytest.approx(expected, rel=1e-6)


def test_grad_loss_only_inside_the_band_hand_computed():
    pred = torch.tensor([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [5.0, 5.0, 5.0]])
    gt = torch.tensor([[0.0, 1.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0], [0.0, 0.0, 0.0]])
    udf = torch.tensor([0.02, 0.05, 0.08, 0.1])  # the last is at the clip (label 0): ignored
    # squared errors of the three band queries: 2, 0, 4 -> mean 2
    assert grad_loss(pred, gt, udf).item() == pytest.approx(2.0)
    assert grad_loss(pred, gt, torch.tensor([0.0, 0.0, 0.2, 0.1])).item() == 0.0  # surface/clip only
    p = pred.clone().requires_grad_(True)
    grad_loss(p, gt, torch.zeros(4)).backward()  # empty band: still differentiable
    assert torch.equal(p.grad, torch.zeros_like(p))


def test_latent_loss_hand_computed():
    z = torch.tensor([[1.0, 0.0], [-1.0, 0.0], [0.0, 2.0], [0.0, -2.0]])
    # unbiased covariance: diag(2/3, 8/3), off-diagonal 0 -> (2/3 - 1)^2 + (8/3 - 1)^2
    assert latent_loss(z).item() == pytest.approx((1 / 3) ** 2 + (5 / 3) ** 2, rel=1e-6)
    zc = torch.tensor([[1.0, 1.0], [-1.0, -1.0]])  # cov [[2, 2], [2, 2]] -> 1 + 4 + 4 + 1
    assert latent_loss(zc).item() == pytest.approx(10.0)
    assert latent_loss(z[:1]).item() == 0.0


def test_unbiased_latent_loss_is_the_four_index_u_statistic():
    # tr(Sigma^2) is the mean over distinct a, b, c, d of ((z_a - z_b) . (z_c - z_d))^2 / 4
    import itertools

    z = torch.randn(6, 5, generator=torch.Generator().manual_seed(0), dtype=torch.float64)
    quads = [(z[a] - z[b]) @ (z[c] - z[d]) for a, b, c, d in itertools.permutations(range(6), 4)]
    tr_sigma2 = torch.stack(quads).pow(2).mean() / 4
    cov = torch.cov(z.t())
    expected = tr_sigma2 - 2 * torch.trace(cov) + 5
    assert latent_loss(z, "unbiased").item() == pytest.approx(expected.item(), rel=1e-4)
    with pytest.raises(ValueError, match="at least 4"):
        latent_loss(z[:3], "unbiased")
    with pytest.raises(ValueError, match="'batch' or 'unbiased'"):
        latent_loss(z, "population")


def test_latent_loss_with_a_queue_uses_all_codes_and_steers_only_the_batch():
    g = torch.Generator().manual_seed(2)
    z = torch.randn(8, 32, generator=g, requires_grad=True)
    queue = torch.randn(120, 32, generator=g)
    loss = latent_loss(z, "unbiased", queue)  # the queue overrides the estimator: batch formula on 128 codes
    assert loss.item() == pytest.approx(latent_loss(torch.cat([z, queue]).detach()).item(), rel=1e-6)
    loss.backward()
    assert z.grad.abs().sum() > 0
    # 128 codes from N(0, I): the estimate is close to the population value 0 (8 codes alone give ~150)
    assert latent_loss(torch.randn(128, 32, generator=g)).item() < 15
    with pytest.raises(ValueError, match="does not match"):
        latent_loss(z, "batch", torch.zeros(4, 16))


def test_unbiased_latent_loss_does_not_reward_shrinking_small_batches():
    # batches of 8 codes in 32 dimensions from N(0, s^2 I): the population loss 32 (s^2 - 1)^2 is smallest at
    # s = 1; the paper's batch formula, averaged over batches, prefers codes shrunk towards their mean
    g = torch.Generator().manual_seed(1)

    def mean_loss(scale, estimator):
        return float(np.mean([latent_loss(scale * torch.randn(8, 32, generator=g), estimator).item()
                              for _ in range(400)]))

    assert mean_loss(0.5, "batch") < mean_loss(1.0, "batch")
    assert mean_loss(1.0, "unbiased") < mean_loss(0.5, "unbiased")
    assert mean_loss(1.0, "unbiased") == pytest.approx(0.0, abs=8.0)          # an unbiased estimate of 0
    assert mean_loss(0.5, "unbiased") == pytest.approx(32 * 0.75 ** 2, abs=3.0)


# ----------------------------------------------------------------------------------------------- training
def test_two_stage_training_writes_run_and_learns(data_dir, tmp_path):
    from wordrobe_lite.latent.checkpoint import read_checkpoint
    from wordrobe_lite.latent.train import train_latent

    cfg = dataclasses.replace(TINY, epochs_coarse=12, epochs_fine=2)
    events = []
    model = train_latent(data_dir, tmp_path / "run", cfg, seed=0, progress=False, callbacks=[events.append])
    assert not model.training
    ckpt = read_checkpoint(tmp_path / "run")
    assert ckpt["completed"] == ["coarse", "fine"] and ckpt["stage"] == "fine" and ckpt["epoch"] == 2
    assert ckpt["data"]["ids"] == [f"skirt_{i:04d}" for i in range(5)]  # seen/train only
    assert ckpt["latent_stats"]["mean"].shape == (cfg.latent_dim,)
    import wordrobe_lite

    assert ckpt["package_version"] == wordrobe_lite.__version__ and ckpt["seed"] == 0
    assert set(ckpt["rng"]) >= {"torch", "numpy", "python"} and ckpt["optimizer"]["state"]
    assert ckpt["config"]["epochs_coarse"] == 12 and ckpt["config"]["encoder_widths"] == list(cfg.encoder_widths)
    lines = [json.loads(s) for s in (tmp_path / "run" / "metrics.jsonl").read_text().splitlines()]
    steps = [r for r in lines if r["event"] == "step"]
    assert len(steps) == (12 + 2) * 2  # 5 garments, batch 4 -> 2 steps per epoch
    assert lines == ckpt["history"]
    assert (tmp_path / "run" / "loss_curve.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [e["event"] for e in events].count("epoch") == 14
    epochs = [r for r in lines if r["event"] == "epoch" and r["stage"] == "coarse"]
    assert epochs[-1]["dist"] < 0.8 * epochs[0]["dist"]
    assert all(math.isfinite(r["loss"]) for r in steps)


def test_fine_stage_freezes_stage_one_and_continues_a_coarse_run(data_dir, tmp_path):
    from wordrobe_lite.latent.train import train_latent

    cfg = dataclasses.replace(TINY, epochs_coarse=1, epochs_fine=1)
    coarse = _state(train_latent(data_dir, tmp_path / "run", cfg, stage="coarse", progress=False))
    fine = _state(train_latent(data_dir, tmp_path / "run", cfg, stage="fine", progress=False))
    for k in coarse:
        if k.startswith(("encoder.", "coarse.")):
            assert torch.equal(coarse[k], fine[k]), k
    assert any(not torch.equal(coarse[k], fine[k]) for k in coarse if k.startswith("fine.") and "weight" in k)
    with pytest.raises(ValueError, match="--resume"):  # the fine stage already ran
        train_latent(data_dir, tmp_path / "run", cfg, stage="fine", progress=False)


def test_interrupted_run_resumes_exactly(data_dir, tmp_path):
    """2 epochs straight == 1 epoch, a crash in epoch 2, and resume (weights and metrics byte for byte)."""
    from wordrobe_lite.latent.train import train_latent

    # with L_latent's queue of earlier codes, which the checkpoint must carry too, and L_consist's second point sets
    cfg = dataclasses.replace(TINY, epochs_coarse=2, epochs_fine=1, latent_queue=6, latent_consistency=0.2)
    straight = _state(train_latent(data_dir, tmp_path / "a", cfg, seed=3, progress=False))

    def crash(ev):
        if ev["event"] == "step" and ev["stage"] == "coarse" and ev["epoch"] == 1 and ev["step"] == 1:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        train_latent(data_dir, tmp_path / "b", cfg, seed=3, progress=False, callbacks=[crash])
    resumed = _state(train_latent(data_dir, tmp_path / "b", cfg, seed=3, resume=True, progress=False))
    _assert_same_state(straight, resumed)
    for name in ("metrics.jsonl", "loss_curve.png"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name
    # same seed, fresh folder: identical again; another seed: different weights
    again = _state(train_latent(data_dir, tmp_path / "c", cfg, seed=3, progress=False))
    _assert_same_state(straight, again)
    other = _state(train_latent(data_dir, tmp_path / "d", dataclasses.replace(cfg, epochs_fine=0), seed=4,
                                progress=False))
    assert not torch.equal(other["encoder.to_latent.weight"], straight["encoder.to_latent.weight"])


def test_run_folder_errors(data_dir, tmp_path):
    from wordrobe_lite.latent.train import train_latent

    cfg = dataclasses.replace(TINY, epochs_coarse=1, epochs_fine=0)
    with pytest.raises(FileNotFoundError, match="drop --resume"):
        train_latent(data_dir, tmp_path / "run", cfg, resume=True, progress=False)
    with pytest.raises(ValueError, match="coarse stage is complete"):
        train_latent(data_dir, tmp_path / "run", cfg, stage="fine", progress=False)
    train_latent(data_dir, tmp_path / "run", cfg, progress=False)
    with pytest.raises(ValueError, match="already holds a latent run"):
        train_latent(data_dir, tmp_path / "run", cfg, progress=False)
    with pytest.raises(ValueError, match="grid_width: checkpoint 32 vs now 16"):
        train_latent(data_dir, tmp_path / "run", dataclasses.replace(cfg, grid_width=16), resume=True,
                     progress=False)
    with pytest.raises(ValueError, match="seed"):
        train_latent(data_dir, tmp_path / "run", cfg, resume=True, seed=9, progress=False)
    with pytest.raises(ValueError, match="stage must be"):
        train_latent(data_dir, tmp_path / "x", cfg, stage="medium", progress=False)
    with pytest.raises(ValueError, match="no garments of group 'unseen'"):
        train_latent(data_dir, tmp_path / "y", dataclasses.replace(cfg, group="unseen"), progress=False)
    with pytest.raises(ValueError, match="n_points"):
        train_latent(data_dir, tmp_path / "z", dataclasses.replace(cfg, n_points=1000, k=8), progress=False)
    with pytest.raises(FileNotFoundError, match="index.json"):
        train_latent(tmp_path / "nowhere", tmp_path / "w", cfg, progress=False)
    # resuming a finished run with more epochs trains on; the finished run itself is left as it was
    more = dataclasses.replace(cfg, epochs_coarse=2)
    train_latent(data_dir, tmp_path / "run", more, resume=True, progress=False)
    from wordrobe_lite.latent.checkpoint import read_checkpoint

    assert read_checkpoint(tmp_path / "run")["epoch"] == 2


def test_bf16_autocast_trains(data_dir, tmp_path):
    from wordrobe_lite.latent.checkpoint import read_checkpoint
    from wordrobe_lite.latent.train import train_latent

    cfg = dataclasses.replace(TINY, epochs_coarse=1, epochs_fine=1, bf16=True)
    train_latent(data_dir, tmp_path / "run", cfg, progress=False)
    hist = read_checkpoint(tmp_path / "run")["history"]
    assert all(math.isfinite(r["loss"]) for r in hist if r["event"] == "step")


def _ddp_worker(rank: int, world: int, port: int, data_dir: str, out: str, result_dir: str) -> None:
    import os

    os.environ.update(MASTER_ADDR="127.0.0.1", MASTER_PORT=str(port), RANK=str(rank), WORLD_SIZE=str(world),
                      LOCAL_RANK=str(rank))
    torch.set_num_threads(1)
    from wordrobe_lite.latent.train import train_latent

    cfg = dataclasses.replace(TINY, epochs_coarse=2, epochs_fine=1, batch_size=2, latent_estimator="batch")
    model = train_latent(data_dir, out, cfg, seed=0, progress=False)
    torch.save(model.state_dict(), os.path.join(result_dir, f"rank{rank}.pt"))


@pytest.mark.slow
def test_torchrun_path_two_cpu_processes(data_dir, tmp_path):
    """DDP with gloo on 2 processes: ranks end with identical weights, rank 0 alone writes the run."""
    import socket

    import torch.multiprocessing as mp

    from wordrobe_lite.latent.checkpoint import read_checkpoint

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    (tmp_path / "res").mkdir()
    mp.spawn(_ddp_worker, args=(2, port, str(data_dir), str(tmp_path / "run"), str(tmp_path / "res")),
             nprocs=2, join=True)
    s0 = torch.load(tmp_path / "res" / "rank0.pt")
    s1 = torch.load(tmp_path / "res" / "rank1.pt")
    for k in s0:  # gradients were averaged (the shards differ) and BatchNorm calibrated alike on every rank
        assert torch.equal(s0[k], s1[k]), k
    ckpt = read_checkpoint(tmp_path / "run")
    assert ckpt["world_size"] == 2 and ckpt["completed"] == ["coarse", "fine"]
    steps = [r for r in ckpt["history"] if r["event"] == "step" and r["stage"] == "coarse"]
    assert len(steps) == 2 * 2  # 5 garments -> 3 per rank (padded) -> 2 steps of batch 2, per epoch
    assert sorted(p.name for p in (tmp_path / "run").iterdir()) == ["checkpoint.pt", "loss_curve.png",
                                                                    "metrics.jsonl"]


def test_learning_rate_schedule_is_a_pure_function_of_the_step():
    from wordrobe_lite.runs import learning_rate

    cfg = dataclasses.replace(TINY, lr=1e-3, lr_final=0.1, lr_schedule="cosine")
    # a stage of 50 steps as `train_latent` schedules it: cosine down to lr * lr_final at its last step
    lrs = [learning_rate(s, cfg.lr, 49, 0, cfg.lr_final, cfg.lr_schedule) for s in range(50)]
    assert lrs[0] == pytest.approx(1e-3) and lrs[-1] == pytest.approx(1e-4)
    assert all(a >= b for a, b in zip(lrs, lrs[1:]))                  # decays monotonically
    assert lrs[25] == pytest.approx(1e-4 + 0.9e-3 * 0.5 * (1 + math.cos(math.pi * 25 / 49)))
    assert {learning_rate(s, cfg.lr, 49, 0, cfg.lr_final, "constant") for s in range(50)} == {1e-3}
    with pytest.raises(ValueError, match="lr_schedule"):
        (dataclasses.replace(cfg, lr_schedule="linear"))
    with pytest.raises(ValueError, match="lr_final"):
        (dataclasses.replace(cfg, lr_final=2.0))
    with pytest.raises(ValueError, match="bn_calibration_every"):
        (dataclasses.replace(cfg, bn_calibration_every=0))


def test_consistency_term_sees_two_disjoint_point_sets_of_each_garment(data_dir, tmp_path):
    """L_consist: two disjoint point sets per garment in stage 1 (none in stage 2), the mean squared code difference,
    recorded in the metrics; without the switch nothing changes."""
    from wordrobe_lite.latent.losses import consistency_loss
    from wordrobe_lite.latent.train import TrainSet, train_latent

    cfg = dataclasses.replace(TINY, latent_consistency=0.5, n_points=64, k=8)
    ts = TrainSet(data_dir, cfg)
    b = ts.batch([0, 1], "coarse", seed=0, epoch=0)
    for g in range(2):
        a, c = b["points"][g].numpy(), b["points2"][g].numpy()
        assert a.shape == c.shape == (64, 3)
        assert not (a[:, None] == c[None]).all(-1).any()           # no point in both sets
    assert "points2" not in ts.batch([0, 1], "fine", seed=0, epoch=0)
    assert "points2" not in TrainSet(data_dir, TINY).batch([0, 1], "coarse", seed=0, epoch=0)
    z = torch.tensor([[0.0, 1.0], [2.0, 0.0]])
    assert consistency_loss(z, torch.zeros(2, 2)).item() == pytest.approx(5.0 / 4)
    with pytest.raises(ValueError, match="one shape"):
        consistency_loss(z, torch.zeros(3, 2))
    train_latent(data_dir, tmp_path / "run", dataclasses.replace(cfg, epochs_coarse=1, epochs_fine=1), seed=0,
                 progress=False)
    recs = [json.loads(line) for line in (tmp_path / "run" / "metrics.jsonl").read_text().splitlines()]
    coarse = [r for r in recs if r.get("event") == "step" and r["stage"] == "coarse"]
    assert coarse and all(r["consist"] > 0 for r in coarse)
    assert all("consist" not in r for r in recs if r.get("stage") == "fine")


def test_query_mix_draws_the_requested_share_of_each_stored_group(data_dir):
    from wordrobe_lite.latent.train import TrainSet

    cfg = dataclasses.replace(TINY, queries_per_garment=100, query_mix=(0.1, 0.2, 0.2, 0.2, 0.3), hard_negatives=0)
    ts = TrainSet(data_dir, cfg)
    assert ts.group_sizes == [300, 300, 300, 200, 200]   # fakes.DATA_CFG, in storage order
    idx = ts._query_indices(np.random.default_rng(0), sum(ts.group_sizes))
    edges = np.cumsum([0] + ts.group_sizes)
    assert np.histogram(idx, edges)[0].tolist() == [10, 20, 20, 20, 30]
    b = ts.batch([0, 1], "coarse", seed=0, epoch=0)
    assert b["queries"].shape == (2, 100, 3)
    uniform = b["udf"][:, 70:]                             # the uniform group comes last: mostly clipped
    assert float((uniform >= 0.1 - 1e-6).float().mean()) > 0.5
    with pytest.raises(ValueError, match="query_mix"):
        TrainSet(data_dir, dataclasses.replace(cfg, query_mix=(0.5, 0.5)))


def test_hard_negatives_lie_on_other_garments_with_this_garments_exact_udf(data_dir):
    """Hard negatives: extra queries on the OTHER garments' surfaces, labelled with this garment's exact (clipped)
    UDF and gradient, the same for the same seed (they carve ghost parts of other garments away)."""
    from wordrobe_lite.data.dataset import open_dataset
    from wordrobe_lite.geometry.udf import unsigned_distance
    from wordrobe_lite.geometry.mesh import to_network_mesh
    from wordrobe_lite.latent.train import TrainSet

    cfg = dataclasses.replace(TINY, queries_per_garment=100, hard_negatives=40)
    ts = TrainSet(data_dir, cfg)
    b = ts.batch([0, 1, 2], "coarse", seed=0, epoch=0)
    assert b["queries"].shape == (3, 140, 3)
    again = ts.batch([0, 1, 2], "coarse", seed=0, epoch=0)
    assert all(torch.equal(b[k], again[k]) for k in b)
    ds = open_dataset(data_dir)
    for j, i in enumerate((0, 1, 2)):
        mesh = to_network_mesh(ds.mesh(ts.entries[i], coarse=True))
        q = b["queries"][j, 100:].double().numpy()
        d, g = unsigned_distance(mesh, q)
        np.testing.assert_allclose(b["udf"][j, 100:].numpy(), np.minimum(d, 0.1), atol=1e-5)
        far = d > 1e-3
        np.testing.assert_allclose(b["grad"][j, 100:].numpy()[far], g[far], atol=1e-4)
        # on (or within noise of) another garment's surface, not this one's: mostly off this garment's surface
        others = [to_network_mesh(ds.mesh(ts.entries[o], coarse=True)) for o in (0, 1, 2) if o != i]
        d_other = np.minimum(*[unsigned_distance(m, q)[0] for m in others])
        assert np.median(d_other) < 0.03


def test_mined_negatives_are_where_the_model_predicts_surface_with_this_garments_exact_udf(data_dir, tmp_path):
    """Mined negatives: of a uniform pool, the points with the smallest UDF the model predicts under this garment's
    code, labelled with this garment's exact (clipped) UDF; the model's BatchNorm statistics stay as they were."""
    from wordrobe_lite.data.dataset import open_dataset
    from wordrobe_lite.geometry.udf import unsigned_distance
    from wordrobe_lite.geometry.mesh import to_network_mesh
    from wordrobe_lite.latent.models import GarmentUDF, logits_to_udf
    from wordrobe_lite.latent.train import TrainSet

    torch.manual_seed(0)
    cfg = dataclasses.replace(TINY, queries_per_garment=100, hard_negatives=0, mined_negatives=30, mined_pool=600)
    ts = TrainSet(data_dir, cfg)
    model = GarmentUDF(cfg).train()
    before = _state(model)
    b = ts.batch([0, 1, 2], "coarse", seed=0, epoch=0)
    m = ts.add_mined_negatives(model, b, [0, 1, 2], "coarse", seed=0, epoch=0)
    _assert_same_state(before, _state(model))             # running statistics untouched
    assert m["queries"].shape == (3, 130, 3) and torch.equal(m["queries"][:, :100], b["queries"])
    again = ts.add_mined_negatives(model, b, [0, 1, 2], "coarse", seed=0, epoch=0)
    assert all(torch.equal(m[k], again[k]) for k in m)
    ds = open_dataset(data_dir)
    with torch.no_grad():
        z = model.encode(b["points"])
        mined_u = logits_to_udf(model.logits(z, m["queries"][:, 100:], "coarse"), cfg.udf_clip)
        pool_u = logits_to_udf(model.logits(z, torch.rand(3, 600, 3) * 2 - 1, "coarse"), cfg.udf_clip)
    for j in range(3):
        # the mined points are the model's predicted surface: below the pool's 10th percentile of predicted UDF
        assert float(mined_u[j].max()) <= float(torch.quantile(pool_u[j], 0.1)) + 1e-6
        mesh = to_network_mesh(ds.mesh(ts.entries[j], coarse=True))
        d, _ = unsigned_distance(mesh, m["queries"][j, 100:].double().numpy())
        np.testing.assert_allclose(m["udf"][j, 100:].numpy(), np.minimum(d, 0.1), atol=1e-5)
    with pytest.raises(ValueError, match="mined_pool"):
        dataclasses.replace(cfg, mined_pool=10)
    # a training run with them: finite losses, and the checkpoint's config carries the setting
    from wordrobe_lite.latent.train import train_latent

    train_latent(data_dir, tmp_path / "run", dataclasses.replace(cfg, epochs_coarse=1, epochs_fine=1), seed=0,
                 progress=False)
    recs = [json.loads(line) for line in (tmp_path / "run" / "metrics.jsonl").read_text().splitlines()]
    assert all(math.isfinite(r["loss"]) for r in recs if r.get("event") == "step")
