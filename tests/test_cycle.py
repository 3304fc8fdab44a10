"""The cycle stage (`wordrobe_lite.latent.cycle`): the encoder learns to invert the frozen decoders on decoded
surfaces of codes beyond the training garments, while the training garments keep their codes."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from wordrobe_lite.config import CycleConfig

#: Enough steps at a high rate for the tiny encoder to move measurably (seconds on one core).
CFG = dataclasses.replace(CycleConfig.tiny(), samples=16, steps=40, lr=3e-3)


@pytest.fixture(scope="module")
def cycled(tiny_latent_run, tmp_path_factory):
    from wordrobe_lite.latent.cycle import refine_encoder

    data, run = tiny_latent_run
    out = tmp_path_factory.mktemp("cycle")
    path = refine_encoder(run, data, out, CFG, seed=0, progress=False)
    return data, run, out, path


def _state(path):
    from wordrobe_lite.latent.checkpoint import read_model

    return read_model(path)["model"]


def test_cycle_moves_only_the_encoder(cycled):
    from wordrobe_lite.latent import LatentSpace

    data, run, out, path = cycled
    before, after = LatentSpace.load(out / "base_model.pt"), LatentSpace.load(path)
    sb, sa = before.model.state_dict(), after.model.state_dict()
    enc = [k for k in sb if k.startswith("encoder.") and sb[k].is_floating_point()]
    assert any(not torch.equal(sb[k], sa[k]) for k in enc), "the encoder did not change"
    for k in sb:
        if not k.startswith("encoder."):
            assert torch.equal(sb[k], sa[k]), f"{k} changed: the decoders must stay frozen"
    hist = torch.load(out / "checkpoint.pt", weights_only=False)["history"]
    assert len(hist) == CFG.steps and all(np.isfinite([h["real"], h["cycle"]]).all() for h in hist)


def test_cycle_error_is_zero_for_the_encoders_own_codes_and_grows_with_wrong_ones(cycled):
    """The measure the stage is judged by (results/latent_diagnosis.md): 0 when the code of a point set decodes
    exactly the UDF of the reference code, larger the farther the reference code is."""
    from wordrobe_lite.latent import LatentSpace
    from wordrobe_lite.latent.cycle import cycle_error

    data, run, out, path = cycled
    space = LatentSpace.load(path)
    with np.load(out / "pairs.npz") as f:
        pts = f["points"][:, 0]
    own = space.encode_points(pts)
    assert cycle_error(space, own, pts) < 1e-6
    far = own + 3.0 * np.sqrt(np.diag(space.latent_cov))
    assert cycle_error(space, far, pts) > cycle_error(space, own + 0.3 * np.sqrt(np.diag(space.latent_cov)), pts) > 0


def test_cycle_records_the_new_encoders_latent_statistics(cycled):
    from wordrobe_lite.latent import LatentSpace
    from wordrobe_lite.latent.checkpoint import read_model

    data, run, out, path = cycled
    ckpt = read_model(path)
    space = LatentSpace.load(path)
    assert ckpt["info"]["encoder_cycle"]["config"] == CFG.to_dict()
    assert not np.allclose(space.latent_mean, LatentSpace.load(out / "base_model.pt").latent_mean)
    assert np.all(np.isfinite(space.latent_cov)) and space.latent_cov.shape == (space.config.latent_dim,) * 2


def test_cycle_resumes_after_an_interruption_to_the_same_encoder(cycled, tmp_path, monkeypatch):
    from wordrobe_lite.latent import cycle

    data, run, out, path = cycled
    calls = {"n": 0}
    real_step = torch.optim.Adam.step

    def flaky(self, *a, **k):
        calls["n"] += 1
        if calls["n"] == 23:
            raise KeyboardInterrupt
        return real_step(self, *a, **k)

    monkeypatch.setattr(cycle, "SAVE_EVERY", 10)
    monkeypatch.setattr(torch.optim.Adam, "step", flaky)
    with pytest.raises(KeyboardInterrupt):
        cycle.refine_encoder(run, data, tmp_path, CFG, seed=0, progress=False)
    assert torch.load(tmp_path / cycle.CHECKPOINT, weights_only=False)["step"] == 20
    monkeypatch.setattr(torch.optim.Adam, "step", real_step)
    resumed = cycle.refine_encoder(run, data, tmp_path, CFG, seed=0, progress=False)
    a, b = _state(path), _state(resumed)
    assert all(torch.equal(a[k], b[k]) for k in a), "the resumed run differs from the uninterrupted one"


def test_a_checkpoint_written_before_a_config_field_existed_still_resumes(cycled, tmp_path):
    """Cycle runs started by an older wordrobe_lite (no ``part_delta`` in their saved config) continue, not refuse."""
    import shutil

    from wordrobe_lite.latent.cycle import CHECKPOINT, refine_encoder

    data, run, out, path = cycled
    old = tmp_path / "old"
    shutil.copytree(out, old)
    ckpt = torch.load(old / CHECKPOINT, weights_only=False)
    del ckpt["config"]["part_delta"]
    torch.save(ckpt, old / CHECKPOINT)
    again = refine_encoder(run, data, old, CFG, seed=0, progress=False)
    a, b = _state(path), _state(again)
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_cycle_errors_name_the_problem(cycled, tmp_path):
    from wordrobe_lite.latent.cycle import refine_encoder

    data, run, out, path = cycled
    with pytest.raises(ValueError, match="trained with seed 0, not 1"):
        refine_encoder(run, data, out, CFG, seed=1, progress=False)
    with pytest.raises(FileNotFoundError, match="not found"):
        refine_encoder(tmp_path / "nope", data, tmp_path / "o", CFG, progress=False)
    with pytest.raises(ValueError, match="t_min <= t_max"):
        CycleConfig(t_min=2.0, t_max=1.0)


def test_train_cycle_cli_writes_a_model_the_cli_loads(tiny_latent_run, tmp_path, capsys):
    from wordrobe_lite.cli import main

    data, run = tiny_latent_run
    out = tmp_path / "c"
    assert main(["train", "cycle", "--model", str(run), "--data", str(data), "--out", str(out), "--preset", "tiny",
                 "--no-progress"]) == 0
    assert "encoder refined" in capsys.readouterr().out and (out / "model.pt").is_file()
    assert main(["train", "cycle", "--model", str(run), "--data", str(data), "--out", str(out), "--preset", "tiny",
                 "--no-progress"]) != 0
    assert "pass --resume" in capsys.readouterr().err
    mesh = tmp_path / "g.obj"
    from wordrobe_lite.data.dataset import open_dataset

    ds = open_dataset(data)
    ds.mesh(ds.entries[0]).export(mesh)
    assert main(["reconstruct", str(mesh), "--model", str(out / "model.pt"), "--out", str(tmp_path / "r.obj"),
                 "--frame", "canonical", "--units", "m", "--resolution", "32", "--no-preview"]) == 0


def test_part_pairs_are_read_from_the_seen_category_names():
    from wordrobe_lite.garments import SEEN
    from wordrobe_lite.latent.cycle import part_pairs

    assert sorted(part_pairs(SEEN)) == [("dress_sleeveless", "wb_dress_sleeveless", "wb"),
                                        ("jacket", "jacket_hood", "hood"), ("tee", "tee_sleeveless", "sleeveless")]
    assert part_pairs(["tee", "pants_straight_sides", "skirt_2_panels", "skirt_4_panels"]) == []


def test_part_analogies_move_one_part_onto_a_garment_that_lacks_it_or_off_one_that_has_it():
    """With codes that are sums of one vector per word of the category name, every part analogy is the code of a
    composed category: a base garment plus or minus exactly one part, never a part added twice."""
    from wordrobe_lite.latent.cycle import part_analogy_codes

    cats = ["jacket", "jacket_hood", "tee", "tee_sleeveless", "pants_straight_sides"] * 3
    vocab = sorted({w for c in cats for w in c.split("_")})
    onehot = {w: np.eye(len(vocab))[i] for i, w in enumerate(vocab)}
    codes = np.stack([sum(onehot[w] for w in c.split("_")) for c in cats])
    z = part_analogy_codes(codes, cats, 300, np.random.default_rng(0))
    assert np.allclose(z, np.round(z)) and z.min() >= 0 and z.max() <= 1, "a part was added twice or removed twice"
    made = {"_".join(w for w, v in zip(vocab, row) if v > 0.5) for row in np.round(z)}
    assert {"hood_tee", "hood_pants_sides_straight", "jacket_sleeveless", "pants_sides_sleeveless_straight"} <= made
    again = part_analogy_codes(codes, cats, 300, np.random.default_rng(0))
    assert np.array_equal(z, again)
    with pytest.raises(ValueError, match="besides the two"):
        part_analogy_codes(codes[:2], ["jacket", "jacket_hood"], 4, np.random.default_rng(0))
    with pytest.raises(ValueError, match="differ by one part"):
        part_analogy_codes(codes[:3], ["tee", "pants_straight_sides", "skirt_2_panels"], 4, np.random.default_rng(0))


def test_category_part_analogies_move_the_difference_of_category_means():
    from wordrobe_lite.latent.cycle import part_analogy_codes

    rng = np.random.default_rng(1)
    cats = ["jacket"] * 4 + ["jacket_hood"] * 4 + ["tee"] * 4
    codes = rng.standard_normal((12, 5))
    hood = codes[4:8].mean(0) - codes[:4].mean(0)
    z = part_analogy_codes(codes, cats, 50, np.random.default_rng(2), delta="category")
    # every code is a training code plus or minus the hood direction of the category means
    d = np.minimum(np.abs(z[:, None] - hood - codes[None]).max(-1), np.abs(z[:, None] + hood - codes[None]).max(-1))
    assert np.allclose(d.min(1), 0)
    with pytest.raises(ValueError, match="part_delta"):
        CycleConfig(part_delta="mean")


def test_a_residual_encoder_head_starts_as_the_old_encoder_trains_and_ships_in_the_model_file(cycled, tmp_path):
    """`CycleConfig.head`: the encoder gets a residual MLP head whose last layer starts at zero (the codes are
    those of the base encoder until it trains); the cycle stage trains it, and the exported model file records it
    (`LatentConfig.encoder_head`) so that `LatentSpace.load` rebuilds the same encoder."""
    from wordrobe_lite.latent import LatentSpace
    from wordrobe_lite.latent.cycle import _add_head, refine_encoder

    data, run, out, path = cycled
    base = LatentSpace.load(out / "base_model.pt")
    pts = np.random.default_rng(0).uniform(-0.5, 0.5, (2, base.config.n_points, 3))
    z_base = base.encode_points(pts)
    _add_head(base.model, base.config, 16, seed=0)
    base.model.eval()
    assert base.model.encoder.head_in is not None
    np.testing.assert_array_equal(base.encode_points(pts), z_base)  # a zero head changes nothing

    cfg = dataclasses.replace(CFG, head=16)
    headed = LatentSpace.load(refine_encoder(run, data, tmp_path / "h", cfg, seed=0, progress=False))
    assert headed.config.encoder_head == 16 and headed.model.encoder.head_in.out_features == 16
    assert float(headed.model.encoder.head_out[-1].weight.detach().abs().max()) > 0, "the head did not train"
    again = LatentSpace.load(refine_encoder(run, data, tmp_path / "h2", cfg, seed=0, progress=False))
    np.testing.assert_array_equal(headed.encode_points(pts), again.encode_points(pts))  # deterministic
    plain = LatentSpace.load(path)
    assert plain.config.encoder_head == 0 and plain.model.encoder.head_in is None
    with pytest.raises(ValueError, match="head"):
        CycleConfig(head=-1)


def test_part_twins_join_the_training_garments_but_not_the_synthetic_codes_or_the_statistics(cycled, tmp_path):
    import json
    import shutil

    from wordrobe_lite.data.dataset import open_dataset
    from wordrobe_lite.latent.checkpoint import read_model
    from wordrobe_lite.latent.cycle import refine_encoder

    data, run, out, path = cycled
    # the tiny run's training tubes, relabelled as tees, so that each gets a (generated) sleeveless twin
    tees = tmp_path / "data"
    shutil.copytree(data, tees)
    index = json.loads((tees / "index.json").read_text())
    for e in index["garments"]:
        e["category"] = "tee" if e["category"] == "skirt_2_panels" else e["category"]
    (tees / "index.json").write_text(json.dumps(index))
    n_train = sum(e["split"] == "train" and e["category"] == "tee" for e in index["garments"])
    twin_path = refine_encoder(run, tees, tmp_path / "cyc", dataclasses.replace(CFG, twins=True), seed=0,
                               progress=False)
    twins = open_dataset(tmp_path / "cyc" / "twins")
    assert len(twins) == n_train and {e["category"] for e in twins.entries} == {"tee_sleeveless"}
    got, plain = read_model(twin_path), read_model(path)
    assert got["info"]["encoder_cycle"]["twins"] == n_train and plain["info"]["encoder_cycle"]["twins"] == 0
    assert int(got["latent_stats"]["n"]) == int(plain["latent_stats"]["n"])  # statistics of the model's garments
    with np.load(out / "pairs.npz") as a, np.load(tmp_path / "cyc" / "pairs.npz") as b:
        assert np.array_equal(a["z"], b["z"])  # the synthetic codes are the base model's, twins or not
    enc = [k for k in got["model"] if k.startswith("encoder.")]
    assert any(not torch.equal(got["model"][k], plain["model"][k]) for k in enc)  # the twins did train it


def test_twin_contrast_queries_lie_on_the_part_one_twin_lacks_with_its_exact_distance(tmp_path):
    from wordrobe_lite.config import DataConfig
    from wordrobe_lite.data import dataset
    from wordrobe_lite.geometry.udf import unsigned_distance
    from wordrobe_lite.garments.frame import frame
    from wordrobe_lite.geometry.frame import to_network
    from wordrobe_lite.geometry.mesh import to_network_mesh
    from wordrobe_lite.latent.cycle import CONTRAST_GAP, twin_contrast

    src = dataset.make_dataset(tmp_path / "src", 2, seed=0, categories=["tee"], workers=1, config=DataConfig.tiny(),
                               progress=False)
    ids = [e["id"] for e in src.select(split="train")]
    tw = dataset.make_twins(tmp_path / "src", tmp_path / "tw", ids=ids, workers=1, progress=False)
    got = twin_contrast(tmp_path / "src", ids, tw)
    q, u = got[len(ids)]  # the sleeveless twin, queried at the tee's sleeves
    shoulder = to_network(np.array([[frame().shoulder_half_width, 0.0, 0.0]]))[0, 0]
    assert len(q) > 1000 and np.mean(np.abs(q[:, 0]) > shoulder) > 0.8  # the sleeves (most beyond the shoulder) ...
    exact = unsigned_distance(to_network_mesh(tw.mesh(tw.entries[0])), q[:200])[0]
    assert np.allclose(u[:200], exact, atol=1e-6) and u.min() > CONTRAST_GAP  # ... at their distance to the twin
