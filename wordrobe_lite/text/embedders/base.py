"""The embedder protocol: text and images into one space of unit vectors (notebook 03).

WordRobe (Srivastava et al., ECCV 2024) maps CLIP embeddings (Radford et al. 2021) of prompts and renders to garment
latents.  Here every backend is an `Embedder`:

* ``embed_text(list[str]) -> (N, D)`` and ``embed_image(list[image]) -> (N, D)`` float32 tensors of unit vectors in
  the same space, computed in batches under ``torch.no_grad``;
* ``identity()``: ``{"name", "version", "dim", "centred"}``.  Whatever stores embeddings or is trained on them (the
  mapping network) keeps this dict and calls `check_identity` when it is loaded, so that a mapping trained with one
  embedder refuses to run with another (`EmbedderMismatch`, a ValueError that names both).

**The modality gap** (Liang et al. 2022): contrastive training leaves text and image embeddings in two separate
cones, so a network trained on image embeddings and queried with text embeddings (WordRobe's weakly supervised
mapping) sees inputs from elsewhere.  An embedder may therefore hold one mean per modality, ``text_mean`` and
``image_mean``; with ``centred=True`` (the default when means exist) each embedding becomes
``normalize(e - mean_of_its_modality)``, which puts both cones around the origin.  The shipped "minilm-lit" weights
carry means measured on their training renders and captions; "clip" has none until `Embedder.set_means` is called.

The backends (`wordrobe_lite.text.embedders.minilm_lit.MiniLMLiT`, `wordrobe_lite.text.embedders.clip.ClipEmbedder`) subclass
`Embedder`; `wordrobe_lite.text.embedders.factory.load_embedder` picks one by name.
"""
from __future__ import annotations

import contextlib

import numpy as np
import torch

from .images import images_to_tensor

#: The keys of an embedder identity.
IDENTITY_KEYS = ("name", "version", "dim", "centred")


class EmbedderMismatch(ValueError):
    """Something was made with one embedder and is used with another (the message names both)."""


def check_texts(texts) -> list[str]:
    """``texts`` as a list of strings (a single string is refused: it is almost always a forgotten list)."""
    if isinstance(texts, str):
        raise ValueError("embed_text takes a list of strings; wrap a single prompt in a list: [prompt]")
    texts = list(texts)
    for t in texts:
        if not isinstance(t, str):
            raise ValueError(f"embed_text takes strings, got {type(t).__name__}")
    return texts


class Embedder:
    """Base class of the embedder backends: batching, no_grad, unit norm, centring and the identity.

    Subclasses set ``name``, ``version``, ``dim`` and ``image_size`` and implement `_text_features` (list of
    strings -> (n, D) tensor) and `_image_features` ((n, 3, S, S) float tensor in [0, 1] -> (n, D) tensor).
    """

    name: str = ""
    version: str = ""
    dim: int = 0
    image_size: int = 224

    def __init__(self, text_mean=None, image_mean=None, centred: bool | None = None, batch_size: int = 64):
        self.text_mean = self.image_mean = None
        self.centred = False
        self.batch_size = int(batch_size)
        if text_mean is not None or image_mean is not None:
            self.set_means(text_mean, image_mean, centred=True if centred is None else centred)
        elif centred:
            raise ValueError(f"{type(self).__name__} has no modality means to centre with; call set_means first")

    # -- to implement ---------------------------------------------------------------------------------------
    def _text_features(self, texts: list[str]):
        raise NotImplementedError

    def _image_features(self, pixels):
        raise NotImplementedError

    # -- the protocol ---------------------------------------------------------------------------------------
    def embed_text(self, texts, batch_size: int | None = None):
        """(N, D) float32 unit vectors of ``texts`` (a list of strings)."""
        texts = check_texts(texts)
        return self._batched(texts, self._text_features, batch_size, self.text_mean)

    def embed_image(self, images, batch_size: int | None = None):
        """(N, D) float32 unit vectors of ``images``: (H, W[, 3|4]) uint8 arrays, PIL images or file paths."""
        pixels = images_to_tensor(images, self.image_size)
        return self._batched(pixels, self._image_features, batch_size, self.image_mean)

    def _batched(self, items, fn, batch_size, mean):
        bs = int(batch_size or self.batch_size)
        if bs < 1:
            raise ValueError(f"batch_size must be >= 1, got {bs}")
        outs = []
        with torch.no_grad():
            for i in range(0, len(items), bs):
                outs.append(torch.nn.functional.normalize(fn(items[i:i + bs]).float(), dim=-1))
            e = torch.cat(outs) if outs else torch.zeros((0, self.dim))
            if self.centred and mean is not None:
                e = torch.nn.functional.normalize(e - mean, dim=-1)
        return e

    # -- modality gap ---------------------------------------------------------------------------------------
    def set_means(self, text_mean, image_mean, centred: bool | None = True) -> None:
        """Store one mean per modality (raw unit-vector embeddings averaged over a reference set) and, with
        ``centred`` (default True), centre every embedding from now on (see the module docstring)."""
        if text_mean is None or image_mean is None:
            raise ValueError("set_means needs both a text mean and an image mean")
        tm = torch.as_tensor(np.asarray(text_mean, dtype=np.float32)).reshape(-1)
        im = torch.as_tensor(np.asarray(image_mean, dtype=np.float32)).reshape(-1)
        if tm.shape != (self.dim,) or im.shape != (self.dim,):
            raise ValueError(f"modality means must have {self.dim} values, got {tuple(tm.shape)} and {tuple(im.shape)}")
        self.text_mean, self.image_mean = tm, im
        self.centred = True if centred is None else bool(centred)

    def raw(self):
        """A context manager that switches centring off inside the block (to measure the gap itself)."""
        @contextlib.contextmanager
        def ctx():
            before = self.centred
            self.centred = False
            try:
                yield self
            finally:
                self.centred = before

        return ctx()

    # -- identity -------------------------------------------------------------------------------------------
    def identity(self) -> dict:
        """``{"name", "version", "dim", "centred"}``: what a mapping network stores and checks."""
        return {"name": self.name, "version": self.version, "dim": int(self.dim), "centred": bool(self.centred)}

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.identity()})"


def check_identity(saved: dict, embedder_or_identity, what: str = "this model") -> None:
    """Raise `EmbedderMismatch` unless ``saved`` (an identity dict) equals the embedder's identity."""
    now = embedder_or_identity.identity() if hasattr(embedder_or_identity, "identity") else dict(embedder_or_identity)
    if not isinstance(saved, dict) or any(k not in saved for k in IDENTITY_KEYS):
        raise EmbedderMismatch(f"{what} has no valid embedder identity (got {saved!r}); it was not made by "
                               "wordrobe_lite's embedders or its file is damaged")
    diff = [k for k in IDENTITY_KEYS if saved[k] != now.get(k)]
    if diff:
        def fmt(d):
            return ", ".join(f"{k}={d.get(k)!r}" for k in IDENTITY_KEYS)

        raise EmbedderMismatch(f"{what} was made with the embedder {{{fmt(saved)}}} but the embedder in use is "
                               f"{{{fmt(now)}}} (they differ in {', '.join(diff)}); load the embedder it was made "
                               "with, or retrain it with this one")
