"""Training runs (`wordrobe_lite.runs`): resume refuses another config, broken checkpoints give clear errors, the
learning-rate schedule meets its documented endpoints, model files round-trip, the shipped ones load."""
from __future__ import annotations

import math

import pytest
import torch

from wordrobe_lite import runs

FMT, VERSION, CMD = "wordrobe_lite.test_checkpoint", 1, "wordrobe train test --out RUN"


def _state(**over):
    model = {"w": torch.arange(6, dtype=torch.float32).reshape(2, 3) / 7, "n": torch.tensor([3]),
             "latent_mean": torch.tensor([0.1, 0.2])}
    return {"format": FMT, "version": VERSION, "config": {"lr": 1e-3, "steps": 10, "width": 8}, "seed": 0,
            "model": model, "history": [{"event": "step", "step": 1, "loss": 0.5}], **over}


def _open(out, resume):
    return runs.open_run(out, FMT, VERSION, "test", CMD, resume)


def test_a_resumed_run_refuses_another_config_seed_or_data(tmp_path):
    runs.save_run(tmp_path, _state(), plot=None)
    assert {p.name for p in tmp_path.iterdir()} == {"checkpoint.pt", "metrics.jsonl"}
    with pytest.raises(runs.RunExists, match="already holds a test run; pass --resume") as info:
        _open(tmp_path, resume=False)
    assert isinstance(info.value, FileExistsError) and isinstance(info.value, ValueError)
    ckpt = _open(tmp_path, resume=True)
    runs.check_resume(tmp_path, ckpt, {"lr": 1e-3, "steps": 20, "width": 8}, 0, resumable=("steps",))
    with pytest.raises(ValueError, match=r"config differs \(width: checkpoint 8 vs now 16\); use the same"):
        runs.check_resume(tmp_path, ckpt, {"lr": 1e-3, "steps": 10, "width": 16}, 0)
    with pytest.raises(ValueError, match="trained with seed 0, not 3; pass --seed 0"):
        runs.check_resume(tmp_path, ckpt, ckpt["config"], 3)
    with pytest.raises(ValueError, match="trained with another training data"):
        runs.check_resume(tmp_path, ckpt, ckpt["config"], 0, training_data=(["a"], ["b"]))
    # a field added after the checkpoint was written takes the value it was trained with
    runs.check_resume(tmp_path, ckpt, {**ckpt["config"], "new": 1}, 0, legacy={"new": 1})
    with pytest.raises(FileNotFoundError, match="nothing to resume.*drop --resume"):
        _open(tmp_path / "empty", resume=True)
    assert runs.open_run(tmp_path / "empty", FMT, VERSION, "test", CMD, True, missing_ok=True) is None


def test_a_trainer_refuses_to_resume_with_another_config(tmp_path):
    import dataclasses

    import numpy as np

    from wordrobe_lite.config import MappingConfig
    from wordrobe_lite.text.map_train import train_mapping
    from wordrobe_lite.text.pairs import Pairs

    rng = np.random.default_rng(0)
    n, views = 12, 2
    unit = rng.normal(size=(n, views, 16)).astype(np.float32)
    unit /= np.linalg.norm(unit, axis=-1, keepdims=True)
    info = {"key": "random", "settings": {}, "embedder": {"name": "random", "version": "0", "dim": 16},
            "latent": {"digest": "000000000000", "latent_dim": 4, "source": "random"}}
    pairs = Pairs(rng.normal(size=(n, 4)).astype(np.float32), unit, unit, np.zeros(n, np.int64), np.arange(n) >= 9,
                  np.array([f"g{i}" for i in range(n)]), np.full((n, views), "a garment"), np.full((n, views), "t"),
                  [{}] * n, ["skirt_4_panels"], info)
    cfg = dataclasses.replace(MappingConfig.tiny(), steps=4, checkpoint_every=2, eval_every=2, batch_size=4)
    train_mapping(tmp_path, pairs, cfg, progress=False)
    with pytest.raises(ValueError, match=r"cannot resume .*: its config differs \(width: checkpoint"):
        train_mapping(tmp_path, pairs, dataclasses.replace(cfg, width=cfg.width * 2), resume=True, progress=False)
    with pytest.raises(runs.RunExists, match="already holds a mapping run"):
        train_mapping(tmp_path, pairs, cfg, progress=False)


def test_truncated_foreign_and_missing_checkpoints_give_clear_errors(tmp_path):
    path = runs.save_checkpoint(tmp_path, _state())
    path.write_bytes(path.read_bytes()[:200])
    with pytest.raises(ValueError, match="not a readable wordrobe_lite test file .*delete it and retrain"):
        runs.read_checkpoint(tmp_path, FMT, VERSION, "test", CMD)
    runs.save_checkpoint(tmp_path, _state(format="someone.else"))
    with pytest.raises(ValueError, match="is not a wordrobe_lite test checkpoint"):
        runs.read_checkpoint(tmp_path, FMT, VERSION, "test", CMD)
    runs.save_checkpoint(tmp_path, _state(version=2))
    with pytest.raises(ValueError, match="test checkpoint version 2, this wordrobe_lite reads 1; retrain"):
        runs.read_checkpoint(tmp_path / "checkpoint.pt", FMT, VERSION, "test", CMD)
    with pytest.raises(FileNotFoundError, match=r"train one first \(`wordrobe train test --out RUN`\)"):
        runs.read_checkpoint(tmp_path / "nope", FMT, VERSION, "test", CMD)
    (tmp_path / "junk.pt").write_bytes(b"not a model")
    with pytest.raises(ValueError, match="not a readable wordrobe_lite test file"):
        runs.read_model(tmp_path / "junk.pt", "m", 1, "test", CMD, FMT, VERSION)


def test_trainer_checkpoints_name_what_they_are(tmp_path):
    from wordrobe_lite.latent.checkpoint import read_checkpoint as latent_checkpoint
    from wordrobe_lite.text.embedders.lit import read_checkpoint as embedder_checkpoint

    runs.save_checkpoint(tmp_path, _state())
    with pytest.raises(ValueError, match="not a wordrobe_lite latent checkpoint"):
        latent_checkpoint(tmp_path)
    with pytest.raises(FileNotFoundError, match="wordrobe train embedder"):
        embedder_checkpoint(tmp_path / "missing")


def test_learning_rate_meets_its_documented_endpoints():
    lr, end, warm = 2e-3, 99, 10
    rates = [runs.learning_rate(s, lr, end, warm, 0.05) for s in range(120)]
    assert rates[0] == pytest.approx(lr / warm) and rates[warm - 1] == pytest.approx(lr)   # linear warm-up
    assert rates[warm] == pytest.approx(lr) and rates[end] == pytest.approx(0.05 * lr)     # cosine to lr * lr_final
    assert rates[54] == pytest.approx(lr * (0.05 + 0.95 * 0.5 * (1 + math.cos(math.pi * 44 / 89))))
    assert all(a >= b for a, b in zip(rates[warm:], rates[warm + 1:]))
    assert set(rates[end:]) == {rates[end]}                                                  # held after the end
    assert {runs.learning_rate(s, lr, end, 0, 0.05, "constant") for s in range(120)} == {lr}
    assert runs.learning_rate(5, lr, 3, 3, 0.1) == lr                  # no room for a cosine: constant
    # overlap: the warm-up ramp multiplies a cosine that runs from step 0 to 0 at ``end``
    over = [runs.learning_rate(s, lr, 100, 4, overlap=True) for s in range(101)]
    assert over[0] == pytest.approx(lr / 4 * 0.5 * (1 + math.cos(0.0)))
    assert over[3] == pytest.approx(lr * 0.5 * (1 + math.cos(math.pi * 0.03))) and over[100] == pytest.approx(0.0)
    with pytest.raises(ValueError, match="schedule must be one of cosine, constant"):
        runs.learning_rate(50, lr, end, 0, 0.1, "linear")


def test_export_then_read_round_trips(tmp_path):
    state = _state()
    for dtype, tol in (("float16", 1e-3), ("float32", 0.0)):
        weights = runs.cast_weights(state["model"], dtype, keep=("latent_",))
        assert weights["w"].dtype == getattr(torch, dtype) and weights["latent_mean"].dtype == torch.float32
        assert weights["n"].dtype == torch.int64
        path = runs.write_model(tmp_path / f"{dtype}.pt", "m", 1, {"config": state["config"], "model": weights,
                                                                    "info": {"note": dtype}})
        back = runs.read_model(path, "m", 1, "test", CMD)
        assert back["format"] == "m" and back["info"] == {"note": dtype} and back["source"] == str(path)
        assert all(v.dtype == torch.float32 for k, v in back["model"].items() if k != "n")
        for k, v in state["model"].items():
            assert torch.allclose(back["model"][k].to(v.dtype), v, atol=tol, rtol=0), k
        stored = runs.read_model(path, "m", 1, "test", CMD, as_stored=True)
        assert stored["model"]["w"].dtype == getattr(torch, dtype) and "source" not in stored
    # a run folder reads as a model too, where the reader accepts runs
    runs.save_checkpoint(tmp_path / "run", state)
    assert torch.equal(runs.read_model(tmp_path / "run", "m", 1, "test", CMD, FMT, VERSION)["model"]["w"],
                       state["model"]["w"])
    with pytest.raises(ValueError, match="is not a wordrobe_lite test model file"):
        runs.read_model(tmp_path / "run", "m", 1, "test", CMD)
    runs.write_model(tmp_path / "v2.pt", "m", 2, {"model": {}})
    with pytest.raises(ValueError, match="test model-file version 2; this wordrobe_lite reads 1"):
        runs.read_model(tmp_path / "v2.pt", "m", 1, "test", CMD)
    with pytest.raises(ValueError, match="dtype must be 'float16' or 'float32'"):
        runs.cast_weights(state["model"], "bfloat16")


@pytest.mark.parametrize("name", ["latent_default.pt", "embedder_default.pt", "mapping_default.pt"])
def test_the_shipped_model_files_are_read_and_rewritten_byte_for_byte(name):
    from wordrobe_lite.latent import checkpoint as latent
    from wordrobe_lite.paths import ASSETS
    from wordrobe_lite.text import mapping
    from wordrobe_lite.text.embedders import minilm_lit

    fmt = {"latent_default.pt": latent.ASSET_FORMAT, "embedder_default.pt": minilm_lit.ASSET_FORMAT,
           "mapping_default.pt": mapping.ASSET_FORMAT}[name]
    path = ASSETS / name
    stored = runs.read_model(path, fmt, 1, "shipped", CMD, as_stored=True)
    assert runs.torch_bytes(stored) == path.read_bytes()
    assert all(v.dtype != torch.float16 for v in runs.read_model(path, fmt, 1, "shipped", CMD)["model"].values())


def test_loss_curve_is_a_deterministic_png(tmp_path):
    curves = [([1, 2, 3], [0.5, 0.3, 0.2], "loss", "-")]
    right = [([1, 3], [0.4, 0.9], "accuracy", {"color": "tab:orange", "marker": "o"})]
    a = runs.plot_curves(tmp_path / "a.png", "t", curves, right=right, right_ylim=(0, 1), marks=[(2, "fine")])
    b = runs.plot_curves(tmp_path / "b.png", "t", curves, right=right, right_ylim=(0, 1), marks=[(2, "fine")])
    assert a.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and a.read_bytes() == b.read_bytes()
