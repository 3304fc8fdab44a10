"""Prompt parsing for the procedural texture generator (notebook 04).

A small, explicit grammar turns a garment description ("navy blue shirt with thin white pinstripes",
"blue plaid with yellow lines", "dark denim cargo shorts") into a `TextureSpec`: colours (with RGB),
a pattern, scale / line-weight multipliers, an orientation and a material.

* Colours come from matplotlib's XKCD table (949 crowd-sourced names, looked up first) and the CSS4 table
  (148 names, written without spaces, so "light sea green" also finds ``lightseagreen``).  Phrases are
  matched longest first, so "navy blue" beats "navy" + "blue".  The modifiers light / dark / pale / deep
  (and bright, pastel, muted) adjust the RGB of the colour that follows when the table has no entry for
  the whole phrase.
* The first colour is the ground; colours after "on"/"over" are the ground instead
  ("red polka dots on a pale pink dress" -> pink ground, red dots).
* A colour followed by "lines", "line", "accents", "trim" or "threads" is an accent colour
  ("blue plaid with yellow lines" -> ground blue, lines yellow); with no pattern word, coloured "lines"
  make stripes.
* Garment words ("shirt", "dress", "cargo shorts", "sleeveless" ...) are recognised and reported in
  ``understood["garment_words"]`` but neither used nor flagged; grammatical filler ("a", "with", "and")
  is skipped silently; every other word goes to ``ignored``.
* Empty or unintelligible prompt (no colour, pattern or material understood): the documented fallback is
  a plain neutral grey cotton, ``understood["fallback"] = True`` and a `UserWarning`.  It never raises.
"""
from __future__ import annotations

import re
import warnings
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from matplotlib import colors as mcolors

#: Pattern vocabulary: canonical pattern name -> words/phrases that select it.
PATTERN_WORDS: dict[str, tuple[str, ...]] = {
    "solid": ("solid", "plain", "monochrome", "block colour", "block color", "unpatterned"),
    "stripes": ("stripes", "striped", "stripe", "stripy", "stripey", "breton", "banded", "bands"),
    "pinstripe": ("pinstripe", "pinstripes", "pinstriped", "pin stripe", "pin stripes", "pin striped"),
    "plaid": ("plaid", "tartan", "plaids", "flannel", "buffalo check", "madras"),
    "checkered": ("checkered", "checked", "chequered", "checkerboard", "checks", "check", "checker"),
    "gingham": ("gingham", "vichy"),
    "dots": ("polka dots", "polka dot", "polka dotted", "polka", "dots", "dotted", "dot", "spots",
             "spotted", "spotty"),
    "floral": ("floral", "flowers", "flower", "flowery", "flowered", "botanical", "blossom", "blossoms"),
    "camouflage": ("camouflage", "camo", "military print"),
    "leopard": ("leopard", "leopard print", "cheetah", "animal print", "jaguar"),
    "denim": ("denim", "chambray"),
    "knit": ("knit", "knitted", "knitwear", "cable knit", "ribbed", "jersey knit", "crochet"),
    "houndstooth": ("houndstooth", "hounds tooth", "dogstooth", "dog tooth", "pied de poule"),
}

#: Material vocabulary: canonical material -> words.
MATERIAL_WORDS: dict[str, tuple[str, ...]] = {
    "silk": ("silk", "silky", "satin", "satiny", "chiffon", "charmeuse", "polyester", "nylon", "glossy",
             "shiny"),
    "cotton": ("cotton", "cottony", "poplin", "jersey", "canvas", "twill", "matte"),
    "wool": ("wool", "woolen", "woollen", "wooly", "woolly", "cashmere", "merino", "tweed", "fleece",
             "flannel wool", "fuzzy"),
    "leather": ("leather", "leathery", "suede", "faux leather", "vegan leather", "pleather"),
    "denim": ("denim", "chambray"),
    "linen": ("linen", "linens", "hemp"),
}

#: Words that also name a pattern imply a material (and vice versa) when the prompt names none.
PATTERN_MATERIAL = {"denim": "denim", "knit": "wool"}
MATERIAL_PATTERN = {"denim": "denim"}

#: Default colours (table names) of patterns and materials when the prompt gives none.
DEFAULT_COLOURS: dict[str, tuple[str, ...]] = {
    "denim": ("denim blue",),
    "leather": ("leather",),
    "linen": ("linen",),
    "silk": ("ivory",),
    "wool": ("grey",),
    "camouflage": ("drab green", "khaki", "dark brown", "dark olive"),
    "leopard": ("sandy brown", "dark brown", "black"),
    "floral": ("cream", "rose", "leaf green", "golden yellow"),
    "plaid": ("red", "dark green", "navy", "yellow"),
    "houndstooth": ("black", "white"),
    "gingham": ("red", "white"),
    "checkered": ("black", "white"),
    "pinstripe": ("navy", "white"),
}
#: The fallback colour of an empty or unintelligible prompt (neutral grey cotton, solid).
FALLBACK_COLOUR = "grey"

#: Scale words: pattern period multiplier and line-weight multiplier.
SCALE_WORDS: dict[str, tuple[float, float]] = {
    "tiny": (0.4, 1.0), "micro": (0.3, 1.0), "small": (0.6, 1.0), "fine": (0.6, 0.8),
    "narrow": (0.7, 0.7), "medium": (1.0, 1.0), "large": (1.7, 1.0), "big": (1.7, 1.0),
    "huge": (2.5, 1.0), "giant": (2.5, 1.0), "oversized": (2.2, 1.0), "wide": (1.6, 1.4),
    "broad": (1.6, 1.4), "thin": (1.0, 0.45), "skinny": (1.0, 0.45), "bold": (1.4, 1.5),
    "thick": (1.2, 1.6), "chunky": (1.6, 1.5),
}
ORIENTATION_WORDS: dict[str, str] = {
    "vertical": "vertical", "vertically": "vertical", "upright": "vertical",
    "horizontal": "horizontal", "horizontally": "horizontal", "crosswise": "horizontal",
    "diagonal": "diagonal", "diagonally": "diagonal", "slanted": "diagonal", "bias": "diagonal",
    "oblique": "diagonal", "angled": "diagonal",
}
#: Colour modifiers applied to the next colour when the table has no entry for the whole phrase.
MODIFIERS = ("light", "dark", "pale", "deep", "bright", "pastel", "muted")
#: Words after a colour that make it an accent ("with yellow lines").
ACCENT_WORDS = ("lines", "line", "accents", "accent", "trim", "threads", "thread", "details", "piping")

#: Garment nouns and garment descriptors: recognised, reported, not used, never flagged.
GARMENT_WORDS = frozenset("""
shirt shirts tshirt t tee tees top tops blouse tunic polo tank camisole cami crop cropped dress dresses gown
frock sundress skirt skirts miniskirt mini midi maxi pants trousers trouser jeans slacks chinos leggings
shorts cargo joggers sweatpants jacket jackets coat overcoat blazer parka anorak windbreaker bomber hoodie
hoody hooded hood sweatshirt sweater jumper pullover cardigan vest waistcoat jumpsuit romper playsuit overall
overalls dungarees onesie uniform suit sleeveless sleeve sleeves sleeved short long full length waistband
waistbanded waist collar collared neckline neck vneck crew pocket pockets button buttons buttoned zip zipper
zipped belt belted pleated pleats panel panels panelled paneled straight fitted loose baggy slim tight
flared aline line wrap garment garments clothing clothes outfit apparel piece wear
""".split())
#: Grammatical filler: skipped silently.
STOPWORDS = frozenset("""
a an the and with of in on or by to for from as at is are be its it this that these those made some all
over allover all-over having has featuring style styled pattern patterned patterns print printed prints
fabric fabrics material colour color colours colors coloured colored tone toned tones shade shades very
plus also both into one two three each their my your
""".split())

_TOKEN_RE = re.compile(r"[a-z0-9]+(?:'[a-z]+)?")


@dataclass
class TextureSpec:
    """What a prompt asks for, as the procedural generator uses it (see `parse_prompt`)."""

    prompt: str
    colours: list[tuple[str, tuple[float, float, float]]]   # (name, rgb in [0, 1]) ground first
    accent_colours: list[tuple[str, tuple[float, float, float]]]  # colours followed by "lines"/"trim"
    pattern: str
    material: str
    scale: float = 1.0
    line_weight: float = 1.0
    orientation: str | None = None
    garment_words: list[str] = field(default_factory=list)
    ignored: list[str] = field(default_factory=list)
    defaults_used: list[str] = field(default_factory=list)   # what came from defaults, not the prompt
    fallback: bool = False

    def understood(self) -> dict:
        """The JSON-able summary reported in `GenerationResult.understood`."""

        def cl(items):
            return [{"name": n, "rgb": [int(round(255 * c)) for c in rgb]} for n, rgb in items]

        return {
            "colours": cl(self.colours),
            "accent_colours": cl(self.accent_colours),
            "pattern": self.pattern,
            "scale": float(self.scale),
            "line_weight": float(self.line_weight),
            "orientation": self.orientation,
            "material": self.material,
            "garment_words": list(self.garment_words),
            "defaults_used": list(self.defaults_used),
            "fallback": bool(self.fallback),
        }


@lru_cache(maxsize=1)
def colour_table() -> dict[str, tuple[float, float, float]]:
    """Colour name -> RGB in [0, 1]: XKCD names (with spaces) first, then CSS4 names (no spaces)."""
    table: dict[str, tuple[float, float, float]] = {}
    for name, hexcode in mcolors.XKCD_COLORS.items():
        key = " ".join(_TOKEN_RE.findall(name[len("xkcd:"):].replace("/", " ")))
        table.setdefault(key, tuple(float(c) for c in mcolors.to_rgb(hexcode)))
    for name, hexcode in mcolors.CSS4_COLORS.items():
        table.setdefault(name, tuple(float(c) for c in mcolors.to_rgb(hexcode)))
    # British spellings.
    for key in list(table):
        if "gray" in key:
            table.setdefault(key.replace("gray", "grey"), table[key])
    return table


def lookup_colour(phrase: str) -> tuple[float, float, float] | None:
    """RGB of a colour phrase ("navy blue", "light sea green", "lightseagreen"), or None."""
    table = colour_table()
    words = _TOKEN_RE.findall(phrase.lower())
    key = " ".join(words)
    if key in table:
        return table[key]
    joined = "".join(words)
    return table.get(joined)


def modify_colour(rgb, modifier: str) -> tuple[float, float, float]:
    """Apply light/dark/pale/deep/bright/pastel/muted to an RGB colour in [0, 1]."""
    c = np.asarray(rgb, dtype=float)
    grey = float(c.mean())
    if modifier == "light":
        c = c + 0.45 * (1.0 - c)
    elif modifier == "pale":
        c = 0.35 * c + 0.65 * np.array([0.95, 0.95, 0.93]) + 0.15 * (c - grey)
    elif modifier == "pastel":
        c = 0.5 * c + 0.5 * np.ones(3)
    elif modifier == "dark":
        c = 0.5 * c
    elif modifier == "deep":
        c = 0.72 * (grey + 1.3 * (c - grey))
    elif modifier == "bright":
        c = grey + 1.3 * (c - grey)
        c = c / max(float(c.max()), 1e-6) if c.max() > 0 else c
    elif modifier == "muted":
        c = grey + 0.5 * (c - grey)
    else:
        raise ValueError(f"unknown colour modifier {modifier!r}; use one of {MODIFIERS}")
    return tuple(float(v) for v in np.clip(c, 0.0, 1.0))


def _phrase_table() -> dict[tuple[str, ...], tuple[str, str]]:
    """Non-colour phrases -> (kind, value); kinds: pattern, material, both (pattern+material)."""
    table: dict[tuple[str, ...], tuple[str, str]] = {}
    for pat, words in PATTERN_WORDS.items():
        for w in words:
            table[tuple(w.split())] = ("pattern", pat)
    for mat, words in MATERIAL_WORDS.items():
        for w in words:
            key = tuple(w.split())
            if key in table and table[key][0] == "pattern":
                table[key] = ("both", mat)      # "denim": pattern denim + material denim
            else:
                table[key] = ("material", mat)
    return table


_MAX_PHRASE = 4


def tokenize(prompt: str) -> list[str]:
    """Lower-case word tokens; hyphens, slashes and punctuation split words ("polka-dot" -> polka dot)."""
    text = prompt.lower().replace("t-shirt", "tshirt").replace("v-neck", "vneck").replace("a-line", "aline")
    return _TOKEN_RE.findall(re.sub(r"[-/_,.;:!?()\[\]\"+&]", " ", text))


def parse_prompt(prompt: str, *, warn: bool = True) -> TextureSpec:
    """Parse a garment texture prompt into a `TextureSpec` (introduced in notebook 04).

    Greedy longest-match over the tokens: non-colour phrases (patterns, materials) first at each position,
    then colour phrases (XKCD, then CSS4), then single words (modifiers, scale, orientation, garment
    words, filler).  Unknown words are collected in ``ignored``.  Colours followed by an accent word
    ("yellow lines") become accent colours.  Missing colours come from the pattern's or material's default
    palette ("denim" -> denim blue).  An empty or unintelligible prompt falls back to solid neutral grey
    cotton with ``fallback=True`` (and a `UserWarning` when ``warn``); it never raises for any string.
    """
    if not isinstance(prompt, str):
        raise ValueError(f"prompt must be a string, got {type(prompt).__name__}")
    tokens = tokenize(prompt)
    phrases = _phrase_table()
    colours: list[tuple[str, tuple[float, float, float]]] = []
    accents: list[tuple[str, tuple[float, float, float]]] = []
    patterns: list[str] = []
    materials: list[str] = []
    scale, weight = 1.0, 1.0
    orientation: str | None = None
    garment_words: list[str] = []
    ignored: list[str] = []
    pending_mod: str | None = None
    grounds: list[tuple[str, tuple[float, float, float]]] = []   # colours after "on": the ground
    after_on = False

    i = 0
    n = len(tokens)
    while i < n:
        # Longest non-colour phrase (pattern / material) and longest colour phrase at this position;
        # the longer wins, a tie goes to the pattern/material ("denim" is the fabric, "denim blue" the
        # colour; "camo" the pattern, "camo green" the colour).
        lp = 0
        for L in range(min(_MAX_PHRASE, n - i), 0, -1):
            if tuple(tokens[i:i + L]) in phrases:
                lp = L
                break
        lc, rgb = 0, None
        for L in range(min(_MAX_PHRASE, n - i), 0, -1):
            rgb = lookup_colour(" ".join(tokens[i:i + L]))
            if rgb is not None:
                lc = L
                break
        if lc == 1 and tokens[i] in MODIFIERS and i + 1 < n:
            lc = 0   # "light" / "pale" ... before another word is a modifier, not the colour "light"
        if lp and lp >= lc:
            kind, value = phrases[tuple(tokens[i:i + lp])]
            if kind in ("pattern", "both"):
                patterns.append(value if kind == "pattern" else MATERIAL_PATTERN.get(value, value))
            if kind in ("material", "both"):
                materials.append(value)
            i += lp
            continue
        if lc:
            phrase = " ".join(tokens[i:i + lc])
            if pending_mod is not None:
                rgb = modify_colour(rgb, pending_mod)
                phrase = f"{pending_mod} {phrase}"
                pending_mod = None
            if i + lc < n and tokens[i + lc] in ACCENT_WORDS:
                target = accents
            else:
                target = grounds if after_on else colours
            target.append((phrase, rgb))
            i += lc
            continue
        w = tokens[i]
        if w in MODIFIERS:
            pending_mod = w
        elif w in SCALE_WORDS:
            s, lw = SCALE_WORDS[w]
            scale *= s
            weight *= lw
        elif w in ORIENTATION_WORDS:
            orientation = ORIENTATION_WORDS[w]
        elif w in GARMENT_WORDS:
            garment_words.append(w)
        elif w in ACCENT_WORDS or w in STOPWORDS:
            after_on = after_on or w in ("on", "over")
        else:
            ignored.append(w)
        i += 1
    colours = grounds + colours   # "red dots on pink": pink is the ground
    if pending_mod is not None and (colours or accents):
        ignored.append(pending_mod)   # a trailing modifier with nothing to modify
        pending_mod = None            # (without any colour it modifies the default colour below)
    fallback = not (colours or accents or patterns or materials)
    defaults_used: list[str] = []
    if patterns:
        pattern = patterns[0]
    elif accents and any(t in ("lines", "line", "threads", "thread") for t in tokens):
        pattern = "stripes"            # "navy with white lines": lines on a plain ground are stripes
        defaults_used.append("pattern")
    else:
        pattern = "solid"
        defaults_used.append("pattern")
    material = materials[0] if materials else PATTERN_MATERIAL.get(pattern, "cotton")
    if not materials:
        defaults_used.append("material")
    if not colours and not accents:
        names = DEFAULT_COLOURS.get(pattern) or DEFAULT_COLOURS.get(material) or (FALLBACK_COLOUR,)
        if pattern in ("solid", "stripes", "dots", "knit") and material in DEFAULT_COLOURS:
            names = DEFAULT_COLOURS[material]
        for k, name in enumerate(names):
            rgb = lookup_colour(name)
            if rgb is None:  # pragma: no cover - the tables ship with matplotlib
                raise RuntimeError(f"default colour {name!r} missing from matplotlib's colour tables")
            if k == 0 and pending_mod is not None:
                rgb = modify_colour(rgb, pending_mod)
                name = f"{pending_mod} {name}"
            colours.append((name, rgb))
        defaults_used.append("colours")
    elif not colours:
        # Only accent colours ("with white lines"): ground from the pattern/material default.
        names = DEFAULT_COLOURS.get(pattern) or DEFAULT_COLOURS.get(material) or (FALLBACK_COLOUR,)
        colours.append((names[0], lookup_colour(names[0])))
        defaults_used.append("ground colour")
    if fallback and warn:
        msg = ("prompt is empty" if not tokens else
               f"no colour, pattern or material understood in {prompt!r}")
        warnings.warn(f"{msg}; using the fallback texture: solid {FALLBACK_COLOUR} cotton", UserWarning,
                      stacklevel=2)
    return TextureSpec(prompt=prompt, colours=colours, accent_colours=accents, pattern=pattern,
                       material=material, scale=float(scale), line_weight=float(weight),
                       orientation=orientation, garment_words=garment_words, ignored=ignored,
                       defaults_used=defaults_used, fallback=fallback)
