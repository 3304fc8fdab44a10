"""The shipped default latent space (``wordrobe_lite/assets/latent_default.pt``) against fixed, independent
baselines on FRESH garments (new seeds, never in any dataset): a constant open cylinder, the decoded mean
training code, and the reconstructions of the other fresh garments (a reconstruction of A must be closer to A
than B's reconstruction is), each with the encoder's code (the paper's protocol) and with the code fitted as
``wordrobe reconstruct --refine 100`` does.  Thresholds are constants justified below, never read back from
``results/``."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from wordrobe_lite.latent.space import DEFAULT_ASSET

pytestmark = pytest.mark.skipif(not DEFAULT_ASSET.is_file(),
                                reason=f"the shipped model {DEFAULT_ASSET} is absent (source checkout without it)")

#: Decoding resolution: the CLI default (a voxel is 1.5 cm).
RESOLUTION = 128
N_SAMPLES = 5000
#: Fresh garments of categories the model never trained on, and of categories it trained on (new seeds).
FRESH_UNSEEN = (("tee_hood", 900_001), ("dress", 900_002), ("jumpsuit", 900_006))
FRESH_SEEN = (("tee", 900_003), ("pants_straight_sides", 900_004), ("skirt_4_panels", 900_005))
#: Ceilings on the mean P2S (network units, 1 unit = 0.95 m) of the three fresh garments of each group.  Blob-like
#: latent spaces measure 0.14-0.22 on such garments, so these reject them; a model that reconstructs garments as
#: garments measures about 0.02 (unseen) and 0.03 (seen): a 2x and 1.5x margin.
P2S_CEILING = {"unseen": 0.04, "seen": 0.045}
#: The model must beat a constant open cylinder (r 0.2 m, y 0.5-1.4 m; CD 0.015-0.06 and P2S ~0.11 on these
#: garments) and the decoded mean training code by this factor in mean CD, and the cylinder in mean P2S.  (A decoded
#: mean code can be a small fragment inside every garment's region, as it was before the cycle-stage encoder; its
#: P2S, reconstruction -> truth, is then small by construction: only its CD, which also counts what it misses, is a
#: fair baseline.)
BASELINE_FACTOR = 3.0
#: A garment's own reconstruction must be at least this much closer (CD) to it than another garment's reconstruction.
NEIGHBOUR_FACTOR = 2.0
#: The hardest of these goals with the encoder's code alone: an encoder that decodes the fresh hooded tee without its
#: hood (CD 61e-4 where its own fit gives 10e-4) makes the dress's reconstruction as close to it as its own.  The
#: shipped encoder (cycle stage with part twins queried half where the twin differs, results/latent_diagnosis.md,
#: "Why do unseen categories fail?") keeps a hood, torn but there (CD 18e-4), and passes.


@pytest.fixture(scope="module")
def baselines(pretrained_space, fakes):
    """The constant open cylinder (r 0.2 m, y 0.5-1.4 m) and the decoded mean training code."""
    from wordrobe_lite.geometry.mesh import to_network_mesh

    space = pretrained_space
    return {"cylinder": to_network_mesh(fakes.cone_tube(0.2, 0.2, 1.4, 0.5, n_theta=48)),
            "mean": to_network_mesh(space.decode(space.latent_mean, resolution=RESOLUTION))}


def _fresh_rows(space, baselines, refine: int):
    """Ground truth, reconstruction and errors of each fresh garment, plus both baselines' errors."""
    from wordrobe_lite.garments import build_garment
    from wordrobe_lite.geometry.mesh import to_network_mesh
    from wordrobe_lite.geometry.metrics import chamfer_distance, point_to_surface
    from wordrobe_lite.latent.evaluate import reconstruction_errors

    out = {}
    for group, garments in (("unseen", FRESH_UNSEEN), ("seen", FRESH_SEEN)):
        for cat, seed in garments:
            gt = build_garment(cat, seed).mesh
            row, rec, _ = reconstruction_errors(space, gt, resolution=RESOLUTION, seed=0, n_samples=N_SAMPLES,
                                                refine=refine)
            gt_n = to_network_mesh(gt)
            for name, b in baselines.items():
                row[f"{name}_cd"] = chamfer_distance(b, gt_n, n=N_SAMPLES, seed=0)
                row[f"{name}_p2s"] = point_to_surface(b, gt_n, n=N_SAMPLES, seed=0)
            out[cat] = dict(row, group=group, gt=gt_n, rec=to_network_mesh(rec))
    return out


@pytest.fixture(scope="module")
def fresh(pretrained_space, baselines):
    """The encoder's codes (the paper's protocol)."""
    return _fresh_rows(pretrained_space, baselines, refine=0)


#: What `wordrobe reconstruct` does by default (`--refine 100`): the encoder's code fitted through the frozen
#: decoders, kept only where the surface check finds it closer (latent/fit.py).  A model of this recipe measured
#: mean CD 7.5e-4 / P2S 0.010 on the three fresh unseen garments (53x below the cylinder's CD, 40x below the mean
#: garment's) and 2.7e-4 / 0.006 on the seen ones, every garment one piece, and no neighbour closer than 2x: the same
#: constants as above hold here with a wide margin, on both groups.
FIT_STEPS = 100


@pytest.fixture(scope="module")
def fresh_fitted(pretrained_space, baselines):
    return _fresh_rows(pretrained_space, baselines, refine=FIT_STEPS)


def test_pretrained_loads_small_and_complete(pretrained_space):
    from wordrobe_lite.config import LatentConfig

    space = pretrained_space
    assert DEFAULT_ASSET.stat().st_size < 8 * 2**20  # a few MB inside the package
    assert space.level == "fine"
    # the documented command (experiments/train_default_model.sh): the default preset, whose encoder the second
    # cycle round gives a residual head of width 256 (`wordrobe train cycle --head 256`)
    assert space.config == dataclasses.replace(LatentConfig.default(), encoder_head=256)
    d = space.config.latent_dim
    assert space.latent_mean.shape == (d,) and space.latent_cov.shape == (d, d)
    assert np.all(np.linalg.eigvalsh(space.latent_cov) > -1e-6) and np.trace(space.latent_cov) > 0
    assert not space.model.training


def _means(fresh, group):
    rows = [r for r in fresh.values() if r["group"] == group]
    assert all(r["faces"] > 500 for r in rows)  # a surface, not a speck
    return {k: float(np.mean([r[k] for r in rows])) for k in rows[0] if k.endswith(("cd", "p2s"))}


@pytest.mark.parametrize("group", ["unseen", "seen"])
def test_pretrained_p2s_ceiling_and_mean_garment_baseline(fresh, group):
    mean = _means(fresh, group)
    assert mean["p2s"] < P2S_CEILING[group], mean
    assert mean["cd"] * BASELINE_FACTOR < mean["mean_cd"], mean


@pytest.mark.parametrize("group", ["seen", "unseen"])
def test_pretrained_beats_the_constant_cylinder(fresh, group):
    mean = _means(fresh, group)
    assert mean["cd"] * BASELINE_FACTOR < mean["cylinder_cd"], mean
    assert mean["p2s"] * BASELINE_FACTOR < mean["cylinder_p2s"], mean


def _neighbour_ratios(fresh):
    from wordrobe_lite.geometry.metrics import chamfer_distance

    out = []
    for a, ra in fresh.items():
        for b, rb in fresh.items():
            if a != b:
                out.append((a, b, chamfer_distance(rb["rec"], ra["gt"], n=N_SAMPLES, seed=0) / ra["cd"]))
    return out


def test_pretrained_reconstruction_is_closer_to_its_garment_than_to_its_neighbours(fresh):
    """Codes carry *this* garment: A's reconstruction is much closer to A than B's reconstruction is (a model that
    ignored its input would fail at any factor)."""
    bad = [r for r in _neighbour_ratios(fresh) if r[2] < NEIGHBOUR_FACTOR]
    assert not bad, bad


@pytest.mark.parametrize("cat", [c for c, _ in FRESH_UNSEEN + FRESH_SEEN])
def test_pretrained_has_no_ghost_parts(fresh, cat):
    """At most one connected component holds more than 1% of a reconstruction's area (the fresh garments are one
    piece each): no detached sleeves or legs."""
    _assert_one_piece(fresh[cat]["rec"], cat)


def _assert_one_piece(rec, cat):
    from wordrobe_lite.geometry.topology import face_components, major_parts

    area = np.bincount(face_components(rec, "edge"), weights=rec.area_faces)
    assert major_parts(rec, 0.01) == 1, (cat, sorted(area / area.sum())[-3:])


@pytest.mark.parametrize("group", ["unseen", "seen"])
def test_fitted_reconstruction_beats_the_cylinder_and_the_mean_garment(fresh_fitted, group):
    """With the code fitted (`--refine 100`, the CLI default): the same goals as the encoder's code above."""
    mean = _means(fresh_fitted, group)
    assert mean["p2s"] < P2S_CEILING[group], mean
    assert mean["cd"] * BASELINE_FACTOR < mean["cylinder_cd"], mean
    assert mean["p2s"] * BASELINE_FACTOR < mean["cylinder_p2s"], mean
    assert mean["cd"] * BASELINE_FACTOR < mean["mean_cd"], mean


def test_fitted_reconstruction_is_closer_to_its_garment_than_to_its_neighbours(fresh_fitted):
    bad = [r for r in _neighbour_ratios(fresh_fitted) if r[2] < NEIGHBOUR_FACTOR]
    assert not bad, bad


@pytest.mark.parametrize("cat", [c for c, _ in FRESH_UNSEEN + FRESH_SEEN])
def test_fitted_reconstruction_has_no_ghost_parts(fresh_fitted, cat):
    _assert_one_piece(fresh_fitted[cat]["rec"], cat)


#: Real garments (A-pose, made by people; ../shared/real_garments): mean CD must stay below this constant, a quarter
#: of a constant open cylinder's (0.043 with the A-pose sleeves raised on import, `garments.pose`) and over 3x the
#: shipped model's (0.0029; `python experiments/evaluate_real.py`); a blob-like latent space measures 0.016.
REAL_CD_CEILING = 0.010


def test_pretrained_reconstructs_real_garments_recognisably(pretrained_space, real_garments_dir):
    from wordrobe_lite.garments.io import prepare_mesh
    from wordrobe_lite.latent.evaluate import reconstruction_errors

    cds = []
    for i, path in enumerate(sorted(real_garments_dir.glob("*.obj"))):
        gt, _, _ = prepare_mesh(path)
        row, rec, _ = reconstruction_errors(pretrained_space, gt, resolution=RESOLUTION, seed=i, n_samples=N_SAMPLES)
        cds.append(row["cd"])
        if path.name == "mh_female_jacket.obj":
            # its A-pose sleeves, raised to the T-pose on import, come back: the reconstruction spans most of the
            # jacket's width (cuff to cuff 1.29 m raised; before, with the sleeves as given, it was a sleeveless top)
            width, rec_width = np.ptp(gt.vertices[:, 0]), np.ptp(rec.vertices[:, 0])
            assert rec_width > 0.8 * width, (rec_width, width)
    assert len(cds) == 6 and np.mean(cds) < REAL_CD_CEILING, cds


def test_sample_follows_the_fitted_gaussian(pretrained_space, tmp_path):
    from wordrobe_lite.cli import main
    from wordrobe_lite.fileio import read_obj

    space = pretrained_space
    for t in (1.0, 0.5):
        z = space.sample(20_000, seed=1, temperature=t)
        # sampling error of a 20k-sample mean / covariance is ~1% of the spread; 5% leaves room
        scale = np.sqrt(np.diag(space.latent_cov)).max()
        assert np.abs(z.mean(0) - space.latent_mean).max() < 0.05 * scale * t
        cov = np.cov(z.T)
        assert np.abs(cov - t * t * space.latent_cov).max() < 0.05 * t * t * np.abs(space.latent_cov).max()
    assert main(["sample", "--n", "2", "--out", str(tmp_path / "s"), "--seed", "0"]) == 0
    for i in range(2):
        assert len(read_obj(tmp_path / "s" / f"sample_{i:03d}.obj").faces) > 500


def test_cli_defaults_to_the_pretrained_model():
    from wordrobe_lite.cli import build_parser
    from wordrobe_lite.commands.latent import _space

    for argv in (["sample", "--out", "x"], ["reconstruct", "a.obj", "--out", "x.obj"], ["interpolate", "a", "b", "--out", "x"]):
        args = build_parser().parse_args(argv)
        assert args.model is None
        assert _space(args).source == DEFAULT_ASSET
        if argv[0] != "sample":  # what users get by default is the fitted path asserted above (--refine 0: the encoder)
            assert args.refine == FIT_STEPS
