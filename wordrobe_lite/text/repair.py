"""Does the garment have what the words asked?  Measure the decoded mesh, and mend it with the edit directions.

The retrieval prior (`wordrobe_lite.text.prior`) picks training garments whose captions and lexicon words fit the
prompt and mixes their codes.  Where no training garment has every attribute a prompt names ("a sleeveless
hoodie", "a short-sleeved maxi dress"), or where the mixed code decodes without one of them, the mesh misses what
the words said.  A user sees that at once; so does this module, because the garment lexicon says what each word
asks for (`wordrobe_lite.garments.lexicon.expected`) and `wordrobe_lite.garments.measure.shape_attributes` reads
the same classes off a mesh.

`check_and_repair`:

1. decode the code and measure the mesh: kind, sleeve (none / short / long), hem class and hood;
2. for each named attribute the mesh misses, choose the edit of `wordrobe_lite.latent.directions` that supplies it
   (`edits_for`): "remove the sleeves" / "add sleeves", "add a hood" / "remove the hood", and "longer" /
   "shorter" by as many steps as the hem is from the middle of the asked class (0.15 m a step, at most 3);
3. apply them all to the code, decode and measure again, and keep the edited garment only when it has more of the
   asked attributes and loses none it had (otherwise the first garment stays: an edit never makes it worse);
4. what is still missed is said in words (`Repair.messages`), e.g. "the words ask for short sleeves; the garment
   has long sleeves (no edit changes a sleeve's length)".

A kind ("a dress", not trousers) is neither edited nor warned about: no direction turns one kind into another, and
reading a kind off a mesh is least sure where a user would be misled by it (a short dress whose hem dips at the
sides reads as legs); report.json's ``check`` still records the measured kind.  The edits are the
attribute directions learned from the generator's design parameters (InterFaceGAN-style, Shen et al., CVPR 2020;
see `wordrobe_lite.latent.directions`), so a repair costs one extra decode a round (at most `ROUNDS`).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..garments import lexicon as lex
from ..garments.frame import frame
from ..garments.measure import shape_attributes
from ..latent.directions import DirectionsConfig

#: The attributes checked on the mesh (the lexicon's scored classes).
CHECKED = ("kind", "sleeve", "hem", "hood")
#: Metres of hem one "longer"/"shorter" step moves (the directions' own step) and the most steps one repair takes.
HEM_STEP = DirectionsConfig().hem_step
MAX_HEM_STEPS = 3.0
MIN_HEM_STEPS = 0.5
#: Edited decodes a repair tries at most (a round edits from the last garment kept; a round that gains nothing ends
#: the repair: trying its edits 1.5x stronger gained nothing on 120 lexicon prompts).
ROUNDS = 2

_CLASSIFIERS = {"skirt": lex.skirt_hem, "legs": lex.leg_hem, "top": lex.top_hem}
_KIND_GROUP = {"skirt": "skirt", "dress": "skirt", "trousers": "legs", "shorts": "legs", "jumpsuit": "legs",
               "top": "top"}


def asked_attributes(prompt: str) -> dict:
    """attribute -> allowed classes that the prompt's lexicon words ask for (kind, sleeve, hem, hood); ``{}`` when
    it holds no lexicon word or its words cannot be met together."""
    found = lex.find_words(prompt)
    if not found:
        return {}
    return {k: frozenset(v) for k, v in lex.expected(found).items() if k in CHECKED}


def missed(asked: dict, measured: dict) -> list[str]:
    """The asked attributes the measured mesh does not have."""
    return [k for k, v in asked.items() if measured.get(k) not in v]


def hem_target(kind: str, classes) -> float | None:
    """The height (m) in the middle of the hem classes ``classes`` of a garment of ``kind`` (None if unknown)."""
    group = _KIND_GROUP.get(kind)
    if group is None:
        return None
    ys = np.arange(frame().ankle_y, frame().chest_y, 0.005)
    hit = [float(y) for y in ys if _CLASSIFIERS[group](float(y)) in classes]
    return float(np.median(hit)) if hit else None


def say(attr: str, value) -> str:
    """A sleeve, hood or hem class in words: "no sleeves", "short sleeves", "a hood", "a knee hem"."""
    if attr == "sleeve":
        return "no sleeves" if value == "none" else f"{value} sleeves"
    if attr == "hood":
        return "a hood" if value in (True, "True") else "no hood"
    return f"a {value} {attr}"


def _asked(attr: str, values) -> str:
    return " or ".join(sorted(say(attr, v) for v in values))


#: What each edit gives, and why an attribute no edit gives stays missed.
EDIT_GIVES = {"remove the sleeves": "sleeve", "add sleeves": "sleeve", "add a hood": "hood",
              "remove the hood": "hood", "longer": "hem", "shorter": "hem"}
NO_EDIT = {"sleeve": "no edit changes a sleeve's length"}


def miss_message(attr: str, asked: dict, measured: dict, why: str) -> str:
    """"the words ask for no sleeves; the garment has short sleeves (why)"."""
    return f"the words ask for {_asked(attr, asked[attr])}; the garment has {say(attr, measured.get(attr))} ({why})"


def edits_for(asked: dict, measured: dict) -> tuple[list[tuple[str, float]], list[str]]:
    """``(edits, notes)``: the direction edits (name, amount) that would give the mesh the asked attributes it
    misses, and a note for each miss no edit can mend."""
    edits: list = []
    notes: list = []
    misses = missed(asked, measured)
    for attr in misses:
        want, have = asked[attr], measured.get(attr)
        target = hem_target(measured["kind"], want) if attr == "hem" else None
        if attr == "sleeve" and have is not None and (want == {"none"} or have == "none"):
            edits.append(("remove the sleeves", 1.0) if want == {"none"} else ("add sleeves", 1.0))
        elif attr == "hood":
            edits.append(("add a hood", 1.0) if True in want else ("remove the hood", 1.0))
        elif target is not None:
            steps = (float(measured["lowest"]) - target) / HEM_STEP      # > 0: the hem must come down
            steps = float(np.sign(steps) * np.clip(abs(steps), MIN_HEM_STEPS, MAX_HEM_STEPS))
            edits.append(("longer" if steps > 0 else "shorter", abs(steps)))
        elif attr != "kind" and "kind" not in misses:      # a kind is not warned about (module docstring)
            notes.append(miss_message(attr, asked, measured, NO_EDIT.get(attr, "no edit gives it")))
    return edits, notes


@dataclass
class Repair:
    """What `check_and_repair` did: the code ``z`` and ``mesh`` kept, what was ``asked``, what the first decode
    ``measured`` and the kept one ``final``, the ``edits`` applied (empty when none were needed or kept) and
    ``messages`` for what is still missed."""

    z: np.ndarray
    mesh: object
    asked: dict
    measured: dict
    final: dict
    edits: list = field(default_factory=list)
    tried: list = field(default_factory=list)
    messages: list = field(default_factory=list)
    skipped: str | None = None

    @property
    def repaired(self) -> bool:
        return bool(self.edits)

    def record(self) -> dict:
        """JSON-ready (report.json's ``check``)."""
        def clean(m):
            return None if m is None else {k: m[k] for k in (*CHECKED, "lowest", "reach") if k in m}
        return {"asked": {k: sorted(map(str, v)) for k, v in self.asked.items()}, "measured": clean(self.measured),
                "final": clean(self.final), "edits": self.edits, "tried": self.tried, "messages": self.messages,
                "skipped": self.skipped}


def _score(asked: dict, measured: dict) -> set:
    return {k for k in asked if measured.get(k) in asked[k]}


def check_and_repair(z, prompt: str, decode, directions=None, mesh=None, rounds: int = ROUNDS) -> Repair:
    """The code ``z`` of ``prompt`` checked and, if need be, mended (module docstring).  ``decode(z) -> mesh``
    decodes at the caller's resolution; ``mesh``: the first decode when the caller already has it;
    ``directions``: a `wordrobe_lite.latent.directions.Directions` of the latent model (None: check only);
    ``rounds``: how many edited decodes to try at most (`ROUNDS`)."""
    z = np.asarray(z, np.float64)
    asked = asked_attributes(prompt)
    mesh = decode(z) if mesh is None else mesh
    if not asked or len(mesh.faces) == 0:
        return Repair(z, mesh, asked, None, None, skipped="no attribute asked" if not asked else "empty mesh")
    m0 = shape_attributes(mesh)
    if not missed(asked, m0):
        return Repair(z, mesh, asked, m0, m0)
    if directions is None:
        edits, notes = edits_for(asked, m0)
        return Repair(z, mesh, asked, m0, m0, messages=notes + _edit_notes(edits, asked, m0),
                      skipped="no edit directions for this latent model" if edits else None)
    best_z, best_mesh, best_m = z, mesh, m0
    kept: list = []
    tried: list = []
    refused: list = []
    for _ in range(int(rounds)):
        edits, _notes = edits_for(asked, best_m)
        z1, applied = best_z.copy(), []
        for name, amount in edits:
            try:
                e = directions.edit(z1, name, amount)
            except ValueError as exc:       # an edit of another kind's part (sleeves on a skirt)
                refused.append(f"{name}: {str(exc).split(';')[0]}")
                continue
            z1 = e.z
            applied.append({"edit": name, "amount": round(float(amount), 3)})
        if not applied:
            break
        tried.extend(applied)
        try:
            mesh1 = decode(z1)
        except ValueError:                  # the edited code decoded to nothing
            mesh1 = None
        m1 = shape_attributes(mesh1) if mesh1 is not None and len(mesh1.faces) else {}
        if _score(asked, m1) > _score(asked, best_m):      # more of what was asked, nothing lost
            best_z, best_mesh, best_m = z1, mesh1, m1
            kept.extend(applied)
            if not missed(asked, best_m):
                break
        else:
            break
    edits, notes = edits_for(asked, best_m)
    msgs = notes + _edit_notes(edits, asked, best_m, tried=bool(tried)) + list(dict.fromkeys(refused))
    return Repair(best_z, best_mesh, asked, m0, best_m, edits=kept, tried=tried, messages=msgs)


def _edit_notes(edits, asked, measured, tried: bool = False) -> list[str]:
    """A message for each miss an edit could mend but did not (or, without directions, was not tried)."""
    out = []
    for name, _ in edits:
        why = (f"the edit {name!r} was tried and did not give it: no training garment is quite like it" if tried
               else f"the edit {name!r} could give it, but this latent model has no edit directions")
        out.append(miss_message(EDIT_GIVES[name], asked, measured, why))
    return list(dict.fromkeys(out))
