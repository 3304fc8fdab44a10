"""``LatentSpace.fit`` / ``latent.fit.fit_code``: the encoder's code refined through the frozen decoders."""
from __future__ import annotations

import numpy as np
import pytest


@pytest.fixture(scope="module")
def space_and_garment(tiny_latent_run):
    from wordrobe_lite.data.dataset import open_dataset
    from wordrobe_lite.latent import LatentSpace

    data, run = tiny_latent_run
    ds = open_dataset(data)
    unseen = next(e for e in ds.entries if e["group"] == "unseen")
    return LatentSpace.load(run), ds.mesh(unseen)


def _heldout_loss(space, mesh, z, seed=99):
    """L_dist of code z on exact-UDF queries the fit never saw (another seed)."""
    import torch

    from wordrobe_lite.data.udf import sample_udf
    from wordrobe_lite.geometry.mesh import to_network_mesh
    from wordrobe_lite.latent.fit import FIT_QUERIES
    from wordrobe_lite.latent.losses import dist_loss

    gt = sample_udf(to_network_mesh(mesh), FIT_QUERIES, np.random.default_rng(seed))
    with torch.no_grad():
        logits = space.model.logits(torch.tensor(z, dtype=torch.float32)[None],
                                    torch.tensor(gt["queries"], dtype=torch.float32)[None], space.level)
        return float(dist_loss(logits, torch.tensor(gt["udf"], dtype=torch.float32)[None], space.model.udf_clip))


def test_fit_lowers_the_heldout_loss_and_is_deterministic(space_and_garment):
    space, mesh = space_and_garment
    before = [p.detach().clone() for p in space.model.parameters()]
    z0 = space.encode(mesh)
    assert np.array_equal(space.fit(mesh, steps=0), z0)  # 0 steps: the encoder's code
    z = space.fit(mesh, steps=40, guard=False)  # the descent itself (the surface check has its own test)
    assert np.array_equal(z, space.fit(mesh, steps=40, guard=False))  # same seed, same code
    assert not np.array_equal(z, space.fit(mesh, steps=40, seed=1, guard=False))
    assert _heldout_loss(space, mesh, z) < _heldout_loss(space, mesh, z0)
    # the decoders are untouched and trainable again afterwards
    assert all(torch_equal(a, p) for a, p in zip(before, space.model.parameters()))
    assert all(p.requires_grad for p in space.model.parameters()) and not space.model.training


def torch_equal(a, b) -> bool:
    import torch

    return bool(torch.equal(a, b))


def test_fit_code_rejects_bad_arguments(space_and_garment):
    from wordrobe_lite.latent.fit import fit_code

    space, mesh = space_and_garment
    with pytest.raises(ValueError, match="steps must be >= 0"):
        fit_code(space, mesh, steps=-1)
    with pytest.raises(ValueError, match="lr > 0"):
        fit_code(space, mesh, steps=2, lr=0.0)
    with pytest.raises(ValueError, match="z0 must have shape"):
        fit_code(space, mesh, z0=np.zeros(3), steps=2)


def test_reconstruct_cli_refine(tiny_latent_run, tmp_path, capsys):
    from wordrobe_lite.cli import main
    from wordrobe_lite.data.dataset import open_dataset
    from wordrobe_lite.fileio import read_obj

    data, run = tiny_latent_run
    ds = open_dataset(data)
    src = str(ds.folder(ds.entries[0]) / "mesh.obj")
    args = ["reconstruct", src, "--model", str(run), "--frame", "canonical", "--units", "m", "--resolution", "32",
            "--no-preview"]
    assert main(args + ["--refine", "10", "--out", str(tmp_path / "r.obj")]) == 0
    assert len(read_obj(tmp_path / "r.obj").faces) > 100
    assert "surface check" in capsys.readouterr().out  # the user sees which code was decoded
    assert main(args + ["--refine", "0", "--out", str(tmp_path / "e.obj")]) == 0  # the encoder alone
    assert "surface check" not in capsys.readouterr().out
    assert main(args + ["--refine", "-1", "--out", str(tmp_path / "x.obj")]) == 2
    assert "--refine" in capsys.readouterr().err


def test_the_surface_check_keeps_the_encoders_code_when_the_fit_makes_the_surface_worse(space_and_garment):
    """A fit that lowers L_dist but moves the decoded surface away from the garment must not be used: here a
    diverging fit (a learning rate 2000x too large) is caught by the surface check and the encoder's code comes back."""
    from wordrobe_lite.latent.fit import fit_code

    space, mesh = space_and_garment
    z0 = space.encode(mesh)
    wild = fit_code(space, mesh, steps=10, lr=60.0, guard=False)
    assert not np.array_equal(wild.code, z0)
    guarded = fit_code(space, mesh, steps=10, lr=60.0)
    assert guarded.check["fitted"] > guarded.check["start"] and guarded.check["kept"] == "start"
    assert np.array_equal(guarded.code, z0)
    good = fit_code(space, mesh, steps=40)
    assert good.check["kept"] == ("fitted" if good.check["fitted"] <= good.check["start"] else "start")
    assert np.array_equal(good.code, fit_code(space, mesh, steps=40, guard=False).code) == (good.check["kept"] == "fitted")
