"""What a lone garment mesh is, read from its openings (notebook 00): top, dress, skirt, trousers or jumpsuit.

A garment is an open surface whose boundary loops (`geometry.topology.boundary_loops`) are where a body goes
through it.  `classify` names each opening by its size, height and x offset from the garment's centre line and
reads the kind from the set:

* *centred* openings (centre within ``CENTRED_X`` of the centre line): neck, waist, hem; an opening spanning
  more than ``FRONT_SHARE`` of the garment's height is a front opening (an open jacket: neck, front and hem in
  one loop);
* *side* openings come in mirrored pairs: a pair at the bottom of the garment, facing up or down and within
  ``LEG_X`` of the centre line, is two leg openings; any other pair is two arm openings: sleeve cuffs when
  centred beyond ``SLEEVE_X`` or hanging more than ``CUFF_DROP`` below the top of the garment, else armholes.

Then: waist + two legs = trousers/shorts ("pants"); waist + hem = "skirt"; neck + two arms + hem (or a front
opening) = "top", or "dress" when it is longer than ``DRESS_LENGTH``; neck + arms + legs = "jumpsuit".  Sleeves
are "none" (armholes), "short" (the cuffs within ``LONG_SLEEVE`` of the shoulder) or "long".  A hood is cloth
rising more than ``HOOD_RISE`` above the arm openings and narrower than ``HOOD_WIDTH`` at its top.

Anything else raises `NotAGarment` (a ValueError) naming what was found: a closed surface (a body, a solid) or
a single opening (a hat, a shoe, a bag, a flat sheet); openings that fit no kind raise its subclass `NoKind`.
A plain tube (two centred openings of about the same size, ``TUBE_RATIO``) is a skirt unless a name says it is
a strapless top.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..geometry.topology import boundary_loops
from .params import FEATURES

#: Boundary loops shorter than this (m) are holes or tears in the cloth, not openings.
MIN_OPENING = 0.06
#: An opening is centred when its centre is within this (m) of the garment's centre line (x).
CENTRED_X = 0.05
#: A centred opening spanning more than this share of the garment's height is a front opening.
FRONT_SHARE = 0.5
#: Leg openings: centred within this (m) of the centre line, their centres within ``LEG_BOTTOM`` of the bottom.
LEG_X, LEG_BOTTOM = 0.3, 0.12
#: Arm openings centred further than this (m) from the centre line are sleeve cuffs (else armholes).
SLEEVE_X = 0.22
#: Arm openings whose top is further than this (m) below the top of the garment are sleeve ends hanging down
#: (an armhole reaches up to the shoulder strap).
CUFF_DROP = 0.085
#: Sleeves whose cuffs are further than this (m) from the shoulder (about the elbow) are long.
LONG_SLEEVE = 0.3
#: A garment with arms longer than this (m, from its top to its hem) is a dress.
DRESS_LENGTH = 0.785
#: A hood: cloth rising this far (m) above the top of the arm openings, narrower than ``HOOD_WIDTH`` at its top.
HOOD_RISE, HOOD_WIDTH = 0.2, 0.3
#: Two centred openings, the top one longer than the bottom one by this factor: a strapped top, not a skirt.
STRAPPED_RATIO = 1.5
#: Two centred openings whose perimeters differ by less than this ratio form a plain tube.
TUBE_RATIO = 1.2
#: A mesh thinner than this share of its size (its smallest principal extent) is a flat sheet.
FLAT_SHARE = 0.02

KINDS = ("top", "dress", "skirt", "pants", "jumpsuit")


class NotAGarment(ValueError):
    """The mesh is no garment: it is closed or has a single opening."""


class NoKind(NotAGarment):
    """The mesh has openings, but they fit no garment kind (a category given by hand may still place it)."""


@dataclass(frozen=True)
class Opening:
    """One boundary loop: ``role`` (neck, waist, hem, front, arm, leg or ?), centre, perimeter (m), y range, normal."""

    role: str
    centre: np.ndarray
    perimeter: float
    y_min: float
    y_max: float
    normal: np.ndarray

    def describe(self) -> str:
        return f"{self.role} ({self.perimeter:.2f} m at y {self.centre[1]:.2f}, x {self.centre[0]:+.2f})"


@dataclass(frozen=True)
class Shape:
    """What `classify` read: the kind, its sleeves and openings, and the y landmarks in the mesh's own frame."""

    kind: str                      # one of KINDS
    sleeves: str                   # "none", "short" or "long"
    hood: bool
    front_open: bool
    openings: tuple = field(repr=False)
    top_y: float = 0.0             # top of the garment (neck/collar, waistband, hood crown)
    cuff_y: float | None = None    # centre height of the sleeve cuffs when they are level (T-pose sleeves)
    tube: bool = False             # a plain tube: a skirt or a strapless top

    def describe(self) -> str:
        s = self.kind if self.kind in ("skirt", "pants") else f"{self.kind} ({self.sleeves} sleeves)"
        extra = [w for w, on in (("hood", self.hood), ("front opening", self.front_open)) if on]
        return s + (f" with {' and '.join(extra)}" if extra else "") + ": " + \
            ", ".join(o.describe() for o in self.openings)

    def category(self) -> str:
        """The `garments.CATEGORIES` name that best fits the shape alone."""
        if self.kind == "skirt":
            return "skirt_2_panels"
        if self.kind == "pants":
            return "pants_straight_sides"
        sleeved = self.sleeves != "none"
        if self.kind == "dress":
            return "dress" if sleeved else "dress_sleeveless"
        if self.kind == "jumpsuit":
            return "jumpsuit" if sleeved else "jumpsuit_sleeveless"
        if self.front_open:
            base = "jacket_hood" if self.hood else "jacket"
        else:
            base = "tee_hood" if self.hood else "tee"
        if sleeved:
            return base
        return {"tee": "tee_sleeveless", "tee_hood": "tee_sleeveless"}.get(base, base + "_sleeveless")

    def fits(self, category: str) -> bool:
        """True when ``category`` (e.g. guessed from a file name) agrees with the shape: same kind and sleeves."""
        ft = FEATURES.get(category)
        if ft is None:
            return False
        if self.tube:  # a plain tube is a skirt or a strapless top or dress: the name decides
            return ft.kind in ("skirt", "top", "dress")
        return ft.kind == self.kind and ft.sleeves == (self.sleeves != "none")


def _loop_stats(v: np.ndarray, loop) -> dict:
    """Centre, perimeter, plane normal (least-variance axis) and y range of one boundary loop."""
    p = v[np.asarray(loop)]
    c = p.mean(0)
    perim = float(np.linalg.norm(np.diff(np.vstack([p, p[:1]]), axis=0), axis=1).sum())
    n = np.linalg.eigh(np.cov((p - c).T))[1][:, 0] if len(p) >= 4 else np.array([0.0, 1.0, 0.0])
    return {"c": c, "L": perim, "n": n, "y0": float(p[:, 1].min()), "y1": float(p[:, 1].max())}


def _flat(v: np.ndarray) -> bool:
    s = np.linalg.svd(v - v.mean(0), compute_uv=False) / np.sqrt(max(len(v), 1))
    return bool(s[-1] < FLAT_SHARE * s[0])


def classify(mesh) -> Shape:
    """The `Shape` of a garment mesh (metres, Y up, any placement); `NotAGarment` when it is none (module doc)."""
    v = np.asarray(mesh.vertices, dtype=np.float64)
    loops = [lp for lp in boundary_loops(mesh) if len(lp) >= 3]
    items = [s for s in (_loop_stats(v, lp) for lp in loops) if s["L"] >= MIN_OPENING]
    if not items:
        raise NotAGarment("the mesh is closed: it has no openings, so it is a solid such as a body, not a garment")
    if len(items) == 1:
        what = "a flat sheet" if _flat(v) else "a hat, a shoe or a bag"
        raise NotAGarment(f"the mesh has one opening only ({items[0]['L']:.2f} m around), so it is {what}, not a "
                          "garment: a garment has at least two (waist and hem, or neck, arms and hem)")
    lo, hi = v.min(0), v.max(0)
    height = float(hi[1] - lo[1])
    x0 = 0.5 * (lo[0] + hi[0])
    centred = [o for o in items if abs(o["c"][0] - x0) < CENTRED_X]
    side = [o for o in items if abs(o["c"][0] - x0) >= CENTRED_X]
    # mirrored pairs of side openings: the right one nearest in height and size to each left one
    left = sorted((o for o in side if o["c"][0] > x0), key=lambda o: -o["c"][1])
    right = [o for o in side if o["c"][0] < x0]
    pairs, odd = [], []
    for o in left:
        if not right:
            odd.append(o)
            continue
        k = int(np.argmin([abs(o["c"][1] - r["c"][1]) + abs(o["L"] - r["L"]) for r in right]))
        r = right[k]
        if abs(o["c"][1] - r["c"][1]) < 0.1 + 0.1 * height and max(o["L"], r["L"]) < 1.6 * min(o["L"], r["L"]):
            pairs.append((o, right.pop(k)))
        else:
            odd.append(o)
    odd += right
    legs, arms = [], []
    for a, b in pairs:
        low = max(a["c"][1], b["c"][1]) - lo[1] < LEG_BOTTOM
        vertical = min(abs(a["n"][1]), abs(b["n"][1])) > 0.7
        near = max(abs(a["c"][0] - x0), abs(b["c"][0] - x0)) < LEG_X
        (legs if low and vertical and near else arms).append((a, b))
    front = [o for o in centred if o["y1"] - o["y0"] > FRONT_SHARE * height]
    if legs and not arms and len(centred) - len(front) >= 2:
        # legs leave no opening on the centre line below the waist; with a neck and a hem there, the low pair
        # is a short top's sleeves hanging down (a crop top in A-pose)
        arms, legs = legs, []
    front_ids = {id(o) for o in front}
    closed = [o for o in centred if id(o) not in front_ids]
    for o in centred:
        o["role"] = "front" if id(o) in front_ids else "?"
    for a, b in arms:
        a["role"] = b["role"] = "arm"
    for a, b in legs:
        a["role"] = b["role"] = "leg"
    for o in odd:
        o["role"] = "?"

    def fail(why: str):
        found = ", ".join(f"{o.get('role', '?')} ({o['L']:.2f} m at y {o['c'][1] - lo[1]:.2f} above the bottom, "
                          f"x {o['c'][0] - x0:+.2f})" for o in items)
        raise NoKind(f"the mesh's {len(items)} openings fit no garment kind ({why}): {found}")

    if odd:
        fail(f"{len(odd)} side opening(s) without a mirror twin")
    if len(arms) > 1 or len(legs) > 1:
        fail("more than one pair of arm or leg openings")
    hood = False
    if arms:
        arm_top = max(arms[0][0]["y1"], arms[0][1]["y1"])
        near_top = v[v[:, 1] > hi[1] - 0.08]
        hood = bool(hi[1] - arm_top > HOOD_RISE and np.ptp(near_top[:, 0]) < HOOD_WIDTH)
    kind, tube = None, False
    by_height = sorted(closed, key=lambda o: -o["c"][1])
    if legs and not arms:
        if len(closed) == 1 and not front:
            kind = "pants"
            closed[0]["role"] = "waist"
    elif legs and arms:
        if len(closed) + len(front) >= 1:
            kind = "jumpsuit"
            if by_height:
                by_height[0]["role"] = "neck"
    elif arms:
        if front or len(closed) >= 2:
            if len(closed) >= 2:
                by_height[0]["role"], by_height[-1]["role"] = "neck", "hem"
                for o in by_height[1:-1]:
                    o["role"] = "?"
            elif closed:
                closed[0]["role"] = "neck"
            bottom = min(o["y0"] for o in front + by_height[-1:])
            collar = hi[1] - (HOOD_RISE + 0.1 if hood else 0.0)
            kind = "dress" if (collar - bottom > DRESS_LENGTH and not front) else "top"
    elif len(closed) == 2 and not front and by_height[0]["L"] > STRAPPED_RATIO * by_height[1]["L"]:
        # the top opening far longer than the bottom one: neck and armholes joined between straps (a camisole,
        # a halter top); no skirt's waist is longer than its hem
        neck, hem = by_height
        neck["role"], hem["role"] = "neck", "hem"
        kind = "dress" if hi[1] - hem["y0"] > DRESS_LENGTH else "top"
    elif len(closed) == 2 and not front:
        kind = "skirt"
        waist, hem = by_height
        waist["role"], hem["role"] = "waist", "hem"
        tube = max(waist["L"], hem["L"]) < TUBE_RATIO * min(waist["L"], hem["L"])
    if kind is None:
        fail("no waist + hem, waist + two legs, neck + two arms + hem, or neck + arms + legs")
    sleeves, cuff_y = "none", None
    if arms:
        a, b = arms[0]
        out = min(abs(a["c"][0] - x0), abs(b["c"][0] - x0)) > SLEEVE_X
        hanging = not hood and hi[1] - max(a["y1"], b["y1"]) > CUFF_DROP
        if out or hanging:
            # the shoulder: about 10 cm below the top of the garment (collar) and 20 cm from the centre line
            top = hi[1] - (0.3 if hood else 0.1)
            reach = float(np.mean([np.hypot(abs(o["c"][0] - x0) - 0.2, o["c"][1] - top) for o in (a, b)]))
            sleeves = "long" if reach > LONG_SLEEVE else "short"
            if min(abs(a["n"][0]), abs(b["n"][0])) > 0.95 and abs(a["c"][1] - b["c"][1]) < 0.02:
                cuff_y = float(0.5 * (a["c"][1] + b["c"][1]))  # square, level cuffs: sleeves along the T-pose axis
    openings = tuple(Opening(o.get("role", "?"), o["c"], o["L"], o["y0"], o["y1"], o["n"])
                     for o in sorted(items, key=lambda o: -o["c"][1]))
    return Shape(kind=kind, sleeves=sleeves, hood=hood, front_open=bool(front), openings=openings,
                 top_y=float(hi[1]), cuff_y=cuff_y, tube=tube)


def resolve(shape: Shape, name_category: str | None) -> tuple[str, str]:
    """(category, how): the name's category when it fits the shape, else the shape's own."""
    if name_category and name_category != "unknown":
        if shape.fits(name_category):
            return name_category, "from the shape, refined by the name"
        return shape.category(), f"from the shape (the name suggested {name_category}, which does not fit it)"
    return shape.category(), "from the shape"
