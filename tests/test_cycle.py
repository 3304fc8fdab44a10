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


def test_cycle_errors_name_the_problem(cycled, tmp_path):
    from wordrobe_lite.latent.cycle import refine_encoder

    data, run, out, path = cycled
    with pytest.raises(ValueError, match="another seed"):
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
