"""The model files of ``MLP_map`` (a CLIP-like embedding -> a garment latent; notebook 03_text_to_garment).

The network and the identities a model file stores are `wordrobe_lite.text.map_net`.

A model file (``torch.load(weights_only=True)``; the shipped ``wordrobe_lite/assets/mapping_default.pt``,
`DEFAULT_ASSET`, written by `export_asset` from a run of ``wordrobe train mapping`` by
``bash experiments/train_mapping.sh``) holds ``format`` `ASSET_FORMAT`, ``version`` `ASSET_VERSION`, ``config``
(`MappingConfig.to_dict`), ``seed``, ``model`` (state dict, fp16 by default), ``embedder`` and ``latent``
(identities), ``in_dim``, ``latent_dim`` and ``info`` (steps, MSE on held-out garments, data).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from .. import runs
from ..config import MappingConfig
from ..paths import ASSETS
from .embedders.base import check_identity
from .embedders.onnx_export import export_onnx
from .map_net import SHIP_COMMAND, build_network, check_latent
from .map_train import CKPT_FORMAT, CKPT_VERSION, COMMAND, read_checkpoint

ASSET_FORMAT = "wordrobe_lite.mapping_asset"
ASSET_VERSION = 1
#: The shipped mapping, inside the package (made by `SHIP_COMMAND`).
DEFAULT_ASSET = ASSETS / "mapping_default.pt"


# ----------------------------------------------------------------------------------------------- model files
class Mapping:
    """A trained mapping: ``net`` (`MLPMap`, eval mode), ``config``, ``embedder`` and ``latent`` identities.

    ``mapping(psi)`` maps (N, D) embeddings (a tensor or array) to (N, L) latents as a float64 numpy array.
    """

    def __init__(self, net, config: MappingConfig, embedder: dict, latent: dict, seed: int = 0,
                 info: dict | None = None, source: str = ""):
        self.net = net.eval()
        for p in self.net.parameters():
            p.requires_grad_(False)
        self.config, self.embedder, self.latent = config, dict(embedder), dict(latent)
        self.seed, self.info, self.source = int(seed), dict(info or {}), str(source)

    def __call__(self, psi):
        x = torch.as_tensor(np.asarray(psi, dtype=np.float32) if not torch.is_tensor(psi) else psi).float()
        single = x.ndim == 1
        x = x.reshape(1, -1) if single else x
        if x.shape[-1] != self.net.in_dim:
            raise ValueError(f"the mapping takes {self.net.in_dim}-d embeddings, got {x.shape[-1]}")
        with torch.no_grad():
            z = self.net(x).double().numpy()
        return z[0] if single else z

    @property
    def name(self) -> str:
        """How messages name this mapping."""
        if self.source == "pretrained":
            return f"the shipped mapping {DEFAULT_ASSET.name}"
        return f"the mapping {self.source or '(in memory)'}"

    def check(self, embedder=None, space=None) -> "Mapping":
        """Raise `EmbedderMismatch` / `LatentMismatch` unless this mapping was trained with these models."""
        what = self.name
        if embedder is not None:
            check_identity(self.embedder, embedder, what=what)
        if space is not None:
            check_latent(self.latent, space, what=what)
        return self

    def identity(self) -> dict:
        """What a garment made with this mapping records: source, supervision, loss, seed and both identities."""
        return {"source": self.source, "supervision": self.config.supervision, "loss": self.config.loss,
                "seed": self.seed, "embedder": dict(self.embedder), "latent": dict(self.latent)}

    def __repr__(self) -> str:
        return (f"Mapping({self.source!r}, {self.config.supervision}/{self.config.loss}, embedder "
                f"{self.embedder.get('name')} {self.embedder.get('version')}, latent {self.latent.get('digest')})")


def _missing_default() -> FileNotFoundError:
    return FileNotFoundError(f"the shipped mapping {DEFAULT_ASSET} does not exist yet; make it with `{SHIP_COMMAND}` "
                             "(it trains MLP_map against the shipped latent model and embedder), or pass "
                             "--mapping RUN from `wordrobe train mapping`")


def read_mapping_state(path=None) -> dict:
    """The state dict of a model file, a run folder of ``wordrobe train mapping`` (or its checkpoint), or the
    shipped asset (None / "pretrained"); weights come back as float32."""
    if path is None or str(path) == "pretrained":
        if not DEFAULT_ASSET.is_file():
            raise _missing_default()
        path = DEFAULT_ASSET
    state = runs.read_model(path, ASSET_FORMAT, ASSET_VERSION, "mapping", COMMAND, CKPT_FORMAT, CKPT_VERSION)
    if state["format"] == CKPT_FORMAT:
        state["info"] = {"steps": int(state["step"]), "train_s": round(float(state.get("train_s", 0.0)), 1),
                         "result": state.get("result"), "pairs": state.get("pairs", {})}
    return state


def load_mapping(path=None, embedder=None, space=None) -> Mapping:
    """A `Mapping` from a model file, a run folder or the shipped asset (None); with ``embedder`` and/or ``space``
    given, their identities are checked (`EmbedderMismatch`, `LatentMismatch`)."""
    state = read_mapping_state(path)
    config = MappingConfig.from_dict(state["config"])
    net = build_network(config, int(state["in_dim"]), int(state["latent_dim"]))
    net.load_state_dict(state["model"])
    m = Mapping(net, config, state["embedder"], state["latent"], int(state.get("seed", 0)), state.get("info"),
                "pretrained" if Path(state["source"]) == DEFAULT_ASSET else state["source"])
    return m.check(embedder, space)


def export_asset(run, out=DEFAULT_ASSET, dtype: str = "float16", info: dict | None = None) -> Path:
    """Write a finished training run as a small model file (fp16 weights by default, the standardisation buffers
    ``latent_*`` in float32), atomically."""
    runs.check_dtype(dtype)
    ckpt = read_checkpoint(run)
    if int(ckpt["step"]) < int(MappingConfig.from_dict(ckpt["config"]).steps) or ckpt.get("result") is None:
        raise ValueError(f"{run} is not finished; finish it with `wordrobe train mapping ... --resume`")
    return runs.write_model(out, ASSET_FORMAT, ASSET_VERSION, {
        "config": ckpt["config"], "seed": int(ckpt["seed"]), "model": runs.cast_weights(ckpt["model"], dtype,
                                                                                        keep=("latent_",)),
        "embedder": ckpt["embedder"], "latent": ckpt["latent"], "in_dim": int(ckpt["in_dim"]),
        "latent_dim": int(ckpt["latent_dim"]),
        "info": {"steps": int(ckpt["step"]), "train_s": round(float(ckpt.get("train_s", 0.0)), 1),
                 "result": ckpt["result"], "pairs": ckpt.get("pairs", {}), **dict(info or {})}})


def export_mapping_onnx(mapping: Mapping, path) -> Path:
    """The mapping as ONNX: input ``embedding`` (N, D) float32, output ``latent`` (N, L) (`onnx_export`; a plain
    MLP, so the fast TorchScript exporter is tried first)."""
    return export_onnx(mapping.net, (torch.randn(2, mapping.net.in_dim),), path, input_names=("embedding",),
                       output_names=("latent",), exporter="torchscript")
