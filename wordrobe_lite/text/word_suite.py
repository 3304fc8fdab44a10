"""Everyday words, measured on meshes: prompts written from the garment lexicon and scored by shape (notebook 03).

`lexicon_prompts(split)` writes prompts from the words of one split of `wordrobe_lite.garments.lexicon`:

* **nouns**: every noun of the split alone ("a pair of jorts", "a romper");
* **modifiers**: every modifier of the split with two nouns it fits ("a cap-sleeved blouse");
* **combinations**: a noun and two or three modifiers of different attributes, at least one word of the split
  ("a pair of baggy full-length joggers", "a sleeveless knee-length sundress").

Each prompt carries what its words ask for (`lexicon.expected`: kind, sleeve, hem, hood, where the words narrow
them).  `score` compares that with what the decoded mesh is (`wordrobe_lite.garments.measure.shape_attributes`):
an attribute is right when the measured class is one the words allow; a prompt is right when all its attributes
are.  `chance` is the same score for a garment drawn at random from the training garments.  ``held-out`` words
never appear in a training caption, so their scores say how the product does on words it never saw;
``dev`` words choose between methods; neither is tuned on by ``experiments/text2garment_eval.py``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..garments.captions import with_article
from ..garments.lexicon import attributes, expected, word, words

SCORED = ("kind", "sleeve", "hem", "hood")
#: Modifier attributes a combination draws from, at most one word each.
COMBO_ATTRIBUTES = ("hem", "sleeve", "hood", "fit", "flare", "open")


@dataclass(frozen=True)
class Prompt:
    """A lexicon prompt: its ``text``, the lexicon ``words`` in it, the ``group`` (noun / modifier / combination)
    and what it asks for (``expected``: attribute -> allowed classes)."""

    text: str
    words: tuple
    group: str
    expected: dict


def phrase(noun: str, modifiers=()) -> str:
    """"a/an [modifiers] noun [with ...]", "a pair of ..." for plural nouns (`garments.captions.with_article`);
    modifiers that are phrases ("with a hood") go after the noun."""
    pre = [m for m in modifiers if not m.startswith(("with ", "without "))]
    post = [m for m in modifiers if m.startswith(("with ", "without "))]
    return " ".join([with_article(" ".join([*pre, noun])), *post])


def _scored(exp: dict) -> dict:
    return {k: frozenset(v) for k, v in exp.items() if k in SCORED}


def lexicon_prompts(split: str, seed: int = 0, combinations: int = 60, per_modifier: int = 2) -> list[Prompt]:
    """The prompts of one lexicon split (module docstring), deterministic per ``seed``."""
    if split not in ("train", "dev", "heldout"):
        raise ValueError(f"split must be train, dev or heldout, got {split!r}")
    rng = np.random.default_rng([int(seed), 0x5EED])
    out: list[Prompt] = []
    seen: set = set()

    def add(noun: str, mods, group: str) -> bool:
        exp = _scored(expected([noun, *mods]))
        text = phrase(noun, mods)
        if not exp or "kind" not in exp or text in seen:
            return False
        seen.add(text)
        out.append(Prompt(text, (noun, *mods), group, exp))
        return True

    for w in words("noun", split):
        add(w.text, (), "noun")
    train_nouns = [w.text for w in words("noun", "train")]
    for m in words("modifier", split):
        ok = [n for n in train_nouns if expected([n, m.text])]
        for i in rng.permutation(len(ok))[:per_modifier]:
            add(ok[int(i)], (m.text,), "modifier")
    all_nouns = [w.text for w in words("noun")]
    mods_by_attr = {a: [w.text for w in words("modifier") if next(iter(w.needs)) == a] for a in COMBO_ATTRIBUTES}
    tries = 0
    n_combo = 0
    while n_combo < int(combinations) and tries < 20000:
        tries += 1
        noun = all_nouns[int(rng.integers(len(all_nouns)))]
        attrs = [COMBO_ATTRIBUTES[int(i)] for i in rng.permutation(len(COMBO_ATTRIBUTES))[: int(rng.integers(2, 4))]]
        mods = tuple(mods_by_attr[a][int(rng.integers(len(mods_by_attr[a])))] for a in attrs)
        if not any(word(t).split == split for t in (noun, *mods)):
            continue
        exp = _scored(expected([noun, *mods]))
        if len(set(exp) - {"kind"}) < 2:       # at least two named attributes besides the kind
            continue
        n_combo += add(noun, mods, "combination")
    return out


def score(prompt: Prompt, measured: dict) -> dict:
    """attribute -> right (bool) for every attribute the prompt asks for, and ``"all"``."""
    right = {k: measured.get(k) in v for k, v in prompt.expected.items()}
    right["all"] = all(right.values())
    return right


def chance(prompts, bank_attributes: list[dict]) -> dict:
    """The score of a training garment drawn at random: attribute -> mean probability, and ``"all"``."""
    sums: dict = {}
    counts: dict = {}
    for p in prompts:
        hits = np.array([[a.get(k) in v for k, v in p.expected.items()] for a in bank_attributes], bool)
        for j, k in enumerate(p.expected):
            sums[k] = sums.get(k, 0.0) + float(hits[:, j].mean())
            counts[k] = counts.get(k, 0) + 1
        sums["all"] = sums.get("all", 0.0) + float(hits.all(1).mean())
        counts["all"] = counts.get("all", 0) + 1
    return {k: sums[k] / counts[k] for k in sums}


def bank_attributes(bank) -> list[dict]:
    """`lexicon.attributes` of every garment of a `wordrobe_lite.text.prior.Bank`."""
    return [attributes(bank.category_of(i), bank.params[i]) for i in range(len(bank))]


__all__ = ["SCORED", "Prompt", "bank_attributes", "chance", "lexicon_prompts", "phrase", "score"]
