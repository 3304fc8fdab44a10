"""Garment categories and their design-parameter spaces.

The 19 categories and the seen/unseen split mirror the Korosteleva & Lee (2021) garment dataset used by
WordRobe (train on the 12 seen categories, test on the 7 unseen ones).  Each category has a small set of
design parameters - lengths, ease (looseness), flare, sleeve length, neckline shape and depth, hood size,
waistband height, panel count, pleats, fold amplitude - each with a documented range.  Ranges that are
heights are written as offsets from the landmarks of `frame.Frame`, so they follow the body.

`sample_params(category, seed)` draws one design with ``numpy.random.default_rng([seed, offset])``, where
``offset`` is a stable CRC32 of the category name (never Python's salted ``hash``), so every category has
its own reproducible stream.  Introduced in notebook 00.
"""
from __future__ import annotations

import zlib
from dataclasses import dataclass

import numpy as np

from .frame import Frame, frame

SEEN: tuple[str, ...] = (
    "dress_sleeveless", "jumpsuit_sleeveless", "skirt_8_panels", "wb_pants_straight", "skirt_2_panels",
    "jacket", "tee_sleeveless", "wb_dress_sleeveless", "jacket_hood", "pants_straight_sides", "tee",
    "skirt_4_panels",
)
UNSEEN: tuple[str, ...] = (
    "jacket_hood_sleeveless", "skirt_waistband", "tee_hood", "jacket_sleeveless", "dress", "jumpsuit",
    "wb_jumpsuit_sleeveless",
)
CATEGORIES: tuple[str, ...] = SEEN + UNSEEN

NECKLINES = ("crew", "v", "scoop", "boat", "square")


@dataclass(frozen=True)
class Features:
    """What a category is made of (which parts its garment volume has)."""

    kind: str                 # "top", "dress", "skirt", "pants" or "jumpsuit"
    sleeves: bool = False
    hood: bool = False
    front_open: bool = False
    waistband: bool = False
    panels: tuple = ()        # allowed panel counts (skirts and dress skirts)


FEATURES: dict[str, Features] = {
    "tee": Features("top", sleeves=True),
    "tee_sleeveless": Features("top"),
    "tee_hood": Features("top", sleeves=True, hood=True),
    "jacket": Features("top", sleeves=True, front_open=True),
    "jacket_sleeveless": Features("top", front_open=True),
    "jacket_hood": Features("top", sleeves=True, hood=True, front_open=True),
    "jacket_hood_sleeveless": Features("top", hood=True, front_open=True),
    "dress": Features("dress", sleeves=True, panels=(2, 4, 6)),
    "dress_sleeveless": Features("dress", panels=(2, 4, 6)),
    "wb_dress_sleeveless": Features("dress", waistband=True, panels=(2, 4, 6)),
    "skirt_2_panels": Features("skirt", panels=(2,)),
    "skirt_4_panels": Features("skirt", panels=(4,)),
    "skirt_8_panels": Features("skirt", panels=(8,)),
    "skirt_waistband": Features("skirt", waistband=True, panels=(2, 4, 6)),
    "pants_straight_sides": Features("pants"),
    "wb_pants_straight": Features("pants", waistband=True),
    "jumpsuit": Features("jumpsuit", sleeves=True),
    "jumpsuit_sleeveless": Features("jumpsuit"),
    "wb_jumpsuit_sleeveless": Features("jumpsuit", waistband=True),
}


def _spec_float(lo: float, hi: float, unit: str, doc: str) -> dict:
    return {"type": "float", "low": round(float(lo), 4), "high": round(float(hi), 4), "unit": unit, "doc": doc}


def _spec_choice(choices, doc: str) -> dict:
    return {"type": "choice", "choices": list(choices), "doc": doc}


def part_pairs(categories) -> list:
    """The pairs of categories that differ by one added part, read from their names: ``(without, with, part)``
    whenever the ``_``-separated words of ``with`` are those of ``without`` plus one (``("jacket", "jacket_hood",
    "hood")``, ``("tee", "tee_sleeveless", "sleeveless")``, ``("dress_sleeveless", "wb_dress_sleeveless", "wb")``
    among the seen categories)."""
    cats = sorted(set(str(c) for c in categories))
    words = {c: set(c.split("_")) for c in cats}
    out = []
    for a in cats:
        for b in cats:
            extra = words[b] - words[a]
            if words[a] < words[b] and len(extra) == 1:
                out.append((a, b, next(iter(extra))))
    return out


def check_category(category: str) -> Features:
    """The `Features` of ``category``; ValueError listing the valid names otherwise."""
    if category not in FEATURES:
        raise ValueError(f"unknown garment category {category!r}; choose one of: {', '.join(CATEGORIES)}")
    return FEATURES[category]


def param_space(category: str, fr: Frame | None = None) -> dict[str, dict]:
    """Documented design parameters of ``category``: name -> spec (JSON-able).

    A spec is ``{"type": "float", "low", "high", "unit", "doc"}`` (sampled uniformly) or
    ``{"type": "choice", "choices", "doc"}`` (sampled uniformly among the choices).  Heights (``*_y``) are
    metres above the floor in the canonical frame; ``sleeve_length`` is a fraction of the arm length.
    """
    ft = check_category(category)
    fr = frame() if fr is None else fr
    sp: dict[str, dict] = {}
    top = ft.kind in ("top", "dress", "jumpsuit")
    jacket = ft.front_open
    if top:
        lo, hi = {"top": (0.02, 0.07), "dress": (0.015, 0.06), "jumpsuit": (0.02, 0.06)}[ft.kind]
        if jacket:
            lo, hi = 0.035, 0.085
        if not ft.sleeves:
            hi = min(hi, 0.055)
        sp["torso_ease"] = _spec_float(lo, hi, "m", "room between the chest/waist and the garment")
        if not ft.hood:
            sp["neckline"] = _spec_choice(("crew", "v") if jacket else NECKLINES, "neckline shape")
            sp["neck_depth"] = _spec_float(0.02, 0.17, "m", "front neckline depth below the shoulder line")
            sp["neck_width"] = _spec_float(0.085, 0.12, "m", "half width of the neck opening")
        if ft.kind == "top":
            if jacket:
                sp["hem_y"] = _spec_float(fr.crotch_y - 0.1, fr.hip_y, "m", "height of the hem")
            else:
                sp["hem_y"] = _spec_float(fr.hip_y - 0.13, fr.waist_y - 0.03, "m", "height of the hem")
        if ft.sleeves:
            slo = 0.7 if jacket else (0.22 if ft.kind != "dress" else 0.2)
            sp["sleeve_length"] = _spec_float(slo, 1.0, "arm length", "sleeve length from the shoulder joint")
            sp["sleeve_ease"] = _spec_float(0.015, 0.055 if jacket else 0.045, "m", "room around the arm")
            sp["sleeve_flare"] = _spec_float(0.0, 0.035, "m", "extra sleeve radius at the sleeve end")
        else:
            sp["armhole_depth"] = _spec_float(0.09, 0.14, "m", "radius of the armhole around the arm axis")
            sp["strap_offset"] = _spec_float(-0.05, -0.012, "m", "armhole cut position from the shoulder joint")
        if ft.hood:
            sp["hood_size"] = _spec_float(0.015, 0.05, "m", "extra room of the hood around the head")
            sp["face_opening"] = _spec_float(0.55, 0.8, "fraction", "face opening width / hood width")
        if jacket:
            sp["front_gap"] = _spec_float(0.035, 0.09, "m", "width of the front opening")
    if ft.kind in ("dress", "skirt"):
        sp["hem_y"] = _spec_float(fr.ankle_y + 0.06, fr.knee_y + (0.2 if ft.kind == "dress" else 0.22), "m",
                                  "height of the skirt hem")
        sp["flare"] = _spec_float(0.0, 0.28, "m", "extra half width of the skirt at the hem (0 = straight)")
        sp["panels"] = _spec_choice(ft.panels, "number of skirt panels (vertical seams)")
        sp["pleats"] = _spec_choice((0, 10, 16, 24), "number of pleats around the skirt (0 = none)")
        sp["pleat_depth"] = _spec_float(0.004, 0.014, "m", "depth of the pleats at the hem")
    if ft.kind in ("skirt", "pants"):
        sp["waist_ease"] = _spec_float(0.006, 0.02, "m", "room at the waist")
        sp["rise"] = _spec_float(-0.08, 0.01, "m", "height of the waist edge relative to the natural waist")
    if ft.kind in ("pants", "jumpsuit"):
        sp["hem_y"] = _spec_float(fr.ankle_y + 0.02, fr.knee_y + 0.12, "m", "height of the leg hems")
        sp["leg_ease"] = _spec_float(0.015, 0.06, "m", "room around the lower leg (straight sides)")
    if ft.waistband:
        sp["waistband_height"] = _spec_float(0.03, 0.07, "m", "height of the waistband")
        sp["waistband_thickness"] = _spec_float(0.004, 0.01, "m", "how far the waistband stands out")
    sp["fold_amplitude"] = _spec_float(0.002, 0.011, "m", "amplitude of folds and wrinkles")
    sp["fold_wavelength"] = _spec_float(0.07, 0.16, "m", "typical spacing of folds")
    return sp


def category_offset(category: str) -> int:
    """Stable per-category seed offset (CRC32 of the name)."""
    return zlib.crc32(category.encode("utf-8"))


def rng_for(category: str, seed: int, stream: int = 0) -> np.random.Generator:
    """The random generator of one (category, seed); ``stream`` separates independent uses."""
    if not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    return np.random.default_rng([int(seed), category_offset(category), int(stream)])


def sample_params(category: str, seed: int) -> dict:
    """Draw the design parameters of one garment of ``category`` (JSON-able dict, reproducible per seed)."""
    space = param_space(category)
    rng = rng_for(category, seed)
    out: dict = {}
    for name, spec in space.items():
        if spec["type"] == "float":
            out[name] = round(float(rng.uniform(spec["low"], spec["high"])), 4)
        else:
            ch = spec["choices"]
            out[name] = ch[int(rng.integers(len(ch)))]
    return out


def apply_overrides(category: str, params: dict, overrides: dict | None) -> dict:
    """``params`` updated with ``overrides``, each checked against `param_space` (ValueError otherwise)."""
    if not overrides:
        return dict(params)
    if not isinstance(overrides, dict):
        raise ValueError(f"overrides must be a dict of parameter -> value, got {type(overrides).__name__}")
    space = param_space(category)
    out = dict(params)
    for name, value in overrides.items():
        if name not in space:
            raise ValueError(f"unknown parameter {name!r} for category {category!r}; valid parameters: "
                             f"{', '.join(space)}")
        spec = space[name]
        if spec["type"] == "float":
            try:
                v = float(value)
            except (TypeError, ValueError):
                raise ValueError(f"parameter {name!r} must be a number in [{spec['low']}, {spec['high']}], "
                                 f"got {value!r}") from None
            if not (spec["low"] - 1e-9 <= v <= spec["high"] + 1e-9):
                raise ValueError(f"parameter {name!r}={v} is outside its range [{spec['low']}, {spec['high']}] "
                                 f"({spec['unit']}) for category {category!r}")
            out[name] = v
        else:
            if value not in spec["choices"]:
                raise ValueError(f"parameter {name!r}={value!r} is not one of {spec['choices']} for category "
                                 f"{category!r}")
            out[name] = value
    return out
