"""``wordrobe train latent``, ``reconstruct``, ``sample`` and ``interpolate`` end to end on a tiny model."""
from __future__ import annotations

import numpy as np
import pytest

from wordrobe_lite.cli import main



@pytest.fixture(scope="module")
def trained(tiny_latent_run):
    """The split dataset of conftest and the tiny preset's model the CLI trained on it (shared with
    tests/test_evaluate.py)."""
    return tiny_latent_run


def test_train_latent_cli_run_folder_and_errors(trained, capsys):
    data, run = trained
    assert {p.name for p in run.iterdir()} == {"checkpoint.pt", "metrics.jsonl", "loss_curve.png"}
    before = (run / "checkpoint.pt").read_bytes()
    capsys.readouterr()
    assert main(["train", "latent", "--data", str(data), "--out", str(run), "--preset", "tiny"]) == 2
    assert "--resume" in capsys.readouterr().err
    # resuming a finished run has nothing left to do and leaves it untouched
    assert main(["train", "latent", "--data", str(data), "--out", str(run), "--preset", "tiny", "--resume",
                 "--no-progress"]) == 0
    assert (run / "checkpoint.pt").read_bytes() == before
    assert main(["train", "latent", "--data", str(data), "--out", str(run), "--preset", "tiny", "--resume",
                 "--lr", "1e-3"]) == 2
    assert "lr: checkpoint 0.005 vs now 0.001" in capsys.readouterr().err
    assert main(["train", "latent", "--data", str(data), "--out", str(run) + "x", "--epochs", "1", "2", "3"]) == 2
    assert "--epochs takes one or two" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["train", "latent", "--data", str(data), "--out", "x", "--preset", "huge"])


def _chamfer(a, b):
    from wordrobe_lite.geometry.metrics import chamfer_distance

    return chamfer_distance(a, b)


def test_reconstruct_is_close_to_its_input_and_deterministic(trained, tmp_path):
    from wordrobe_lite.data.dataset import open_dataset
    from wordrobe_lite.fileio import read_obj

    data, run = trained
    ds = open_dataset(data)
    src = ds.folder(ds.entries[0]) / "mesh.obj"
    args = ["reconstruct", str(src), "--model", str(run), "--frame", "canonical", "--units", "m",
            "--resolution", "32"]
    assert main(args + ["--out", str(tmp_path / "a.obj")]) == 0
    assert main(args + ["--out", str(tmp_path / "b.obj")]) == 0
    assert (tmp_path / "a.obj").read_bytes() == (tmp_path / "b.obj").read_bytes()
    assert (tmp_path / "a.png").stat().st_size > 1000  # preview: input | reconstruction
    rec = read_obj(tmp_path / "a.obj")
    assert len(rec.faces) > 100
    own, other = _chamfer(rec, ds.mesh(ds.entries[0])), _chamfer(rec, ds.mesh(ds.entries[4]))
    assert own < 0.5 * other, (own, other)

    # an input in centimetres, somewhere else in space: the reconstruction comes back overlaying it
    import trimesh

    from wordrobe_lite.fileio import write_obj

    gt = ds.mesh(ds.entries[0])
    moved = trimesh.Trimesh(np.asarray(gt.vertices) * 100 + np.array([40.0, 250.0, -30.0]), gt.faces, process=False)
    write_obj(tmp_path / "skirt_cm.obj", moved)
    assert main(["reconstruct", str(tmp_path / "skirt_cm.obj"), "--model", str(run), "--units", "cm",
                 "--category", "skirt_2_panels", "--resolution", "32", "--out", str(tmp_path / "cm.obj"), "--no-preview"]) == 0
    back = read_obj(tmp_path / "cm.obj")
    assert not (tmp_path / "cm.png").exists()
    assert _chamfer(back, moved) / 100 ** 2 < 2 * own + 1e-6  # the same fit, in the input's cm frame
    # centred on the input (cm): within a few cm for this tiny model (5.3 on some CPUs), against 250 cm unmoved
    assert np.abs(back.bounds.mean(0) - moved.bounds.mean(0)).max() < 8.0

    # bf16 decoding gives nearly the same surface
    assert main(args + ["--out", str(tmp_path / "bf.obj"), "--bf16", "--no-preview"]) == 0
    assert _chamfer(read_obj(tmp_path / "bf.obj"), rec) < 0.2 * other
    assert main(["reconstruct", str(src), "--model", str(run), "--out", str(tmp_path / "a.ply")]) == 2
    assert main(["reconstruct", str(tmp_path / "missing.obj"), "--model", str(run),
                 "--out", str(tmp_path / "c.obj")]) == 2


def test_interpolate_ends_at_the_reconstructions_and_sample_writes_garments(trained, tmp_path):
    from wordrobe_lite.data.dataset import open_dataset

    data, run = trained
    ds = open_dataset(data)
    a, b = (str(ds.folder(ds.entries[i]) / "mesh.obj") for i in (0, 3))
    opts = ["--model", str(run), "--frame", "canonical", "--units", "m", "--resolution", "32"]
    assert main(["interpolate", a, b, "--steps", "3", "--out", str(tmp_path / "interp")] + opts) == 0
    assert sorted(p.name for p in (tmp_path / "interp").iterdir()) == [
        "latents.npz", "preview.png", "step_000.obj", "step_001.obj", "step_002.obj"]
    assert main(["reconstruct", a, "--out", str(tmp_path / "a.obj"), "--align", "none"] + opts) == 0
    from wordrobe_lite.fileio import read_obj

    # canonical input, no alignment: the reconstruction and the first interpolation step are the same surface
    np.testing.assert_allclose(read_obj(tmp_path / "interp" / "step_000.obj").vertices,
                               read_obj(tmp_path / "a.obj").vertices, atol=1e-5)
    z = np.load(tmp_path / "interp" / "latents.npz")["latents"]
    np.testing.assert_allclose(z[1], 0.5 * (z[0] + z[2]), atol=1e-6)

    assert main(["sample", "--n", "2", "--temperature", "0.5", "--out", str(tmp_path / "s"), "--model", str(run),
                 "--resolution", "32"]) == 0
    assert sorted(p.name for p in (tmp_path / "s").iterdir()) == ["latents.npz", "preview.png", "sample_000.obj",
                                                                  "sample_001.obj"]
    assert main(["sample", "--n", "0", "--out", str(tmp_path / "t"), "--model", str(run)]) == 2
    assert main(["sample", "--out", str(tmp_path / "t"), "--model", str(tmp_path / "norun")]) == 2


def test_decoding_in_chunks_gives_the_one_call_udf(trained):
    import torch

    from wordrobe_lite.latent import space as latent
    from wordrobe_lite.latent import LatentSpace
    from wordrobe_lite.latent.models import logits_to_udf

    space = LatentSpace.load(trained[1])
    z = space.latent_mean
    q = np.random.default_rng(0).uniform(-1, 1, (2 * latent.DECODE_CHUNK + 17, 3)).astype(np.float32)
    with torch.no_grad():
        ref = logits_to_udf(space.model.logits(torch.as_tensor(z[None], dtype=torch.float32),
                                               torch.as_tensor(q[None]), space.level)[0], space.model.udf_clip)
        got = space.udf_function(z)(q)
        assert len(space.udf_function(z)(q[:0])) == 0
    torch.testing.assert_close(got, ref, rtol=1e-5, atol=1e-6)
