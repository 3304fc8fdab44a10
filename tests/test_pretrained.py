"""The shipped default latent space (``wordrobe_lite/assets/latent_default.pt``): loads, is small, reconstructs
freshly generated garments of UNSEEN categories at the level measured in the committed results (MeshUDF meshes),
and is the CLI default.  (It does not yet beat the decoded mean garment on fresh garments: see
results/latent_ablation.md; a "beats the mean garment" test belongs here once a longer training does.)"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from wordrobe_lite.latent import DEFAULT_ASSET

pytestmark = pytest.mark.skipif(not DEFAULT_ASSET.is_file(),
                                reason=f"the shipped model {DEFAULT_ASSET} is absent (source checkout without it)")

#: The committed evaluation of the shipped model (experiments/train_default_model.sh): mean P2S (network units)
#: on the unseen-category test garments of data/default, MeshUDF meshes.  The test allows 1.5 times that on two
#: fresh garments decoded at a lower resolution.
RESULTS = Path(__file__).resolve().parents[1] / "results" / "latent_default_unseen.json"
RESOLUTION = 64
#: Fresh garments: categories the model never saw in training, seeds unlike the dataset's (31-bit hashes).
FRESH = (("tee_hood", 900_001), ("dress", 900_002))


def measured_unseen_p2s() -> float:
    res = json.loads(RESULTS.read_text())
    assert res["method"] == "mesh" and res["split"] == "unseen" and res["model"].endswith("latent_default.pt")
    return float(res["overall"]["p2s"])


@pytest.fixture(scope="module")
def space():
    from wordrobe_lite.latent import LatentSpace

    return LatentSpace.pretrained()


def test_pretrained_loads_small_and_complete(space):
    from wordrobe_lite.config import LatentConfig

    assert DEFAULT_ASSET.stat().st_size < 8 * 2**20  # a few MB inside the package
    assert space.level == "fine"
    # the documented command: the default preset (with --bf16)
    assert space.config == LatentConfig(bf16=True)
    d = space.config.latent_dim
    assert space.latent_mean.shape == (d,) and space.latent_cov.shape == (d, d)
    assert np.all(np.linalg.eigvalsh(space.latent_cov) > -1e-6) and np.trace(space.latent_cov) > 0
    assert not space.model.training


def _fresh_p2s(space, garments):
    from wordrobe_lite.evaluate import reconstruction_errors
    from wordrobe_lite.garments import generate

    p2s = []
    for cat, seed in garments:
        row, _, _ = reconstruction_errors(space, generate(cat, seed).mesh, resolution=RESOLUTION, seed=0,
                                          n_samples=5000)
        assert row["faces"] > 100  # the decoded surface is not empty
        p2s.append(row["p2s"])
    return p2s


def test_pretrained_reconstructs_fresh_unseen_garments_at_the_measured_level(space):
    from wordrobe_lite.garments import UNSEEN

    assert all(cat in UNSEEN for cat, _ in FRESH)
    limit = 1.5 * measured_unseen_p2s()
    p2s = _fresh_p2s(space, FRESH)
    assert np.mean(p2s) < limit, (p2s, limit)


def test_cli_defaults_to_the_pretrained_model():
    from wordrobe_lite.cli import build_parser
    from wordrobe_lite.commands.latent import _space

    for argv in (["sample", "--out", "x"], ["reconstruct", "a.obj", "--out", "x.obj"], ["interpolate", "a", "b", "--out", "x"]):
        args = build_parser().parse_args(argv)
        assert args.model is None
        assert _space(args).source == DEFAULT_ASSET
