"""A retrieval prior over the training garments: words -> the latents of garments whose captions say them (notebook 03).

**Why.**  ``MLP_map`` is trained with an L1 (or L2) loss, so for a prompt that fits many garments it predicts the
*mean* of their codes.  A mean of trouser and skirt codes is no garment: it decodes with a membrane between the
legs.  Measured on the shipped models (``experiments/text2garment_eval.py``, results/text2garment.md), the mapped
code of a prompt lies farther from every training code than the training codes lie from each other, and decoding
the nearest training code instead parts the legs.  A prior keeps generated codes on the garment manifold.

**The bank** (`Bank`): the mapping's training garments (`wordrobe_lite.text.pairs`: all 19 categories), each with
its latent φ, its captions' text embeddings (unit vectors of the embedder the mapping was trained with), its
category and its design parameters.  It is stored in the mapping's model file.  φ is the garment's *fitted* code
(`fitted_bank`: `wordrobe_lite.latent.fit.fit_code` from the encoder's code, ``BANK_FIT_STEPS`` steps, the first
``BANK_PER_CATEGORY`` training garments of each category), not the encoder's: the encoder reconstructs unseen
categories at about twice the fitted chamfer distance, and a generated garment is only as good as the codes it
mixes.

**Modes** (`PriorConfig.mode`):

* ``"none"``: the paper: ``z = MLP_map(ψ)``;
* ``"nearest"``: ``MLP_map(ψ)`` replaced by the softmax-weighted mean of its ``k`` nearest bank codes *of the
  nearest code's category* (a projection onto the manifold near the mapped code);
* ``"retrieval"`` (the default for text): the prompt's text embedding is compared with every training caption
  (cosine; a garment scores its best caption), and ``z`` is the softmax-weighted (``temperature``) mean of the
  codes of the ``k`` best garments of the best garment's category.  Text is compared with text, in the locked
  text tower's own space, so words no caption used can still land near the captions that mean the same.  A picture
  has no words: it uses ``"nearest"``.

**Known words** (``lexicon=True``, the default): the garment lexicon (`wordrobe_lite.garments.lexicon`) knows what
its words ask for, so before ranking, the bank is narrowed to the garments that fit the most of the prompt's
lexicon words ("jeans": trousers; "knee-length": a knee-length hem), nouns counting double (`lexicon_mask`).  Words
the lexicon does not know only move the ranking.  The lexicon is a dictionary, not training data: its held-out
words are in no caption, so ``lexicon=False`` on held-out words measures what the learned path alone makes of words
it never saw (``experiments/text2garment_eval.py`` reports both).

`Retrieval` records which training garments a code came from (garment.json's ``prior``).
"""
from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np
import torch
from tqdm.auto import tqdm

from .. import fileio
from ..garments import lexicon as lex
from ..latent.fit import fit_code

PRIOR_MODES = ("none", "nearest", "retrieval")
#: Fitting steps and garments per category of the shipped bank (`fitted_bank`).
BANK_FIT_STEPS = 60
BANK_PER_CATEGORY = 24


@dataclass(frozen=True)
class PriorConfig:
    """How a prompt or picture becomes a code (module docstring)."""

    mode: str = "retrieval"
    k: int = 8
    temperature: float = 0.02
    lexicon: bool = True

    def __post_init__(self):
        if self.mode not in PRIOR_MODES:
            raise ValueError(f"unknown prior mode {self.mode!r}; choose one of {', '.join(PRIOR_MODES)}")
        if int(self.k) < 1:
            raise ValueError(f"the prior's k must be at least 1, got {self.k}")
        if not float(self.temperature) > 0:
            raise ValueError(f"the prior's temperature must be positive, got {self.temperature}")

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict | None) -> PriorConfig:
        return cls(**{k: v for k, v in (d or {}).items() if k in cls.__dataclass_fields__})


@dataclass
class Bank:
    """The training garments a prior may land on: ``phi`` (G, L), ``text`` (G, C, D) unit caption embeddings,
    ``category`` (G,) index into ``categories``, ``ids`` (G,), ``params`` (G,) dicts."""

    phi: np.ndarray
    text: np.ndarray
    category: np.ndarray
    categories: list
    ids: np.ndarray
    params: list = field(default_factory=list)

    def __post_init__(self):
        self.phi = np.asarray(self.phi, np.float32)
        t = np.asarray(self.text, np.float32)
        t = t[:, None] if t.ndim == 2 else t
        self.text = t / np.maximum(np.linalg.norm(t, axis=-1, keepdims=True), 1e-12)
        self.category = np.asarray(self.category, np.int64)
        self.ids = np.asarray(self.ids, dtype=str)
        if not (len(self.phi) == len(self.text) == len(self.category) == len(self.ids)) or len(self.phi) == 0:
            raise ValueError("a prior bank needs one latent, caption embeddings, category and id per garment")

    def __len__(self) -> int:
        return int(len(self.phi))

    @classmethod
    def from_pairs(cls, pairs) -> Bank:
        """The training garments of `wordrobe_lite.text.pairs.Pairs` (held-out garments left out)."""
        tr = pairs.train()
        return cls(tr.phi, tr.text, tr.category, list(pairs.categories), tr.ids, list(tr.params))

    def state(self) -> dict:
        """Plain tensors and lists for a model file (caption embeddings in fp16)."""
        return {"phi": torch.from_numpy(self.phi.copy()), "text": torch.from_numpy(self.text.astype(np.float16)),
                "category": torch.from_numpy(self.category.copy()), "categories": list(self.categories),
                "ids": [str(i) for i in self.ids], "params": [json.dumps(p, sort_keys=True) for p in self.params]}

    @classmethod
    def from_state(cls, s: dict) -> Bank:
        return cls(s["phi"].float().numpy(), s["text"].float().numpy(), s["category"].numpy(), list(s["categories"]),
                   np.asarray(s["ids"], dtype=str), [json.loads(p) for p in s.get("params", [])])

    def category_of(self, i: int) -> str:
        return str(self.categories[int(self.category[int(i)])])

    @cached_property
    def spacing(self) -> float:
        """The median distance from a training code to its nearest other one (the scale of `manifold_distance`)."""
        phi = self.phi.astype(np.float64)
        sq = (phi ** 2).sum(1)
        dd = np.sqrt(np.maximum(sq[:, None] + sq[None] - 2 * phi @ phi.T, 0.0))
        np.fill_diagonal(dd, np.inf)
        return float(np.median(dd.min(1)))

    @cached_property
    def attributes(self) -> list[dict]:
        """`lexicon.attributes` of every garment (what the lexicon's words are checked against)."""
        return [lex.attributes(self.category_of(i), self.params[i]) for i in range(len(self))]


def fitted_bank(pairs, refs: dict, space, steps: int = BANK_FIT_STEPS, per_category: int = BANK_PER_CATEGORY,
                cache=None, shard: tuple = (0, 1), dataset=None, progress: bool = False) -> Bank | None:
    """The bank of the first ``per_category`` training garments of each category of ``pairs``, each code fitted
    (``steps`` of `fit_code` from the pairs' encoder code ``phi``).  ``refs``: id -> `pairs.GarmentRef` (how to
    rebuild each mesh); ``cache``: a folder of one ``<id>.npz`` per fitted code, written atomically, so that a run
    resumes and several processes can share the work (``shard=(i, n)``: this process fits every n-th garment from
    the i-th).  Returns None while garments of other shards are still missing from the cache."""
    tr = pairs.train()
    keep = np.concatenate([np.nonzero(tr.category == c)[0][: int(per_category)] for c in np.unique(tr.category)])
    keep.sort()
    i0, n = int(shard[0]), int(shard[1])
    codes: dict = {}
    for j, g in enumerate(tqdm(keep, desc="fitting the bank's codes", disable=not progress)):
        gid = str(tr.ids[g])
        path = None if cache is None else Path(cache) / f"{gid}.npz"
        if path is not None and path.is_file():
            with np.load(path) as f:
                codes[g] = f["code"]
            continue
        if j % n != i0:
            continue
        mesh = refs[gid].load(dataset)[0]
        z = np.asarray(fit_code(space, mesh, z0=tr.phi[g], steps=int(steps), seed=0).code, np.float32)
        if path is not None:
            fileio.write_npz(path, {"code": z})
        codes[g] = z
    if len(codes) < len(keep):
        return None
    return Bank(np.stack([codes[g] for g in keep]), tr.text[keep], tr.category[keep], list(pairs.categories),
                tr.ids[keep], [tr.params[g] for g in keep])


def lexicon_mask(bank: Bank, prompt: str) -> tuple[np.ndarray, list[str]]:
    """(G,) the garments that fit the most of the lexicon words in ``prompt`` (nouns count double), and those
    words; all garments when the prompt holds none (or the bank has no design parameters)."""
    found = lex.find_words(prompt)
    if not found or len(bank.params) != len(bank):
        return np.ones(len(bank), bool), []
    cats = [bank.category_of(i) for i in range(len(bank))]
    score = np.zeros(len(bank))
    for t in found:
        w = lex.word(t)
        fits = np.array([w.fits(c, a) for c, a in zip(cats, bank.attributes)], float)
        score += (2.0 if w.part == "noun" else 1.0) * fits
    return score == score.max(), found


@dataclass(frozen=True)
class Retrieval:
    """A code from the prior: ``z`` (L,), the bank ``indices`` it mixes with their ``weights``, and the ``mode``."""

    z: np.ndarray
    indices: np.ndarray
    weights: np.ndarray
    mode: str

    def record(self, bank: Bank) -> dict:
        """JSON-ready: mode, and the training garments (id, category, weight) the code came from."""
        return {"mode": self.mode, "garments": [
            {"id": str(bank.ids[i]), "category": bank.category_of(i), "weight": round(float(w), 4)}
            for i, w in zip(self.indices, self.weights)]}


def _mix(bank: Bank, scores: np.ndarray, k: int, temperature: float, mode: str, allowed=None) -> Retrieval:
    """Softmax-weighted mean of the ``k`` best-scoring (``allowed``) garments of the best garment's category."""
    if allowed is not None:
        scores = np.where(allowed, scores, -np.inf)
    best = int(np.argmax(scores))
    same = np.nonzero((bank.category == bank.category[best]) & np.isfinite(scores))[0]
    top = same[np.argsort(-scores[same], kind="stable")[: int(k)]]
    w = np.exp((scores[top] - scores[top].max()) / float(temperature))
    w = w / w.sum()
    z = (w[:, None] * bank.phi[top].astype(np.float64)).sum(0)
    return Retrieval(z, top, w, mode)


def caption_scores(bank: Bank, psi) -> np.ndarray:
    """(G,) cosine similarity of the text embedding ``psi`` to each garment's best caption."""
    v = np.asarray(psi, np.float32).reshape(-1)
    v = v / max(float(np.linalg.norm(v)), 1e-12)
    return (bank.text @ v).max(axis=1).astype(np.float64)


def retrieve(bank: Bank, psi, config: PriorConfig = PriorConfig(), prompt: str | None = None) -> Retrieval:
    """The ``"retrieval"`` code of a prompt's text embedding ``psi`` (module docstring); with ``prompt`` and
    ``config.lexicon``, among the garments that fit its lexicon words (`lexicon_mask`)."""
    allowed = lexicon_mask(bank, prompt)[0] if prompt is not None and config.lexicon else None
    return _mix(bank, caption_scores(bank, psi), config.k, config.temperature, "retrieval", allowed)


def nearest(bank: Bank, z, config: PriorConfig = PriorConfig()) -> Retrieval:
    """The ``"nearest"`` code: a mapped code ``z`` (L,) replaced by the mean of its nearest bank codes (weights by
    squared distance over the bank's mean squared spread, at ``temperature``)."""
    z = np.asarray(z, np.float64).reshape(-1)
    d2 = ((bank.phi.astype(np.float64) - z) ** 2).sum(1)
    spread = float(((bank.phi - bank.phi.mean(0)) ** 2).sum(1).mean())
    return _mix(bank, -d2 / max(spread, 1e-12), config.k, config.temperature, "nearest")


def manifold_distance(bank: Bank, z) -> dict:
    """How far ``z`` lies from the training codes: its distance to the nearest one, and that distance over the
    median nearest-neighbour distance among the training codes themselves (1 = as close as garments are to each
    other)."""
    d = np.sqrt(((bank.phi.astype(np.float64) - np.asarray(z, np.float64).reshape(-1)) ** 2).sum(1))
    return {"nearest": float(d.min()), "ratio": float(d.min() / max(bank.spacing, 1e-12)),
            "nearest_id": str(bank.ids[int(d.argmin())])}
