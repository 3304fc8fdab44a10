"""The real embedder backend "clip": transformers' CLIP (Radford et al. 2021), loaded offline (notebook 03).

Where the weights come from (first match wins; nothing is ever downloaded, ``local_files_only=True``):

1. the ``model_dir`` argument (a folder written by ``save_pretrained``, or a Hugging Face snapshot folder);
2. the environment variable ``WORDROBE_CLIP_MODEL`` (such a folder);
3. the Hugging Face cache (``HF_HUB_CACHE``, else ``HF_HOME/hub``, else ``~/.cache/huggingface/hub``) for the repo
   id ``model_id`` (default ``openai/clip-vit-base-patch32``).

Nothing found raises `ClipWeightsNotFound` (a FileNotFoundError) saying how to get the weights.  Images are
preprocessed here, not by CLIPProcessor (whose fast image processor would pull in torchvision): on white, padded to a
square, resized to the model's input size (bicubic) and normalised with the mean and std of the folder's
``preprocessor_config.json`` (CLIP's published values when it has none).  Text is tokenised with the folder's
CLIPTokenizer, truncated at 77 tokens.  Embeddings are the projected, L2-normalised features; there are no modality
means until `Embedder.set_means` is given some (see the modality gap in `wordrobe_lite.text.embedders.base`).
"""
from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import torch

from ...texture.generators.controlnet import hub_cache_dir
from .base import Embedder

ENV_CLIP_MODEL = "WORDROBE_CLIP_MODEL"
DEFAULT_MODEL_ID = "openai/clip-vit-base-patch32"
#: CLIP's published preprocessing statistics (used when a folder has no preprocessor_config.json).
CLIP_MEAN = (0.48145466, 0.4578275, 0.40821073)
CLIP_STD = (0.26862954, 0.26130258, 0.27577711)
MAX_TOKENS = 77


class ClipWeightsNotFound(FileNotFoundError):
    """CLIP weights are not on this machine (the message says how to get them)."""


def _how_to(model_id: str) -> str:
    return (f"To get them, on a machine with internet access run\n"
            f"    huggingface-cli download {model_id}\n"
            f"and copy its Hugging Face cache folder (~/.cache/huggingface/hub) here, pointing HF_HUB_CACHE (or HF_HOME) "
            f"at it; or save the model to a folder with\n"
            f"    python -c \"from transformers import CLIPModel, CLIPTokenizer; "
            f"CLIPModel.from_pretrained('{model_id}').save_pretrained('DIR'); "
            f"CLIPTokenizer.from_pretrained('{model_id}').save_pretrained('DIR')\"\n"
            f"and set {ENV_CLIP_MODEL}=DIR (or pass model_dir=DIR).  Without CLIP, use the embedded embedder: "
            f"load_embedder('minilm-lit').")


def resolve_model_dir(model_dir=None, model_id: str = DEFAULT_MODEL_ID) -> Path:
    """The CLIP folder to load (see the module docstring); raises `ClipWeightsNotFound`."""
    source = "argument"
    if model_dir is None and os.environ.get(ENV_CLIP_MODEL):
        model_dir, source = os.environ[ENV_CLIP_MODEL], f"${ENV_CLIP_MODEL}"
    if model_dir is not None:
        path = Path(model_dir).expanduser()
        if not (path / "config.json").is_file():
            raise ClipWeightsNotFound(f"CLIP weights not found: {source} points to {str(path)!r}, which has no "
                                      f"config.json.\n" + _how_to(model_id))
        return path
    cache = hub_cache_dir()
    try:
        from huggingface_hub import snapshot_download
        from huggingface_hub.errors import LocalEntryNotFoundError

        snap = Path(snapshot_download(model_id, cache_dir=str(cache), local_files_only=True))
        if (snap / "config.json").is_file():
            return snap
    except (ImportError, LocalEntryNotFoundError, OSError, ValueError):
        pass
    raise ClipWeightsNotFound(f"CLIP weights not found (looked for {model_id} in {cache}; ${ENV_CLIP_MODEL} is not "
                              "set).\n" + _how_to(model_id))


class ClipEmbedder(Embedder):
    """transformers' CLIPModel as an `Embedder` (see the module docstring)."""

    name = "clip"

    def __init__(self, model_dir=None, model_id: str = DEFAULT_MODEL_ID, batch_size: int = 32,
                 text_mean=None, image_mean=None, centred: bool | None = None):
        from transformers import CLIPModel, CLIPTokenizer
        from transformers.utils import logging as hf_logging

        path = resolve_model_dir(model_dir, model_id)
        verbosity, bars = hf_logging.get_verbosity(), hf_logging.is_progress_bar_enabled()
        hf_logging.set_verbosity_error()
        hf_logging.disable_progress_bar()
        try:
            self.model = CLIPModel.from_pretrained(str(path), local_files_only=True).eval()
            self.tokenizer = CLIPTokenizer.from_pretrained(str(path), local_files_only=True)
        except OSError as exc:
            raise ClipWeightsNotFound(f"{path} is not a complete CLIP folder ({exc}).\n" + _how_to(model_id)) from exc
        finally:
            hf_logging.set_verbosity(verbosity)
            if bars:
                hf_logging.enable_progress_bar()
        self.tokenizer.model_max_length = MAX_TOKENS
        cfg = self.model.config
        self.dim = int(cfg.projection_dim)
        self.image_size = int(cfg.vision_config.image_size)
        mean, std = CLIP_MEAN, CLIP_STD
        pre = path / "preprocessor_config.json"
        if pre.is_file():
            p = json.loads(pre.read_text())
            mean, std = tuple(p.get("image_mean", mean)), tuple(p.get("image_std", std))
        self._mean = torch.tensor(mean, dtype=torch.float32).view(1, 3, 1, 1)
        self._std = torch.tensor(std, dtype=torch.float32).view(1, 3, 1, 1)
        self.path = path
        # the identity names the weights, not the folder: a digest of the two projection matrices
        h = hashlib.sha256()
        for w in (self.model.text_projection.weight, self.model.visual_projection.weight):
            h.update(w.detach().float().contiguous().numpy().tobytes())
        self.version = f"clip-{self.dim}.{h.hexdigest()[:12]}"
        super().__init__(text_mean, image_mean, centred, batch_size)

    @staticmethod
    def _features(out):
        # transformers < 5 returns the projected tensor, 5 returns an output whose pooler_output is projected
        return out if torch.is_tensor(out) else out.pooler_output

    def _text_features(self, texts):
        batch = self.tokenizer(list(texts), padding=True, truncation=True, max_length=MAX_TOKENS, return_tensors="pt")
        return self._features(self.model.get_text_features(input_ids=batch["input_ids"],
                                                           attention_mask=batch["attention_mask"]))

    def _image_features(self, pixels):
        return self._features(self.model.get_image_features(pixel_values=(pixels - self._mean) / self._std))
