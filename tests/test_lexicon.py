"""The garment lexicon, the shape classes of a mesh, and the retrieval prior (notebook 03).

What a user relies on: everyday words (British and American) name our garments, held-out words never reach a
training caption, a mesh is read as the kind, sleeves, hem and hood its design has, words we cannot make get a
warning that names the nearest garment, and the prior keeps a prompt's code among the training garments of one
category.
"""
from __future__ import annotations

import numpy as np
import pytest

from wordrobe_lite.garments import build_garment, lexicon
from wordrobe_lite.garments.captions import captions
from wordrobe_lite.garments.measure import shape_attributes
from wordrobe_lite.garments.params import CATEGORIES, sample_params
from wordrobe_lite.text import prior
from wordrobe_lite.text.word_suite import lexicon_prompts, phrase, score
from wordrobe_lite.text.reading import DEFAULT_GARMENT, read_prompt, texture_warnings


def test_lexicon_names_every_category_in_everyday_words():
    assert len(lexicon.WORDS) >= 150
    texts = {w.text for w in lexicon.WORDS}
    for everyday in ("jeans", "chinos", "joggers", "leggings", "culottes", "shorts", "dungarees", "overalls",
                     "onesie", "romper", "playsuit", "boiler suit", "cardigan", "blazer", "parka", "anorak", "gilet",
                     "waistcoat", "blouse", "polo shirt", "camisole", "jumper", "sweater", "turtleneck", "gown",
                     "sundress", "shift dress", "slip dress", "shirt dress", "pencil skirt", "wrap skirt",
                     "a-line skirt", "circle skirt"):
        assert everyday in texts, everyday
    assert all(w.reason for w in lexicon.WORDS)
    assert {w.dialect for w in lexicon.WORDS} >= {"UK", "US"}
    for c in CATEGORIES:                        # every category keeps training nouns
        assert any(w.can_name(c) for w in lexicon.words("noun", "train")), c


def test_words_ask_for_what_they_mean():
    assert lexicon.expected(["jeans"])["kind"] == {"trousers"}
    assert lexicon.expected(["shorts"])["kind"] == {"shorts"}
    onesie = lexicon.expected(["onesie"])
    assert onesie["kind"] == {"jumpsuit"} and onesie["sleeve"] == {"long"}
    sundress = lexicon.expected(["knee-length", "sundress"])
    assert sundress["kind"] == {"dress"} and sundress["sleeve"] == {"none"} and sundress["hem"] == {"knee"}
    assert lexicon.expected(["cardigan"])["sleeve"] == {"long"}
    assert lexicon.expected(["hooded", "parka"])["hood"] == {True}
    assert lexicon.expected(["sleeveless", "t-shirt"]) == {}           # words that cannot be met together
    assert lexicon.expected(["shorts", "full-length"]) == {}
    assert phrase("jeans", ["baggy"]) == "a pair of baggy jeans"
    assert phrase("onesie") == "a onesie" and phrase("anorak", ["with a hood"]) == "an anorak with a hood"


def test_held_out_words_never_reach_a_caption():
    held = lexicon.words(split="heldout")
    assert len(held) >= 0.1 * len(lexicon.WORDS) and lexicon.words(split="dev")
    assert not set(lexicon.CORE) & {w.text for w in held}
    for c in CATEGORIES:
        for seed in range(12):
            for text in captions(c, sample_params(c, seed), seed):
                assert not lexicon.leaks(text), (text, lexicon.leaks(text))
    # the prompts measured on held-out words each hold one
    for p in lexicon_prompts("heldout", combinations=10):
        assert any(lexicon.word(t).split == "heldout" for t in p.words), p.text


def test_words_we_cannot_make_get_a_warning_naming_the_nearest_garment():
    w = lexicon.unsupported_words("a red bikini with a silk scarf")
    assert len(w) == 2 and "bikini" in w[0] and "the nearest is a crop top" in w[0] and "scarf" in w[1]
    assert lexicon.unsupported_words("a pair of baggy jeans") == []
    assert lexicon.find_words("a pencil skirt") == ["pencil skirt"]
    assert read_prompt("a pair of jorts").warnings == ()                  # a held-out word is still a word
    assert "names no garment" in read_prompt("something hooded and warm").warnings[0]


def test_prompts_that_ask_for_nothing_or_too_much_say_so():
    # colours only: the default garment, textured as asked, and a warning saying so
    r = read_prompt("something red")
    assert r.shape_prompt == DEFAULT_GARMENT and r.default_shape and "'red'" in r.warnings[0]
    assert "default garment" in r.warnings[0]
    # a contradiction names both words
    r = read_prompt("a sleeveless long-sleeved top")
    assert not r.default_shape and len(r.warnings) == 1
    assert "'sleeveless' and 'long-sleeved' contradict each other" in r.warnings[0]
    assert lexicon.conflicting_words(["sleeveless", "long-sleeved", "top"]) == ["sleeveless", "long-sleeved"]
    assert lexicon.conflicting_words(["floor-length", "mini skirt"]) == ["floor-length", "mini skirt"]
    assert lexicon.conflicting_words(["hooded", "long-sleeved", "top"]) == []   # a hooded top is no contradiction
    assert read_prompt("a hooded long-sleeved knee-length dress").warnings == ()
    # nonsense and another language: the words it did not know, and the default garment
    r = read_prompt("xkcd blorp quux")
    assert r.default_shape and "'blorp'" in r.warnings[0] and "English" in r.warnings[0]
    r = read_prompt("une robe longue")
    assert r.default_shape and "'robe'" in r.warnings[0]
    # a garment named: the prompt itself, no warning
    r = read_prompt("a red knee-length dress")
    assert r.shape_prompt == "a red knee-length dress" and r.warnings == ()
    assert texture_warnings("navy denim") == [] and "plain grey" in texture_warnings("blorp")[0]


def test_shape_classes_read_back_the_design_of_fresh_garments():
    wrong = []
    for c in CATEGORIES:
        g = build_garment(c, 975_001)
        truth, seen = lexicon.attributes(c, g.params), shape_attributes(g.mesh)
        # a hem within 1 cm of a class boundary may read as either class
        near = [lexicon.attributes(c, {**g.params, "hem_y": g.params["hem_y"] + d}) for d in (-0.01, 0.01)]
        for k in ("kind", "sleeve", "hem", "hood"):
            if k in truth and seen[k] not in {truth[k], *(a[k] for a in near)}:
                wrong.append((c, k, truth[k], seen[k]))
    assert not wrong


def _toy_bank():
    rng = np.random.default_rng(0)
    centres = np.array([[3.0, 0, 0], [-3.0, 0, 0]])
    phi = np.concatenate([centres[0] + 0.1 * rng.normal(size=(6, 3)), centres[1] + 0.1 * rng.normal(size=(6, 3))])
    text = rng.normal(size=(12, 2, 8))
    return prior.Bank(phi, text, np.repeat([0, 1], 6), ["a", "b"], [f"g{i}" for i in range(12)],
                      [{} for _ in range(12)])


def test_prior_mixes_codes_of_one_category_only():
    bank = _toy_bank()
    psi = bank.text[8, 1] + 0.01                      # close to a caption of garment 8 (category b)
    r = prior.retrieve(bank, psi, prior.PriorConfig(k=4, temperature=0.05))
    assert set(bank.category[r.indices]) == {1} and r.indices[0] == 8
    assert abs(r.weights.sum() - 1) < 1e-9 and r.z[0] < -2.5
    between = prior.nearest(bank, np.array([0.4, 0.0, 0.0]), prior.PriorConfig(k=3))   # a mean between the two
    assert set(bank.category[between.indices]) == {0} and between.z[0] > 2.5
    assert prior.manifold_distance(bank, np.zeros(3))["ratio"] > 5
    again = prior.Bank.from_state(bank.state())
    assert np.allclose(again.phi, bank.phi) and np.allclose(again.text, bank.text, atol=1e-3)
    with pytest.raises(ValueError, match="mode"):
        prior.PriorConfig(mode="magic")


def test_score_counts_an_attribute_right_only_when_the_words_allow_it():
    p = next(x for x in lexicon_prompts("train", combinations=0) if x.text == "a pair of jeans")
    assert score(p, {"kind": "trousers", "hood": False, "hem": "full"})["all"]
    assert not score(p, {"kind": "skirt", "hood": False, "hem": "knee"})["kind"]


def test_known_words_narrow_the_bank_before_the_captions_rank_it():
    cats = ["pants_straight_sides", "skirt_4_panels", "dress_sleeveless", "tee"]
    params = [sample_params(c, s) for c in cats for s in range(6)]
    category = np.repeat(np.arange(4), 6)
    rng = np.random.default_rng(1)
    bank = prior.Bank(rng.normal(size=(24, 4)), rng.normal(size=(24, 2, 8)), category, cats,
                      [f"g{i}" for i in range(24)], params)
    mask, found = prior.lexicon_mask(bank, "a pair of baggy jeans")
    assert found == ["jeans", "baggy"] and mask.any()
    assert all(bank.category_of(i) == "pants_straight_sides" for i in np.nonzero(mask)[0])
    assert all(lexicon.attributes("pants_straight_sides", params[i])["kind"] == "trousers" for i in np.nonzero(mask)[0])
    r = prior.retrieve(bank, rng.normal(size=8), prior.PriorConfig(k=3), prompt="a pair of baggy jeans")
    assert set(r.indices) <= set(np.nonzero(mask)[0])
    assert prior.lexicon_mask(bank, "something warm")[0].all()          # no known word: every garment stays
