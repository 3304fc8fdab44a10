"""The embedder a user relies on (notebook 03): one space of unit vectors for text, photos and sketches, that refuses
bad images and foreign mapping files, trains reproducibly (resume = uninterrupted), and exports to ONNX."""
from __future__ import annotations

import dataclasses
import struct
import zlib

import numpy as np
import pytest
import torch

from wordrobe_lite.config import EmbedderConfig
from wordrobe_lite.text.embedders import lit
from wordrobe_lite.text.embedders.base import EmbedderMismatch, check_identity
from wordrobe_lite.text.embedders.factory import load_embedder
from wordrobe_lite.text.embedders.minilm_lit import DEFAULT_ASSET, MiniLMLiT

TINY = EmbedderConfig.tiny()


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    """A tiny embedder trained once (about 15 s on one core), with its evaluation pool built."""
    torch.set_num_threads(1)
    run = tmp_path_factory.mktemp("embedder") / "run"
    lit.train_embedder(run, TINY, seed=0, progress=False)
    lit.build_pool(run / "data", TINY, 0, "eval")
    return run


@pytest.fixture(scope="module")
def tiny_embedder(tiny_run):
    return MiniLMLiT.load(tiny_run)


def _png_header(width: int, height: int) -> bytes:
    """A PNG whose header claims width x height (no pixel data): a reader must refuse it before decoding."""
    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0))
            + chunk(b"IEND", b""))


def test_text_tower_is_deterministic_unit_norm_and_batch_independent(tiny_embedder):
    texts = ["a red dress", "a pair of wide-leg trousers in navy blue denim", "a hooded jacket", "a mini skirt"]
    with tiny_embedder.raw():
        a = tiny_embedder.embed_text(texts)
        b = tiny_embedder.embed_text(texts, batch_size=1)
        c = tiny_embedder.embed_text(texts[::-1], batch_size=3).flip(0)
    assert a.shape == (4, 384) and a.dtype == torch.float32
    assert torch.allclose(a.norm(dim=1), torch.ones(4), atol=1e-5)
    assert torch.allclose(a, b, atol=1e-5) and torch.allclose(a, c, atol=1e-5)
    assert (a @ a.T).fill_diagonal_(0).max() < 0.95          # different prompts, different vectors
    centred = tiny_embedder.embed_text(texts)
    assert torch.allclose(centred.norm(dim=1), torch.ones(4), atol=1e-5) and not torch.allclose(centred, a)
    assert tiny_embedder.embed_text([]).shape == (0, 384)
    with pytest.raises(ValueError, match="list"):
        tiny_embedder.embed_text("a red dress")


def test_images_of_any_size_and_background_embed_alike(tiny_embedder, tmp_path):
    from PIL import Image

    rng = np.random.default_rng(0)
    drawing = np.full((150, 100, 3), 255, np.uint8)
    drawing[30:120, 40:60] = 0                                  # a black stroke on white
    rgba = np.zeros((150, 100, 4), np.uint8)                    # the same stroke on a transparent background
    rgba[30:120, 40:60, 3] = 255
    Image.fromarray(rgba).save(tmp_path / "stroke.png")
    Image.fromarray(drawing).save(tmp_path / "stroke.jpg", quality=95)
    big = np.asarray(Image.fromarray(drawing).resize((1000, 1500), Image.NEAREST))
    others = [rng.integers(0, 256, (40, 70, 3), dtype=np.uint8), drawing[..., 0]]
    e = tiny_embedder.embed_image([drawing, rgba, str(tmp_path / "stroke.png"), tmp_path / "stroke.jpg", big, *others])
    assert e.shape == (7, 384)
    assert torch.allclose(e.norm(dim=1), torch.ones(7), atol=1e-5)
    assert torch.allclose(e[0], e[1], atol=1e-5) and torch.allclose(e[0], e[2], atol=1e-5)   # transparent = white
    assert float(e[0] @ e[3]) > 0.99 and float(e[0] @ e[4]) > 0.99     # JPEG artefacts, 10x the size
    assert torch.allclose(e[0], e[6], atol=1e-5)                       # grey = RGB
    alone = tiny_embedder.embed_image([others[0]])
    assert torch.allclose(alone[0], e[5], atol=1e-5)                   # batching changes nothing


def test_bad_images_are_refused_with_a_clear_error(tiny_embedder, tmp_path):
    (tmp_path / "junk.png").write_bytes(b"not an image at all")
    (tmp_path / "huge.png").write_bytes(_png_header(16_384, 16_384))
    for bad, match in ((np.zeros((1, 1, 3), np.uint8), "1x1 pixels"),
                       (np.zeros((9000, 20, 3), np.uint8), "largest side"),
                       (np.zeros((32, 32, 3), np.float32), "uint8"),
                       (np.zeros((32, 32, 2), np.uint8), "shape"),
                       (str(tmp_path / "junk.png"), "not a readable image"),
                       (str(tmp_path / "huge.png"), "largest side accepted"),
                       (str(tmp_path / "missing.png"), "does not exist")):
        with pytest.raises((ValueError, FileNotFoundError), match=match):
            tiny_embedder.embed_image([bad])


def test_identity_is_checked_with_a_clear_error(tiny_embedder):
    ident = tiny_embedder.identity()
    assert ident["name"] == "minilm-lit" and ident["dim"] == 384 and ident["centred"] is True
    check_identity(ident, tiny_embedder)                               # same embedder: fine
    for change in ({"name": "clip"}, {"version": "1.000000000000"}, {"centred": False}, {"dim": 512}):
        with pytest.raises(EmbedderMismatch, match="was made with the embedder") as info:
            check_identity({**ident, **change}, tiny_embedder, what="mapping.pt")
        assert "mapping.pt" in str(info.value) and str(next(iter(change.values()))) in str(info.value)
    with pytest.raises(EmbedderMismatch, match="no valid embedder identity"):
        check_identity({"name": "minilm-lit"}, tiny_embedder)
    with pytest.raises(ValueError, match="unknown embedder"):
        load_embedder("open_clip")


def test_tiny_training_lowers_the_loss_and_retrieves_above_chance(tiny_run, tiny_embedder):
    from wordrobe_lite.text.embedders.retrieval import evaluate_embedder

    ckpt = lit.read_checkpoint(tiny_run)
    losses = [r["loss"] for r in ckpt["history"]]
    assert len(losses) == TINY.steps and np.mean(losses[-10:]) < 0.6 * np.mean(losses[:5])
    assert np.log(TINY.batch_size) * 0.9 < losses[0] < np.log(TINY.batch_size) * 1.6   # starts near chance
    res = evaluate_embedder(tiny_embedder, lit.build_pool(tiny_run / "data", TINY, 0, "eval"))
    photo = res["photo"]["centred"]
    assert photo["text_to_image"]["R@5"] > 1.5 * photo["chance"]["R@5"]
    assert photo["category_top1"]["text_to_image"] > 2 * photo["category_top1"]["chance"]
    assert res["sketch"]["raw"]["image_to_text"]["R@5"] > res["sketch"]["raw"]["chance"]["R@5"]
    assert res["photo"]["centred"]["gap"] < res["photo"]["raw"]["gap"]       # centring closes the gap


def test_resume_gives_the_uninterrupted_weights(tiny_run, tmp_path):
    cfg = dataclasses.replace(TINY, steps=8, checkpoint_every=4)
    data = tiny_run / "data"
    full = lit.read_checkpoint(lit.train_embedder(tmp_path / "full", cfg, seed=0, progress=False, data_dir=data))

    class Stop(Exception):
        pass

    def interrupt(step, record):
        if step == 6:
            raise Stop

    with pytest.raises(Stop):
        lit.train_embedder(tmp_path / "cut", cfg, seed=0, progress=False, data_dir=data, callbacks=[interrupt])
    assert lit.read_checkpoint(tmp_path / "cut")["step"] == 4
    with pytest.raises(FileExistsError, match="--resume"):
        lit.train_embedder(tmp_path / "cut", cfg, seed=0, progress=False, data_dir=data)
    with pytest.raises(ValueError, match="config differs"):
        lit.train_embedder(tmp_path / "cut", dataclasses.replace(cfg, lr=1e-3), seed=0, resume=True, data_dir=data,
                           progress=False)
    resumed = lit.read_checkpoint(lit.train_embedder(tmp_path / "cut", cfg, seed=0, resume=True, progress=False,
                                                     data_dir=data))
    again = lit.read_checkpoint(lit.train_embedder(tmp_path / "again", cfg, seed=0, progress=False, data_dir=data))
    for other in (resumed, again):
        assert other["step"] == 8 and other["logit_scale"] == full["logit_scale"]
        assert all(torch.equal(full["model"][k], other["model"][k]) for k in full["model"])
        assert [r["loss"] for r in other["history"]] == [r["loss"] for r in full["history"]]
    with pytest.raises(FileNotFoundError, match="nothing to resume"):
        lit.train_embedder(tmp_path / "none", cfg, resume=True, data_dir=data, progress=False)


def test_exported_model_file_is_small_and_loads_the_same(tiny_run, tiny_embedder, tmp_path):
    from wordrobe_lite.text.embedders.minilm_lit import export_asset

    path = export_asset(tiny_run, tmp_path / "emb.pt")
    emb = load_embedder("minilm-lit", weights=path)
    n_params = sum(p.numel() for p in emb.tower.parameters())
    assert path.stat().st_size < 2.2 * n_params + 50_000 and emb.identity()["name"] == "minilm-lit"   # fp16
    assert emb.version != tiny_embedder.version                       # fp16 weights are other weights
    img = [np.full((64, 64, 3), 200, np.uint8)]
    assert float(emb.embed_image(img)[0] @ tiny_embedder.embed_image(img)[0]) > 0.999


def test_clip_backend_loads_offline_and_embeds(tiny_clip, tmp_path, monkeypatch):
    pytest.importorskip("transformers")
    from wordrobe_lite.text.embedders.clip import ENV_CLIP_MODEL, ClipWeightsNotFound

    monkeypatch.delenv(ENV_CLIP_MODEL, raising=False)
    monkeypatch.setenv("HF_HUB_CACHE", str(tmp_path / "empty_cache"))
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    with pytest.raises(ClipWeightsNotFound, match="huggingface-cli download") as info:
        load_embedder("clip")
    assert ENV_CLIP_MODEL in str(info.value)
    with pytest.raises(ClipWeightsNotFound, match="no config.json"):
        load_embedder("clip", model_dir=tmp_path)
    folder = tiny_clip
    monkeypatch.setenv(ENV_CLIP_MODEL, str(folder))
    emb = load_embedder("clip")
    texts = ["a red dress", "red", "a dress with a very long description " * 20]     # truncated at 77 tokens
    t = emb.embed_text(texts)
    i = emb.embed_image([np.full((100, 80, 3), 30, np.uint8), np.zeros((64, 64, 4), np.uint8)])
    assert t.shape == (3, 32) and i.shape == (2, 32)
    assert torch.allclose(t.norm(dim=1), torch.ones(3), atol=1e-5) and torch.allclose(i.norm(dim=1), torch.ones(2), atol=1e-5)
    assert torch.allclose(emb.embed_text(texts, batch_size=1), t, atol=1e-5)
    ident = emb.identity()
    assert ident["name"] == "clip" and ident["dim"] == 32 and ident["centred"] is False
    assert load_embedder("clip", model_dir=folder).identity() == ident          # same weights, same identity
    with pytest.raises(EmbedderMismatch, match="minilm-lit"):
        check_identity({"name": "minilm-lit", "version": "1.0", "dim": 384, "centred": True}, emb)
    emb.set_means(t.mean(0), i.mean(0))                                          # the gap can be centred here too
    assert emb.identity()["centred"] and torch.allclose(emb.embed_text(texts).norm(dim=1), torch.ones(3), atol=1e-5)


def test_onnx_image_tower_matches_torch(tiny_embedder, tmp_path):
    pytest.importorskip("onnxruntime")
    from wordrobe_lite.text.embedders.minilm_lit import export_image_tower_onnx
    from wordrobe_lite.text.embedders.onnx_export import onnx_parity, onnx_session

    path = export_image_tower_onnx(tiny_embedder, tmp_path / "image_tower.onnx")
    sess = onnx_session(path)
    assert [i.name for i in sess.get_inputs()] == ["pixels"] and [o.name for o in sess.get_outputs()] == ["embedding"]
    x = torch.rand(5, 3, TINY.image_size, TINY.image_size, generator=torch.Generator().manual_seed(0))
    tower = tiny_embedder.tower
    mean = tiny_embedder.image_mean

    def reference(pixels):
        return torch.nn.functional.normalize(tower(pixels) - mean, dim=-1)

    ref = torch.nn.Module()
    ref.forward = reference
    assert onnx_parity(ref, path, (x,)) <= 1e-4                        # batch 5, exported at batch 2


def test_texture_prompts_are_understood_by_the_texture_generator():
    from wordrobe_lite.text.embedders.renders import sample_texture_prompt
    from wordrobe_lite.texture.generators.prompt import parse_prompt

    rng = np.random.default_rng(0)
    for _ in range(200):
        prompt = sample_texture_prompt(rng)
        spec = parse_prompt(prompt, warn=False)
        assert not spec.fallback and not spec.ignored, prompt


def test_photos_and_sketches_look_like_their_kind():
    from wordrobe_lite.garments import build_garment
    from wordrobe_lite.text.embedders.renders import photo, random_view, sketch

    g = build_garment("skirt_4_panels", 3)
    rng = np.random.default_rng(1)
    ph = photo(g.mesh, "red cotton", random_view(rng, "photo", tight_share=1.0), size=64)
    sk = sketch(g.mesh, random_view(rng, "sketch", tight_share=1.0), rng, size=64)
    assert ph.shape == sk.shape == (64, 64, 3) and ph.dtype == sk.dtype == np.uint8
    garment = (ph != 255).any(axis=2)
    assert 0.15 < garment.mean() < 0.9 and ph[garment][:, 0].mean() > 1.5 * ph[garment][:, 2].mean()  # red
    assert (sk[..., 0] == sk[..., 1]).all() and (sk[..., 0] == sk[..., 2]).all()       # grey levels only
    assert (sk > 250).mean() > 0.6 and (sk < 100).mean() > 0.02                          # black lines on white


def test_cli_train_and_evaluate_embedder(tiny_run, tmp_path, capsys):
    from wordrobe_lite import cli

    assert cli.main(["train", "embedder", "--out", str(tmp_path / "r"), "--preset", "tiny", "--resume"]) == 2
    assert "nothing to resume" in capsys.readouterr().err
    js, md = tmp_path / "res.json", tmp_path / "res.md"
    assert cli.main(["evaluate", "embedder", str(tiny_run), "--json", str(js), "--md", str(md), "--no-progress"]) == 0
    import json

    res = json.loads(js.read_text())
    assert res["embedder"]["name"] == "minilm-lit" and "R@5" in res["photo"]["raw"]["text_to_image"]
    assert "text→image" in md.read_text()


@pytest.mark.skipif(not DEFAULT_ASSET.is_file(), reason="shipped embedder weights not built yet")
def test_shipped_embedder_finds_the_garment_a_prompt_names():
    from wordrobe_lite.garments import build_garment
    from wordrobe_lite.text.embedders.renders import photo

    emb = load_embedder()
    assert emb.identity()["name"] == "minilm-lit" and emb.centred and DEFAULT_ASSET.stat().st_size < 8_000_000
    cats = {"skirt_4_panels": "a navy blue skirt", "tee": "a navy blue t-shirt",
            "pants_straight_sides": "a pair of navy blue trousers", "jacket_hood": "a navy blue hooded jacket"}
    view = {"azimuth": 0.0, "elevation": 5.0, "framing": "tight"}
    images = [photo(build_garment(c, 777).mesh, "navy blue cotton", view, size=emb.image_size) for c in cats]
    sim = emb.embed_text(list(cats.values())) @ emb.embed_image(images).T
    assert (sim.argmax(dim=1) == torch.arange(len(cats))).float().mean() >= 0.75
