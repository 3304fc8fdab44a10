"""The embedded default embedder "minilm-lit" and its model files (notebook 03).

A locked all-MiniLM-L6-v2 text tower and a small CNN image tower trained to meet it (`wordrobe_lite.text.embedders.towers`;
LiT, Zhai et al. 2022).  The shipped weights, ``wordrobe_lite/assets/embedder_default.pt`` (`DEFAULT_ASSET`), are
written by `export_asset` from a run of ``wordrobe train embedder`` (``experiments/train_embedder.sh``).

A model file holds (``torch.load(weights_only=True)``: plain tensors and containers): ``format`` `ASSET_FORMAT`,
``version`` `ASSET_VERSION`, ``config`` (`EmbedderConfig.to_dict`), ``seed``, ``model`` (image-tower weights, fp16 by
default), ``logit_scale``, ``means`` (``text`` and ``image``: the modality means of the training renders and
captions, see the modality gap in `wordrobe_lite.text.embedders.base`), ``text_tower`` (which MiniLM) and ``info``.

The identity's ``version`` is ``"<ASSET_VERSION>.<12 hex digits>"``: a SHA-256 of the weights as used (float32),
the means and the text tower's name, so any retraining gives a new identity.
"""
from __future__ import annotations

import hashlib
from pathlib import Path

import torch

from ... import runs
from ...config import EmbedderConfig
from ...paths import ASSETS
from .base import Embedder
from .lit import CKPT_FORMAT, CKPT_VERSION, COMMAND, read_checkpoint
from .onnx_export import export_onnx
from .towers import TEXT_DIM, image_tower_from_config, text_tower

ASSET_FORMAT = "wordrobe_lite.embedder_asset"
ASSET_VERSION = 1
#: The shipped default weights, inside the package.
DEFAULT_ASSET = ASSETS / "embedder_default.pt"


def weights_digest(model_state: dict, means: dict | None, text_tag: str) -> str:
    """12 hex digits of SHA-256 over the float32 weights (sorted by name), the modality means and the text tower."""
    h = hashlib.sha256(text_tag.encode())
    for k in sorted(model_state):
        v = model_state[k]
        h.update(k.encode())
        h.update((v.float() if v.is_floating_point() else v).contiguous().numpy().tobytes())
    for k in ("text", "image"):
        if means and means.get(k) is not None:
            h.update(torch.as_tensor(means[k]).float().contiguous().numpy().tobytes())
    return h.hexdigest()[:12]


class MiniLMLiT(Embedder):
    """The "minilm-lit" backend: ``MiniLMLiT.load()`` gives the shipped weights (see the module docstring)."""

    name = "minilm-lit"
    dim = TEXT_DIM

    def __init__(self, tower, means: dict | None = None, centred: bool | None = None, config: EmbedderConfig | None = None,
                 logit_scale: float | None = None, info: dict | None = None, source: str = "", text=None):
        self.tower = tower.eval()
        for p in self.tower.parameters():
            p.requires_grad_(False)
        self.text = text or text_tower()
        self.image_size = int(tower.image_size)
        self.config = config
        self.logit_scale = logit_scale
        self.info = dict(info or {})
        self.source = str(source)
        self.seed = None          # the training seed, when loaded from a file
        means = means or {}
        super().__init__(means.get("text"), means.get("image"), centred)
        self.version = f"{ASSET_VERSION}.{weights_digest(tower.state_dict(), means, self.text.tag)}"

    def _text_features(self, texts):
        return self.text(texts)

    def _image_features(self, pixels):
        return self.tower(pixels)

    @classmethod
    def load(cls, weights=None, centred: bool | None = None, batch_size: int = 64) -> "MiniLMLiT":
        """From a model file, a training run folder (or its checkpoint) or None / "pretrained" (the shipped
        weights); ``centred`` defaults to True when the file has modality means."""
        state = read_weights(weights)
        config = EmbedderConfig.from_dict(state["config"])
        tower = image_tower_from_config(config)
        tower.load_state_dict(state["model"])
        emb = cls(tower, state.get("means"), centred, config, state.get("logit_scale"), state.get("info"),
                  state.get("source", ""))
        emb.batch_size = int(batch_size)
        emb.seed = state.get("seed")
        return emb


def read_weights(weights=None) -> dict:
    """``{"config", "model" (float32), "means", "logit_scale", "seed", "info", "source"}`` from a model file, a run
    folder of ``wordrobe train embedder`` or its checkpoint, or the shipped asset (None or "pretrained")."""
    if weights is None or str(weights) == "pretrained":
        path = DEFAULT_ASSET
        if not path.is_file():
            raise FileNotFoundError(f"the shipped embedder weights {path} are missing; reinstall wordrobe_lite or "
                                    "train them: bash experiments/train_embedder.sh")
    else:
        path = weights
    state = runs.read_model(path, ASSET_FORMAT, ASSET_VERSION, "embedder", COMMAND, CKPT_FORMAT, CKPT_VERSION)
    if state["format"] == CKPT_FORMAT and state.get("means") is None:
        raise ValueError(f"{state['source']} is an unfinished training run (no modality means yet); finish it with "
                         "`wordrobe train embedder --out RUN --resume`")
    means = {k: torch.as_tensor(v).float() for k, v in (state.get("means") or {}).items()}
    return {"config": state["config"], "model": state["model"], "means": means or None, "seed": state.get("seed"),
            "logit_scale": float(state["logit_scale"]) if state.get("logit_scale") is not None else None,
            "info": dict(state.get("info") or {}), "source": state["source"]}


def export_asset(run, out=DEFAULT_ASSET, dtype: str = "float16", info: dict | None = None) -> Path:
    """Write a finished training run as a small model file (fp16 weights by default), atomically; returns its path."""
    runs.check_dtype(dtype)
    ckpt = read_checkpoint(run)
    if ckpt.get("means") is None:
        raise ValueError(f"{run} is not finished (no modality means yet); finish it with --resume")
    return runs.write_model(out, ASSET_FORMAT, ASSET_VERSION, {
        "config": ckpt["config"], "seed": ckpt["seed"], "model": runs.cast_weights(ckpt["model"], dtype),
        "logit_scale": float(ckpt["logit_scale"]), "means": {k: v.float().clone() for k, v in ckpt["means"].items()},
        "text_tower": text_tower().tag,
        "info": {"steps": int(ckpt["step"]), "train_s": round(float(ckpt.get("train_s", 0.0)), 1),
                 "data_s": round(float(ckpt.get("data_s", 0.0)), 1),
                 "n_train_renders": int(ckpt.get("n_train_renders", 0)),
                 "n_train_garments": int(ckpt.get("n_train_garments", 0)), **dict(info or {})}})


def export_image_tower_onnx(embedder: MiniLMLiT, path, centred: bool | None = None) -> Path:
    """The image tower of ``embedder`` as ONNX: input ``pixels`` (N, 3, S, S) float32 in [0, 1], output ``embedding``
    (N, 384) unit vectors, centred as the embedder centres (or as ``centred`` says)."""
    centred = embedder.centred if centred is None else bool(centred)
    mean = embedder.image_mean if centred else None

    class ImageEncoder(torch.nn.Module):
        def __init__(self):
            super().__init__()
            self.tower = embedder.tower
            self.register_buffer("mean", torch.zeros(embedder.dim) if mean is None else mean.clone())

        def forward(self, pixels):
            return torch.nn.functional.normalize(self.tower(pixels) - self.mean, dim=-1)

    s = embedder.image_size
    return export_onnx(ImageEncoder().eval(), (torch.rand(2, 3, s, s),), path, input_names=("pixels",),
                       output_names=("embedding",))
