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


def _two_pieces(mesh):
    """``mesh`` plus a copy of it shifted 3 m along x: a reconstruction with a detached (ghost) piece."""
    import trimesh

    far = mesh.copy()
    far.vertices = far.vertices + np.array([3.0, 0.0, 0.0])
    return trimesh.util.concatenate([mesh, far])


def test_fit_and_decode_fits_on_while_the_mesh_has_more_pieces_than_the_input(space_and_garment, monkeypatch):
    """The meshed check: a fitted code whose mesh has a detached piece the input lacks is fitted on from (another
    round, new queries); a round whose mesh has even more pieces is not taken; at most ``rounds`` rounds."""
    from wordrobe_lite.geometry.topology import major_parts
    from wordrobe_lite.latent import fit as fit_mod

    space, mesh = space_and_garment
    assert major_parts(mesh) == 1
    one = space.decode(space.encode(mesh), resolution=32)
    plan = {}  # pieces of the mesh decoded after the n-th fit

    def fake_decode(z, resolution=128, level=None):
        n = plan[float(z[0])]
        return _two_pieces(one) if n == 2 else _two_pieces(_two_pieces(one)) if n == 4 else one

    calls = []

    def fake_fit(space_, mesh_, z0=None, steps=100, seed=0, level=None, progress=False, **kw):
        calls.append((None if z0 is None else float(z0[0]), seed))
        code = np.full(space.config.latent_dim, float(len(calls)))
        return fit_mod.FitResult(code, [], {"start": 1.0, "fitted": 0.5, "kept": "fitted"})

    monkeypatch.setattr(fit_mod, "fit_code", fake_fit)
    monkeypatch.setattr(space, "decode", fake_decode)
    plan.update({1.0: 2, 2.0: 1})  # the first fit leaves a ghost piece, the next round joins it
    res = fit_mod.fit_and_decode(space, mesh, steps=5, resolution=32, seed=3)
    assert [r["parts"] for r in res.rounds] == [2, 1] and res.want == 1 and float(res.code[0]) == 2.0
    assert calls == [(None, 3), (1.0, 1003)]  # fitted on from the first fit's code, with other queries
    assert major_parts(res.mesh) == 1
    calls.clear()
    plan.update({1.0: 2, 2.0: 4, 3.0: 2})  # a round with more pieces is not taken, the next starts from the last kept
    res = fit_mod.fit_and_decode(space, mesh, steps=5, resolution=32, seed=0)
    assert [(r["parts"], r["kept"]) for r in res.rounds] == [(2, True), (4, False), (2, True)]
    assert calls[1][0] == 1.0 and calls[2][0] == 1.0 and float(res.code[0]) == 3.0
    calls.clear()
    plan.update({1.0: 1})  # one piece at once: no second round
    assert len(fit_mod.fit_and_decode(space, mesh, steps=5, resolution=32).rounds) == 1 and len(calls) == 1
    with pytest.raises(ValueError, match="rounds must be >= 0"):
        fit_mod.fit_and_decode(space, mesh, steps=5, rounds=-1)


def test_fit_and_decode_real_model(space_and_garment):
    """On the tiny model: the mesh is the decoded fitted code, the same seed gives the same code."""
    from wordrobe_lite.latent.fit import fit_and_decode

    space, mesh = space_and_garment
    a = fit_and_decode(space, mesh, steps=10, resolution=32, seed=1)
    b = fit_and_decode(space, mesh, steps=10, resolution=32, seed=1)
    assert np.array_equal(a.code, b.code) and len(a.mesh.faces) > 100
    assert np.array_equal(a.mesh.faces, space.decode(a.code, resolution=32).faces)
    assert all(r["parts"] >= 1 for r in a.rounds) and a.rounds[0]["check"]["kept"] in ("fitted", "start")
    assert np.array_equal(space.reconstruct(mesh, resolution=32, seed=1, refine=10).faces, a.mesh.faces)
