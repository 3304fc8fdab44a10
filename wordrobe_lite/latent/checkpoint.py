"""The latent space's files: run folders, checkpoints and model files (notebook 01).

A run folder of `wordrobe_lite.latent.train.train_latent` holds, written atomically after every epoch:

* ``checkpoint.pt`` (`CHECKPOINT`): a dict with ``format`` `CKPT_FORMAT`, ``version`` `CKPT_VERSION`,
  ``package_version``, ``config`` (`config_to_dict`), ``seed``, ``world_size``, ``data`` (root and training ids),
  ``stage``, ``epoch``, ``completed`` stages, ``model`` and ``optimizer`` state dicts, ``rng`` (`wordrobe_lite.runs.rng_state`),
  ``history`` and ``latent_stats`` (mean/cov of the training latents once the coarse stage is done);
* ``metrics.jsonl`` (`METRICS`): one JSON record per step and per epoch;
* ``loss_curve.png`` (`CURVE`, `plot_loss_curve`).

A model file (`export_asset`, such as the shipped ``wordrobe_lite/assets/latent_default.pt``: `DEFAULT_ASSET`)
keeps only the weights (fp16 by default), config, latent statistics and ``info``.  `read_model` reads either kind;
everything is loaded with ``torch.load(weights_only=True)`` (plain tensors and containers, no pickled classes).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from .. import runs
from ..config import LatentConfig
from ..paths import ASSETS

COMMAND = "wordrobe train latent"
CKPT_FORMAT = "wordrobe_lite.latent_checkpoint"
CKPT_VERSION = 1
#: Config fields that may differ on resume (training length); every other field must match the checkpoint.
#: (Changing the length of a stage also stretches its cosine learning-rate schedule from that step on.)
RESUMABLE_FIELDS = ("epochs_coarse", "epochs_fine")


def config_to_dict(config: LatentConfig) -> dict:
    """``config`` as plain JSON values (tuples become lists): `LatentConfig.to_dict`."""
    return config.to_dict()


def config_from_dict(d: dict) -> LatentConfig:
    """Inverse of `config_to_dict` (unknown keys raise, so a newer checkpoint is not misread silently; fields
    added later take the value older checkpoints trained with): `LatentConfig.from_dict`."""
    return LatentConfig.from_dict(d, strict=True)


def read_checkpoint(path, map_location="cpu") -> dict:
    """Load a latent-space checkpoint (a run folder or its ``checkpoint.pt``), checking its format."""
    return runs.read_checkpoint(path, CKPT_FORMAT, CKPT_VERSION, "latent", COMMAND, map_location)


def legacy_config() -> dict:
    """The values of config fields added later, as checkpoints written before them were trained."""
    defaults = config_to_dict(LatentConfig())
    return {**{k: defaults[k] for k in ("stage1_target", "single_stage")}, **LatentConfig.LEGACY_DEFAULTS}


def plot_loss_curve(history: list[dict], path) -> Path:
    """Save the per-step losses (log scale, both stages) of a metrics history as a PNG (atomically)."""
    steps = [r for r in history if r.get("event") == "step"]
    x = np.arange(len(steps))
    curves = []
    for key, style in (("loss", "-"), ("dist", "--"), ("grad", ":"), ("latent", "-."), ("consist", (0, (1, 3)))):
        y = [r.get(key) for r in steps]
        if any(v is not None for v in y):
            curves.append((x, [np.nan if v is None else max(v, 1e-8) for v in y], key,
                           {"linestyle": style, "linewidth": 1.2}))
    marks = [(i - 0.5, "fine") for i in range(1, len(steps)) if steps[i]["stage"] != steps[i - 1]["stage"]]
    return runs.plot_curves(path, "latent space training", curves, log=True, marks=marks, size=(7, 3.5))


# ----------------------------------------------------------------------------------------------- model files
ASSET_FORMAT = "wordrobe_lite.latent_asset"
ASSET_VERSION = 1
#: The shipped default latent space, inside the package.
DEFAULT_ASSET = ASSETS / "latent_default.pt"


def export_asset(run, out=DEFAULT_ASSET, dtype: str = "float16", info: dict | None = None) -> Path:
    """Write a finished run as a small, self-contained model file (``LatentSpace.load``/``pretrained`` read it).

    Keeps the weights (floating point tensors cast to ``dtype``: "float16" or "float32"), the config, the
    training latents' mean/covariance and ``info`` (e.g. the commands that made it); drops the optimizer
    state, RNG states and per-step history.  Written atomically.
    """

    runs.check_dtype(dtype)
    ckpt = read_checkpoint(run)
    if ckpt.get("latent_stats") is None:
        raise ValueError(f"{run} has no latent statistics yet (its coarse stage is not finished); finish training")
    stats = {k: (v.float().clone() if torch.is_tensor(v) else v) for k, v in ckpt["latent_stats"].items()}
    return runs.write_model(out, ASSET_FORMAT, ASSET_VERSION, {
        "config": ckpt["config"], "seed": ckpt["seed"], "completed": list(ckpt["completed"]),
        "model": runs.cast_weights(ckpt["model"], dtype), "latent_stats": stats,
        "train_ids": list(ckpt["data"]["ids"]), "info": dict(info or {})})


def read_model(run, map_location="cpu") -> dict:
    """A checkpoint dict from a run folder, its ``checkpoint.pt`` or a model file of `export_asset` (weights
    in float32); raises ValueError/FileNotFoundError naming the problem."""
    return runs.read_model(run, ASSET_FORMAT, ASSET_VERSION, "latent", COMMAND, CKPT_FORMAT, CKPT_VERSION,
                           map_location)
