"""The fit's similarity alignment (`latent.fit`, ``align``) and what ``wordrobe reconstruct`` makes of a real garment
with it, on the shipped model.  Bounds are fixed numbers measured before the alignment existed, never read back from
``results/``."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree

from wordrobe_lite.latent.space import DEFAULT_ASSET

pytestmark = pytest.mark.skipif(not DEFAULT_ASSET.is_file(), reason=f"the shipped model {DEFAULT_ASSET} is absent")


def _chamfer_mm(a, b, n=10_000) -> float:
    from wordrobe_lite.geometry.mesh import sample_surface

    pa, pb = sample_surface(a, n, 0)[0], sample_surface(b, n, 0)[0]
    return 500.0 * (cKDTree(pb).query(pa)[0].mean() + cKDTree(pa).query(pb)[0].mean())


@pytest.fixture(scope="module")
def space():
    import torch

    from wordrobe_lite.latent.space import LatentSpace

    torch.set_num_threads(1)
    return LatentSpace.pretrained()


def test_the_fit_finds_the_scale_and_shift_of_a_garment_made_for_a_smaller_body(space):
    """A fresh t-shirt shrunk by 1/1.1 and lowered 3 cm, as a garment made for a smaller body and placed by its
    bounding box would be: the aligned fit finds the similarity back, and its reconstruction overlays the input
    closer than the fit without alignment."""
    from wordrobe_lite.garments import build_garment
    from wordrobe_lite.latent.fit import Similarity, fit_and_decode

    truth = Similarity(1.1, (0.0, 0.03 / 0.95 * 1.1, 0.0))  # input -> model frame (network units)
    tee = build_garment("tee", 990_003).mesh
    small = trimesh.Trimesh(truth.to_input(tee.vertices), tee.faces, process=False)
    assert small.bounds[1, 1] - small.bounds[0, 1] < 0.93 * (tee.bounds[1, 1] - tee.bounds[0, 1])
    aligned = fit_and_decode(space, small, align=True)
    assert abs(aligned.align.scale - 1.1) < 0.04
    assert np.allclose(aligned.align.shift, truth.shift, atol=0.02)
    back = trimesh.Trimesh(aligned.align.to_input(aligned.mesh.vertices), aligned.mesh.faces, process=False)
    plain = fit_and_decode(space, small)
    assert plain.align.is_identity()
    assert _chamfer_mm(back, small) < 0.8 * _chamfer_mm(plain.mesh, small)


def test_reconstruct_brings_a_held_out_real_tshirt_back_as_itself(tmp_path, capsys):
    """A MakeHuman t-shirt of the held-out real set (never trained on), reconstructed by the CLI's defaults.
    Before the alignment it came back at 30.6 mm (results/real_heldout.md of that model); the bound is 24 mm."""
    from wordrobe_lite.cli import main as wordrobe
    from wordrobe_lite.fileio import write_obj
    from wordrobe_lite.garments.real import heldout_real_garments

    name, mesh, meta = next(g for g in heldout_real_garments() if g[0] == "mhd_camo_tshirt")
    assert meta["sleeve"] == "short"
    src = write_obj(tmp_path / "camo_tshirt.obj", mesh)
    out = tmp_path / "rec.obj"
    assert wordrobe(["reconstruct", str(src), "--out", str(out), "--no-preview"]) == 0
    printed = capsys.readouterr().out
    assert "aligned to the model's body: scale" in printed
    rec = trimesh.load(out, process=False, force="mesh")
    assert _chamfer_mm(rec, mesh) < 24.0
    # short sleeves stay short: the reconstruction reaches no further sideways than the input, give or take 4 cm
    assert abs(np.abs(rec.vertices[:, 0]).max() - np.abs(mesh.vertices[:, 0]).max()) < 0.04


def test_a_reconstructed_garment_has_its_openings_and_its_normals(space):
    """A fresh sleeveless dress (a seed no training set used), reconstructed as `wordrobe reconstruct` does: MeshUDF
    leaves pinholes and bumps on the network's UDF (more boundary loops than the dress has); the finish closes them
    and fairs the surface, and never closes one of the dress's own openings."""
    from wordrobe_lite.garments import build_garment
    from wordrobe_lite.geometry.surface import surface_report
    from wordrobe_lite.latent.fit import fit_and_decode
    from wordrobe_lite.meshing.cleanup import finish_garment, reconstruction_max_hole

    dress = build_garment("dress_sleeveless", 990_011).mesh
    fitted = fit_and_decode(space, dress, align=True)
    raw = trimesh.Trimesh(fitted.align.to_input(fitted.mesh.vertices), fitted.mesh.faces, process=False)
    finished, info = finish_garment(raw, max_hole=reconstruction_max_hole(dress))
    before, after = surface_report(raw, dress), surface_report(finished, dress)
    assert after["loops_ref"] == 4  # neck, two armholes, hem
    assert after["loops"] == 4 and after["pieces"] == 1
    assert before["loops"] > 4  # the raw MeshUDF surface of this dress has pinholes
    assert after["normal_consistency"] > before["normal_consistency"] + 0.005
    assert abs(after["boundary_ratio"] - 1) <= 0.15


def test_trousers_standing_apart_are_fitted_at_the_body_stance_and_turned_back(space, real_garments_dir):
    """The real A-pose trousers of ``shared/real_garments`` stand 7.4 degrees out where the body's legs stand 1.9:
    fitted as they stand they melt (27.8 mm before the stance was tried); `fit_garment` finds the body's stance closer,
    fits the garment in it and turns the result back (bound 23 mm)."""
    from wordrobe_lite.garments.io import prepare_mesh
    from wordrobe_lite.latent.fit import fit_garment

    mesh, _, _ = prepare_mesh(real_garments_dir / "mh_male_pants.obj", pose="keep")
    g = fit_garment(space, mesh, align=True)
    assert g.legs is not None and g.legs["read_deg"] > 5.0 and g.legs["turned"]
    assert g.legs["chamfer_mm"]["turned"] < g.legs["chamfer_mm"]["as_given"]
    assert _chamfer_mm(g.mesh, mesh) < 23.0
    # the reconstruction stands like the input: its hems as far apart as the input's, give or take 3 cm
    lo = lambda v: v[v[:, 1] < v[:, 1].min() + 0.1]  # noqa: E731
    assert abs(np.abs(lo(g.mesh.vertices)[:, 0]).mean() - np.abs(lo(mesh.vertices)[:, 0]).mean()) < 0.03
