"""The latent space's files: run folders, checkpoints and model files (notebook 01).

A run folder of `wordrobe_lite.latent.train.train_latent` holds, written atomically after every epoch:

* ``checkpoint.pt`` (`CHECKPOINT`): a dict with ``format`` `CKPT_FORMAT`, ``version`` `CKPT_VERSION`,
  ``package_version``, ``config`` (`config_to_dict`), ``seed``, ``world_size``, ``data`` (root and training ids),
  ``stage``, ``epoch``, ``completed`` stages, ``model`` and ``optimizer`` state dicts, ``rng`` (`_rng_state`),
  ``history`` and ``latent_stats`` (mean/cov of the training latents once the coarse stage is done);
* ``metrics.jsonl`` (`METRICS`): one JSON record per step and per epoch;
* ``loss_curve.png`` (`CURVE`, `plot_loss_curve`).

A model file (`export_asset`, such as the shipped ``wordrobe_lite/assets/latent_default.pt``: `DEFAULT_ASSET`)
keeps only the weights (fp16 by default), config, latent statistics and ``info``.  `read_model` reads either kind;
everything is loaded with ``torch.load(weights_only=True)`` (plain tensors and containers, no pickled classes).
"""
from __future__ import annotations

import io
import json
import random
from pathlib import Path

import numpy as np
import torch
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from .. import __version__, fileio
from ..config import LatentConfig, config_differences
from ..paths import ASSETS

CHECKPOINT = "checkpoint.pt"
METRICS = "metrics.jsonl"
CURVE = "loss_curve.png"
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


def _rng_state() -> dict:
    np_state = np.random.get_state()
    state = {"torch": torch.get_rng_state(), "python": random.getstate(),
             "numpy": (np_state[0], np_state[1].tolist(), int(np_state[2]), int(np_state[3]), float(np_state[4]))}
    if torch.cuda.is_available():
        state["cuda"] = torch.cuda.get_rng_state_all()
    return state


def _set_rng_state(state: dict) -> None:
    torch.set_rng_state(state["torch"])
    random.setstate(tuple(tuple(x) if isinstance(x, list) else x for x in state["python"]))
    name, keys, pos, has_gauss, cached = state["numpy"]
    np.random.set_state((name, np.asarray(keys, dtype=np.uint32), pos, has_gauss, cached))
    if "cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])


def _seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed % 2**32)
    torch.manual_seed(seed)


def read_checkpoint(path, map_location="cpu") -> dict:
    """Load a latent-space checkpoint (a run folder or its ``checkpoint.pt``), checking its format."""
    path = Path(path)
    if path.is_dir():
        path = path / CHECKPOINT
    if not path.is_file():
        raise FileNotFoundError(f"{path} not found; train a latent space first (`wordrobe train latent`)")
    try:
        ckpt = torch.load(path, map_location=map_location, weights_only=True)
    except Exception as exc:  # truncated or foreign file
        raise ValueError(f"{path} is not a readable wordrobe_lite checkpoint ({exc}); delete it and retrain") from exc
    if not isinstance(ckpt, dict) or ckpt.get("format") != CKPT_FORMAT:
        raise ValueError(f"{path} is not a wordrobe_lite latent checkpoint")
    if ckpt.get("version") != CKPT_VERSION:
        raise ValueError(f"{path} has checkpoint version {ckpt.get('version')}, this wordrobe_lite reads "
                         f"{CKPT_VERSION}; retrain or use the matching package version")
    return ckpt


def _config_mismatch(saved: dict, config: LatentConfig) -> list[str]:
    now = config_to_dict(config)
    # checkpoints older than the ablation switches were trained with their defaults
    defaults = config_to_dict(LatentConfig())
    saved = {**{k: defaults[k] for k in ("stage1_target", "single_stage")}, **LatentConfig.LEGACY_DEFAULTS, **saved}
    return config_differences(saved, now, RESUMABLE_FIELDS)


def _write_metrics(out: Path, history: list[dict]) -> None:
    lines = "".join(json.dumps(r, sort_keys=True) + "\n" for r in history)
    fileio.atomic_write_bytes(out / METRICS, lines.encode("utf-8"))


def plot_loss_curve(history: list[dict], path) -> Path:
    """Save the per-step losses (log scale, both stages) of a metrics history as a PNG (atomically)."""
    steps = [r for r in history if r.get("event") == "step"]
    fig = Figure(figsize=(7, 3.5), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    x = np.arange(len(steps))
    for key, style in (("loss", "-"), ("dist", "--"), ("grad", ":"), ("latent", "-."), ("consist", (0, (1, 3)))):
        y = [r.get(key) for r in steps]
        if any(v is not None for v in y):
            ax.plot(x, [np.nan if v is None else max(v, 1e-8) for v in y], linestyle=style, label=key, linewidth=1.2)
    for i in range(1, len(steps)):
        if steps[i]["stage"] != steps[i - 1]["stage"]:
            ax.axvline(i - 0.5, color="grey", linewidth=0.8)
            ax.text(i, ax.get_ylim()[1] if steps else 1, " fine", va="top", fontsize=8)
    ax.set_yscale("log")
    ax.set_xlabel("step")
    ax.set_ylabel("loss")
    ax.set_title("latent space training")
    if steps:
        ax.legend(fontsize=8, loc="upper right")
    fig.subplots_adjust(left=0.1, right=0.97, bottom=0.14, top=0.9)
    return fileio.write_figure(path, fig)


def _save_checkpoint(out: Path, state: dict) -> None:
    buf = io.BytesIO()
    torch.save(state, buf)
    fileio.atomic_write_bytes(out / CHECKPOINT, buf.getvalue())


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
    if dtype not in ("float16", "float32"):
        raise ValueError(f"dtype must be 'float16' or 'float32', got {dtype!r}")
    ckpt = read_checkpoint(run)
    if ckpt.get("latent_stats") is None:
        raise ValueError(f"{run} has no latent statistics yet (its coarse stage is not finished); finish training")
    tdt = getattr(torch, dtype)
    weights = {k: (v.to(tdt) if v.is_floating_point() else v).clone() for k, v in ckpt["model"].items()}
    stats = {k: (v.float().clone() if torch.is_tensor(v) else v) for k, v in ckpt["latent_stats"].items()}
    state = {"format": ASSET_FORMAT, "version": ASSET_VERSION, "package_version": __version__,
             "config": ckpt["config"], "seed": ckpt["seed"], "completed": list(ckpt["completed"]),
             "model": weights, "latent_stats": stats, "train_ids": list(ckpt["data"]["ids"]),
             "info": dict(info or {})}
    buf = io.BytesIO()
    torch.save(state, buf)
    return fileio.atomic_write_bytes(Path(out), buf.getvalue())


def read_model(run, map_location="cpu") -> dict:
    """A checkpoint dict from a run folder, its ``checkpoint.pt`` or a model file of `export_asset` (weights
    cast back to float32); raises ValueError/FileNotFoundError naming the problem."""
    path = Path(run)
    if path.is_file() and path.suffix == ".pt" and path.name != CHECKPOINT:
        try:
            ckpt = torch.load(path, map_location=map_location, weights_only=True)
        except Exception as exc:
            raise ValueError(f"{path} is not a readable wordrobe_lite model file ({exc})") from exc
        if isinstance(ckpt, dict) and ckpt.get("format") == ASSET_FORMAT:
            if ckpt.get("version") != ASSET_VERSION:
                raise ValueError(f"{path} has model-file version {ckpt.get('version')}; this wordrobe_lite "
                                 f"reads {ASSET_VERSION}")
            return dict(ckpt, model={k: (v.float() if v.is_floating_point() else v) for k, v in ckpt["model"].items()})
        return read_checkpoint(path, map_location=map_location)
    return read_checkpoint(run, map_location=map_location)
