"""``MLP_map``: a CLIP-like embedding -> a garment latent, and the identities of the models it ties (notebook 03).

WordRobe (Srivastava et al., ECCV 2024, §3.2) learns the map from embeddings to garment latents *without text*:
it is trained on image embeddings ψ of textured renders paired with the garment's latent φ
(`wordrobe_lite.text.pairs`), and queried with the *text* embedding of a prompt, which CLIP puts near the images it
describes.  The network (§Implementation) is an MLP of 10 linear layers with a skip connection from the input to
the 4th hidden layer; it is trained with AdamW and an L1 loss (`wordrobe_lite.text.map_train`); its model files are
`wordrobe_lite.text.mapping`.

`MLPMap` (``layers`` linear layers of ``width``, ReLU; the input is concatenated to the input of hidden layer
``skip_layer``, as in DeepSDF's skip) predicts the latent standardised by the training latents' mean and standard
deviation (buffers of the module), so every latent dimension weighs alike in the loss; its last layer starts at
zero, so an untrained mapping predicts the mean garment.  ``forward`` returns latents in the latent model's units.

**Identities.**  A mapping is tied to two models, and a model file stores both:

* the embedder's identity (``Embedder.identity()``), checked with `wordrobe_lite.text.embedders.base.check_identity`;
* the latent model's identity, `latent_identity`: ``{"digest", "latent_dim", "source"}`` where ``digest`` is a
  SHA-256 (12 hex digits) over the weights and buffers (names, values rounded to float16, so a training run and the
  fp16 model file exported from it agree).  The config is left out on purpose: a field added to `LatentConfig`
  later would otherwise change the identity of every existing model.  `check_latent` raises `LatentMismatch` when they differ, naming the command that
  re-derives the mapping.
"""
from __future__ import annotations

import hashlib
from pathlib import Path

import torch
from torch import nn

from ..config import MappingConfig
from ..latent.checkpoint import DEFAULT_ASSET as LATENT_ASSET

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
