"""What a T-pose garment mesh is, read from its shape: kind, sleeves, hem and hood (notebook 03).

The garment lexicon (`wordrobe_lite.garments.lexicon`) says which attribute classes a word asks for; this module
measures the same classes on a mesh in the canonical frame (metres, T-pose), so that a generated garment can be
checked against its prompt without knowing how it was made:

* **kind**: two separate legs make trousers (in horizontal slices through the lowest ``LEG_BAND`` of the
  garment's height, the cloth within ``MID_GAP`` of the centre plane x = 0 reaches neither the front nor the back
  of the slice, as a skirt's does: legs meet the centre plane, if at all, only where they touch; a skirt with a
  notch in its hem at the front misses only the front, and was read as shorts when one side was enough), shorts
  (the legs' hems above ``SHORTS_HEM``) or, reaching above
  ``UPPER_Y``, a jumpsuit; otherwise a garment reaching above ``UPPER_Y`` is a top or, ending below
  ``DRESS_HEM``, a dress; the rest is a skirt;
* **sleeve**: how far the cloth above ``ARM_Y`` reaches sideways (99.5th percentile of |x|): none below ``SLEEVELESS_REACH``,
  short below ``LONG_REACH`` (the reach of a sleeve of `lexicon.LONG_SLEEVE_FRACTION` of the arm), else long;
* **hem**: the class (`lexicon.skirt_hem`, `leg_hem` or `top_hem`) of the lowest cloth (0.2nd percentile of y);
* **hood**: cloth above ``HOOD_Y`` (the neck plus 12 cm).

`tests/test_lexicon.py` checks the classes against the design parameters of fresh procedural garments.
"""
from __future__ import annotations

import numpy as np

from ..geometry.mesh import sample_surface
from .frame import frame
from .lexicon import LONG_SLEEVE_FRACTION, leg_hem, skirt_hem, top_hem

#: Cloth above this height (m) belongs to an upper-body garment (the waist line + 8 cm).
UPPER_Y = frame().waist_y + 0.08
#: Half width (m) of the centre band that two separate legs leave empty, and the share of the height checked.
MID_GAP, LEG_BAND = 0.025, 0.3
#: Only cloth ending below this height (m) can have legs (the shortest shorts end at 0.62 m, the longest jacket at
#: 0.72 m, and an open front looks like a gap between legs).
LEGS_BELOW = 0.70
#: An upper-body garment without legs ending below this height (m) is a dress (the longest coat ends at 0.72 m).
DRESS_HEM = 0.71
#: Legs whose hems end above this height (m) are shorts (the knee less 10 cm, as `lexicon.leg_hem`).
SHORTS_HEM = frame().knee_y - 0.10
#: Sleeves are measured on the cloth above this height (m): the chest less 5 cm, above any skirt.
ARM_Y = frame().chest_y - 0.05
#: Sideways reach (m) of a sleeveless garment at most, and of a short sleeve at most (T-pose).
SLEEVELESS_REACH = 0.29
LONG_REACH = frame().shoulder_half_width + LONG_SLEEVE_FRACTION * (frame().upper_arm_length + frame().forearm_length)
#: Cloth above this height (m) is a hood.
HOOD_Y = frame().neck_y + 0.12


def shape_attributes(mesh, samples: int = 20_000, seed: int = 0) -> dict:
    """``{"kind", "sleeve", "hem", "hood", "lowest", "highest", "reach"}`` of a T-pose garment in canonical metres
    (module docstring); ``sleeve`` is None for garments without an upper body."""
    if mesh is None or len(getattr(mesh, "faces", ())) == 0:
        raise ValueError("the mesh is empty: there is no garment to measure")
    p = sample_surface(mesh, int(samples), int(seed))[0]
    y = p[:, 1]
    lo, hi = float(np.percentile(y, 0.2)), float(np.percentile(y, 99.9))
    legs = lo < LEGS_BELOW and _two_legs(p, lo, min(lo + LEG_BAND * (hi - lo), frame().crotch_y - 0.03))
    upper = hi > UPPER_Y
    if legs:
        kind = "jumpsuit" if upper else ("shorts" if lo > SHORTS_HEM else "trousers")
        hem = leg_hem(lo)
    elif upper:
        kind = "dress" if lo < DRESS_HEM else "top"
        hem = skirt_hem(lo) if kind == "dress" else top_hem(lo)
    else:
        kind, hem = "skirt", skirt_hem(lo)
    arms = p[y > ARM_Y]
    reach = float(np.percentile(np.abs(arms[:, 0]), 99.5)) if len(arms) else 0.0
    sleeve = None
    if upper:
        sleeve = "none" if reach < SLEEVELESS_REACH else "short" if reach < LONG_REACH else "long"
    return {"kind": kind, "sleeve": sleeve, "hem": hem, "hood": bool(hi > HOOD_Y), "lowest": round(lo, 4),
            "highest": round(hi, 4), "reach": round(reach, 4)}


def _two_legs(p: np.ndarray, y0: float, y1: float, slices: int = 7) -> bool:
    """Whether the cloth between heights ``y0`` and ``y1`` is two legs (module docstring): a majority of slices
    whose centre-plane cloth misses both the front and the back of the slice."""
    votes = []
    for h in np.linspace(y0, y1, slices + 2)[1:-1]:
        s = p[np.abs(p[:, 1] - h) < 0.01]
        if len(s) < 20:
            continue
        zc, half = 0.5 * (s[:, 2].max() + s[:, 2].min()), 0.5 * (s[:, 2].max() - s[:, 2].min())
        mid = s[np.abs(s[:, 0]) < MID_GAP, 2] - zc
        votes.append(not (np.any(mid > 0.6 * half) or np.any(mid < -0.6 * half)))
    return bool(votes) and sum(votes) > len(votes) / 2
