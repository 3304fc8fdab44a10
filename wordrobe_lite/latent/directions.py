"""Edits that do what they say: attribute directions in the latent space (notebook 03_text_to_garment).

WordRobe's CLIP arithmetic (`wordrobe_lite.text.edit`, §3.4) edits a garment through the text embedding and moves
the hem of a skirt the intended way a fraction of the time (results/text_editing.md).  This module learns the
edits from the procedural generator's *design parameters* instead, in the spirit of InterFaceGAN (Shen et al.,
CVPR 2020: a linear attribute boundary in a generator's latent space, edits along its normal, one attribute
projected off the others so that they stay put):

* **The bank**: procedural garments of all 19 categories, garment ``i`` of category ``c`` built from
  ``garment_seed(seed, c, i)`` (the mapping's own training garments), encoded with the latent model as the
  mapping's latents are (mean code of several point sets; the encoder is passed in), plus *twins*
  (`wordrobe_lite.garments.generate_twin`: the same garment with its sleeves or hood removed or added).
* **Continuous edits** ("longer"/"shorter", "looser"/"tighter"), per kind group (`GROUPS`: the hem of a top, of a
  skirt or dress and of trousers are different things; the ease is ``torso_ease`` for tops, ``flare`` for skirts
  and dresses, ``leg_ease`` for trousers and jumpsuits).  The direction is the code's change per unit of the
  parameter with the group's other parameter and the category held fixed (least squares of the codes on the
  parameters and category one-hots: the others' components are removed by the fit itself); the step makes a ridge
  regression of the parameter on the codes predict a change of ``DirectionsConfig.hem_step`` (0.15 m of hem) or
  ``ease_share`` (half the parameter's range).  Measured against the ridge weights themselves, projected off the
  other parameters' and the part directions (the textbook InterFaceGAN step): both move the decoded hem alike, but
  the projected ridge step took the sleeves off some dresses and jumpsuits ("longer" on a dress: sleeve reach
  0.74 -> 0.21 m), the fitted one kept them (0.74 -> 0.74 m).
* **Ease steps calibrated on decoded garments** (`calibrate_ease`, as the part steps are): the latent model decodes
  the ease compressed, so a step that moves the *predicted* parameter by half its range may barely move the decoded
  cloth.  Each group's ease step is multiplied by the smallest of `EASE_SCALES` that moves `ease_measure` of decoded
  bank garments (4 per category and sign with room for the step; never the evaluation garments) by more than a voxel
  for all but one in eight.  For trousers and jumpsuits the measure is the width across both legs below the knee,
  not their front-to-back depth: the generator puts ``leg_ease`` outwards (each leg's radius and its offset from the
  body axis grow, so the width moves about twice as much as the depth), and the latent model decodes the depth with
  a floor (bank trousers of ``leg_ease`` 0.028-0.057 m: true depth 0.16-0.22 m, decoded 0.16-0.19 m).  Measured on
  the 40 calibration trousers and jumpsuits (resolution 48, voxel 40 mm), the depth moved by more than a voxel for
  0 of 40 at 1x the step (median 14 mm looser, 12 mm tighter) and 1 of 40 at 1.5x; the width for 26 of 40 at 1x
  (46 / 39 mm) and 36 of 40 at 1.5x (79 / 52 mm): legs x1.5.  Tops take x1.75, skirts and dresses x1 (the hem steps
  are not scaled).  ``experiments/edit_eval.py`` measures "looser"/"tighter" with the same `ease_measure`.  A known
  side effect: on *sleeved* jumpsuits the legs' "tighter" step also shortens the sleeves (two bank jumpsuits at
  1.5x: sleeve reach 0.61 -> 0.41 m and 0.71 -> 0.62 m); on trousers the hem moves far less than the legs' width.
* **Part edits** ("add sleeves"/"remove the sleeves", "add a hood"/"remove the hood") from the category pairs that
  differ by one part (`wordrobe_lite.garments.params.part_pairs`): the mean matched-twin difference of the pair the
  garment belongs to (which pair: the nearest bank codes), times a multiple calibrated on decoded bank garments
  (`calibrate_parts`).  A matched-twin difference leaves the garment's other parameters where they were, which a
  difference of category means does not; the calibration is needed because the latent model decodes the mean code
  of some categories without the part (the bank's own sleeveless hooded jackets decode without a hood): measured on
  fresh sleeveless jackets, the difference of category means and 1x the twin difference both left the cloth 0.06 m
  above the neck, 1.5x the twin difference gave a hood (0.32 m).  A classifier on the codes would stop at those
  codes that decode hoodless, so the step is calibrated on decoded garments instead.
* **What a latent is**: its ``knn`` nearest bank codes vote for the kind group, the category and whether it has
  sleeves or a hood; an edit that does not apply raises ValueError naming what the garment is and which edits do.

`parse_edit` maps phrases ("make it longer", "sleeveless", "with a hood") to the eight edits and returns None for
anything else (the caller then uses the CLIP arithmetic).  The fitted directions ship as
``wordrobe_lite/assets/edit_directions.npz`` with the identity of the latent model they were fitted on;
`load_directions` refuses another model, naming `REDERIVE_COMMAND`.  How well it works: ``experiments/edit_eval.py``.
"""
from __future__ import annotations

import json
import re
import unicodedata
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from .. import fileio
from ..data.dataset import garment_seed
from ..garments import CATEGORIES, build_garment, generate_twin
from ..garments.frame import frame
from ..garments.params import FEATURES, param_space, part_pairs
from ..geometry.frame import NET_SCALE
from ..geometry.mesh import sample_surface, to_network_mesh
from ..paths import ASSETS

#: The shipped directions of the shipped latent model.
DEFAULT_ASSET = ASSETS / "edit_directions.npz"
#: The one command that re-derives the shipped asset.
REDERIVE_COMMAND = "bash experiments/train_directions.sh"
ASSET_FORMAT = "wordrobe_lite.edit_directions"
ASSET_VERSION = 2

#: Kind groups: a hem or an ease means one thing within a group.
GROUPS = {"top": ("top",), "skirt": ("skirt", "dress"), "legs": ("pants", "jumpsuit")}
GROUP_NAMES = {"top": "a top", "skirt": "a skirt or dress", "legs": "trousers or a jumpsuit"}
#: The continuous parameters regressed in each group: (hem parameter, ease parameter).
GROUP_PARAMS = {"top": ("hem_y", "torso_ease"), "skirt": ("hem_y", "flare"), "legs": ("hem_y", "leg_ease")}
#: The eight edits: name -> (what it moves, sign).  Continuous edits move a parameter, part edits a part.
EDITS = {
    "longer": ("length", -1.0), "shorter": ("length", +1.0),      # a longer garment has a lower hem
    "looser": ("ease", +1.0), "tighter": ("ease", -1.0),
    "add sleeves": ("sleeves", +1.0), "remove the sleeves": ("sleeves", -1.0),
    "add a hood": ("hood", +1.0), "remove the hood": ("hood", -1.0),
}
#: Part -> the word of `part_pairs` and whether the category *with* that word has the part.
PARTS = {"sleeves": ("sleeveless", False), "hood": ("hood", True)}
#: Multiples of a pair's mean twin difference tried by `calibrate_parts`.
PART_SCALES = (1.0, 1.25, 1.5, 1.75, 2.0)
#: Multiples of a fitted ease step tried by `calibrate_ease`.
EASE_SCALES = (1.0, 1.25, 1.5, 1.75, 2.0)


@dataclass(frozen=True)
class DirectionsConfig:
    """How the directions are fitted (`fit_directions`; notebook 03).

    ``hem_step`` / ``ease_share``: how far the fitted step moves the predicted parameter, in its units: 0.15 m of
    hem, and for the ease a share of its range within the group's categories; one edit (``amount=1``) is that step
    times its calibrated multiple (`calibrate_ease`).  ``ridge``: the ridge penalty as a share of the codes' mean
    variance.  ``twins_per_pair``: matched twins built per part pair and direction.  ``calibrate``: decoded bank
    garments per side of a part pair, and per category and sign of an ease, that calibrate a step.
    """

    per_category: int = 24
    twins_per_pair: int = 12
    seed: int = 0
    latent_samples: int = 4           # point sets averaged per garment (as the mapping's latents)
    ridge: float = 0.05
    hem_step: float = 0.15            # metres of hem per edit
    ease_share: float = 0.5           # share of the ease parameter's range per edit
    knn: int = 7
    calibrate: int = 4                # bank garments per side (per category and sign: ease) to calibrate a step
    calibrate_resolution: int = 48
    categories: tuple = field(default_factory=lambda: tuple(CATEGORIES))

    def to_dict(self) -> dict:
        d = asdict(self)
        d["categories"] = list(self.categories)
        return d


class DirectionsMismatch(ValueError):
    """Directions fitted on one latent model are used with another (the message names the command to re-derive)."""


def group_of(category: str) -> str:
    """The kind group (`GROUPS`) of a category."""
    kind = FEATURES[category].kind
    return next(g for g, kinds in GROUPS.items() if kind in kinds)


def has_part(category: str, part: str) -> bool:
    """Whether garments of ``category`` have ``part`` ("sleeves" or "hood")."""
    ft = FEATURES[category]
    return bool(ft.sleeves if part == "sleeves" else ft.hood)


def part_edit_pairs(categories=CATEGORIES) -> list[tuple[str, str, str]]:
    """``(without, with, part)`` for the category pairs that differ by sleeves or a hood."""
    out = []
    for a, b, word in part_pairs(categories):
        for part, (w, with_has) in PARTS.items():
            if word == w:
                out.append((a, b, part) if with_has else (b, a, part))
    return out


# ------------------------------------------------------------------------------------------------------ phrases
_FILLERS = ("please", "can you", "could you", "make it", "make this", "make the garment", "make", "give it",
            "a bit", "a little", "slightly", "much", "even", "more", "so it is", "so that it is", "it", "one")
_ARTICLES = {"a", "an", "the", "its", "some"}
PHRASES = {
    "longer": ("longer", "lengthen", "lengthen it", "longer hem", "lower hem", "lower the hem", "longer length",
               "extend hem", "extend the hem"),
    "shorter": ("shorter", "shorten", "shorten it", "shorter hem", "raise hem", "raise the hem", "shorter length",
                "cropped", "crop"),
    "looser": ("looser", "loose", "wider", "baggier", "baggy", "roomier", "oversized", "relaxed", "fuller"),
    "tighter": ("tighter", "tight", "slimmer", "slim", "narrower", "fitted", "snug", "snugger"),
    "add sleeves": ("add sleeves", "with sleeves", "sleeved", "sleeves", "give sleeves", "put sleeves on"),
    "remove the sleeves": ("remove sleeves", "sleeveless", "no sleeves", "without sleeves", "cut off sleeves",
                           "drop sleeves", "take off sleeves", "delete sleeves"),
    "add a hood": ("add hood", "with hood", "hood", "hooded", "give hood", "put hood on"),
    "remove the hood": ("remove hood", "no hood", "without hood", "hoodless", "drop hood", "take off hood",
                        "delete hood"),
}


def _normalise(phrase: str) -> str:
    s = unicodedata.normalize("NFKC", str(phrase)).lower()
    s = " " + re.sub(r"[^a-z]+", " ", s).strip() + " "
    for f in sorted(_FILLERS, key=len, reverse=True):
        s = s.replace(f" {f} ", " ")
    return " ".join(w for w in s.split() if w not in _ARTICLES)


_LOOKUP = {_normalise(p): edit for edit, ps in PHRASES.items() for p in (*ps, edit)}


def parse_edit(phrase: str) -> str | None:
    """The edit (a key of `EDITS`) a phrase asks for, or None when it asks for something else.

    Case, punctuation, articles and fillers ("make it", "a bit", "please", "more") are ignored, then the phrase
    must be one of `PHRASES` exactly: "make it a bit longer" is "longer", "with a hood" is "add a hood";
    "shorter sleeves" or "a longer dress" are *not* "shorter"/"longer" (they name something else) and return None.
    """
    return _LOOKUP.get(_normalise(phrase))


def phrase_list() -> str:
    """The accepted phrases, one edit per line (for error messages and ``--help``)."""
    return "; ".join(f"{e}: {', '.join(repr(p) for p in ps[:4])}" for e, ps in PHRASES.items())


# --------------------------------------------------------------------------------------------------------- bank
def garment_points(mesh, n: int, seed: int) -> np.ndarray:
    """``n`` area-uniform surface points (network units, float32) of a garment mesh, seeded."""
    pts, _ = sample_surface(to_network_mesh(mesh), int(n), np.random.default_rng([int(seed), 0x9F]))
    return pts.astype(np.float32)


def build_bank(space, encode, config: DirectionsConfig = DirectionsConfig(), progress=None) -> dict:
    """The training garments' codes and parameters (module docstring).

    ``encode(space, points (G, P, 3), samples) -> (G, L)`` is the mapping's latent encoder
    (`wordrobe_lite.text.pairs.garment_latents`), passed in so that the directions see codes as the mapping makes
    them.  Returns ``codes`` (G, L), ``category`` (G,), ``seed`` (G,), ``params`` (list of dicts) and ``twin_of``
    (G,): for a twin, the bank index of the garment it was made from (-1 for bank garments).
    """
    n_pts = int(space.config.n_points) * int(config.latent_samples)
    cats, seeds, params, twin_of, points = [], [], [], [], []
    index = {}

    def add(g, origin: int):
        cats.append(g.category)
        seeds.append(int(g.seed))
        params.append(dict(g.params))
        twin_of.append(origin)
        points.append(garment_points(g.mesh, n_pts, g.seed))
        if progress is not None:
            progress(len(cats))
        return len(cats) - 1

    for c in config.categories:
        for i in range(int(config.per_category)):
            index[(c, i)] = add(build_garment(c, garment_seed(config.seed, c, i)), -1)
    for without, with_, _ in part_edit_pairs(config.categories):
        for a, b in ((without, with_), (with_, without)):
            for i in range(min(int(config.twins_per_pair), int(config.per_category))):
                add(generate_twin(a, garment_seed(config.seed, a, i), b), index[(a, i)])
    P = np.stack(points)
    codes = np.concatenate([encode(space, P[s:s + 32], int(config.latent_samples)) for s in range(0, len(P), 32)])
    return {"codes": np.asarray(codes, np.float64), "category": np.asarray(cats), "seed": np.asarray(seeds),
            "params": params, "twin_of": np.asarray(twin_of, np.int64)}


# ---------------------------------------------------------------------------------------------------- fitting
def ridge(Z: np.ndarray, y: np.ndarray, alpha: float) -> tuple[np.ndarray, float]:
    """Ridge regression ``y ~ Z w + b`` with penalty ``alpha`` times the codes' mean variance: (w, b)."""
    mz, my = Z.mean(0), y.mean()
    Zc = Z - mz
    lam = float(alpha) * len(Z) * float(np.mean(Zc.var(0)))
    w = np.linalg.solve(Zc.T @ Zc + lam * np.eye(Z.shape[1]), Zc.T @ (y - my))
    return w, float(my - mz @ w)


def project_off(v: np.ndarray, others: list) -> np.ndarray:
    """``v`` minus its component in the span of ``others`` (least squares)."""
    if not others:
        return v.copy()
    A = np.stack(others, 1)
    return v - A @ np.linalg.lstsq(A, v, rcond=None)[0]


def _param_range(group: str, name: str) -> float:
    """The widest range of parameter ``name`` among the group's categories (metres)."""
    spans = [param_space(c)[name]["high"] - param_space(c)[name]["low"]
             for c in CATEGORIES if group_of(c) == group and name in param_space(c)]
    return float(max(spans))


def part_measure(mesh, part: str, fr=None) -> float:
    """The geometric sign of a part on a decoded mesh (canonical metres, T-pose): ``sleeves`` = reach along x
    (99th percentile of |x|) of the cloth above the waist; ``hood`` = height of the cloth above the neck (99.5th
    percentile of y minus the neck height)."""
    fr = frame() if fr is None else fr
    v = np.asarray(mesh.vertices, np.float64)
    if part == "sleeves":
        v = v[v[:, 1] > fr.waist_y + 0.1]
        return float(np.percentile(np.abs(v[:, 0]), 99)) if len(v) >= 10 else 0.0
    return float(np.percentile(v[:, 1], 99.5) - fr.neck_y) if len(v) else -1.0


def ease_measure(mesh, group: str, fr=None) -> float | None:
    """Where the ease acts on a decoded mesh (canonical metres, T-pose; what "looser"/"tighter" move), None with
    fewer than 10 vertices there.  Tops: the front-to-back extent (95th - 5th percentile of z) of the cloth within
    0.25 m of the body axis between the waist and the chest; skirts and dresses: the same in the 0.15 m above the hem
    (2nd percentile of y); trousers and jumpsuits: the width across both legs (97.5th - 2.5th percentile of x)
    between the hem and the knee, or in the 0.12 m above the hem where the hem is above the knee (shorts)."""
    fr = frame() if fr is None else fr
    v = np.asarray(mesh.vertices, np.float64)
    if len(v) < 10:
        return None
    hem = float(np.percentile(v[:, 1], 2))
    if group == "legs":
        v = v[np.abs(v[:, 0]) < 0.4]
        band = v[(v[:, 1] >= hem + 0.02) & (v[:, 1] <= max(fr.knee_y, hem + 0.12))]
        return None if len(band) < 10 else float(np.percentile(band[:, 0], 97.5) - np.percentile(band[:, 0], 2.5))
    v = v[np.abs(v[:, 0]) < 0.25]
    lo, hi = (fr.waist_y, fr.chest_y) if group == "top" else (hem, hem + 0.15)
    band = v[(v[:, 1] >= lo) & (v[:, 1] <= hi)]
    return None if len(band) < 10 else float(np.percentile(band[:, 2], 95) - np.percentile(band[:, 2], 5))


def has_room(category: str, params: dict, name: str, sign: float, delta: float) -> bool:
    """Whether moving parameter ``name`` by ``sign * delta`` keeps it inside its category's range."""
    spec = param_space(category)[name]
    return spec["low"] <= params[name] + sign * delta <= spec["high"]


#: `part_measure` above which a decoded garment has the part: sleeves reach past the shoulder (0.20 m) by 0.1 m; a
#: hood rises 0.2 m above the neck (the head is 0.28 m tall, a collar stays under 0.1 m).
PART_PRESENT = {"sleeves": 0.30, "hood": 0.20}


def fit_directions(bank: dict, identity: dict, config: DirectionsConfig = DirectionsConfig(),
                   space=None) -> Directions:
    """Fit every edit's direction on ``bank`` (`build_bank`); ``identity`` is the latent model's (stored).

    With ``space`` (the latent model), each part pair's step and each ease step are calibrated on decoded bank
    garments (`calibrate_parts`, `calibrate_ease`); without it, the steps are the mean twin difference and the
    fitted step themselves.
    """
    Z, cats, twin_of = bank["codes"], bank["category"], bank["twin_of"]
    L = Z.shape[1]
    # part directions: mean matched-twin difference (with - without) per pair
    pairs, part_dirs = [], []
    for without, with_, part in part_edit_pairs(config.categories):
        diffs = []
        for t in np.flatnonzero(twin_of >= 0):
            o = int(twin_of[t])
            if cats[o] == without and cats[t] == with_:
                diffs.append(Z[t] - Z[o])
            elif cats[o] == with_ and cats[t] == without:
                diffs.append(Z[o] - Z[t])
        if diffs:
            pairs.append((without, with_, part))
            part_dirs.append(np.mean(diffs, 0))
    part_dirs = np.asarray(part_dirs, np.float64).reshape(-1, L)
    # continuous directions per group, on the bank garments (not the twins)
    base = twin_of < 0
    groups = np.asarray([group_of(c) for c in cats])
    cont, cont_w, cont_b, cont_step = [], [], [], []
    for g, names in GROUP_PARAMS.items():
        sel = np.flatnonzero(base & (groups == g))
        Y = np.asarray([[bank["params"][i][n] for n in names] for i in sel], np.float64)
        # the code's change per unit of each parameter with the others and the category held fixed: z on
        # (parameters, category one-hots) by least squares; keeps sleeves and hoods where they are
        cs = sorted(set(cats[sel]))
        X = np.concatenate([Y, (cats[sel][:, None] == np.asarray(cs)[None]).astype(np.float64)], 1)
        B = np.linalg.lstsq(X, Z[sel], rcond=None)[0]
        for k, name in enumerate(names):
            w, b = ridge(Z[sel], Y[:, k], config.ridge)       # the parameter read off a code
            delta = config.hem_step if name == "hem_y" else config.ease_share * _param_range(g, name)
            cont.append((g, name))
            cont_w.append(w)
            cont_b.append(b)
            cont_step.append(B[k] * (delta / float(w @ B[k])))    # the predicted parameter moves by +delta
    d = Directions(
        codes=Z[base].astype(np.float32), category=np.asarray(cats)[base], identity=dict(identity),
        config=config.to_dict(), pairs=pairs, part_steps=part_dirs, part_scale=np.ones(len(pairs)),
        cont=cont, cont_w=np.asarray(cont_w), cont_b=np.asarray(cont_b), cont_steps=np.asarray(cont_step),
        cont_scale=np.ones(len(cont)))
    if space is not None:
        d.part_scale = calibrate_parts(d, bank, space, config)
        d.cont_scale = calibrate_ease(d, bank, space, config)
    return d


def _enough(ok: int, n: int) -> bool:
    """A calibration's bar: all but one in eight of the decoded bank garments show the edit."""
    return n > 0 and ok >= n - n // 8


def calibrate_parts(d: Directions, bank: dict, space, config: DirectionsConfig) -> np.ndarray:
    """Per part pair, the smallest multiple (of `PART_SCALES`) of the mean twin difference that adds and removes
    the part on ``config.calibrate`` decoded bank garments of each side (at ``config.calibrate_resolution``) for all
    but at most one of them; the largest multiple where none does.  Some pairs need more than the mean difference:
    a latent model may decode the average sleeveless hooded jacket without its hood."""
    Z, cats, twin_of = bank["codes"], bank["category"], bank["twin_of"]
    scales = []
    for (without, with_, part), step in zip(d.pairs, d.part_steps):
        chosen = PART_SCALES[-1]
        for s in PART_SCALES:
            ok = n = 0
            for cat, sign in ((without, +1.0), (with_, -1.0)):
                for i in np.flatnonzero((twin_of < 0) & (cats == cat))[: int(config.calibrate)]:
                    mesh = space.decode(Z[i] + sign * s * step, resolution=int(config.calibrate_resolution))
                    present = len(mesh.vertices) > 0 and part_measure(mesh, part) > PART_PRESENT[part]
                    ok += present == (sign > 0)
                    n += 1
            if _enough(ok, n):
                chosen = s
                break
        scales.append(chosen)
    return np.asarray(scales, np.float64)


def calibrate_ease(d: Directions, bank: dict, space, config: DirectionsConfig) -> np.ndarray:
    """Per continuous direction, the multiple of the fitted step one edit takes (1 for the hem): for each ease
    direction the smallest multiple (of `EASE_SCALES`) that moves `ease_measure` of decoded bank garments the right way
    by more than one voxel (at ``config.calibrate_resolution``) for all but one in eight of them; the largest where
    none does.  The garments: per category of the group and per sign, the first ``config.calibrate`` bank garments
    (never a twin, never an evaluation garment) with room for the step in the design parameter (`has_room`) and a
    measure.  As `calibrate_parts`, this follows the decoded geometry, not the regression: the latent model decodes
    the ease compressed (module docstring)."""
    Z, cats, twin_of, params = bank["codes"], bank["category"], bank["twin_of"], bank["params"]
    res = int(config.calibrate_resolution)
    voxel = 2.0 / res / NET_SCALE
    base = {}

    def measure(i, z):
        mesh = space.decode(z, resolution=res)
        return ease_measure(mesh, group_of(cats[i]))

    scales = np.ones(len(d.cont))
    for j, (g, name) in enumerate(d.cont):
        if name == "hem_y":
            continue
        cases = []                                   # (bank index, sign)
        for c in (c for c in config.categories if group_of(c) == g):
            delta = float(config.ease_share) * (param_space(c)[name]["high"] - param_space(c)[name]["low"])
            for sign in (+1.0, -1.0):
                found = 0
                for i in np.flatnonzero((twin_of < 0) & (cats == c)):
                    if found == int(config.calibrate):
                        break
                    if not has_room(c, params[i], name, sign, delta):
                        continue
                    if i not in base:
                        base[i] = measure(i, Z[i])
                    if base[i] is not None:
                        cases.append((i, sign))
                        found += 1
        chosen = EASE_SCALES[-1]
        for s in EASE_SCALES:
            ok = 0
            for i, sign in cases:
                m1 = measure(i, Z[i] + sign * s * d.cont_steps[j])
                ok += m1 is not None and sign * (m1 - base[i]) > voxel
            if _enough(ok, len(cases)):
                chosen = s
                break
        scales[j] = chosen
    return scales


# --------------------------------------------------------------------------------------------------- applying
@dataclass
class DirectionEdit:
    """An edit's result: the edited latent ``z``, the ``step`` added, and what was read off the garment."""

    z: np.ndarray
    step: np.ndarray
    edit: str
    phrase: str
    amount: float
    group: str
    category: str
    detail: dict

    def record(self) -> dict:
        """JSON-ready description (what ``garment.json`` keeps of the edit)."""
        return {"method": "directions", "phrase": self.phrase, "edit": self.edit, "amount": self.amount,
                "group": self.group, "nearest_category": self.category, "step_norm": float(np.linalg.norm(self.step)),
                "step": [float(x) for x in self.step], **self.detail}


@dataclass
class Directions:
    """The fitted directions (module docstring): `read` / `load_directions` open the shipped asset."""

    codes: np.ndarray              # (G, L) bank codes (kNN)
    category: np.ndarray           # (G,) their categories
    identity: dict                 # the latent model's identity
    config: dict
    pairs: list                    # [(without, with, part)]
    part_steps: np.ndarray         # (P, L) with - without (mean twin difference)
    part_scale: np.ndarray         # (P,) the multiple of it one edit takes (`calibrate_parts`)
    cont: list                     # [(group, parameter)]
    cont_w: np.ndarray             # (C, L) ridge weights (the predicted parameter is w . z + b)
    cont_b: np.ndarray             # (C,)
    cont_steps: np.ndarray         # (C, L) the step moving the predicted parameter by +delta, others by 0
    cont_scale: np.ndarray         # (C,) the multiple of it one edit takes (`calibrate_ease`; 1 for the hem)

    # -- reading a latent ----------------------------------------------------------------------------------
    def describe(self, z) -> dict:
        """What the nearest bank codes say a latent is: group, category, sleeves, hood (majority votes)."""
        z = self._check(z)
        k = int(self.config.get("knn", 7))
        near = np.argsort(np.linalg.norm(self.codes - z[None], axis=1), kind="stable")[:k]
        cats = [str(self.category[i]) for i in near]

        def vote(values):
            vals, counts = np.unique(values, return_counts=True)
            return vals[np.argmax(counts)]

        group = str(vote([group_of(c) for c in cats]))
        cats_g = [c for c in cats if group_of(c) == group]
        return {"group": group, "category": str(vote(cats_g)), "neighbours": cats,
                "sleeves": bool(np.mean([has_part(c, "sleeves") for c in cats_g]) > 0.5),
                "hood": bool(np.mean([has_part(c, "hood") for c in cats_g]) > 0.5)}

    def applicable(self, info: dict) -> list[str]:
        """The edits that apply to a garment described by `describe`."""
        out = []
        for edit, (what, sign) in EDITS.items():
            if what in ("length", "ease"):
                out.append(edit)
                continue
            pair = self._pair(info, what, sign)
            if pair is not None:
                out.append(edit)
        return out

    def _pair(self, info: dict, part: str, sign: float):
        """The part pair (index) an add (+1) / remove (-1) edit of ``part`` uses for this garment, or None when no
        pair is of its kind.  Whether the garment has the part already is not asked: codes fitted to a mesh sit
        between the bank's codes, where the neighbours' vote on a short sleeve is close (a tee fitted by
        `wordrobe_lite.latent.fit` read 4 to 3 as sleeveless), so refusing on it would refuse real edits."""
        side = 0 if sign > 0 else 1                # the garment is the pair's "without" side when adding
        kind = FEATURES[info["category"]].kind     # sleeves go on dresses, not on skirts (the same group)
        cands = [j for j, p in enumerate(self.pairs) if p[2] == part and FEATURES[p[side]].kind == kind]
        if not cands:
            return None
        for c in info["neighbours"]:               # the nearest neighbour's category that is such a pair's side
            for j in cands:
                if self.pairs[j][side] == c:
                    return j
        return cands[0]

    # -- editing -------------------------------------------------------------------------------------------
    def edit(self, z, edit_or_phrase: str, amount: float = 1.0) -> DirectionEdit:
        """The latent ``z`` (L,) edited by an edit name or phrase (`parse_edit`); ``amount`` scales the step.

        Raises ValueError when the phrase is none of the eight edits, or the edit does not apply to this kind of
        garment (a hood on trousers or a dress, sleeves on a skirt), naming what the garment reads as and which
        edits apply.
        """
        phrase = str(edit_or_phrase)
        edit = parse_edit(phrase)
        if edit is None:
            raise ValueError(f"{phrase!r} is not one of the direction edits; use one of: {phrase_list()} "
                             "(or the CLIP arithmetic, --method clip, for other feature prompts)")
        amount = float(amount)
        if not np.isfinite(amount) or abs(amount) > 3.0:
            raise ValueError(f"amount must be a number in [-3, 3] (1 = one step of the edit), got {amount}")
        z = self._check(z)
        info = self.describe(z)
        what, sign = EDITS[edit]
        detail = {"neighbours": info["neighbours"], "reads_with_sleeves": info["sleeves"], "reads_with_hood": info["hood"]}
        if what in ("length", "ease"):
            name = GROUP_PARAMS[info["group"]][0 if what == "length" else 1]
            j = self.cont.index((info["group"], name))
            step = sign * amount * self.cont_scale[j] * self.cont_steps[j]
            delta = float(self.cont_w[j] @ step)
            detail.update({"parameter": name, "predicted_before": float(self.cont_w[j] @ z + self.cont_b[j]),
                           "predicted_change": delta, "scale": float(self.cont_scale[j])})
        else:
            j = self._pair(info, what, sign)
            if j is None:
                what_is = (f"{info['category']} ({GROUP_NAMES[info['group']]}; "
                           f"{'with' if info['sleeves'] else 'without'} sleeves, "
                           f"{'with' if info['hood'] else 'without'} a hood)")
                raise ValueError(f"{edit!r} does not apply to this garment: its nearest training garments read it "
                                 f"as {what_is}; edits that apply: "
                                 f"{', '.join(repr(e) for e in self.applicable(info))}")
            step = sign * amount * self.part_scale[j] * self.part_steps[j]
            detail.update({"pair": list(self.pairs[j]), "scale": float(self.part_scale[j])})
        return DirectionEdit(z + step, step, edit, phrase, amount, info["group"], info["category"], detail)

    def _check(self, z) -> np.ndarray:
        z = np.asarray(z, np.float64).reshape(-1)
        if z.shape != (self.codes.shape[1],) or not np.all(np.isfinite(z)):
            raise ValueError(f"the latent must be {self.codes.shape[1]} finite numbers (the latent model's size), "
                             f"got shape {z.shape}")
        return z

    # -- files ---------------------------------------------------------------------------------------------
    def arrays(self) -> dict:
        """The asset's arrays (plain numbers and strings: ``np.load(allow_pickle=False)`` reads them)."""
        meta = {"format": ASSET_FORMAT, "version": ASSET_VERSION, "identity": self.identity, "config": self.config,
                "pairs": [list(p) for p in self.pairs], "cont": [list(c) for c in self.cont]}
        return {"meta": np.asarray(json.dumps(meta, sort_keys=True)), "codes": self.codes.astype(np.float32),
                "category": np.asarray(self.category, dtype=str), "part_steps": self.part_steps.astype(np.float32),
                "part_scale": self.part_scale.astype(np.float32),
                "cont_w": self.cont_w.astype(np.float32), "cont_b": self.cont_b.astype(np.float32),
                "cont_steps": self.cont_steps.astype(np.float32), "cont_scale": self.cont_scale.astype(np.float32)}

    def save(self, path) -> Path:
        """Write the asset atomically (`wordrobe_lite.fileio.write_npz`: the same fit gives the same bytes)."""
        return fileio.write_npz(path, self.arrays())

    @classmethod
    def read(cls, path) -> Directions:
        """Open an asset written by `save` (no identity check: `load_directions` checks it)."""
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"{path} does not exist; re-derive the edit directions with `{REDERIVE_COMMAND}`")
        try:
            with np.load(path, allow_pickle=False) as f:
                a = {k: f[k] for k in f.files}
            meta = json.loads(str(a["meta"]))
        except Exception as exc:
            raise ValueError(f"{path} is not an edit-directions file ({exc}); re-derive it with "
                             f"`{REDERIVE_COMMAND}`") from exc
        if meta.get("format") != ASSET_FORMAT or meta.get("version") != ASSET_VERSION:
            raise ValueError(f"{path} is not a version-{ASSET_VERSION} edit-directions file; re-derive it with "
                             f"`{REDERIVE_COMMAND}`")
        f64 = {k: np.asarray(a[k], np.float64)
               for k in ("codes", "part_steps", "part_scale", "cont_w", "cont_b", "cont_steps", "cont_scale")}
        return cls(codes=f64["codes"], category=np.asarray(a["category"]).astype(str), identity=meta["identity"],
                   config=meta["config"], pairs=[tuple(p) for p in meta["pairs"]], part_steps=f64["part_steps"],
                   part_scale=f64["part_scale"], cont=[tuple(c) for c in meta["cont"]], cont_w=f64["cont_w"], cont_b=f64["cont_b"],
                   cont_steps=f64["cont_steps"], cont_scale=f64["cont_scale"])


def rederive_hint(latent_source: str = "pretrained") -> str:
    """What to run to fit the directions of a latent model again."""
    if latent_source in ("", "pretrained", None):
        return f"re-derive the shipped directions with `{REDERIVE_COMMAND}`"
    return (f"fit directions for it with `wordrobe train directions --latent {latent_source} --out FILE.npz` and "
            "pass --directions FILE.npz")


def load_directions(path=None, identity: dict | None = None) -> Directions:
    """The directions at ``path`` (default: the shipped asset), checked against the latent model ``identity``
    (``{"digest", "latent_dim", "source"}`` of `wordrobe_lite.text.map_net.latent_identity`): DirectionsMismatch,
    naming the command that re-derives them, when they were fitted on another model."""
    d = Directions.read(DEFAULT_ASSET if path is None else path)
    if identity is not None:
        saved = d.identity
        if any(saved.get(k) != identity.get(k) for k in ("digest", "latent_dim")):
            raise DirectionsMismatch(
                f"the edit directions {path or DEFAULT_ASSET} were fitted on the latent model {saved.get('digest')} "
                f"({saved.get('source') or '?'}, {saved.get('latent_dim')}-d) but the latent model in use is "
                f"{identity.get('digest')} ({identity.get('source') or '?'}, {identity.get('latent_dim')}-d): "
                f"{rederive_hint(identity.get('source', 'pretrained'))}")
    return d
