"""The mapping a user relies on (notebook 03_text_to_garment): MLP_map's shape, training that beats the mean garment,
resume = uninterrupted, weak-supervision pairs cached atomically, identities that refuse foreign models, and the
text2garment / image2garment commands with their bad-input errors (exit 2, nothing half-written)."""
from __future__ import annotations

import dataclasses
import json
import struct
import zlib

import numpy as np
import pytest
import torch

from wordrobe_lite.cli import main
from wordrobe_lite.config import MappingConfig
from wordrobe_lite.text import map_net, map_train, mapping, pairs as pairs_mod
from wordrobe_lite.text.embedders.base import EmbedderMismatch
from wordrobe_lite.text.map_net import LatentMismatch, MLPMap
from wordrobe_lite.text.mapping import export_asset, load_mapping

torch.set_num_threads(1)

#: Small real pairs: three categories (skirts and trousers generate fastest), 3 + 1 garments each, 2 views.
SMALL = dataclasses.replace(MappingConfig.tiny(), categories=("skirt_4_panels", "pants_straight_sides", "tee"),
                            garments_per_category=3, test_garments_per_category=1, views_per_garment=2, steps=60)


def synthetic_pairs(n: int = 160, n_test: int = 40, dim: int = 32, latent: int = 8, views: int = 3, seed: int = 0):
    """Pairs whose embeddings are a noisy nonlinear function of the latents (what a mapping should invert)."""
    rng = np.random.default_rng(seed)
    phi = rng.normal(size=(n, latent)).astype(np.float32)
    A = rng.normal(size=(latent, dim))

    def emb(noise):
        e = np.tanh(phi @ A / 2)[:, None] + noise * rng.normal(size=(n, views, dim))
        return (e / np.linalg.norm(e, axis=-1, keepdims=True)).astype(np.float32)

    test = np.arange(n) >= n - n_test
    info = {"key": "synthetic", "settings": {}, "embedder": {"name": "synthetic", "version": "0", "dim": dim,
                                                              "centred": False},
            "latent": {"digest": "000000000000", "latent_dim": latent, "source": "synthetic"}}
    return pairs_mod.Pairs(phi, emb(0.1), emb(0.2), np.zeros(n, np.int64), test, np.array([f"g{i}" for i in range(n)]),
                           np.full((n, views), "a garment"), np.full((n, views), "t"), [{}] * n, ["skirt_4_panels"],
                           info)


@pytest.fixture(scope="module")
def models(pretrained_space):
    """The shipped latent model and embedder (the mapping under test is trained here, against them)."""
    from wordrobe_lite.text.embedders.factory import load_embedder

    return pretrained_space, load_embedder("minilm-lit")


@pytest.fixture(scope="module")
def small(models, tmp_path_factory):
    """Real weak-supervision pairs of 12 garments and a mapping trained on them (a few seconds)."""
    space, emb = models
    root = tmp_path_factory.mktemp("mapping")
    p = pairs_mod.build_pairs(root / "pairs", SMALL, 0, emb, space)
    run = root / "run"
    map_train.train_mapping(run, p, SMALL, seed=0, progress=False)
    return p, run, export_asset(run, root / "mapping.pt")


def _png_header(width: int, height: int) -> bytes:
    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0))
            + chunk(b"IEND", b""))


# ------------------------------------------------------------------------------------------------- network
def test_mlp_map_has_ten_layers_a_skip_into_the_fourth_and_starts_at_the_mean():
    mean, std = torch.arange(8.0), torch.full((8,), 2.0)
    net = MLPMap(32, 8, width=16, layers=10, skip_layer=4, latent_mean=mean, latent_std=std)
    lin = list(net.linears)
    assert len(lin) == 10 and lin[0].in_features == 32 and lin[-1].out_features == 8
    assert lin[3].in_features == 16 + 32 and all(l.in_features == 16 for i, l in enumerate(lin[1:-1], 1) if i != 3)
    x = torch.nn.functional.normalize(torch.randn(5, 32), dim=1)
    assert torch.equal(net(x), mean.expand(5, 8))                   # untrained: the mean latent
    for l in lin[:3]:                                                # cut the path through layers 1-3 ...
        torch.nn.init.zeros_(l.weight)
        torch.nn.init.zeros_(l.bias)
    torch.nn.init.normal_(lin[-1].weight)
    y = net(x)                                                       # ... the input still arrives by the skip
    assert y.shape == (5, 8) and not torch.allclose(y[0], y[1])
    with pytest.raises(ValueError, match="skip_layer"):
        MLPMap(32, 8, layers=4, skip_layer=4)


def test_l1_training_beats_the_mean_latent_on_held_out_garments(tmp_path):
    p = synthetic_pairs()
    cfg = dataclasses.replace(MappingConfig.tiny(), steps=200, batch_size=32, width=32, lr=3e-3, eval_every=100,
                              checkpoint_every=200)
    ck = map_train.read_checkpoint(map_train.train_mapping(tmp_path / "l1", p, cfg, progress=False))
    r = ck["result"]
    assert r["mse_image"] < 0.5 * r["mse_const"], r
    assert [e["mse_image"] for e in ck["history"] if e["event"] == "eval"][-1] == r["mse_image"]
    assert r["n_garments"] == 40 and r["n_renders"] == 120 and r["mse_text"] is not None
    assert abs(r["mse_const"] - float(((p.phi[-40:] - p.phi[:120].mean(0)) ** 2).mean())) < 1e-6
    assert {f.name for f in (tmp_path / "l1").iterdir()} == {"checkpoint.pt", "metrics.jsonl", "loss_curve.png"}


def test_the_three_losses():
    a, b = torch.tensor([[1.0, 0.0], [0.0, 2.0]]), torch.tensor([[1.0, 1.0], [0.0, 0.0]])
    assert float(map_train.mapping_loss(a, b, "l1")) == pytest.approx(0.75)
    assert float(map_train.mapping_loss(a, b, "l2")) == pytest.approx(1.25)
    cos = 1 - (1 / 2 ** 0.5 + 0.0) / 2                               # the second row has a zero target: cos 0
    assert float(map_train.mapping_loss(a, b, "l1_cos", cos_weight=2.0)) == pytest.approx(0.75 + 2 * cos, rel=1e-5)
    with pytest.raises(ValueError, match="unknown mapping loss"):
        map_train.mapping_loss(a, b, "huber")


def test_text_and_mixed_supervision_feed_caption_embeddings():
    p = synthetic_pairs(n=20, n_test=4)
    rng = np.random.default_rng(0)
    cfg = dataclasses.replace(MappingConfig.tiny(), batch_size=200, input_noise=0.0)
    x, g, used = map_train.sample_batch(p.train(), dataclasses.replace(cfg, supervision="text"), rng)
    assert used.all() and any(np.allclose(x[0], t) for t in p.train().text[g[0]])
    x, g, used = map_train.sample_batch(p.train(), dataclasses.replace(cfg, supervision="mixed", text_share=0.5), rng)
    assert 0.3 < used.mean() < 0.7
    x, g, used = map_train.sample_batch(p.train(), cfg, rng)
    assert not used.any() and any(np.allclose(x[0], v) for v in p.train().psi[g[0]])
    noisy, _, _ = map_train.sample_batch(p.train(), dataclasses.replace(cfg, input_noise=0.05), rng)
    assert np.allclose(np.linalg.norm(noisy, axis=1), 1, atol=1e-5)          # noise, then back on the sphere


def test_resume_gives_the_uninterrupted_weights(tmp_path):
    p = synthetic_pairs(n=40, n_test=8)
    cfg = dataclasses.replace(MappingConfig.tiny(), steps=8, checkpoint_every=4, eval_every=4)
    full = map_train.read_checkpoint(map_train.train_mapping(tmp_path / "full", p, cfg, progress=False))

    class Stop(Exception):
        pass

    def interrupt(step, record):
        if step == 6:
            raise Stop

    with pytest.raises(Stop):
        map_train.train_mapping(tmp_path / "cut", p, cfg, progress=False, callbacks=[interrupt])
    assert map_train.read_checkpoint(tmp_path / "cut")["step"] == 4
    with pytest.raises(FileExistsError, match="--resume"):
        map_train.train_mapping(tmp_path / "cut", p, cfg, progress=False)
    with pytest.raises(ValueError, match="config differs"):
        map_train.train_mapping(tmp_path / "cut", p, dataclasses.replace(cfg, loss="l2"), resume=True, progress=False)
    with pytest.raises(ValueError, match="seed"):
        map_train.train_mapping(tmp_path / "cut", p, cfg, seed=1, resume=True, progress=False)
    resumed = map_train.read_checkpoint(map_train.train_mapping(tmp_path / "cut", p, cfg, resume=True, progress=False))
    assert resumed["step"] == 8
    assert all(torch.equal(full["model"][k], resumed["model"][k]) for k in full["model"])
    assert [r.get("loss") for r in resumed["history"]] == [r.get("loss") for r in full["history"]]
    with pytest.raises(FileNotFoundError, match="nothing to resume"):
        map_train.train_mapping(tmp_path / "none", p, cfg, resume=True, progress=False)


# --------------------------------------------------------------------------------------------------- pairs
def test_pairs_use_the_template_prompt_hold_out_garments_and_embed_no_text(small):
    p, _, _ = small
    assert len(p) == 12 and p.test.sum() == 3 and sorted(set(p.category[p.test])) == [0, 1, 2]
    assert p.psi.shape == (12, 2, 384) and p.phi.shape == (12, 32) and p.text.shape == (12, 3, 384)
    assert p.info["latent_samples"] == SMALL.latent_samples == 2 and p.info["key"].endswith("-k2")
    words = {(m, c) for m in pairs_mod.TEMPLATE_MATERIALS for c in pairs_mod.TEMPLATE_COLORS}
    assert {str(t) for t in p.templates.reshape(-1)} <= {pairs_mod.TEMPLATE.format(material=m, color=c)
                                                          for m, c in words}
    assert np.allclose(np.linalg.norm(p.psi, axis=-1), 1, atol=1e-5)
    # the garments are those of `wordrobe data make --seed 0`
    from wordrobe_lite.data.dataset import garment_seed

    assert str(p.ids[0]) == "skirt_4_panels_0000"
    with np.load(p.info["dir"] + "/renders/skirt_4_panels.npz") as z:
        assert int(z["seeds"][1]) == garment_seed(0, "skirt_4_panels", 1) and z["images"].shape == (4, 2, 64, 64, 3)


def test_the_controlnet_path_gets_the_template_itself_at_512_pixels(fakes):
    gen = fakes.PositionGenerator((-1, 0, -1), (1, 2, 1))
    seen = []
    generate = gen.generate
    gen.generate = lambda depth, mask, prompt, seed=0, **kw: seen.append((depth.shape, prompt)) or generate(
        depth, mask, prompt, seed, **kw)
    rng = np.random.default_rng(0)
    template, prompt = pairs_mod.template_prompt(rng)
    assert prompt.startswith(template + ", in ") and prompt.split(", in ")[1] in sum(pairs_mod.PALETTES.values(), ())
    mesh = fakes.tube()
    view = {"azimuth": 0.0, "elevation": 0.0, "roll": 0.0, "framing": "tight"}
    img = pairs_mod.textured_render(mesh, template, prompt, view, 64, 0, gen, backend="controlnet")
    small = pairs_mod.textured_render(mesh, template, prompt, view, 64, 0, gen, backend="procedural")
    assert seen == [((512, 512), template), ((64, 64), prompt)]
    assert img.shape == small.shape == (64, 64, 3) and (img[0, 0] == 255).all() and (img < 250).any()


def test_garment_latents_average_disjoint_point_sets(models):
    space, _ = models
    n = space.config.n_points
    pts = np.random.default_rng(0).uniform(-0.5, 0.5, (2, 3 * n, 3)).astype(np.float32)
    manual = np.mean([space.encode_points(pts[:, j * n:(j + 1) * n]) for j in range(3)], axis=0)
    assert np.allclose(pairs_mod.garment_latents(space, pts, 3), manual, atol=1e-5)
    with pytest.raises(ValueError, match=f"surface_points >= {4 * n}"):
        pairs_mod.garment_latents(space, pts, 4)


def test_pair_cache_resumes_after_an_interruption_and_refuses_other_settings(tmp_path):
    cfg = dataclasses.replace(SMALL, categories=("skirt_4_panels", "skirt_8_panels"), garments_per_category=1,
                              views_per_garment=1)
    whole = pairs_mod.build_renders(tmp_path / "whole", cfg, 0)

    class Stop(Exception):
        pass

    def stop(path):
        raise Stop

    with pytest.raises(Stop):
        pairs_mod.build_renders(tmp_path / "cut", cfg, 0, on_shard=stop)
    assert [f.name for f in (tmp_path / "cut" / "renders").iterdir()] == ["skirt_4_panels.npz"]   # no temp files
    done = pairs_mod.build_renders(tmp_path / "cut", cfg, 0)
    assert [a.read_bytes() == b.read_bytes() for a, b in zip(whole, done)] == [True, True]
    with pytest.raises(ValueError, match="other settings"):
        pairs_mod.build_renders(tmp_path / "cut", dataclasses.replace(cfg, views_per_garment=2), 0)


# ---------------------------------------------------------------------------------------------- identities
def _other_latent_space(path=None):
    """A random tiny latent model (another identity), optionally saved as a model file."""
    from wordrobe_lite.config import LatentConfig
    from wordrobe_lite.latent.models import GarmentUDF
    from wordrobe_lite.latent.space import LatentSpace

    cfg = LatentConfig.tiny()
    torch.manual_seed(1)
    model = GarmentUDF(cfg).eval()
    if path is not None:
        L = cfg.latent_dim
        torch.save({"format": "wordrobe_lite.latent_asset", "version": 1, "config": cfg.to_dict(), "seed": 0,
                    "completed": ["coarse"], "model": model.state_dict(), "train_ids": [], "info": {},
                    "latent_stats": {"mean": torch.zeros(L), "cov": torch.eye(L)}}, path)
        return LatentSpace.load(path)
    return LatentSpace(model, cfg, np.zeros(cfg.latent_dim), np.eye(cfg.latent_dim))


def test_a_mapping_refuses_another_latent_model_or_embedder(small, models, tmp_path, monkeypatch):
    space, emb = models
    _, run, asset = small
    m = load_mapping(asset, embedder=emb, space=space)
    assert asset.stat().st_size < 200_000 and m.latent == map_net.latent_identity(space)
    assert m.latent["source"] == "pretrained" and m.embedder == emb.identity()
    z = m(emb.embed_text(["a skirt"]))
    assert z.shape == (1, 32)
    assert np.allclose(z, load_mapping(run)(emb.embed_text(["a skirt"])), atol=0.05)       # fp16 asset ~ run
    with pytest.raises(LatentMismatch, match="experiments/train_mapping.sh") as info:
        load_mapping(asset, space=_other_latent_space())
    assert m.latent["digest"] in str(info.value)
    other = _other_latent_space(tmp_path / "other.pt")
    with pytest.raises(LatentMismatch, match=f"wordrobe train mapping --latent {tmp_path / 'other.pt'}"):
        m.check(space=other)
    state = torch.load(asset, weights_only=True)
    state["embedder"] = {**state["embedder"], "version": "1.000000000000"}
    torch.save(state, tmp_path / "foreign.pt")
    with pytest.raises(EmbedderMismatch, match="was made with the embedder"):
        load_mapping(tmp_path / "foreign.pt", embedder=emb)
    monkeypatch.setattr(mapping, "DEFAULT_ASSET", tmp_path / "missing.pt")
    with pytest.raises(FileNotFoundError, match="bash experiments/train_mapping.sh"):
        load_mapping()


def test_mapping_exports_to_onnx_with_parity(small, tmp_path):
    pytest.importorskip("onnxscript")
    pytest.importorskip("onnxruntime")
    from wordrobe_lite.text.embedders.onnx_export import onnx_parity

    m = load_mapping(small[2])
    path = mapping.export_mapping_onnx(m, tmp_path / "mapping.onnx")
    x = torch.nn.functional.normalize(torch.randn(7, 384), dim=1)
    assert onnx_parity(m.net, path, (x,)) <= 1e-4


def test_a_mapping_with_a_bank_keeps_codes_among_its_training_garments(small, tmp_path):
    from wordrobe_lite.text.prior import Bank

    p, run, plain = small
    bank = Bank.from_pairs(p)
    path = export_asset(run, tmp_path / "with_bank.pt", bank=bank)
    m, paper = load_mapping(path), load_mapping(plain)
    assert m.prior.mode == "retrieval" and len(m.bank) == int((~p.test).sum())
    assert paper.bank is None and paper.prior.mode == "none"
    psi = p.text[0, 0]
    code = m.text_code(psi)                            # the caption's own garment comes first
    assert m.bank.ids[code.indices[0]] == p.ids[0] and abs(code.weights.sum() - 1) < 1e-6
    assert len({int(m.bank.category[i]) for i in code.indices}) == 1
    assert np.allclose(m.text_code(psi, "none").z, paper(psi))
    img = m.image_code(p.psi[0, 0])
    assert np.allclose(img.z, (img.weights[:, None] * m.bank.phi[img.indices]).sum(0), atol=1e-5)
    with pytest.raises(ValueError, match="bank"):
        paper.text_code(psi, "retrieval")


# ----------------------------------------------------------------------------------------------------- CLI
def _leftovers(folder):
    return sorted(p.name for p in folder.iterdir() if p.name.startswith((".tmp-", ".old-")))


def test_text2garment_writes_obj_preview_and_json(small, tmp_path, capsys):
    from wordrobe_lite.fileio import read_obj

    _, _, asset = small
    out = tmp_path / "dress"
    assert main(["text2garment", "a knee-length skirt", "--mapping", str(asset), "--out", str(out),
                 "--resolution", "32"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["garment.json", "garment.obj", "latent.npz", "preview.png"]
    rec = json.loads((out / "garment.json").read_text())
    with np.load(out / "latent.npz") as z:                 # what `wordrobe edit` continues from
        assert np.allclose(z["latent"], rec["latent"]) and z["psi"].shape == (384,)
        assert abs(float(np.linalg.norm(z["psi"])) - 1.0) < 1e-5
    assert rec["prompt"] == "a knee-length skirt" and len(rec["latent"]) == 32
    assert rec["embedder"]["name"] == "minilm-lit" and rec["mapping"]["latent"] == rec["latent_model"]
    assert len(read_obj(out / "garment.obj").faces) == rec["n_faces"] > 0
    assert (out / "preview.png").stat().st_size > 2000
    # non-ASCII is accepted (NFKC-normalised); an existing folder is replaced only with --overwrite
    assert main(["text2garment", "une jupe \u2014 \u00e0 la cheville", "--mapping", str(asset), "--out", str(out),
                 "--resolution", "16"]) == 2
    assert "--overwrite" in capsys.readouterr().err
    assert main(["text2garment", "une jupe \u2014 \u00e0 la cheville", "--mapping", str(asset), "--out", str(out),
                 "--resolution", "16", "--overwrite"]) == 0
    assert json.loads((out / "garment.json").read_text())["prompt"] == "une jupe \u2014 \u00e0 la cheville"
    assert _leftovers(tmp_path) == []


@pytest.mark.parametrize("prompt, message", [("", "empty"), ("   \n ", "empty"), ("x" * 10_000, "10000 characters"),
                                             ("a skirt\x00", "control"), ("!!! ???", "no letters")])
def test_text2garment_refuses_bad_prompts_and_writes_nothing(small, tmp_path, capsys, prompt, message):
    out = tmp_path / "out"
    assert main(["text2garment", prompt, "--mapping", str(small[2]), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert not out.exists() and _leftovers(tmp_path) == []


def test_image2garment_takes_a_render_and_refuses_bad_images(small, tmp_path, capsys):
    from PIL import Image

    p, _, asset = small
    with np.load(p.info["dir"] + "/renders/tee.npz") as z:
        Image.fromarray(z["images"][0, 0]).save(tmp_path / "tee.png")
    out = tmp_path / "from_image"
    assert main(["image2garment", str(tmp_path / "tee.png"), "--mapping", str(asset), "--out", str(out),
                 "--resolution", "24"]) == 0
    rec = json.loads((out / "garment.json").read_text())
    assert rec["kind"] == "image2garment" and rec["image"].endswith("tee.png")
    (tmp_path / "junk.png").write_bytes(b"not an image")
    Image.fromarray(np.zeros((1, 1, 3), np.uint8)).save(tmp_path / "dot.png")
    (tmp_path / "huge.png").write_bytes(_png_header(16_384, 16_384))
    for name, message in (("junk.png", "not a readable image"), ("dot.png", "1x1"), ("huge.png", "largest side"),
                          ("missing.png", "does not exist")):
        bad_out = tmp_path / f"out_{name}"
        assert main(["image2garment", str(tmp_path / name), "--mapping", str(asset), "--out", str(bad_out)]) == 2
        assert message in capsys.readouterr().err
        assert not bad_out.exists()
    assert _leftovers(tmp_path) == []


def test_edit_changes_only_the_top_k_dimensions_by_the_amount(small, models):
    """WordRobe §3.4: psi_edit = w psi + (1 - w) psi_feature; only the k most-changed dimensions move, by ``amount``
    of the difference to MLP_map(psi_edit); w = 1 keeps the garment's own embedding."""
    from wordrobe_lite.text.edit import edit_latent
    from wordrobe_lite.text.garment import Text2Garment
    from wordrobe_lite.text.mapping import load_mapping

    space, emb = models
    t2g = Text2Garment(load_mapping(small[2]), emb, space)
    psi = t2g.embed_prompt("a knee-length skirt")
    z = t2g.mapping(psi[None])[0]
    e = edit_latent(t2g, z, psi, "ankle-length", w=0.5, k=5)
    changed = np.flatnonzero(~np.isclose(e.z, z))
    assert set(changed) <= set(e.dims.tolist()) and len(e.dims) == 5
    assert np.allclose(e.z[e.dims], e.z_mod[e.dims])                       # amount 1: all the way
    mix = 0.5 * psi + 0.5 * np.asarray(t2g.embedder.embed_text(["ankle-length"]), np.float64)[0]
    assert np.allclose(e.psi_edit, mix / np.linalg.norm(mix), atol=1e-6)
    assert np.allclose(e.z_mod, t2g.mapping(e.psi_edit[None])[0])
    # the k dimensions are those where the target differs most
    others = np.setdiff1d(np.arange(32), e.dims)
    assert np.abs(e.z_mod - z)[e.dims].min() >= np.abs(e.z_mod - z)[others].max()
    half = edit_latent(t2g, z, psi, "ankle-length", w=0.5, k=5, amount=0.5)
    assert np.allclose(half.z[e.dims], 0.5 * (z + e.z_mod)[e.dims])
    same = edit_latent(t2g, z, psi, "ankle-length", w=1.0, k=32)
    assert np.allclose(same.psi_edit, psi / np.linalg.norm(psi)) and np.allclose(same.z, t2g.mapping(psi[None])[0])
    for kwargs, message in (({"w": 1.5}, "w must be"), ({"k": 0}, "k must be"), ({"k": 33}, "k must be"),
                            ({"amount": float("nan")}, "amount")):
        with pytest.raises(ValueError, match=message):
            edit_latent(t2g, z, psi, "longer", **kwargs)
    with pytest.raises(ValueError, match="empty"):
        edit_latent(t2g, z, psi, "   ")
    with pytest.raises(ValueError, match="another embedder"):
        edit_latent(t2g, z, psi[:100], "longer")


def test_edit_cli_continues_from_a_latent_or_a_mesh_and_refuses_bad_input(small, tmp_path, capsys):
    from wordrobe_lite.garments import build_garment

    asset = str(small[2])
    src = tmp_path / "skirt"
    assert main(["text2garment", "a knee-length skirt", "--mapping", asset, "--out", str(src), "--resolution", "24"]) == 0
    out = tmp_path / "longer"
    assert main(["edit", str(src), "ankle-length", "--mapping", asset, "--out", str(out), "--k", "4",
                 "--resolution", "24"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["garment.json", "garment.obj", "latent.npz", "preview.png"]
    rec = json.loads((out / "garment.json").read_text())
    before = np.array(json.loads((src / "garment.json").read_text())["latent"])
    assert rec["kind"] == "edit" and rec["edit"]["feature_prompt"] == "ankle-length" and rec["edit"]["k"] == 4
    assert np.allclose(rec["source_latent"], before)
    assert np.count_nonzero(~np.isclose(np.array(rec["latent"]), before)) <= 4
    # a mesh in: encoded, and rendered for its embedding
    import trimesh

    g = build_garment("tee", 5)
    trimesh.Trimesh(g.mesh.vertices, g.mesh.faces, process=False).export(tmp_path / "tee.obj")
    assert main(["edit", str(tmp_path / "tee.obj"), "sleeveless", "--mapping", asset, "--out", str(tmp_path / "t2"),
                 "--resolution", "24"]) == 0
    np.savez(tmp_path / "nolatent.npz", z=np.zeros(32))
    np.savez(tmp_path / "short.npz", latent=np.zeros(8))
    capsys.readouterr()
    for args, message in (([str(src), "   "], "empty"), ([str(src), "longer", "--k", "0"], "k must be"),
                          ([str(src), "longer", "--w", "2"], "w must be"), ([str(tmp_path / "none.npz"), "longer"],
                                                                             "does not exist"),
                          ([str(tmp_path / "nolatent.npz"), "longer"], "no 'latent'"),
                          ([str(tmp_path / "short.npz"), "longer"], "8-d latent"),
                          ([str(tmp_path / "tee.obj"), "longer", "--refine", "-1"], "--refine")):
        bad = tmp_path / "bad"
        assert main(["edit", *args, "--mapping", asset, "--out", str(bad), "--resolution", "16"]) == 2, args
        err = capsys.readouterr().err
        assert message in err and err.count("\n") == 1, (args, err)
        assert not bad.exists()
    assert _leftovers(tmp_path) == []


def test_a_mapping_on_the_clip_backend_trains_and_generates_end_to_end(tiny_clip, models, tmp_path, capsys,
                                                                     monkeypatch):
    """The real-backend path: pairs embedded by a (tiny, random) transformers CLIP, a mapping trained on them, and
    text2garment with it; the minilm-lit embedder is refused for this mapping."""
    from wordrobe_lite.text.embedders.clip import ENV_CLIP_MODEL

    monkeypatch.setenv(ENV_CLIP_MODEL, str(tiny_clip))
    cfg = dataclasses.replace(SMALL, categories=("skirt_4_panels", "tee"), garments_per_category=2, steps=20)
    run = tmp_path / "clip_run"
    space, _ = models
    from wordrobe_lite.text.embedders.factory import load_embedder

    emb = load_embedder("clip")
    p = pairs_mod.build_pairs(tmp_path / "pairs", cfg, 0, emb, space)
    assert p.psi.shape[-1] == 32                                   # CLIP's projection size, not MiniLM's 384
    map_train.train_mapping(run, p, cfg, seed=0, progress=False)
    asset = export_asset(run, tmp_path / "clip_map.pt")
    out = tmp_path / "clip_garment"
    assert main(["text2garment", "a knee-length skirt", "--mapping", str(asset), "--out", str(out),
                 "--resolution", "16"]) == 0
    rec = json.loads((out / "garment.json").read_text())
    assert rec["embedder"]["name"] == "clip" and rec["mapping"]["embedder"]["dim"] == 32
    capsys.readouterr()
    assert main(["text2garment", "a skirt", "--mapping", str(asset), "--embedder", "minilm-lit",
                 "--out", str(tmp_path / "refused"), "--resolution", "16"]) == 2
    assert "clip" in capsys.readouterr().err and not (tmp_path / "refused").exists()


def test_cli_refuses_a_mapping_of_another_latent_model_or_embedder(small, tmp_path, capsys, monkeypatch):
    _, _, asset = small
    state = torch.load(asset, weights_only=True)
    for key, change, message in (("latent", {"digest": "ffffffffffff"}, "experiments/train_mapping.sh"),
                                 ("embedder", {"version": "1.000000000000"}, "was made with the embedder")):
        bad = dict(state, **{key: {**state[key], **change}})
        torch.save(bad, tmp_path / f"{key}.pt")
        assert main(["text2garment", "a skirt", "--mapping", str(tmp_path / f"{key}.pt"), "--out",
                     str(tmp_path / key)]) == 2
        assert message in capsys.readouterr().err and not (tmp_path / key).exists()
    _other_latent_space(tmp_path / "other.pt")
    assert main(["text2garment", "a skirt", "--mapping", str(asset), "--latent", str(tmp_path / "other.pt"),
                 "--out", str(tmp_path / "o")]) == 2
    assert "wordrobe train mapping --latent" in capsys.readouterr().err
    assert main(["text2garment", "a skirt", "--mapping", str(asset), "--embedder", "clip", "--out",
                 str(tmp_path / "c")]) == 2
    assert "name='clip'" in capsys.readouterr().err
    monkeypatch.setattr(mapping, "DEFAULT_ASSET", tmp_path / "not_made_yet.pt")
    assert main(["text2garment", "a skirt", "--out", str(tmp_path / "d")]) == 2
    assert "bash experiments/train_mapping.sh" in capsys.readouterr().err
    assert _leftovers(tmp_path) == []


def test_train_mapping_cli_on_a_dataset_folder_exports_and_resumes(fakes, models, tmp_path, capsys):
    data = fakes.make_fake_dataset(tmp_path / "data")
    args = ["train", "mapping", "--data", str(data), "--out", str(tmp_path / "run"), "--preset", "tiny", "--steps",
            "20", "--pairs", str(tmp_path / "pairs"), "--no-progress", "--threads", "1"]
    assert main(args + ["--export", str(tmp_path / "m.pt"), "--bank-fit-steps", "2"]) == 0
    assert "held-out MSE" in capsys.readouterr().out
    m = load_mapping(tmp_path / "m.pt")
    assert m.config.supervision == "weak" and m.info["pairs"]["n_test"] == 1 and m.info["pairs"]["n_train"] == 5
    assert len(m.bank) == 5 and m.prior.mode == "retrieval"          # the prior's bank: the training garments
    assert main(args) == 2 and "--resume" in capsys.readouterr().err
    assert main(args + ["--resume"]) == 0                                   # finished: nothing left to do
    assert main(args + ["--resume", "--loss", "l2"]) == 2
    assert "loss: checkpoint 'l1' vs now 'l2'" in capsys.readouterr().err


# ------------------------------------------------------------------------------------------------ evaluation
def test_geometry_measures_order_the_attributes_of_real_garments():
    from wordrobe_lite.garments import build_garment
    from wordrobe_lite.garments.frame import frame
    from wordrobe_lite.text.prompt_suite import geometry_measures, param_measures

    fr = frame()
    mini = build_garment("skirt_4_panels", 0, overrides={"hem_y": fr.knee_y + 0.2})
    maxi = build_garment("skirt_4_panels", 0, overrides={"hem_y": fr.ankle_y + 0.08})
    long_ = build_garment("tee", 0, overrides={"sleeve_length": 1.0})
    short = build_garment("tee", 0, overrides={"sleeve_length": 0.25})
    hood, plain = build_garment("jacket_hood", 0), build_garment("jacket", 0)
    loose = build_garment("tee", 1, overrides={"torso_ease": 0.07})
    fitted = build_garment("tee", 1, overrides={"torso_ease": 0.02})
    g = {k: geometry_measures(v.mesh) for k, v in
         dict(mini=mini, maxi=maxi, long=long_, short=short, hood=hood, plain=plain, loose=loose, fitted=fitted).items()}
    assert g["mini"]["hem_height"] > g["maxi"]["hem_height"] + 0.2
    assert g["long"]["sleeve_reach"] > g["short"]["sleeve_reach"] + 0.15
    assert g["hood"]["hood"] > g["plain"]["hood"] + 0.1
    assert g["loose"]["girth"] > g["fitted"]["girth"]
    assert param_measures("jacket_hood", hood.params)["hood"] == 1 and param_measures("jacket", plain.params)["hood"] == 0
    assert param_measures("tee_sleeveless", build_garment("tee_sleeveless", 0).params)["sleeve_reach"] == 0


def test_prompt_suite_paraphrases_are_not_training_captions_and_scores_have_chance(small, models):
    from wordrobe_lite.garments import CATEGORIES
    from wordrobe_lite.garments.captions import captions
    from wordrobe_lite.garments.params import sample_params
    from wordrobe_lite.text.prompt_suite import CATEGORY_PROMPTS, evaluate_prompts, novel_prompts, results_markdown

    assert set(CATEGORY_PROMPTS) == set(CATEGORIES)
    caps = [c for cat in CATEGORIES for s in range(40) for c in captions(cat, sample_params(cat, s), s)]
    assert novel_prompts(caps)["n_in_training_captions"] == 0
    space, emb = models
    p, _, asset = small
    res = evaluate_prompts(load_mapping(asset), emb, space, p, decode=False)
    cat = res["category"]
    assert cat["n_prompts"] == 6 and abs(cat["chance"]["top1"] - 1 / 3) < 1e-9 and cat["decoded"] is None
    assert 0 <= cat["latent"]["top1"] <= cat["latent"]["top3"] <= 1
    assert res["attributes"]["n_pairs"] >= 12 and res["attributes"]["geometry"] is None
    assert 0 <= res["attributes"]["params"] <= 1
    md = results_markdown({"weak": res})
    assert "| chance |" in md and "a pair of slacks" in md


def test_the_shipped_mapping_belongs_to_the_shipped_latent_model_and_embedder(models):
    """Fails after the latent model (or the embedder) is replaced until `bash experiments/train_mapping.sh` has
    re-derived wordrobe_lite/assets/mapping_default.pt: users would otherwise get the refusal below."""
    space, emb = models
    if not mapping.DEFAULT_ASSET.is_file():
        pytest.fail(f"{mapping.DEFAULT_ASSET} is missing: make it with `{map_net.SHIP_COMMAND}`")
    m = load_mapping(None, embedder=emb, space=space)
    r = m.info["result"]
    assert m.config.supervision == "weak" and m.config.loss == "l1"
    assert r["mse_image"] < 0.8 * r["mse_const"] and r["mse_text"] < 0.8 * r["mse_const"]
