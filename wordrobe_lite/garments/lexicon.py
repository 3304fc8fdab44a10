"""The garment lexicon: everyday garment words, what they name, and which of them training may see (notebook 03).

A user writes "jeans", "a onesie" or "a knee-length sundress"; the project's 19 categories are named for their cut
(``wb_pants_straight``).  This module is the dictionary between the two:

* **Garment attributes** (`attributes`): the classes a garment's design parameters fall in, read the same way for
  every category: ``kind`` (top, dress, skirt, trousers, shorts, jumpsuit), ``sleeve`` (none, short, long),
  ``hem`` (mini/knee/midi/floor for skirts and dresses; short/knee/cropped/full for legs; cropped/hip/long for
  tops), ``hood``, ``open`` (an open front), ``waistband``, ``fit`` (tight .. oversized), ``flare``
  (straight, a-line, flared), ``pleats``, ``neckline`` and ``rise``.  `garments.measure` reads ``kind``,
  ``sleeve``, ``hem`` and ``hood`` back from a mesh.
* **Words** (`WORDS`): over 250 nouns and modifiers in British and American English, each with the categories
  it can name (nouns), the attribute values it asks for (``needs``) and a note on its source or on the nearest
  thing our categories can make ("a turtleneck's rolled collar is beyond our necklines").  A word whose British
  and American meanings differ says so ("vest").  Words that name a material ("a denim jacket") are left out:
  captions speak of shape only, and the noun alone is in the lexicon.
* **What we cannot make** (`UNSUPPORTED`): a bikini, a scarf, shoes; `unsupported_words` finds them in a prompt
  and names the nearest garment, for the warning of ``wordrobe generate``.
* **The split** (`Word.split`): a fixed share of the words is *held out* ("heldout") and another is kept for
  choosing methods ("dev"): no training caption ever contains them (`words(split="train")`), so the measurement
  of ``experiments/text2garment_eval.py`` on held-out words says how the product does on words it never saw.  The
  split is a stable hash of the word (CRC32), with the words every category needs kept for training (`CORE`).

The captions of `garments.captions` draw their nouns and modifiers from the training words.
"""
from __future__ import annotations

import re
import zlib
from dataclasses import dataclass, field
from functools import cache

import numpy as np

from .frame import frame
from .params import CATEGORIES, FEATURES, param_space, sample_params

# ------------------------------------------------------------------------------------------------ attributes
KINDS = ("top", "dress", "skirt", "trousers", "shorts", "jumpsuit")
SLEEVES = ("none", "short", "long")
#: Hem classes by what the hem belongs to: a skirt (skirts and dresses), legs (trousers, shorts, jumpsuits), a top.
SKIRT_HEMS = ("mini", "knee", "midi", "floor")
LEG_HEMS = ("short", "knee", "cropped", "full")
TOP_HEMS = ("cropped", "hip", "long")
FITS = ("tight", "fitted", "regular", "loose", "oversized")
FLARES = ("straight", "a-line", "flared")
#: Sleeve length (fraction of the arm) from which a sleeve counts as long (three-quarter sleeves included).
LONG_SLEEVE_FRACTION = 0.56


def skirt_hem(hem_y: float) -> str:
    """mini (above the knee by 8 cm+), knee (within 8 cm of it), midi (calf) or floor (within 14 cm of the ankle)."""
    fr = frame()
    if hem_y > fr.knee_y + 0.08:
        return "mini"
    if hem_y > fr.knee_y - 0.08:
        return "knee"
    if hem_y > fr.ankle_y + 0.14:
        return "midi"
    return "floor"


def leg_hem(hem_y: float) -> str:
    """short (above the knee), knee, cropped (calf) or full (within 8 cm of the ankle)."""
    fr = frame()
    if hem_y > fr.knee_y + 0.04:
        return "short"
    if hem_y > fr.knee_y - 0.10:
        return "knee"
    if hem_y > fr.ankle_y + 0.08:
        return "cropped"
    return "full"


def top_hem(hem_y: float) -> str:
    """cropped (above the waist line less 9 cm), hip, or long (below the hip less 9 cm)."""
    fr = frame()
    if hem_y > fr.waist_y - 0.09:
        return "cropped"
    if hem_y > fr.hip_y - 0.09:
        return "hip"
    return "long"


def _position(category: str, name: str, value: float) -> float:
    spec = param_space(category)[name]
    return (float(value) - spec["low"]) / max(spec["high"] - spec["low"], 1e-9)


def attributes(category: str, params: dict) -> dict:
    """The attribute classes of a garment of ``category`` with design parameters ``params`` (module docstring)."""
    ft = FEATURES[category]
    P = params
    out: dict = {"hood": bool(ft.hood), "open": bool(ft.front_open), "waistband": bool(ft.waistband)}
    if ft.kind in ("top", "dress", "jumpsuit"):
        out["sleeve"] = ("short" if P["sleeve_length"] < LONG_SLEEVE_FRACTION else "long") if ft.sleeves else "none"
        out["neckline"] = P.get("neckline")
    if ft.kind == "top":
        out["kind"], out["hem"] = "top", top_hem(P["hem_y"])
    elif ft.kind in ("dress", "skirt"):
        out["kind"], out["hem"] = ft.kind, skirt_hem(P["hem_y"])
        t = P["flare"] / param_space(category)["flare"]["high"]
        out["flare"] = "straight" if t < 0.2 else "a-line" if t < 0.6 else "flared"
        out["pleats"] = bool(P["pleats"])
    else:
        out["hem"] = leg_hem(P["hem_y"])
        out["kind"] = "jumpsuit" if ft.kind == "jumpsuit" else ("trousers" if out["hem"] in ("cropped", "full")
                                                                 else "shorts")
    ease = "torso_ease" if "torso_ease" in P else "leg_ease" if "leg_ease" in P else "waist_ease"
    out["fit"] = FITS[min(int(_position(category, ease, P[ease]) * 5), 4)]
    if "rise" in P:
        out["rise"] = "low" if P["rise"] < -0.05 else "high" if P["rise"] > -0.01 else "mid"
    return out


@cache
def draws(category: str, n: int = 600) -> tuple:
    """The attribute classes of ``n`` parameter draws of ``category``, plus the ends of its hem, sleeve and flare
    ranges: what garments of the category can be."""
    space = param_space(category)
    probes = [sample_params(category, s) for s in range(n)]
    for name in ("hem_y", "sleeve_length", "flare"):
        if name in space:
            probes += [{**p, name: space[name][end]} for p in probes[:40] for end in ("low", "high")]
    return tuple(attributes(category, P) for P in probes)


@cache
def possible(category: str) -> dict:
    """attribute -> the set of values garments of ``category`` take (`draws`)."""
    seen: dict = {}
    for a in draws(category):
        for k, v in a.items():
            seen.setdefault(k, set()).add(v)
    return {k: frozenset(v) for k, v in seen.items()}


# ----------------------------------------------------------------------------------------------------- words
TOPS = ("tee", "tee_sleeveless")
TEE = ("tee",)
TANK = ("tee_sleeveless",)
JACKETS = ("jacket", "jacket_hood")
DRESSES = ("dress", "dress_sleeveless", "wb_dress_sleeveless")
SUNDRESSES = ("dress_sleeveless", "wb_dress_sleeveless")
SKIRTS = ("skirt_2_panels", "skirt_4_panels", "skirt_8_panels", "skirt_waistband")
PANTS = ("pants_straight_sides", "wb_pants_straight")
JUMPSUITS = ("jumpsuit", "jumpsuit_sleeveless", "wb_jumpsuit_sleeveless")
BIBS = ("jumpsuit_sleeveless", "wb_jumpsuit_sleeveless")
LOOSE, TIGHT = ("loose", "oversized"), ("tight", "fitted")
TROUSERS, SHORTS = {"kind": ("trousers",)}, {"kind": ("shorts",)}


@dataclass(frozen=True, eq=False)
class Word:
    """One lexicon entry: ``text`` as a prompt writes it, ``part`` ("noun" / "modifier"), the ``categories`` a noun
    names (empty for a modifier: it fits any category whose attributes it can take), ``needs`` (attribute ->
    allowed values), a ``note`` (source or reason), ``dialect`` ("UK", "US" or ""), ``plural`` (a pair of ...)."""

    text: str
    part: str
    categories: tuple = ()
    needs: dict = field(default_factory=dict)
    note: str = ""
    dialect: str = ""
    plural: bool = False

    @property
    def split(self) -> str:
        """"train", "dev" or "heldout" (module docstring, `splits`)."""
        return splits()[self.text]

    @property
    def reason(self) -> str:
        """The note, or what the entry says it means: the kinds a noun names and what a word asks for."""
        asks = "; ".join(f"{k} {'/'.join(map(str, v))}" for k, v in self.needs.items())
        if self.part == "noun":
            kinds = sorted({FEATURES[c].kind for c in self.categories})
            base = f"names a {' or '.join(kinds)} ({', '.join(self.categories)})" + (f"; {asks}" if asks else "")
        else:
            base = f"asks for {asks}"
        where = {"UK": "British English", "US": "American English"}.get(self.dialect, "")
        return "; ".join(x for x in (self.note, base, where) if x)

    def fits(self, category: str, attrs: dict) -> bool:
        """Whether this word can describe a garment of ``category`` with attribute classes ``attrs``."""
        if self.categories and category not in self.categories:
            return False
        return all(attrs.get(k) in v for k, v in self.needs.items())

    def can_name(self, category: str) -> bool:
        """Whether some garment of ``category`` fits this word."""
        if self.categories and category not in self.categories:
            return False
        pos = possible(category)
        return all(k in pos and pos[k] & set(v) for k, v in self.needs.items())


def _n(text, categories, needs=None, note="", dialect="", plural=False) -> Word:
    return Word(text, "noun", tuple(categories), {k: tuple(v) for k, v in (needs or {}).items()}, note, dialect,
                plural)


def _m(text, needs, note="") -> Word:
    return Word(text, "modifier", (), {k: tuple(v) for k, v in needs.items()}, note)


_NOUNS = [
    # tops that pull over the head
    _n("top", TOPS, note="any upper-body garment"),
    _n("t-shirt", TEE, note="a knit top with short or long sleeves"),
    _n("tee", TEE, note="short for t-shirt"),
    _n("tee-shirt", TEE, note="spelling variant of t-shirt"),
    _n("shirt", TEE, note="a sleeved top; collars and buttons are beyond our shapes"),
    _n("blouse", TEE, {"fit": ("fitted", "regular", "loose", "oversized")}, "a loose woman's shirt"),
    _n("polo shirt", TEE, {"sleeve": ("short",)}, "a short-sleeved knit shirt"),
    _n("polo", TEE, {"sleeve": ("short",)}, "short for polo shirt"),
    _n("jumper", TEE, {"sleeve": ("long",)}, "a knitted pullover (in the US a jumper is a pinafore dress)", "UK"),
    _n("sweater", TEE, {"sleeve": ("long",)}, "a knitted pullover", "US"),
    _n("pullover", TEE, {"sleeve": ("long",)}, "a sweater put on over the head"),
    _n("sweatshirt", TEE, {"sleeve": ("long",)}, "a long-sleeved cotton-fleece top"),
    _n("jersey", TEE, {"sleeve": ("long",)}, "a knitted pullover; also a sports shirt", "UK"),
    _n("turtleneck", TEE, {"sleeve": ("long",)}, "a rolled high collar is beyond our necklines: the nearest is a "
                                                  "long-sleeved top"),
    _n("henley", TEE, note="a collarless shirt with a short button placket"),
    _n("long-sleeve top", TEE, {"sleeve": ("long",)}),
    _n("tunic", TOPS, {"hem": ("long",)}, "a long top reaching the thighs"),
    _n("crop top", TOPS, {"hem": ("cropped",)}, "a top ending above the waist"),
    _n("tank top", TANK, note="a sleeveless top with wide straps"),
    _n("tank", TANK, note="short for tank top", dialect="US"),
    _n("vest", ("tee_sleeveless", "jacket_sleeveless"), note="UK: a sleeveless undershirt; US: a waistcoat"),
    _n("singlet", TANK, note="a sleeveless athletic top", dialect="UK"),
    _n("camisole", TANK, note="a sleeveless top on thin straps"),
    _n("cami", TANK, note="short for camisole"),
    _n("muscle shirt", TANK, note="a sleeveless t-shirt with deep armholes", dialect="US"),
    _n("sleeveless top", TANK),
    _n("sleeveless shirt", TANK),
    _n("halter top", TANK, note="a halter neck tied behind it: the nearest is a sleeveless top"),
    _n("hoodie", ("tee_hood", "jacket_hood"), note="a hooded sweatshirt, pulled on or zipped"),
    _n("hoody", ("tee_hood", "jacket_hood"), note="spelling variant of hoodie", dialect="UK"),
    _n("hooded sweatshirt", ("tee_hood",)),
    _n("hooded top", ("tee_hood",)),
    _n("hooded t-shirt", ("tee_hood",)),
    # jackets and coats (open at the front)
    _n("jacket", JACKETS, note="a sleeved garment open at the front"),
    _n("coat", JACKETS, {"hem": ("long",)}, "a long jacket"),
    _n("overcoat", ("jacket",), {"hem": ("long",)}),
    _n("trench coat", ("jacket",), {"hem": ("long",)}),
    _n("topcoat", ("jacket",), {"hem": ("long",)}),
    _n("blazer", ("jacket",), {"hem": ("hip",)}, "a tailored jacket"),
    _n("suit jacket", ("jacket",), {"hem": ("hip",)}),
    _n("sport coat", ("jacket",), {"hem": ("hip",)}, dialect="US"),
    _n("cardigan", ("jacket",), note="a knitted jacket open at the front"),
    _n("windbreaker", JACKETS, note="a light wind-resistant jacket", dialect="US"),
    _n("windcheater", JACKETS, note="a light wind-resistant jacket", dialect="UK"),
    _n("bomber jacket", ("jacket",), {"hem": ("hip",)}),
    _n("peacoat", ("jacket",)),
    _n("raincoat", ("jacket_hood", "jacket"), {"hem": ("long",)}),
    _n("parka", ("jacket_hood",), note="a hooded winter coat"),
    _n("anorak", ("jacket_hood", "tee_hood"), note="a hooded weatherproof jacket"),
    _n("duffel coat", ("jacket_hood",), note="a hooded wool coat"),
    _n("zip-up hoodie", ("jacket_hood",)),
    _n("hooded jacket", ("jacket_hood",)),
    _n("hooded coat", ("jacket_hood",)),
    _n("kimono", ("jacket",), {"fit": LOOSE}, "a wrapped robe: the nearest is a loose open jacket"),
    _n("bathrobe", ("jacket",), {"hem": ("long",), "fit": LOOSE}, "an open robe"),
    _n("dressing gown", ("jacket",), {"hem": ("long",), "fit": LOOSE}, "an open robe", "UK"),
    _n("waistcoat", ("jacket_sleeveless",), note="a sleeveless jacket worn over a shirt", dialect="UK"),
    _n("gilet", ("jacket_sleeveless", "jacket_hood_sleeveless"), note="a sleeveless jacket", dialect="UK"),
    _n("body warmer", ("jacket_sleeveless",), note="a padded sleeveless jacket", dialect="UK"),
    _n("puffer vest", ("jacket_sleeveless",), note="a padded sleeveless jacket", dialect="US"),
    _n("sleeveless jacket", ("jacket_sleeveless",)),
    _n("hooded vest", ("jacket_hood_sleeveless",), dialect="US"),
    _n("hooded gilet", ("jacket_hood_sleeveless",), dialect="UK"),
    _n("sleeveless hoodie", ("jacket_hood_sleeveless",)),
    # dresses
    _n("dress", DRESSES),
    _n("frock", DRESSES, dialect="UK"),
    _n("gown", DRESSES, {"hem": ("floor",)}, "a long formal dress"),
    _n("evening gown", DRESSES, {"hem": ("floor",)}),
    _n("ball gown", DRESSES, {"hem": ("floor",), "flare": ("flared",)}),
    _n("wedding dress", DRESSES, {"hem": ("floor",)}),
    _n("maxi dress", DRESSES, {"hem": ("floor",)}),
    _n("midi dress", DRESSES, {"hem": ("midi",)}),
    _n("mini dress", DRESSES, {"hem": ("mini",)}),
    _n("sundress", SUNDRESSES, note="a light sleeveless summer dress"),
    _n("shift dress", ("dress_sleeveless",), {"flare": ("straight",)}, "a straight sleeveless dress"),
    _n("slip dress", ("dress_sleeveless",), note="a dress on thin straps"),
    _n("sheath dress", DRESSES, {"flare": ("straight",), "fit": TIGHT}),
    _n("shirt dress", ("dress",), note="a dress cut like a long shirt"),
    _n("tea dress", ("dress",), {"hem": ("midi",)}, dialect="UK"),
    _n("cocktail dress", DRESSES, {"hem": ("knee",)}),
    _n("skater dress", DRESSES, {"flare": ("flared",), "hem": ("mini", "knee")}),
    _n("sweater dress", ("dress",), {"sleeve": ("long",)}),
    _n("pinafore dress", ("dress_sleeveless",), note="a sleeveless dress worn over a top", dialect="UK"),
    _n("wrap dress", ("dress",)),
    _n("babydoll dress", ("dress_sleeveless",), {"hem": ("mini",), "flare": ("a-line", "flared")}),
    _n("smock dress", DRESSES, {"fit": LOOSE}),
    _n("kaftan", ("dress",), {"fit": LOOSE}, "a long loose tunic dress"),
    _n("nightgown", DRESSES, {"fit": LOOSE}),
    _n("nightdress", DRESSES, {"fit": LOOSE}, dialect="UK"),
    _n("belted dress", ("wb_dress_sleeveless",)),
    _n("tube dress", ("dress_sleeveless",), note="strapless: the nearest is a sleeveless dress"),
    _n("bodycon dress", DRESSES, {"fit": ("tight",)}),
    _n("a-line dress", DRESSES, {"flare": ("a-line",)}),
    _n("qipao", ("dress", "dress_sleeveless"), {"fit": TIGHT}, "a fitted Chinese dress (also cheongsam)"),
    _n("cheongsam", ("dress", "dress_sleeveless"), {"fit": TIGHT}, "a fitted Chinese dress (also qipao)"),
    # skirts
    _n("skirt", SKIRTS),
    _n("miniskirt", SKIRTS, {"hem": ("mini",)}),
    _n("mini skirt", SKIRTS, {"hem": ("mini",)}),
    _n("midi skirt", SKIRTS, {"hem": ("midi",)}),
    _n("maxi skirt", SKIRTS, {"hem": ("floor",)}),
    _n("pencil skirt", SKIRTS, {"flare": ("straight",), "hem": ("knee",)}, "a straight knee-length skirt"),
    _n("a-line skirt", SKIRTS, {"flare": ("a-line",)}),
    _n("circle skirt", SKIRTS, {"flare": ("flared",)}),
    _n("skater skirt", SKIRTS, {"flare": ("flared",), "hem": ("mini",)}),
    _n("pleated skirt", SKIRTS, {"pleats": (True,)}),
    _n("kilt", SKIRTS, {"pleats": (True,), "hem": ("knee",)}, "a pleated knee-length wrap skirt"),
    _n("tennis skirt", SKIRTS, {"pleats": (True,), "hem": ("mini",)}),
    _n("gored skirt", ("skirt_4_panels", "skirt_8_panels"), note="a skirt of tapered panels (gores)"),
    _n("wrap skirt", SKIRTS),
    _n("tulip skirt", SKIRTS),
    _n("prairie skirt", SKIRTS, {"hem": ("midi", "floor")}),
    _n("peasant skirt", SKIRTS, {"flare": ("flared",)}),
    _n("sarong", SKIRTS, {"flare": ("straight",)}, "a wrapped length of cloth worn as a skirt"),
    _n("tutu", SKIRTS, {"hem": ("mini",), "flare": ("flared",)}, "a short stiff flared skirt"),
    _n("dirndl skirt", SKIRTS, {"flare": ("flared",)}),
    _n("yoke skirt", ("skirt_waistband",), note="a skirt hung from a fitted band at the hips"),
    _n("full skirt", SKIRTS, {"flare": ("flared",)}),
    _n("straight skirt", SKIRTS, {"flare": ("straight",)}),
    # trousers
    _n("trousers", PANTS, TROUSERS, dialect="UK", plural=True),
    _n("pants", PANTS, TROUSERS, "trousers (in the UK, underwear)", "US", plural=True),
    _n("slacks", PANTS, TROUSERS, plural=True),
    _n("chinos", PANTS, TROUSERS, "cotton twill trousers", plural=True),
    _n("khakis", PANTS, TROUSERS, dialect="US", plural=True),
    _n("jeans", PANTS, TROUSERS, "denim trousers", plural=True),
    _n("skinny jeans", PANTS, {**TROUSERS, "fit": ("tight",)}, plural=True),
    _n("joggers", PANTS, {**TROUSERS, "fit": ("regular", "loose", "oversized")}, plural=True),
    _n("sweatpants", PANTS, {**TROUSERS, "fit": ("regular", "loose", "oversized")}, dialect="US", plural=True),
    _n("tracksuit bottoms", PANTS, TROUSERS, dialect="UK", plural=True),
    _n("track pants", PANTS, TROUSERS, plural=True),
    _n("leggings", PANTS, {**TROUSERS, "fit": TIGHT}, plural=True),
    _n("jeggings", PANTS, {**TROUSERS, "fit": ("tight",)}, plural=True),
    _n("yoga pants", PANTS, {**TROUSERS, "fit": TIGHT}, plural=True),
    _n("cargo pants", PANTS, TROUSERS, plural=True),
    _n("cargo trousers", PANTS, TROUSERS, plural=True),
    _n("palazzo pants", PANTS, {**TROUSERS, "fit": LOOSE, "hem": ("full",)}, "very wide-legged trousers",
       plural=True),
    _n("wide-leg trousers", PANTS, {**TROUSERS, "fit": LOOSE}, plural=True),
    _n("culottes", PANTS, {"hem": ("cropped",), "fit": LOOSE}, "wide calf-length trousers", plural=True),
    _n("capri pants", PANTS, {"hem": ("cropped",)}, "calf-length trousers", plural=True),
    _n("capris", PANTS, {"hem": ("cropped",)}, plural=True),
    _n("cigarette trousers", PANTS, {**TROUSERS, "fit": TIGHT}, plural=True),
    _n("drainpipes", PANTS, {**TROUSERS, "fit": ("tight",)}, dialect="UK", plural=True),
    _n("flares", PANTS, {**TROUSERS, "fit": LOOSE}, "trousers flared from the knee: our legs are straight, the "
                                                    "nearest is wide-legged", plural=True),
    _n("bell-bottoms", PANTS, {**TROUSERS, "fit": LOOSE}, "as flares", plural=True),
    _n("harem pants", PANTS, {**TROUSERS, "fit": ("oversized",)}, plural=True),
    _n("corduroys", PANTS, TROUSERS, plural=True),
    _n("dress pants", PANTS, TROUSERS, dialect="US", plural=True),
    _n("suit trousers", PANTS, TROUSERS, dialect="UK", plural=True),
    _n("pajama pants", PANTS, {**TROUSERS, "fit": LOOSE}, dialect="US", plural=True),
    _n("pyjama bottoms", PANTS, {**TROUSERS, "fit": LOOSE}, dialect="UK", plural=True),
    _n("lounge pants", PANTS, {**TROUSERS, "fit": LOOSE}, plural=True),
    # shorts
    _n("shorts", PANTS, SHORTS, plural=True),
    _n("bermuda shorts", PANTS, {"hem": ("knee",)}, "knee-length shorts", plural=True),
    _n("bermudas", PANTS, {"hem": ("knee",)}, plural=True),
    _n("cargo shorts", PANTS, SHORTS, plural=True),
    _n("hot pants", PANTS, {"hem": ("short",)}, "very short shorts", plural=True),
    _n("short shorts", PANTS, {"hem": ("short",)}, plural=True),
    _n("board shorts", PANTS, SHORTS, plural=True),
    _n("running shorts", PANTS, {"hem": ("short",)}, plural=True),
    _n("cycling shorts", PANTS, {**SHORTS, "fit": TIGHT}, dialect="UK", plural=True),
    _n("bike shorts", PANTS, {**SHORTS, "fit": TIGHT}, dialect="US", plural=True),
    _n("jorts", PANTS, SHORTS, "denim shorts", plural=True),
    _n("cut-offs", PANTS, SHORTS, "jeans cut off above the knee", plural=True),
    _n("gym shorts", PANTS, SHORTS, plural=True),
    _n("chino shorts", PANTS, SHORTS, plural=True),
    # one-piece garments with legs
    _n("jumpsuit", JUMPSUITS),
    _n("boiler suit", ("jumpsuit",), {"hem": ("cropped", "full")}, "a one-piece work suit", "UK"),
    _n("coveralls", ("jumpsuit",), {"hem": ("cropped", "full")}, "a one-piece work suit", "US", plural=True),
    _n("coverall", ("jumpsuit",), {"hem": ("cropped", "full")}, "a one-piece work suit", "US"),
    _n("overalls", BIBS, note="US: trousers with a bib and straps (UK dungarees); in the UK a boiler suit",
       plural=True),
    _n("dungarees", BIBS, note="trousers with a bib and straps", dialect="UK", plural=True),
    _n("bib overalls", BIBS, dialect="US", plural=True),
    _n("shortalls", BIBS, {"hem": ("short", "knee")}, "dungarees with short legs", "US", plural=True),
    _n("onesie", ("jumpsuit",), {"sleeve": ("long",), "hem": ("full", "cropped")}, "a loose one-piece lounge suit"),
    _n("romper", JUMPSUITS, {"hem": ("short", "knee")}, "a one-piece with short legs", "US"),
    _n("playsuit", JUMPSUITS, {"hem": ("short", "knee")}, "a one-piece with short legs", "UK"),
    _n("catsuit", ("jumpsuit",), {"fit": TIGHT, "hem": ("full",)}),
    _n("unitard", ("jumpsuit_sleeveless",), {"fit": TIGHT, "hem": ("full", "cropped")}),
    _n("flight suit", ("jumpsuit",), {"hem": ("full", "cropped")}),
    _n("snowsuit", ("jumpsuit",), {"fit": LOOSE, "sleeve": ("long",), "hem": ("full",)}),
    _n("ski suit", ("jumpsuit",), {"fit": LOOSE, "sleeve": ("long",), "hem": ("full",)}),
    _n("wetsuit", ("jumpsuit",), {"fit": ("tight",), "sleeve": ("long",)}, "closed at the wrists and ankles in "
                                                                            "life; ours is open"),
    _n("all-in-one", JUMPSUITS, dialect="UK"),
]

_MODIFIERS = [
    # lengths
    _m("mini", {"hem": ("mini",)}), _m("short", {"hem": ("mini", "short")}, "of a skirt, a dress or legs"),
    _m("above-the-knee", {"hem": ("mini", "short")}),
    _m("knee-length", {"hem": ("knee",)}), _m("midi", {"hem": ("midi",)}),
    _m("mid-calf", {"hem": ("midi", "cropped")}), _m("calf-length", {"hem": ("midi", "cropped")}),
    _m("tea-length", {"hem": ("midi",)}), _m("maxi", {"hem": ("floor",)}), _m("floor-length", {"hem": ("floor",)}),
    _m("ankle-length", {"hem": ("floor", "full")}), _m("full-length", {"hem": ("floor", "full")}),
    _m("long", {"hem": ("midi", "floor", "full", "long")}, "of a skirt, a dress, legs or a coat"),
    _m("cropped", {"hem": ("cropped",)}, "a top above the waist, trousers above the ankle"),
    _m("capri", {"hem": ("cropped",)}), _m("three-quarter-length", {"hem": ("cropped",)}),
    _m("longline", {"hem": ("long",)}), _m("hip-length", {"hem": ("hip",)}), _m("thigh-length", {"hem": ("long",)}),
    _m("waist-length", {"hem": ("cropped",)}),
    # sleeves
    _m("sleeveless", {"sleeve": ("none",)}), _m("armless", {"sleeve": ("none",)}),
    _m("strappy", {"sleeve": ("none",)}), _m("spaghetti-strap", {"sleeve": ("none",)}),
    _m("strapless", {"sleeve": ("none",)}, "no straps: the nearest is sleeveless"),
    _m("halter-neck", {"sleeve": ("none",)}),
    _m("short-sleeved", {"sleeve": ("short",)}), _m("short-sleeve", {"sleeve": ("short",)}),
    _m("cap-sleeved", {"sleeve": ("short",)}), _m("half-sleeved", {"sleeve": ("short",)}),
    _m("elbow-sleeved", {"sleeve": ("short",)}),
    _m("long-sleeved", {"sleeve": ("long",)}), _m("long-sleeve", {"sleeve": ("long",)}),
    _m("full-sleeved", {"sleeve": ("long",)}), _m("three-quarter-sleeved", {"sleeve": ("long",)}),
    _m("sleeved", {"sleeve": ("short", "long")}),
    # hood and front
    _m("hooded", {"hood": (True,)}), _m("hoodless", {"hood": (False,), "kind": ("top",)}),
    _m("with a hood", {"hood": (True,)}), _m("without a hood", {"hood": (False,), "kind": ("top",)}),
    _m("with long sleeves", {"sleeve": ("long",)}), _m("with short sleeves", {"sleeve": ("short",)}),
    _m("without sleeves", {"sleeve": ("none",)}), _m("with no sleeves", {"sleeve": ("none",)}),
    _m("open-front", {"open": (True,)}), _m("zip-up", {"open": (True,)}), _m("zip-front", {"open": (True,)}),
    _m("button-up", {"open": (True,)}, "buttons are beyond our shapes: an open front"),
    # fit
    _m("tight", {"fit": ("tight",)}), _m("skinny", {"fit": ("tight",)}), _m("slim-fit", {"fit": TIGHT}),
    _m("fitted", {"fit": TIGHT}), _m("form-fitting", {"fit": TIGHT}), _m("figure-hugging", {"fit": ("tight",)}),
    _m("bodycon", {"fit": ("tight",)}), _m("regular-fit", {"fit": ("regular",)}),
    _m("relaxed", {"fit": ("regular", "loose")}), _m("loose", {"fit": LOOSE}), _m("loose-fitting", {"fit": LOOSE}),
    _m("baggy", {"fit": LOOSE}), _m("oversized", {"fit": ("oversized",)}), _m("boxy", {"fit": LOOSE}),
    _m("slouchy", {"fit": LOOSE}), _m("roomy", {"fit": LOOSE}),
    _m("wide-leg", {"fit": LOOSE, "kind": ("trousers", "shorts", "jumpsuit")}),
    _m("straight-leg", {"fit": ("tight", "fitted", "regular"), "kind": ("trousers", "shorts", "jumpsuit")}),
    # skirt shape
    _m("straight", {"flare": ("straight",)}), _m("a-line", {"flare": ("a-line",)}),
    _m("flared", {"flare": ("flared",)}), _m("swing", {"flare": ("flared",)}),
    _m("flowing", {"flare": ("a-line", "flared")}), _m("pencil", {"flare": ("straight",)}),
    _m("pleated", {"pleats": (True,)}), _m("accordion-pleated", {"pleats": (True,)}),
    _m("box-pleated", {"pleats": (True,)}), _m("unpleated", {"pleats": (False,)}),
    # waist
    _m("belted", {"waistband": (True,)}), _m("banded", {"waistband": (True,)}),
    _m("high-waisted", {"rise": ("high",)}), _m("high-rise", {"rise": ("high",)}),
    _m("mid-rise", {"rise": ("mid",)}), _m("low-rise", {"rise": ("low",)}), _m("hipster", {"rise": ("low",)}),
    # necklines
    _m("crew-neck", {"neckline": ("crew",)}), _m("round-neck", {"neckline": ("crew",)}),
    _m("v-neck", {"neckline": ("v",)}), _m("scoop-neck", {"neckline": ("scoop",)}),
    _m("boat-neck", {"neckline": ("boat",)}), _m("bateau", {"neckline": ("boat",)}),
    _m("square-neck", {"neckline": ("square",)}),
]

WORDS: tuple[Word, ...] = tuple(_NOUNS + _MODIFIERS)

#: Words every category needs in its captions: always trained on, never held out.
CORE = frozenset({
    "top", "t-shirt", "tee", "tank top", "sleeveless top", "hoodie", "hooded top", "jacket", "coat",
    "sleeveless jacket", "hooded jacket", "hooded vest", "dress", "skirt", "trousers", "pants", "shorts", "jumpsuit",
    "sleeveless", "short-sleeved", "long-sleeved", "hooded", "mini", "knee-length", "midi", "maxi", "full-length",
    "cropped", "loose", "fitted", "tight", "straight", "a-line", "flared", "pleated", "belted", "v-neck",
})

#: The base nouns of each category: the first noun of every caption (`garments.captions`), and its fall-backs.
BASE_NOUNS = {
    "tee": ["t-shirt", "tee", "top"],
    "tee_sleeveless": ["sleeveless top", "tank top", "sleeveless tee"],
    "tee_hood": ["hooded top", "hoodie", "hooded t-shirt"],
    "jacket": ["jacket", "open jacket", "coat"],
    "jacket_sleeveless": ["sleeveless jacket", "sleeveless open jacket", "open vest"],
    "jacket_hood": ["hooded jacket", "hoodie", "jacket"],
    "jacket_hood_sleeveless": ["sleeveless hooded jacket", "hooded vest", "sleeveless jacket"],
    "dress": ["dress", "sleeved dress", "dress with sleeves"],
    "dress_sleeveless": ["sleeveless dress", "dress", "dress without sleeves"],
    "wb_dress_sleeveless": ["sleeveless dress", "belted sleeveless dress", "dress"],
    "skirt_2_panels": ["skirt", "two-panel skirt", "panelled skirt"],
    "skirt_4_panels": ["skirt", "four-panel skirt", "panelled skirt"],
    "skirt_8_panels": ["skirt", "eight-panel skirt", "panelled skirt"],
    "skirt_waistband": ["skirt", "waistband skirt", "skirt with a waistband"],
    "pants_straight_sides": ["pants", "trousers", "straight-leg pants"],
    "wb_pants_straight": ["pants", "trousers", "straight pants"],
    "jumpsuit": ["jumpsuit", "one-piece jumpsuit", "sleeved jumpsuit"],
    "jumpsuit_sleeveless": ["sleeveless jumpsuit", "jumpsuit", "jumpsuit without sleeves"],
    "wb_jumpsuit_sleeveless": ["sleeveless jumpsuit", "belted sleeveless jumpsuit", "jumpsuit"],
}

#: Words and phrases the captions write from the design parameters themselves (`garments.captions.describe`):
#: a lexicon word inside one of them is always a training word.
CAPTION_VOCABULARY = (
    "mini", "short", "knee-length", "midi", "maxi", "ankle-length", "full-length", "cropped", "capri", "longline",
    "hip-length", "waist-length", "long", "tight", "fitted", "regular-fit", "loose", "oversized", "tight fit",
    "regular fit", "loose fit", "oversized fit", "straight", "slightly flared", "a-line", "flared", "very flared",
    "short-sleeved", "elbow-sleeved", "three-quarter-sleeved", "long-sleeved", "sleeveless", "short sleeves",
    "elbow-length sleeves", "three-quarter sleeves", "long sleeves", "flared short sleeves", "deep armholes",
    "a crew neck", "a round neck", "a v-neck", "a deep v-neck", "a scoop neck", "a deep scoop neck",
    "a wide boat neck", "a square neckline", "a deep square neckline", "a roomy hood", "a close-fitting hood",
    "a wide front opening", "an open front", "panels", "pleated", "pleats", "deep pleats", "low-rise",
    "high-waisted", "wide-leg", "straight-leg", "a waistband", "a wide waistband", "deep folds", "smooth", "hooded",
    *(n for nouns in BASE_NOUNS.values() for n in nouns),
)

#: What our categories cannot make: word -> (the nearest garment, why).
UNSUPPORTED = {
    "bikini": ("a crop top", "a two-piece swimsuit is closed at the crotch and has cups"),
    "swimsuit": ("a sleeveless top", "a one-piece swimsuit is closed at the crotch"),
    "swimming costume": ("a sleeveless top", "a one-piece swimsuit is closed at the crotch"),
    "leotard": ("a sleeveless jumpsuit", "a leotard is closed at the crotch"),
    "bodysuit": ("a sleeveless top", "a bodysuit is closed at the crotch"),
    "bra": ("a crop top", "a bra has cups and straps only"),
    "underwear": ("a pair of shorts", "underwear is beyond our garments"),
    "knickers": ("a pair of shorts", "underwear is beyond our garments"),
    "briefs": ("a pair of shorts", "underwear is beyond our garments"),
    "boxers": ("a pair of shorts", "underwear is beyond our garments"),
    "tights": ("a pair of leggings", "tights cover the feet"),
    "stockings": ("a pair of leggings", "stockings cover the feet"),
    "socks": ("a pair of leggings", "socks are footwear"),
    "shoes": ("a pair of trousers", "footwear is beyond our garments"),
    "boots": ("a pair of trousers", "footwear is beyond our garments"),
    "sneakers": ("a pair of trousers", "footwear is beyond our garments"),
    "trainers": ("a pair of trousers", "footwear is beyond our garments"),
    "sandals": ("a pair of trousers", "footwear is beyond our garments"),
    "hat": ("a hooded top", "headwear is beyond our garments"),
    "cap": ("a hooded top", "headwear is beyond our garments"),
    "beanie": ("a hooded top", "headwear is beyond our garments"),
    "scarf": ("a hooded top", "a scarf is a strip of cloth, not a garment on the body's frame"),
    "shawl": ("a sleeveless jacket", "a shawl is a loose sheet of cloth"),
    "cape": ("a sleeveless jacket", "a cape hangs from the shoulders without armholes"),
    "cloak": ("a sleeveless jacket", "a cloak hangs from the shoulders without armholes"),
    "poncho": ("a loose sleeveless top", "a poncho has no armholes"),
    "gloves": ("a long-sleeved top", "handwear is beyond our garments"),
    "mittens": ("a long-sleeved top", "handwear is beyond our garments"),
    "tie": ("a t-shirt", "accessories are beyond our garments"),
    "belt": ("a belted dress", "accessories are beyond our garments"),
    "bag": ("a t-shirt", "accessories are beyond our garments"),
    "apron": ("a sleeveless dress", "an apron is open at the back"),
    "sari": ("a floor-length dress", "a sari is draped from one length of cloth"),
    "saree": ("a floor-length dress", "a saree is draped from one length of cloth"),
    "corset": ("a fitted sleeveless top", "a corset is boned and laced"),
    "tracksuit": ("a jumpsuit with long sleeves", "a tracksuit is two garments, a top and trousers"),
    "pyjamas": ("a loose jumpsuit with long sleeves", "pyjamas are two garments"),
    "pajamas": ("a loose jumpsuit with long sleeves", "pajamas are two garments"),
    "suit": ("a jacket", "a suit is two or three garments"),
}


def normalize(text: str) -> str:
    """Lower case, hyphens as spaces, single spaces: how held-out words are looked for in captions."""
    return " ".join(re.findall(r"[a-z0-9']+", text.lower().replace("-", " ")))


def contains(text: str, phrase: str) -> bool:
    """Whether ``phrase`` occurs in ``text`` as whole words (`normalize`d)."""
    return f" {normalize(phrase)} " in f" {normalize(text)} "


@cache
def splits() -> dict:
    """text -> "train", "dev" or "heldout" for every word.  A stable hash (CRC32) puts 20 % of the words in
    "heldout" and 10 % in "dev"; then any such word that occurs inside a training word or a phrase the captions
    write anyway (`CAPTION_VOCABULARY`; "tank" inside "tank top") goes back to "train", so that no caption can
    contain a held-out word.  `CORE` words are always trained on."""
    out = {}
    for w in WORDS:
        r = zlib.crc32(f"wordrobe-lexicon:{w.text}".encode()) % 100
        out[w.text] = "train" if w.text in CORE else "heldout" if r < 20 else "dev" if r < 30 else "train"
    changed = True
    while changed:
        changed = False
        fixed = [t for t, sp in out.items() if sp == "train"] + list(CAPTION_VOCABULARY)
        for t, sp in out.items():
            if sp != "train" and any(contains(f, t) for f in fixed):
                out[t] = "train"
                changed = True
    return out


def leaks(caption: str) -> list[str]:
    """The held-out and dev words in a caption (empty for every caption `garments.captions` writes)."""
    text = f" {normalize(caption)} "
    return [t for t, sp in splits().items() if sp != "train" and f" {normalize(t)} " in text]


# ----------------------------------------------------------------------------------------------------- lookup
def words(part: str | None = None, split: str | None = None) -> list[Word]:
    """The lexicon's words, optionally of one ``part`` ("noun" / "modifier") and one ``split``."""
    return [w for w in WORDS if (part is None or w.part == part) and (split is None or w.split == split)]


def word(text: str) -> Word:
    """The entry for ``text``; KeyError naming near entries otherwise."""
    for w in WORDS:
        if w.text == text:
            return w
    raise KeyError(f"{text!r} is not in the garment lexicon")


def plural_nouns() -> frozenset:
    """Nouns that take "a pair of"."""
    return frozenset(w.text for w in WORDS if w.plural)


def describing(category: str, params: dict, part: str, split: str | None = "train") -> list[Word]:
    """The words of one ``part`` (and ``split``; None = all) that describe this garment."""
    attrs = attributes(category, params)
    return [w for w in words(part, split) if w.fits(category, attrs)]


def _tokens(text: str) -> str:
    return " " + " ".join(re.findall(r"[a-z0-9]+(?:[-'][a-z0-9]+)*", text.lower())) + " "


def find_words(prompt: str, table=None) -> list[str]:
    """The lexicon texts (or keys of ``table``) that occur in ``prompt`` as whole words, longest first, without
    overlaps ("a pencil skirt" finds "pencil skirt", not "skirt" too)."""
    keys = sorted(table if table is not None else (w.text for w in WORDS), key=len, reverse=True)
    text = _tokens(prompt)
    found = []
    for k in keys:
        pat = f" {k} "
        if pat in text:
            found.append(k)
            text = text.replace(pat, " | ")
    return found


def unsupported_words(prompt: str) -> list[str]:
    """Warnings for words our categories cannot make, each naming the nearest garment; empty when none."""
    out = []
    for k in find_words(prompt, UNSUPPORTED):
        nearest, why = UNSUPPORTED[k]
        out.append(f"{k!r} is not a garment this model can make ({why}); the nearest is {nearest}")
    return out


def conflicting_words(texts) -> list[str]:
    """The first two of ``texts`` (lexicon entries) that ask for different values of one attribute ("sleeveless"
    and "long-sleeved", "floor-length" and "mini skirt"); empty when none do.  Words that only name categories
    ("a hooded top") are not contradictions: the prior finds the nearest garment."""
    texts = list(dict.fromkeys(texts))
    for i, a in enumerate(texts):
        for b in texts[i + 1:]:
            na, nb = word(a).needs, word(b).needs
            if any(set(na[k]).isdisjoint(nb[k]) for k in set(na) & set(nb)):
                return [a, b]
    return []


def expected(texts: list[str]) -> dict:
    """What a prompt made of lexicon words asks for: attribute -> the values that garments fitting every word at once
    take (`draws` of every category the nouns name), for ``kind``, ``sleeve``, ``hem`` and ``hood``; an attribute
    whose every value is allowed is left out, and so is ``hem`` when the garments' hems are of different kinds.
    ``{}`` when the words cannot be met together ("a sleeveless t-shirt with long sleeves")."""
    flat = _flat_draws()
    mask = np.logical_and.reduce([_fit_mask(t) for t in texts]) if texts else np.ones(len(flat), bool)
    fitting = [flat[i] for i in np.nonzero(mask)[0]]
    if not fitting:
        return {}
    out: dict = {}
    for attr, universe in (("kind", KINDS), ("sleeve", SLEEVES), ("hood", (True, False))):
        vals = {a[attr] for _, a in fitting if attr in a}
        if vals and vals != set(universe) and all(attr in a for _, a in fitting):
            out[attr] = vals
    groups = {attributes_kind_group(c) for c, _ in fitting}
    if len(groups) == 1:
        vals = {a["hem"] for _, a in fitting}
        if vals != set(HEMS_OF[next(iter(groups))]):
            out["hem"] = vals
    return out


@cache
def _flat_draws() -> tuple:
    return tuple((c, a) for c in CATEGORIES for a in draws(c))


@cache
def _fit_mask(text: str) -> np.ndarray:
    w = word(text)
    return np.array([w.fits(c, a) for c, a in _flat_draws()], bool)


#: The hem classes of each kind group.
HEMS_OF = {"skirt": SKIRT_HEMS, "legs": LEG_HEMS, "top": TOP_HEMS}


def attributes_kind_group(category: str) -> str:
    """"skirt" (skirts, dresses), "legs" (trousers, shorts, jumpsuits) or "top": which hem classes apply."""
    kind = FEATURES[category].kind
    return "skirt" if kind in ("dress", "skirt") else "top" if kind == "top" else "legs"

