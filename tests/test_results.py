"""The paper-vs-ours tables of notebook 05 (wordrobe_lite.results) and the texture CLIP score (Table 2)."""
import numpy as np
import pytest
import torch
import trimesh

from wordrobe_lite import results as R

torch.set_num_threads(1)


def _row(variant, split, cd, p2s, da=0.1, dv=0.1):
    return {"variant": variant, "split": split, "cd": cd, "p2s": p2s, "delta_area": da, "delta_vol": dv,
            "n_garments": 3}


def test_claims_agree_or_disagree_per_metric_and_skip_missing_variants():
    rows = [_row("ours", "unseen", 0.001, 0.02, da=0.05), _row("drapenet_like", "unseen", 0.002, 0.01),
            _row("no_latent", "unseen", 0.001, 0.02, da=0.20)]
    checks = R.check_claims(rows)
    by = {(c["worse"], c["metric"]): c for c in checks}
    assert by[("drapenet_like", "cd")]["agrees"] is True        # 0.001 < 0.002
    assert by[("drapenet_like", "p2s")]["agrees"] is False      # 0.02 > 0.01
    assert by[("no_latent", "delta_area")]["agrees"] is True
    assert not any(c["worse"] == "single_stage" for c in checks)  # no single_stage row: nothing claimed
    assert all(c["split"] == "unseen" for c in checks)
    assert R.agreement(checks, "paper") == (2, 4)  # cd yes, p2s no, delta_area yes, delta_vol (equal) no
    text = "\n".join(R.claims_markdown(checks))
    assert "disagrees" in text and "agrees" in text


def test_a_missing_value_is_not_counted_as_agreement():
    rows = [_row("ours", "seen", None, 0.01), _row("drapenet_like", "seen", 0.002, 0.02)]
    checks = R.check_claims(rows)
    cd = next(c for c in checks if c["metric"] == "cd")
    assert cd["agrees"] is None
    assert R.agreement(checks) == (1, 1)


def test_ablation_table_orders_variants_and_scales_units():
    rows = [_row("ours", "seen", 0.0012, 0.0150, da=0.031), _row("drapenet_like", "seen", 0.003, 0.02),
            _row("ours", "unseen", 0.5, 0.5)]
    table = R.ablation_table(rows, "seen")
    assert [t["variant"] for t in table] == ["drapenet_like", "ours"]  # the paper's table order
    assert table[1]["CD x1e4"] == 12.0 and table[1]["P2S x1e2"] == 1.5 and table[1]["Delta-area %"] == 3.1


def test_missing_result_file_names_the_scripts(tmp_path):
    with pytest.raises(FileNotFoundError, match="experiments"):
        R.read_result("latent_ablation", tmp_path)


def test_committed_results_build_every_table_of_notebook_05():
    mapping = R.mapping_table(R.read_result("mapping_losses"))
    assert {m["loss"] for m in mapping} >= {"L1", "L2", "L1 + cos"}
    assert all(m["MSE (renders)"] < m["constant baseline"] for m in mapping)  # every mapping beats the mean
    t2g = R.text2garment_table(R.read_result("text2garment"))
    assert {t["words"] for t in t2g} == {"dev", "heldout"}
    assert {t["method"] for t in t2g} >= {"paper", "captions", "default", "chance"}
    chance = {t["words"]: t["all"] for t in t2g if t["method"] == "chance"}
    assert all(t["all"] > chance[t["words"]] for t in t2g if t["method"] == "default")
    real = R.real_table(R.read_result("latent_default_real"))
    assert len(real) >= 1 and all(r["CD x1e4"] < r["cylinder CD x1e4"] for r in real)
    abl = R.read_result("latent_ablation")
    assert R.ablation_table(abl, "unseen") and R.check_claims(abl)


# ----------------------------------------------------------------------------------------------- CLIP score
def _plane(colour):
    v = np.array([[-0.3, 0.6, 0.0], [0.3, 0.6, 0.0], [0.3, 1.4, 0.0], [-0.3, 1.4, 0.0]])
    f = np.array([[0, 1, 2], [0, 2, 3]])
    uv = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    mesh = trimesh.Trimesh(v, f, process=False)
    mesh.visual = trimesh.visual.TextureVisuals(uv=uv)
    tex = np.zeros((32, 32, 3), np.uint8)
    tex[:] = colour
    return mesh, tex


@pytest.fixture(scope="module")
def embedder():
    from wordrobe_lite.text.embedders.factory import load_embedder

    return load_embedder("minilm-lit")


def test_random_views_are_seeded():
    from wordrobe_lite.texture.metrics import random_views

    assert random_views(4, seed=1) == random_views(4, seed=1) != random_views(4, seed=2)
    with pytest.raises(ValueError):
        random_views(0)


def test_clip_score_prefers_the_prompt_that_describes_the_texture(embedder):
    from wordrobe_lite.texture.metrics import clip_score

    mesh, red = _plane((200, 20, 20))
    s_red = clip_score(embedder, mesh, red, "a red garment", n_views=2, seed=0)
    s_blue = clip_score(embedder, mesh, red, "a blue garment", n_views=2, seed=0)
    assert len(s_red["per_view"]) == 2 and -1.0 <= s_red["score"] <= 1.0
    assert s_red["score"] > s_blue["score"]
    assert clip_score(embedder, mesh, red, "a red garment", n_views=2, seed=0) == s_red  # reproducible


def test_clip_score_refuses_a_mesh_without_uvs_and_an_empty_prompt(embedder):
    from wordrobe_lite.texture.metrics import clip_score

    mesh, tex = _plane((0, 0, 0))
    with pytest.raises(ValueError, match="non-empty prompt"):
        clip_score(embedder, mesh, tex, "  ")
    bare = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
    with pytest.raises(ValueError, match="UV"):
        clip_score(embedder, bare, tex, "a garment")


def test_compare_methods_scores_both_methods_with_references(embedder):
    from wordrobe_lite.texture.evaluate import compare_methods, results_markdown

    mesh = trimesh.creation.cylinder(radius=0.2, height=0.8, sections=24)
    mesh.apply_translation([0.0, 1.0, 0.0])
    res = compare_methods({"tube": mesh}, prompts=["a red silk garment", "a blue denim garment"], embedder=embedder,
                          n_views=2, resolution=64, view_size=64, n_steps=2)
    assert len(res["rows"]) == 4
    for m in ("composite", "multiview"):
        s = res["summary"][m]
        assert 0.0 <= s["retrieval"] <= 1.0 and s["seconds"]["mean"] > 0
    assert {r["generator_calls"] for r in res["rows"] if r["method"] == "composite"} == {1}
    assert res["time_ratio"] > 0
    md = results_markdown(res, "cmd")
    assert "| composite |" in md and "| multiview |" in md and "cmd" in md
    with pytest.raises(ValueError, match="two prompts"):
        compare_methods({"tube": mesh}, prompts=["one"], embedder=embedder)


def test_seam_mask_marks_only_where_two_views_meet():
    label = np.full((6, 6), -1, np.int8)
    label[1:5, 1:3] = 0
    label[1:5, 3:5] = 1          # two painted views side by side, inside a chart surrounded by -1
    m = R.seam_mask(label)
    assert m[1:5, 2:4].all()      # both sides of the view boundary
    assert not m[:, 0].any() and not m[0, :].any() and not m[1:5, 1].any()  # chart borders are not view seams


def test_texture_score_runs_with_a_real_clip_backend(tiny_clip):
    """The CLIP score path with transformers' CLIP (a tiny random one here: the numbers mean nothing, the wiring
    does): what `experiments/texture_score.py --embedder clip --clip-weights DIR` runs."""
    from wordrobe_lite.text.embedders.factory import load_embedder
    from wordrobe_lite.texture.metrics import clip_score

    clip = load_embedder("clip", model_dir=tiny_clip)
    mesh, red = _plane((200, 20, 20))
    s = clip_score(clip, mesh, red, "a red garment", n_views=2, seed=0)
    assert len(s["per_view"]) == 2 and np.isfinite(s["score"]) and -1.0 <= s["score"] <= 1.0


def test_a_rewritten_results_page_keeps_its_hand_written_observations(tmp_path):
    md = tmp_path / "page.md"
    assert R.kept_observations(md).startswith(R.NOTES_HEADING) and "to be written" in R.kept_observations(md)
    md.write_text("# Table\n\n| a | b |\n\n## Observations\n\n* the hems are ragged.\n\n")
    assert R.kept_observations(md) == "## Observations\n\n* the hems are ragged."
