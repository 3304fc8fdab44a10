"""Latent attribute-direction edits (wordrobe_lite.latent.directions, ``wordrobe edit``): the shipped directions
match the shipped latent model, "longer" lengthens a fresh skirt, "looser" widens a fresh pair of trousers' legs,
"remove the sleeves" takes a fresh tee's sleeves off, edits that do not apply are refused with what the garment is, phrases parse, a foreign latent model is refused
with the command that re-derives the directions, and the CLI uses the method the phrase calls for."""
from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from wordrobe_lite.cli import main as cli_main
from wordrobe_lite.fileio import write_npz
from wordrobe_lite.garments import build_garment, sample_params
from wordrobe_lite.garments.params import param_space
from wordrobe_lite.latent.directions import (
    DEFAULT_ASSET,
    EDITS,
    REDERIVE_COMMAND,
    DirectionsMismatch,
    ease_measure,
    load_directions,
    parse_edit,
    part_measure,
)
from wordrobe_lite.text.map_net import latent_identity
from wordrobe_lite.text.prompt_suite import geometry_measures

RES = 56
VOXEL = 2.0 / RES * 0.95       # one MeshUDF voxel in metres


@pytest.fixture(scope="module")
def dirs(pretrained_space):
    torch.set_num_threads(1)
    return load_directions(None, latent_identity(pretrained_space))


def _fresh(category: str, room=None, start: int = 961_000, ease_below=None):
    """A procedural garment with a seed the directions' bank never used (hem with ``room`` m above its low end;
    ``leg_ease`` under ``ease_below`` m)."""
    def fits(p: dict) -> bool:
        return ((room is None or p["hem_y"] >= param_space(category)["hem_y"]["low"] + room)
                and (ease_below is None or p["leg_ease"] < ease_below))

    seed = start
    while not fits(sample_params(category, seed)):
        seed += 1
    return build_garment(category, seed)


def test_shipped_directions_load_and_match_the_shipped_latent_model(pretrained_space, dirs):
    assert DEFAULT_ASSET.is_file()
    assert dirs.identity["digest"] == latent_identity(pretrained_space)["digest"]
    assert dirs.codes.shape[1] == pretrained_space.config.latent_dim
    assert {p for _, _, p in dirs.pairs} == {"sleeves", "hood"}
    assert len(dirs.cont) == 6 and np.all(np.isfinite(dirs.cont_steps))


def test_longer_moves_a_fresh_skirts_decoded_hem_down(pretrained_space, dirs):
    g = _fresh("skirt_4_panels", room=0.25)
    z = pretrained_space.encode(g.mesh, seed=g.seed)
    e = dirs.edit(z, "make it longer")
    assert e.edit == "longer" and e.group == "skirt"
    assert e.detail["predicted_change"] == pytest.approx(-0.15, abs=1e-6)    # the stated step: 0.15 m of hem
    before = geometry_measures(pretrained_space.decode(z, RES))["hem_height"]
    after = geometry_measures(pretrained_space.decode(e.z, RES))["hem_height"]
    assert after < before - VOXEL, (before, after)


def test_looser_widens_a_fresh_pair_of_trousers_decoded_legs(pretrained_space, dirs):
    g = _fresh("pants_straight_sides", ease_below=0.035)      # room for one step (half the 0.015-0.06 m range)
    z = pretrained_space.encode(g.mesh, seed=g.seed)
    e = dirs.edit(z, "make it looser")
    assert e.edit == "looser" and e.group == "legs" and e.detail["parameter"] == "leg_ease"
    assert e.detail["scale"] >= 1.0
    before = ease_measure(pretrained_space.decode(z, RES), "legs")
    after = ease_measure(pretrained_space.decode(e.z, RES), "legs")
    assert before is not None and after is not None and after > before + VOXEL, (before, after)


def test_remove_the_sleeves_takes_a_fresh_tees_sleeves_off(pretrained_space, dirs):
    g = _fresh("tee")
    z = pretrained_space.encode(g.mesh, seed=g.seed)
    before = part_measure(pretrained_space.decode(z, RES), "sleeves")
    e = dirs.edit(z, "sleeveless")
    assert e.edit == "remove the sleeves" and e.detail["pair"][2] == "sleeves"
    after = part_measure(pretrained_space.decode(e.z, RES), "sleeves")
    assert before > 0.30 and after < 0.27 and after < before - VOXEL, (before, after)


def test_edits_that_do_not_apply_are_refused_naming_the_garment(pretrained_space, dirs):
    z = pretrained_space.encode(_fresh("pants_straight_sides").mesh, seed=1)
    with pytest.raises(ValueError, match=r"'add a hood' does not apply.*pants.*trousers or a jumpsuit.*apply: 'longer'"):
        dirs.edit(z, "with a hood")
    skirt = pretrained_space.encode(_fresh("skirt_8_panels").mesh, seed=1)
    with pytest.raises(ValueError, match="'add sleeves' does not apply.*skirt"):
        dirs.edit(skirt, "add sleeves")
    with pytest.raises(ValueError, match="not one of the direction edits.*longer"):
        dirs.edit(z, "ankle-length")
    with pytest.raises(ValueError, match="amount"):
        dirs.edit(z, "longer", amount=10)


@pytest.mark.parametrize("phrase, edit", [
    ("longer", "longer"), ("Make it a bit longer!", "longer"), ("lengthen", "longer"), ("shorter", "shorter"),
    ("crop it", "shorter"), ("cropped", "shorter"), ("make it looser", "looser"), ("more fitted", "tighter"),
    ("tighter", "tighter"), ("add sleeves", "add sleeves"), ("with sleeves", "add sleeves"),
    ("sleeveless", "remove the sleeves"), ("remove the sleeves", "remove the sleeves"),
    ("no sleeves", "remove the sleeves"), ("add a hood", "add a hood"), ("with a hood", "add a hood"),
    ("hooded", "add a hood"), ("no hood", "remove the hood"), ("remove the hood", "remove the hood"),
    ("shorter sleeves", None), ("a longer dress", None), ("ankle-length", None), ("red", None), ("", None),
])
def test_phrases_parse_to_the_eight_edits_or_none(phrase, edit):
    assert parse_edit(phrase) == edit
    assert edit is None or edit in EDITS


def test_directions_of_another_latent_model_are_refused_with_the_rederive_command(pretrained_space):
    other = {**latent_identity(pretrained_space), "digest": "0123456789ab"}
    with pytest.raises(DirectionsMismatch, match=REDERIVE_COMMAND.replace(" ", r"\s")):
        load_directions(None, other)
    with pytest.raises(DirectionsMismatch, match="wordrobe train directions --latent runs/x"):
        load_directions(None, {**other, "source": "runs/x"})


def test_cli_edit_uses_directions_for_a_direction_phrase(pretrained_space, tmp_path, capsys):
    z = pretrained_space.encode(_fresh("skirt_2_panels", room=0.25).mesh, seed=0)
    write_npz(tmp_path / "latent.npz", {"latent": z})
    out = tmp_path / "longer"
    assert cli_main(["edit", str(tmp_path / "latent.npz"), "longer", "--out", str(out), "--resolution", "24",
                     "--amount", "0.5", "--threads", "1"]) == 0
    rec = json.loads((out / "garment.json").read_text())
    assert rec["edit"]["method"] == "directions" and rec["edit"]["edit"] == "longer"
    assert rec["edit"]["amount"] == 0.5 and rec["edit"]["predicted_change"] == pytest.approx(-0.075, abs=1e-6)
    np.testing.assert_allclose(np.load(out / "latent.npz")["latent"], z + np.asarray(rec["edit"]["step"]), atol=1e-9)
    assert rec["latent_model"]["digest"] == latent_identity(pretrained_space)["digest"]
    assert cli_main(["edit", str(out), "ankle-length", "--method", "directions", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert "not one of the direction edits" in err and "'sleeveless'" in err and "--method clip" in err
