"""The model files of ``MLP_map`` (a CLIP-like embedding -> a garment latent; notebook 03_text_to_garment).

The network and the identities a model file stores are `wordrobe_lite.text.map_net`.

A model file (``torch.load(weights_only=True)``; the shipped ``wordrobe_lite/assets/mapping_default.pt``,
`DEFAULT_ASSET`, written by `export_asset` from a run of ``wordrobe train mapping`` by
``bash experiments/train_mapping.sh``) holds ``format`` `ASSET_FORMAT`, ``version`` `ASSET_VERSION`, ``config``
(`MappingConfig.to_dict`), ``seed``, ``model`` (state dict, fp16 by default), ``embedder`` and ``latent``
(identities), ``in_dim``, ``latent_dim`` and ``info`` (steps, MSE on held-out garments, data), and, since the
retrieval prior (`wordrobe_lite.text.prior`), ``bank`` (the training garments' latents and caption embeddings) and
``prior`` (`PriorConfig`).  A file without a bank maps as the paper does (mode "none").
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
from .prior import Bank, PriorConfig, Retrieval, nearest, retrieve

ASSET_FORMAT = "wordrobe_lite.mapping_asset"
ASSET_VERSION = 1
#: The shipped mapping, inside the package (made by `SHIP_COMMAND`).
DEFAULT_ASSET = ASSETS / "mapping_default.pt"


# ----------------------------------------------------------------------------------------------- model files
class Mapping:
    """A trained mapping: ``net`` (`MLPMap`, eval mode), ``config``, ``embedder`` and ``latent`` identities.

    ``mapping(psi)`` maps (N, D) embeddings (a tensor or array) to (N, L) latents as a float64 numpy array: the
    paper's MLP_map.  `text_code` and `image_code` apply the prior (``bank``, ``prior``) on top.
    """

    def __init__(self, net, config: MappingConfig, embedder: dict, latent: dict, seed: int = 0,
                 info: dict | None = None, source: str = "", bank: Bank | None = None,
                 prior: PriorConfig | None = None):
        self.net = net.eval()
        for p in self.net.parameters():
            p.requires_grad_(False)
        self.config, self.embedder, self.latent = config, dict(embedder), dict(latent)
        self.seed, self.info, self.source = int(seed), dict(info or {}), str(source)
        self.bank = bank
        self.prior = prior or PriorConfig(mode="retrieval" if bank is not None else "none")
        if self.prior.mode != "none" and bank is None:
            raise ValueError(f"the prior mode {self.prior.mode!r} needs a bank of training garments; this mapping "
                             f"has none (re-export it with `{SHIP_COMMAND}`) or use mode 'none'")

    def __call__(self, psi):
        x = torch.as_tensor(np.asarray(psi, dtype=np.float32) if not torch.is_tensor(psi) else psi).float()
        single = x.ndim == 1
        x = x.reshape(1, -1) if single else x
        if x.shape[-1] != self.net.in_dim:
            raise ValueError(f"the mapping takes {self.net.in_dim}-d embeddings, got {x.shape[-1]}")
        with torch.no_grad():
            z = self.net(x).double().numpy()
        return z[0] if single else z

    def _mode(self, mode: str | None) -> PriorConfig:
        if mode is None:
            return self.prior
        cfg = PriorConfig(mode, self.prior.k, self.prior.temperature, self.prior.lexicon)
        if cfg.mode != "none" and self.bank is None:
            raise ValueError(f"the prior {cfg.mode!r} needs a bank of training garments, and {self.name} has none; "
                             f"re-export it with `{SHIP_COMMAND}` or use --prior none")
        return cfg

    def text_code(self, psi, mode: str | None = None, prompt: str | None = None) -> Retrieval:
        """The code of a prompt's text embedding ``psi`` (D,) under the prior (`wordrobe_lite.text.prior`;
        ``mode`` overrides the mapping's own: "retrieval", "nearest" or "none", the paper's MLP_map alone); the
        ``prompt`` itself lets the retrieval use the lexicon's known words."""
        cfg = self._mode(mode)
        if cfg.mode == "retrieval":                     # words against captions: MLP_map is not needed
            return retrieve(self.bank, psi, cfg, prompt)
        z = self(psi)
        if cfg.mode == "nearest":
            return nearest(self.bank, z, cfg)
        return Retrieval(np.asarray(z, np.float64), np.zeros(0, np.int64), np.zeros(0), "none")

    def image_code(self, psi, mode: str | None = None) -> Retrieval:
        """The code of a picture's image embedding: MLP_map, moved onto the nearest training codes when the mapping
        has a prior (a picture has no words to retrieve captions by; "retrieval" means "nearest" here)."""
        cfg = self._mode(mode)
        z = self(psi)
        if cfg.mode == "none":
            return Retrieval(np.asarray(z, np.float64), np.zeros(0, np.int64), np.zeros(0), "none")
        return nearest(self.bank, z, cfg)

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
                "seed": self.seed, "embedder": dict(self.embedder), "latent": dict(self.latent),
                "prior": self.prior.to_dict(), "bank_garments": 0 if self.bank is None else len(self.bank)}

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
    bank = Bank.from_state(state["bank"]) if state.get("bank") else None
    prior = PriorConfig.from_dict(state["prior"]) if state.get("prior") else None
    m = Mapping(net, config, state["embedder"], state["latent"], int(state.get("seed", 0)), state.get("info"),
                "pretrained" if Path(state["source"]) == DEFAULT_ASSET else state["source"], bank, prior)
    return m.check(embedder, space)


def export_asset(run, out=DEFAULT_ASSET, dtype: str = "float16", info: dict | None = None, bank: Bank | None = None,
                 prior: PriorConfig | None = None) -> Path:
    """Write a finished training run as a small model file (fp16 weights by default, the standardisation buffers
    ``latent_*`` in float32), atomically; with ``bank``, the retrieval prior's training garments and ``prior``
    (default `PriorConfig()`) go in too."""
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
                 "result": ckpt["result"], "pairs": ckpt.get("pairs", {}), **dict(info or {})},
        **({"bank": bank.state(), "prior": (prior or PriorConfig()).to_dict()} if bank is not None else {})})


def export_mapping_onnx(mapping: Mapping, path) -> Path:
    """The mapping as ONNX: input ``embedding`` (N, D) float32, output ``latent`` (N, L) (`onnx_export`; a plain
    MLP, so the fast TorchScript exporter is tried first)."""
    return export_onnx(mapping.net, (torch.randn(2, mapping.net.in_dim),), path, input_names=("embedding",),
                       output_names=("latent",), exporter="torchscript")
