"""``wordrobe_lite.latent.evaluate`` and ``wordrobe evaluate latent`` on a tiny trained model and a fake dataset."""
from __future__ import annotations

import json

import numpy as np
import pytest

from wordrobe_lite.config import LatentConfig



@pytest.fixture(scope="module")
def trained(tiny_latent_run):
    """The split dataset (``fakes.make_split_dataset``) and the tiny model the CLI trained on it (shared with
    tests/test_cli_latent.py: one training per session)."""
    return tiny_latent_run


def test_split_selection_and_limits(trained):
    from wordrobe_lite.data.dataset import open_dataset
    from wordrobe_lite.latent.evaluate import split_entries

    ds = open_dataset(trained[0])
    assert [e["id"] for e in split_entries(ds, "unseen")] == ["skirt_waistband_0015", "skirt_waistband_0035"]
    assert [e["id"] for e in split_entries(ds, "seen")] == ["skirt_2_panels_0025"]  # test garments only
    assert len(split_entries(ds, "all")) == 3
    assert [e["id"] for e in split_entries(ds, "unseen", per_category=1)] == ["skirt_waistband_0015"]
    with pytest.raises(ValueError, match="split must be one of"):
        split_entries(ds, "train")


def test_evaluate_numbers_schema_and_determinism(trained, fakes):
    from wordrobe_lite.latent.evaluate import evaluate_latent, reconstruction_errors
    from wordrobe_lite.data.dataset import open_dataset
    from wordrobe_lite.latent import LatentSpace

    data, run = trained
    kw = dict(split="unseen", resolution=32, n_pairs=2, seed=3, n_samples=4000, progress=False)
    res = evaluate_latent(run, data, **kw)
    assert res == evaluate_latent(run, data, **kw)  # same seed, same numbers
    json.dumps(res, allow_nan=False)  # JSON-able
    assert res["split"] == "unseen" and res["resolution"] == 32 and res["level"] == "fine"
    assert [g["id"] for g in res["garments"]] == ["skirt_waistband_0015", "skirt_waistband_0035"]
    assert set(res["per_category"]) == {"skirt_waistband"}
    o = res["overall"]
    assert o["n"] == 2 and o["n_empty"] == 0
    assert all(g["gt_parts"] == 1 and g["parts"] >= 1 for g in res["garments"])  # a skirt is one piece
    assert o["n_ghost"] == sum(g["parts"] > 1 for g in res["garments"])
    assert o["cd"] == pytest.approx(np.mean([g["cd"] for g in res["garments"]]))
    assert res["per_category"]["skirt_waistband"]["p2s"] == pytest.approx(o["p2s"])
    it = res["interpolation"]
    assert it["n_pairs"] == 2 and all(0 <= p["alpha"] <= 1 for p in it["pairs"])
    assert it["delta_area"] >= 0 and it["delta_vol"] >= 0

    # the numbers are what the metrics say about that decoded mesh, and far below a wrong-garment baseline
    space = LatentSpace.load(run)
    ds = open_dataset(data)
    gt = ds.mesh(ds.entry("skirt_waistband_0015"))
    row, rec, _ = reconstruction_errors(space, gt, resolution=32, seed=3, n_samples=4000)
    assert row["cd"] == pytest.approx(res["garments"][0]["cd"]) and row["p2s"] == pytest.approx(res["garments"][0]["p2s"])
    from wordrobe_lite.latent.evaluate import _network
    from wordrobe_lite.geometry.metrics import chamfer_distance

    # far below a fixed wrong-shape baseline: an open cylinder of radius 0.3 m over the same heights (a tiny model
    # on five near-identical tubes is not asked to tell them apart; test_pretrained asks that of the real model)
    cylinder = fakes.cone_tube(0.3, 0.3, 1.05, 0.6)
    assert row["cd"] < 0.5 * chamfer_distance(_network(cylinder), _network(gt), n=4000)
    assert row["p2s"] < 0.05  # network units: a tight fit of a ~1-unit garment

    # the mean-garment baseline: the decoded mean training code against the same garments and samples
    mean_mesh = space.decode(space.latent_mean, resolution=32)
    g0 = res["garments"][0]
    assert g0["mean_cd"] == pytest.approx(chamfer_distance(_network(mean_mesh), _network(gt), n=4000, seed=3))
    assert res["mean_garment"]["p2s"] == pytest.approx(np.mean([g["mean_p2s"] for g in res["garments"]]))

    # bf16 decoding is recorded and measures nearly the same surfaces
    fast = evaluate_latent(run, data, **dict(kw, bf16=True))
    assert fast["bf16"] is True and res["bf16"] is False
    assert fast["overall"]["p2s"] == pytest.approx(o["p2s"], rel=0.25, abs=2e-3)

    # a different seed moves the pairs (and alpha) but the split is the same
    res2 = evaluate_latent(run, data, **dict(kw, seed=4, split="all"))
    assert res2["overall"]["n"] == 3 and set(res2["per_category"]) == {"skirt_2_panels", "skirt_waistband"}
    assert [p["alpha"] for p in res2["interpolation"]["pairs"]] != [p["alpha"] for p in it["pairs"]]


def test_evaluate_errors(fakes, trained, tmp_path):
    from wordrobe_lite.latent.evaluate import evaluate_latent

    data, run = trained
    with pytest.raises(ValueError, match="split must be one of"):
        evaluate_latent(run, data, split="test", progress=False)
    with pytest.raises(FileNotFoundError, match="not found"):
        evaluate_latent(tmp_path / "norun", data, progress=False)
    with pytest.raises(FileNotFoundError, match="index.json"):
        evaluate_latent(run, tmp_path / "nodata", progress=False)

    seen_only = fakes.make_fake_dataset(tmp_path / "seen_only")
    with pytest.raises(ValueError, match="no test garments in split 'unseen'"):
        evaluate_latent(run, seen_only, split="unseen", progress=False)
    with pytest.raises(ValueError, match="resolution"):
        evaluate_latent(run, data, resolution=4, progress=False)


def test_evaluate_cli_writes_json(trained, tmp_path, capsys):
    from wordrobe_lite.cli import main
    from wordrobe_lite.latent.evaluate import evaluate_latent

    data, run = trained
    out = tmp_path / "ev.json"
    args = ["evaluate", "latent", str(run), "--data", str(data), "--split", "seen", "--resolution", "32",
            "--pairs", "0", "--samples", "4000", "--seed", "1", "--json", str(out), "--no-progress"]
    assert main(args) == 0
    printed = capsys.readouterr().out
    assert "skirt_2_panels" in printed and "overall" in printed and "mean garment (baseline)" in printed
    saved = json.loads(out.read_text())
    assert saved == evaluate_latent(run, data, split="seen", resolution=32, n_pairs=0, n_samples=4000, seed=1,
                                    progress=False)
    first = out.read_bytes()
    assert main(args) == 0 and out.read_bytes() == first  # byte-identical on a rerun
    assert main(["evaluate", "latent", str(tmp_path / "missing"), "--data", str(data)]) == 2
    assert "not found" in capsys.readouterr().err
    assert main(args[:-3] + ["--json", str(tmp_path / "ev.txt")]) == 2
    with pytest.raises(SystemExit):
        main(["evaluate", "latent", str(run), "--data", str(data), "--split", "train"])


def test_ablation_switches_train_what_they_say(fakes, tmp_path):
    """single_stage trains encoder + both decoders in one stage on the fine GT; stage1_target='fine' fits the
    coarse decoder to the fine GT; the defaults reproduce the two-stage method."""
    import dataclasses

    import torch

    from wordrobe_lite.latent.models import GarmentUDF
    from wordrobe_lite.latent.train import TrainSet, stage_level, stage_target, train_latent


    data = fakes.make_fake_dataset(tmp_path / "data")
    tiny = dataclasses.replace(LatentConfig.tiny(), epochs_coarse=1, epochs_fine=0)
    single = dataclasses.replace(tiny, single_stage=True)
    direct = dataclasses.replace(tiny, stage1_target="fine")
    assert (stage_level(tiny, "coarse"), stage_target(tiny, "coarse")) == ("coarse", "coarse")
    assert (stage_level(single, "coarse"), stage_target(single, "coarse")) == ("fine", "fine")
    assert (stage_level(direct, "coarse"), stage_target(direct, "coarse")) == ("coarse", "fine")
    # the batches of stage 1 come from the fine ground truth for the DrapeNet-like variant
    b_fine = TrainSet(data, direct).batch([0], "coarse", 0, 0)
    ts = TrainSet(data, tiny, stages=("coarse", "fine"))
    b_coarse, b_ref = ts.batch([0], "coarse", 0, 0), ts.batch([0], "fine", 0, 0)
    a = ts.arrays[0]
    assert np.isin(b_fine["queries"][0, :, 0].numpy(), a["fine_queries"][:, 0]).all()
    assert not np.isin(b_coarse["queries"][0, :, 0].numpy(), a["fine_queries"][:, 0]).all()
    assert b_ref["points"].shape == b_fine["points"].shape

    torch.manual_seed(0)
    init = GarmentUDF(tiny).state_dict()
    fine_keys = [k for k in init if k.startswith("fine.") and init[k].is_floating_point()]
    m_single = train_latent(data, tmp_path / "single", single, seed=0, progress=False)
    m_two = train_latent(data, tmp_path / "two", tiny, seed=0, progress=False)
    changed = lambda m: any(not torch.equal(m.state_dict()[k], init[k]) for k in fine_keys)  # noqa: E731
    assert changed(m_single) and not changed(m_two)  # only the single stage touches D_fine in stage 1
    from wordrobe_lite.latent import LatentSpace

    assert LatentSpace.load(tmp_path / "single").level == "fine"
    assert LatentSpace.load(tmp_path / "two").level == "coarse"  # no fine epochs: the coarse decoder decodes
    with pytest.raises(ValueError, match="epochs_fine = 0"):
        train_latent(data, tmp_path / "bad", dataclasses.replace(single, epochs_fine=1), progress=False)


def test_points_method_agrees_with_meshes(trained):
    """The cheap NDF-projection protocol gives the same order of magnitude as MeshUDF meshes, no pairs."""
    from wordrobe_lite.latent.evaluate import evaluate_latent

    data, run = trained
    kw = dict(split="unseen", n_pairs=2, seed=3, n_samples=4000, progress=False)
    pts = evaluate_latent(run, data, method="points", **kw)
    mesh = evaluate_latent(run, data, method="mesh", resolution=32, **kw)
    assert pts == evaluate_latent(run, data, method="points", **kw)
    assert pts["method"] == "points" and pts["resolution"] is None and pts["interpolation"]["n_pairs"] == 0
    assert pts["overall"]["n"] == 2 and pts["overall"]["p2s"] < 0.05
    assert 0.2 < pts["overall"]["p2s"] / mesh["overall"]["p2s"] < 5
    with pytest.raises(ValueError, match="method must be"):
        evaluate_latent(run, data, method="voxels", progress=False)
