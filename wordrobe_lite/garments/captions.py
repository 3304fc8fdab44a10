"""Geometry-only captions written from a garment's design parameters (introduced in notebook 00).

Each parameter is turned into words with thresholds on its value (hem height -> "mini" / "knee-length" /
"maxi", ease -> "fitted" / "loose", sleeve length -> "short-sleeved" / "three-quarter sleeves", flare ->
"straight" / "A-line" / "flared", panel and pleat counts, neckline shape and depth, hood, waistband, rise,
folds).  Several templates combine them in different orders and levels of detail, e.g. "a knee-length
flared skirt with eight panels" or "short sleeveless dress, loose fit".

The nouns, and the everyday modifiers of one template ("a baggy cropped pair of joggers"), come from the
*training* words of the garment lexicon (`wordrobe_lite.garments.lexicon`) that fit the garment: a pair of
trousers with its hem above the knee may be called "shorts" or "cargo shorts", a sleeveless dress a "sundress"
only if that word is not held out.  Held-out words never appear in a caption.  Captions never mention colour or
material: the latent space only knows shape, texture comes later from the texture prompt.  They are
deterministic per (category, seed).
"""
from __future__ import annotations

from . import lexicon
from .frame import frame
from .params import FEATURES, param_space, rng_for

#: Bumped whenever the captions change, so caches keyed on it (the mapping's render pairs) are rebuilt.
CAPTIONS_VERSION = 3

NUMBERS = {2: "two", 4: "four", 6: "six", 8: "eight", 10: "ten", 16: "sixteen", 24: "twenty-four"}

#: The base nouns of each category (`lexicon.BASE_NOUNS`): the first noun of every caption, and the fall-backs.
NOUNS = lexicon.BASE_NOUNS


def _t(category: str, name: str, value: float) -> float:
    """Position of ``value`` inside the parameter's range, 0..1."""
    spec = param_space(category)[name]
    return (value - spec["low"]) / max(spec["high"] - spec["low"], 1e-9)


def _fit(t: float) -> str:
    return ["tight", "fitted", "regular-fit", "loose", "oversized"][min(int(t * 5), 4)]


def _skirt_length(hem: float) -> str:
    """The length word of a skirt's or dress's hem, inside its lexicon class (`lexicon.skirt_hem`)."""
    fr = frame()
    return {"mini": "mini" if hem > fr.knee_y + 0.15 else "short", "knee": "knee-length", "midi": "midi",
            "floor": "maxi" if hem > fr.ankle_y + 0.12 else "ankle-length"}[lexicon.skirt_hem(hem)]


def _pants_length(hem: float) -> str:
    """The length word of the legs' hems, inside their lexicon class (`lexicon.leg_hem`)."""
    fr = frame()
    return {"short": "short", "knee": "knee-length", "cropped": "cropped" if hem < fr.ankle_y + 0.17 else "capri",
            "full": "full-length"}[lexicon.leg_hem(hem)]


def _top_length(category: str, hem: float) -> str:
    """The length word of a top's hem, inside its lexicon class (`lexicon.top_hem`)."""
    cls = lexicon.top_hem(hem)
    if FEATURES[category].front_open:
        return {"cropped": "waist-length", "hip": "hip-length", "long": "long"}[cls]
    return {"cropped": "cropped", "hip": "hip-length", "long": "longline"}[cls]


def _sleeve(frac: float) -> tuple[str, str]:
    """(adjective, 'with ...' phrase) for a sleeve length fraction."""
    if frac < 0.34:
        return "short-sleeved", "short sleeves"
    if frac < 0.56:
        return "elbow-sleeved", "elbow-length sleeves"
    if frac < 0.86:
        return "three-quarter-sleeved", "three-quarter sleeves"
    return "long-sleeved", "long sleeves"


def _neck(P: dict) -> str | None:
    shape = P.get("neckline")
    if shape is None:
        return None
    depth = P["neck_depth"]
    deep = depth > 0.1
    return {
        "crew": "a crew neck" if depth < 0.05 else "a round neck",
        "v": "a deep v-neck" if deep else "a v-neck",
        "scoop": "a deep scoop neck" if deep else "a scoop neck",
        "boat": "a wide boat neck",
        "square": "a deep square neckline" if deep else "a square neckline",
    }[shape]


def describe(category: str, P: dict) -> dict:
    """The words each parameter maps to: adjectives, 'with' phrases, a length word and a fit word."""
    ft = FEATURES[category]
    adj: list[str] = []          # shape adjectives before the noun
    withs: list[str] = []        # "with ..." phrases
    length = fit = None
    if "torso_ease" in P:
        fit = _fit(_t(category, "torso_ease", P["torso_ease"]))
    elif "leg_ease" in P:
        fit = _fit(_t(category, "leg_ease", P["leg_ease"]))
    elif ft.kind == "skirt":
        fit = _fit(_t(category, "waist_ease", P["waist_ease"]))
    if ft.kind == "top":
        length = _top_length(category, P["hem_y"])
    elif ft.kind in ("dress", "skirt"):
        length = _skirt_length(P["hem_y"])
    elif ft.kind in ("pants", "jumpsuit"):
        length = _pants_length(P["hem_y"])
    if ft.kind in ("top", "dress", "jumpsuit"):
        if ft.sleeves:
            a, w = _sleeve(P["sleeve_length"])
            adj.append(a)
            if P["sleeve_flare"] >= 0.022:
                withs.append("flared " + w)
        else:
            adj.append("sleeveless")
            if P["armhole_depth"] > 0.125:
                withs.append("deep armholes")
        neck = _neck(P)
        if neck:
            withs.append(neck)
        if ft.hood:
            withs.append("a roomy hood" if P["hood_size"] > 0.035 else "a close-fitting hood")
        if ft.front_open:
            withs.append("a wide front opening" if P["front_gap"] > 0.065 else "an open front")
    if ft.kind in ("dress", "skirt"):
        t = P["flare"] / param_space(category)["flare"]["high"]
        adj.append(["straight", "slightly flared", "A-line", "flared", "very flared"][min(int(t * 5), 4)])
        n = int(P["panels"])
        withs.append(f"{NUMBERS[n]} panels")
        if P["pleats"]:
            adj.append("pleated")
            withs.append(f"{NUMBERS[int(P['pleats'])]} {'deep ' if P['pleat_depth'] > 0.01 else ''}pleats")
    if "rise" in P:
        if P["rise"] < -0.05:
            adj.append("low-rise")
        elif P["rise"] > -0.01:
            adj.append("high-waisted")
    if ft.kind in ("pants",):
        adj.append("wide-leg" if P["leg_ease"] > 0.045 else "straight-leg")
    if ft.waistband:
        withs.append("a wide waistband" if P["waistband_height"] > 0.055 else "a waistband")
    fa = P["fold_amplitude"]
    if fa > 0.008:
        withs.append("deep folds")
    elif fa < 0.004:
        adj.append("smooth")
    return {"adj": adj, "with": withs, "length": length, "fit": fit}


def _join(items: list[str]) -> str:
    if len(items) <= 1:
        return "".join(items)
    return ", ".join(items[:-1]) + " and " + items[-1]


PLURALS = lexicon.plural_nouns()


def with_article(phrase: str) -> str:
    """'a'/'an' + phrase, or a pair of ... for plural garments (pants, jeans, dungarees)."""
    head = phrase.split(" with")[0]
    if any(head == p or head.endswith(" " + p) for p in PLURALS):
        return "a pair of " + phrase
    vowel = phrase[:1] in "aeiou" and not phrase.startswith(("one", "uni", "eu"))
    return ("an " if vowel else "a ") + phrase


def _stem(word: str) -> str:
    return word.rstrip("s").replace("-", " ").split(" ")[-1]


def _compose(noun: str, adjs: list[str], withs: list[str], article: bool = True, tail: str | None = None) -> str:
    """'[a] adj adj noun with x, y and z[, tail]', dropping words the noun already says."""
    noun_words = {_stem(w) for w in noun.replace("-", " ").split(" ")}
    adjs = [a for a in adjs if a and _stem(a) not in noun_words and a not in noun]
    withs = [w for w in withs if _stem(w.split(" ")[-1]) not in noun_words]
    text = " ".join(adjs + [noun])
    if article:
        text = with_article(text)
    if withs:
        text += " with " + _join(withs)
    if tail and tail not in text:
        text += ", " + tail
    return " ".join(text.split())


def captions(category: str, P: dict, seed: int, n: int = 5) -> list[str]:
    """``n`` (>= 3) distinct geometry-only captions for a garment of ``category`` with parameters ``P``."""
    d = describe(category, P)
    rng = rng_for(category, seed, stream=2)
    nouns = _nouns(category, P, rng)
    length, fit, adj, withs = d["length"], d["fit"], d["adj"], d["with"]
    fit_words = {"tight": "tight fit", "fitted": "fitted", "regular-fit": "regular fit", "loose": "loose fit",
                 "oversized": "oversized fit"}
    out: list[str] = []

    def add(text: str):
        # a caption that happens to spell a held-out word ("a midi skirt") is left out
        if text and text not in out and not lexicon.leaks(text):
            out.append(text)

    order = [withs[i] for i in rng.permutation(len(withs))] if withs else []
    # 1. full description
    add(_compose(nouns[0], [length, *adj[:2], fit], withs))
    # 2. short: "length adj noun, fit"
    add(_compose(nouns[1], [length, adj[0] if adj else None], [], article=False,
                 tail=fit_words[fit] if fit else None))
    # 3. feature focused, shuffled, length at the end
    add(_compose(nouns[2], [], order[:2], tail=length))
    # 4. everyday words of the lexicon: up to three modifiers, one per attribute, and an everyday noun
    add(_compose(nouns[1], _everyday_modifiers(category, P, rng), []))
    # 5. everything, another order and noun
    add(_compose(nouns[1], [fit, length], order[::-1]))
    k = 0
    while len(out) < max(3, n) and k < 12:      # fall-backs guaranteeing enough distinct captions
        add(_compose(nouns[k % 3], [length, fit][: 1 + k // 3], order[k % 2:], article=k % 2 == 0))
        k += 1
    return out[:max(3, n)]


def _nouns(category: str, P: dict, rng) -> list[str]:
    """Three nouns: the category's base noun, then two drawn from the training nouns of the lexicon that fit the
    garment (the base nouns where fewer fit)."""
    base = NOUNS[category]
    pool = [w.text for w in lexicon.describing(category, P, "noun") if w.text != base[0]]
    picks = [pool[i] for i in rng.permutation(len(pool))[:2]] if pool else []
    return [base[0], *picks, *base[1:]][:3] if len(picks) < 2 else [base[0], *picks]


def _everyday_modifiers(category: str, P: dict, rng) -> list[str]:
    """Up to three training modifiers of the lexicon that fit the garment, one per attribute, in random order
    (single words only: phrases such as "with a hood" are left to the other templates)."""
    by_attr: dict = {}
    for w in lexicon.describing(category, P, "modifier"):
        if " " not in w.text:
            by_attr.setdefault(next(iter(w.needs)), []).append(w.text)
    keys = sorted(by_attr)
    chosen = [keys[i] for i in rng.permutation(len(keys))[:3]]
    return [by_attr[k][int(rng.integers(len(by_attr[k])))] for k in chosen]
