"""``MLP_map``: a CLIP-like embedding -> a garment latent, and its model files (notebook 03_text_to_garment).

WordRobe (Srivastava et al., CVPR 2024, §3.2) learns the map from embeddings to garment latents *without text*:
it is trained on image embeddings ψ of textured renders paired with the garment's latent φ
(`wordrobe_lite.text.pairs`), and queried with the *text* embedding of a prompt, which CLIP puts near the images it
describes.  The network (§Implementation) is an MLP of 10 linear layers with a skip connection from the input to
the 4th hidden layer; it is trained with AdamW and an L1 loss (`wordrobe_lite.text.map_train`).

`MLPMap` (``layers`` linear layers of ``width``, ReLU; the input is concatenated to the input of hidden layer
``skip_layer``, as in DeepSDF's skip) predicts the latent standardised by the training latents' mean and standard
deviation (buffers of the module), so every latent dimension weighs alike in the loss; its last layer starts at
zero, so an untrained mapping predicts the mean garment.  ``forward`` returns latents in the latent model's units.

**Identities.**  A mapping is tied to two models, and a model file stores both:

* the embedder's identity (``Embedder.identity()``), checked with `wordrobe_lite.text.embedder.check_identity`;
* the latent model's identity, `latent_identity`: ``{"digest", "latent_dim", "source"}`` where ``digest`` is a
  SHA-256 (12 hex digits) over the weights and buffers (names, values rounded to float16, so a training run and the
  fp16 model file exported from it agree).  The config is left out on purpose: a field added to `LatentConfig`
  later would otherwise change the identity of every existing model.  `check_latent` raises `LatentMismatch` when they differ, naming the command that
  re-derives the mapping.

A model file (``torch.load(weights_only=True)``; the shipped ``wordrobe_lite/assets/mapping_default.pt``,
`DEFAULT_ASSET`, written by `export_asset` from a run of ``wordrobe train mapping`` by
``bash experiments/train_mapping.sh``) holds ``format`` `ASSET_FORMAT`, ``version`` `ASSET_VERSION`, ``config``
(`MappingConfig.to_dict`), ``seed``, ``model`` (state dict, fp16 by default), ``embedder`` and ``latent``
(identities), ``in_dim``, ``latent_dim`` and ``info`` (steps, MSE on held-out garments, data).
"""
from __future__ import annotations

import hashlib
from pathlib import Path

import torch
from torch import nn

from .. import runs
from ..config import MappingConfig
from ..paths import ASSETS
from .map_train import CKPT_FORMAT, CKPT_VERSION, COMMAND, read_checkpoint

ASSET_FORMAT = "wordrobe_lite.mapping_asset"
ASSET_VERSION = 1
#: The shipped mapping, inside the package (made by `SHIP_COMMAND`).
DEFAULT_ASSET = ASSETS / "mapping_default.pt"
#: The one command that (re-)derives the shipped mapping from the shipped latent model and embedder.
SHIP_COMMAND = "bash experiments/train_mapping.sh"
#: The keys of a latent-model identity that must agree.
LATENT_KEYS = ("digest", "latent_dim")


class LatentMismatch(ValueError):
    """A mapping trained against one latent model is used with another (the message says how to re-derive it)."""


# --------------------------------------------------------------------------------------------------- network
class MLPMap(nn.Module):
    """``MLP_map`` (module docstring): ``(N, in_dim)`` embeddings -> ``(N, latent_dim)`` latents."""

    def __init__(self, in_dim: int, latent_dim: int, width: int = 256, layers: int = 10, skip_layer: int = 4,
                 latent_mean=None, latent_std=None):
        super().__init__()
        if layers < 2 or not 1 <= skip_layer < layers:
            raise ValueError(f"MLPMap needs layers >= 2 and 1 <= skip_layer < layers, got {layers}, {skip_layer}")
        self.in_dim, self.latent_dim, self.skip_layer = int(in_dim), int(latent_dim), int(skip_layer)
        sizes = []
        for i in range(layers):                     # hidden layers 1 .. layers-1, then the output layer
            fan_in = in_dim if i == 0 else width
            if self._skips(i):                      # paper §Implementation: the input joins the 4th hidden layer
                fan_in += in_dim
            sizes.append((fan_in, width if i < layers - 1 else latent_dim))
        self.linears = nn.ModuleList(nn.Linear(a, b) for a, b in sizes)
        for lin in self.linears[:-1]:
            nn.init.kaiming_normal_(lin.weight, nonlinearity="relu")
            nn.init.zeros_(lin.bias)
        nn.init.zeros_(self.linears[-1].weight)     # starts at the mean latent (the constant baseline)
        nn.init.zeros_(self.linears[-1].bias)
        mean = torch.zeros(latent_dim) if latent_mean is None else torch.as_tensor(latent_mean).float()
        std = torch.ones(latent_dim) if latent_std is None else torch.as_tensor(latent_std).float()
        self.register_buffer("latent_mean", mean.reshape(latent_dim).clone())
        self.register_buffer("latent_std", std.reshape(latent_dim).clone())

    def _skips(self, i: int) -> bool:
        """Whether linear layer ``i`` (0-based; hidden layer ``i + 1``) also takes the network input."""
        return i > 0 and i + 1 == self.skip_layer

    def standardised(self, x):
        """The prediction in standardised latent units, ``(z - latent_mean) / latent_std``."""
        h = x
        last = len(self.linears) - 1
        for i, lin in enumerate(self.linears):
            if self._skips(i):
                h = torch.cat([h, x], dim=-1)
            h = lin(h)
            if i < last:
                h = torch.relu(h)
        return h

    def forward(self, x):
        return self.latent_mean + self.latent_std * self.standardised(x)


def build_network(config: MappingConfig, in_dim: int, latent_dim: int, latent_mean=None, latent_std=None):
    """The `MLPMap` of ``config``."""
    return MLPMap(in_dim, latent_dim, config.width, config.layers, config.skip_layer, latent_mean, latent_std)


# ------------------------------------------------------------------------------------------------ identities
def latent_identity(space) -> dict:
    """The identity of a `wordrobe_lite.latent.space.LatentSpace` (module docstring)."""
    h = hashlib.sha256(f"latent_dim={int(space.config.latent_dim)}".encode())
    state = space.model.state_dict()
    for k in sorted(state):
        v = state[k].detach().cpu()
        h.update(k.encode())
        h.update((v.to(torch.float16) if v.is_floating_point() else v).contiguous().numpy().tobytes())
    from ..latent.checkpoint import DEFAULT_ASSET as LATENT_ASSET

    shipped = space.source is not None and Path(space.source).resolve() == LATENT_ASSET.resolve()
    source = "pretrained" if shipped else str(space.source or "")
    return {"digest": h.hexdigest()[:12], "latent_dim": int(space.config.latent_dim), "source": source}


def rederive_hint(latent_source: str = "pretrained") -> str:
    """What to run to train a mapping against a latent model again."""
    if latent_source in ("", "pretrained"):
        return f"re-derive the shipped mapping with `{SHIP_COMMAND}` (or train your own with " \
               "`wordrobe train mapping --latent pretrained --out RUN`)"
    return f"train a mapping against it with `wordrobe train mapping --latent {latent_source} --out RUN`"


def check_latent(saved: dict, space_or_identity, what: str = "this mapping") -> None:
    """Raise `LatentMismatch` unless ``saved`` (a latent identity) matches the latent model in use."""
    now = latent_identity(space_or_identity) if hasattr(space_or_identity, "model") else dict(space_or_identity)
    if not isinstance(saved, dict) or any(k not in saved for k in LATENT_KEYS):
        raise LatentMismatch(f"{what} has no valid latent-model identity (got {saved!r}); {rederive_hint()}")
    diff = [k for k in LATENT_KEYS if saved[k] != now.get(k)]
    if diff:
        raise LatentMismatch(
            f"{what} was trained against the latent model {saved['digest']} ({saved.get('source') or '?'}, "
            f"{saved['latent_dim']}-d) but the latent model in use is {now.get('digest')} "
            f"({now.get('source') or '?'}, {now.get('latent_dim')}-d); its latents mean nothing to this decoder: "
            f"{rederive_hint(now.get('source', 'pretrained'))}")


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
        import numpy as np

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
        from .embedder import check_identity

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
    from .onnx_export import export_onnx

    return export_onnx(mapping.net, (torch.randn(2, mapping.net.in_dim),), path, input_names=("embedding",),
                       output_names=("latent",), exporter="torchscript")
