"""The latent ablation's variants (experiments/latent_ablation.py) share one budget and differ only in their switch."""
from __future__ import annotations

import dataclasses
import importlib.util
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "experiments" / "latent_ablation.py"


@pytest.fixture(scope="module")
def ablation():
    spec = importlib.util.spec_from_file_location("latent_ablation", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_variants_differ_only_in_their_switch_and_share_the_budget(ablation):
    ours = dataclasses.asdict(ablation.variant_config("ours"))
    expected = {"ours": set(), "no_grad": {"lambda_grad"}, "no_latent": {"lambda_latent"},
                "no_hard_negatives": {"hard_negatives"},
                "batch_latent": {"latent_estimator", "lambda_latent", "latent_queue"},
                "single_stage": {"single_stage", "epochs_coarse", "epochs_fine"},
                "drapenet_like": {"stage1_target", "lambda_latent", "latent_consistency", "epochs_coarse",
                                  "epochs_fine"}}
    assert set(expected) == set(ablation.VARIANTS) == set(ablation.DEFINITIONS)
    for name, fields in expected.items():
        cfg = dataclasses.asdict(ablation.variant_config(name))
        assert {k for k in cfg if cfg[k] != ours[k]} == fields, name
        assert cfg["epochs_coarse"] + cfg["epochs_fine"] == ours["epochs_coarse"] + ours["epochs_fine"]
    assert not ablation.variant_config("ours").bf16  # one precision for every row
    with pytest.raises(ValueError, match="unknown variant"):
        ablation.variant_config("nope")


def test_comparison_reports_agreement_per_claim(ablation):
    rows = [{"variant": v, "split": "unseen", "cd": c, "p2s": c, "delta_area": c, "delta_vol": c}
            for v, c in (("ours", 1.0), ("drapenet_like", 2.0), ("single_stage", 0.5))]
    lines = ablation.comparison(rows)
    assert len(lines) == 2  # only the claims whose two variants were measured
    assert "(agrees)" in lines[0] and "drapenet_like" in lines[0]
    assert "(disagrees)" in lines[1] and "single_stage" in lines[1]
