"""Embedder backends by name: `load_embedder` ("minilm-lit", the embedded default, or "clip"; notebook 03).

* ``"minilm-lit"`` (default, embedded, no downloads): `wordrobe_lite.text.embedders.minilm_lit.MiniLMLiT`;
* ``"clip"``: `wordrobe_lite.text.embedders.clip.ClipEmbedder`, transformers' CLIP loaded offline.
"""
from __future__ import annotations

from .base import Embedder
from .clip import ClipEmbedder
from .minilm_lit import MiniLMLiT

#: Backend names `load_embedder` knows.
BACKENDS = ("minilm-lit", "clip")


def load_embedder(name: str = "minilm-lit", **kwargs) -> Embedder:
    """An embedder backend by name (`BACKENDS`); keyword arguments go to its constructor.

    * ``"minilm-lit"``: ``weights=`` a model file of `wordrobe_lite.text.embedders.lit.export_asset`, a training run folder,
      or None for the shipped ``wordrobe_lite/assets/embedder_default.pt``; ``centred=`` (default True);
    * ``"clip"``: ``model_dir=`` a CLIP folder (else ``$WORDROBE_CLIP_MODEL``, else the Hugging Face cache);
      a missing model raises `wordrobe_lite.text.embedders.clip.ClipWeightsNotFound` saying how to get it.
    """
    key = str(name).strip().lower()
    if key == "minilm-lit":
        return MiniLMLiT.load(**kwargs)
    if key == "clip":
        return ClipEmbedder(**kwargs)
    raise ValueError(f"unknown embedder {name!r}; choose one of {', '.join(BACKENDS)}")
