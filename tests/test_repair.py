"""Checking a generated garment against its words, and mending it with the edit directions (`text.repair`).

The decoded garment of a prompt is measured (kind, sleeves, hem, hood) against what the lexicon says its words
ask for; a missed sleeve, hood or hem is mended with the shipped edit directions, and what cannot be mended is
said in words.  Decoded at 48 cells: the shipped models' behaviour on these prompts is the same at 128.
"""
from __future__ import annotations

import numpy as np
import pytest
import torch

from wordrobe_lite.text.repair import asked_attributes, check_and_repair, edits_for, hem_target

RES = 48


@pytest.fixture(scope="module")
def t2g():
    torch.set_num_threads(1)
    from wordrobe_lite.text.garment import Text2Garment

    return Text2Garment.load()


def _measured(**kw):
    base = {"kind": "dress", "sleeve": "long", "hem": "knee", "hood": False, "lowest": 0.45, "reach": 0.7}
    return {**base, **kw}


def test_the_edit_chosen_is_the_one_that_gives_the_missing_attribute():
    asked = asked_attributes("a sleeveless maxi dress")
    assert asked["sleeve"] == {"none"} and asked["hem"] == {"floor"}
    edits, notes = edits_for(asked, _measured())
    names = dict(edits)
    assert set(names) == {"remove the sleeves", "longer"} and not notes
    # the hem is 0.45 m up and a floor hem ends near the ankle: about two 0.15 m steps, never more than three
    assert 1.5 < names["longer"] <= 3.0
    assert hem_target("dress", {"floor"}) < hem_target("dress", {"knee"}) < hem_target("dress", {"mini"})
    # a cropped top that came out long is shortened; a hood asked for is added
    edits, _ = edits_for(asked_attributes("a cropped hoodie"), _measured(kind="top", hem="long", lowest=0.8, hood=True))
    assert dict(edits).keys() == {"shorter"}
    edits, _ = edits_for({"hood": frozenset({True})}, _measured(kind="top"))
    assert edits == [("add a hood", 1.0)]


def test_what_no_edit_can_give_is_said_and_not_edited():
    # short sleeves asked, long ones made: no direction shortens a sleeve
    edits, notes = edits_for(asked_attributes("a short-sleeved dress"), _measured(sleeve="long"))
    assert edits == [] and "short sleeves" in notes[0] and "long sleeves" in notes[0]
    # trousers asked, a skirt made: no direction changes the kind, and its hem is another kind's: nothing edited
    edits, notes = edits_for(asked_attributes("a pair of jeans"), _measured(kind="skirt", sleeve=None, hem="floor"))
    assert edits == [] and notes == []


def test_a_garment_missing_what_the_words_ask_is_mended(t2g):
    # the lexicon-narrowed retrieval gives this strappy dress long sleeves; the mended one has none and keeps
    # its floor-length hem
    prompt = "a strappy bodycon wedding dress"
    z = t2g.latent_from_text(prompt)
    r = t2g.checked_decode(z, prompt, RES)
    assert r.measured["sleeve"] == "long"
    assert r.final["sleeve"] == "none" and r.final["hem"] == "floor" and r.final["kind"] == "dress"
    assert [e["edit"] for e in r.edits] == ["remove the sleeves"] and not r.messages
    assert not np.allclose(r.z, z)
    # a waist-length top that came out hip-length is shortened by as many steps as it needs
    prompt = "a waist-length baggy turtleneck with long sleeves"
    r = t2g.checked_decode(t2g.latent_from_text(prompt), prompt, RES)
    assert r.measured["hem"] == "long" and r.final["hem"] == "cropped" and r.final["sleeve"] == "long"
    assert r.record()["edits"][0]["edit"] == "shorter"


def test_a_right_garment_is_left_alone_and_a_miss_is_reported(t2g):
    prompt = "a red knee-length skirt"
    z = t2g.latent_from_text(prompt)
    r = t2g.checked_decode(z, prompt, RES)
    assert r.final["kind"] == "skirt" and not r.edits and not r.tried and np.array_equal(r.z, z)
    prompt = "a flared cap-sleeved maxi dress"
    r = t2g.checked_decode(t2g.latent_from_text(prompt), prompt, RES)
    assert not r.edits and any("short sleeves" in m for m in r.messages)
    # no directions (a latent model of one's own): measured and said, never edited
    r2 = check_and_repair(t2g.latent_from_text("a strappy bodycon wedding dress"), "a strappy bodycon wedding dress",
                          lambda c: t2g.decode(c, RES), None)
    assert not r2.edits and r2.skipped and "no edit directions" in r2.messages[0]
