"""The shipped default latent space (``wordrobe_lite/assets/latent_default.pt``): loads, is small, reconstructs
freshly generated garments of UNSEEN categories at the level measured in the committed results (MeshUDF meshes),
reconstructs fresh garments of the seen categories better than its decoded mean garment (so the codes carry the
garment, not just "a garment"), and is the CLI default."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from wordrobe_lite.latent.space import DEFAULT_ASSET

pytestmark = pytest.mark.skipif(not DEFAULT_ASSET.is_file(),
                                reason=f"the shipped model {DEFAULT_ASSET} is absent (source checkout without it)")

#: The committed evaluation of the shipped model (experiments/train_default_model.sh): mean P2S (network units)
#: on the unseen-category test garments of data/default32, MeshUDF meshes.  The test allows 1.5 times that on two
#: fresh garments decoded at a lower resolution.
RESULTS = Path(__file__).resolve().parents[1] / "results" / "latent_default_unseen.json"
RESOLUTION = 64
#: Reconstructions of fresh seen-category garments must beat the decoded mean garment in mean P2S by this factor
#: (measured for the shipped model: 0.195 vs 0.229, ratio 0.85; session 2's model, trained on 72 garments: 0.99).
MEAN_GARMENT_RATIO = 0.95
#: Fresh garments: categories the model never saw in training, seeds unlike the dataset's (31-bit hashes).
FRESH = (("tee_hood", 900_001), ("dress", 900_002))
#: Fresh garments of categories it trained on (new garments, not its training garments).
FRESH_SEEN = (("tee", 900_003), ("pants_straight_sides", 900_004), ("skirt_4_panels", 900_005))


def measured_unseen_p2s() -> float:
    res = json.loads(RESULTS.read_text())
    assert res["method"] == "mesh" and res["split"] == "unseen" and res["model"].endswith("latent_default.pt")
    return float(res["overall"]["p2s"])


@pytest.fixture
def space(pretrained_space):
    """The shipped model, loaded once per session (conftest.py)."""
    return pretrained_space


def test_pretrained_loads_small_and_complete(space):
    from wordrobe_lite.config import LatentConfig

    assert DEFAULT_ASSET.stat().st_size < 8 * 2**20  # a few MB inside the package
    assert space.level == "fine"
    # the documented command: the default preset
    assert space.config == LatentConfig()
    d = space.config.latent_dim
    assert space.latent_mean.shape == (d,) and space.latent_cov.shape == (d, d)
    assert np.all(np.linalg.eigvalsh(space.latent_cov) > -1e-6) and np.trace(space.latent_cov) > 0
    assert not space.model.training


def _fresh_p2s(space, garments, baseline=None):
    """P2S of each fresh garment's reconstruction (and of ``baseline``, a decoded mesh, against the garment)."""
    from wordrobe_lite.latent.evaluate import _network, reconstruction_errors
    from wordrobe_lite.garments import generate
    from wordrobe_lite.geometry.metrics import point_to_surface

    p2s, base = [], []
    for cat, seed in garments:
        gt = generate(cat, seed).mesh
        row, _, _ = reconstruction_errors(space, gt, resolution=RESOLUTION, seed=0, n_samples=5000)
        assert row["faces"] > 100  # the decoded surface is not empty
        p2s.append(row["p2s"])
        if baseline is not None:
            base.append(point_to_surface(_network(baseline), _network(gt), n=5000, seed=0))
    return (p2s, base) if baseline is not None else p2s


def test_pretrained_reconstructs_fresh_unseen_garments_at_the_measured_level(space):
    from wordrobe_lite.garments import UNSEEN

    assert all(cat in UNSEEN for cat, _ in FRESH)
    limit = 1.5 * measured_unseen_p2s()
    p2s = _fresh_p2s(space, FRESH)
    assert np.mean(p2s) < limit, (p2s, limit)


def test_pretrained_beats_its_mean_garment_on_fresh_seen_category_garments(space):
    from wordrobe_lite.garments import UNSEEN

    assert not any(cat in UNSEEN for cat, _ in FRESH_SEEN)
    mean_garment = space.decode(space.latent_mean, resolution=RESOLUTION)
    p2s, base = _fresh_p2s(space, FRESH_SEEN, baseline=mean_garment)
    assert np.mean(p2s) < MEAN_GARMENT_RATIO * np.mean(base), (p2s, base)


def test_cli_defaults_to_the_pretrained_model():
    from wordrobe_lite.cli import build_parser
    from wordrobe_lite.commands.latent import _space

    for argv in (["sample", "--out", "x"], ["reconstruct", "a.obj", "--out", "x.obj"], ["interpolate", "a", "b", "--out", "x"]):
        args = build_parser().parse_args(argv)
        assert args.model is None
        assert _space(args).source == DEFAULT_ASSET
