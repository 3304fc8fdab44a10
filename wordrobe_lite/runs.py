"""Training runs: the run folder, its checkpoint, resume checks, the learning-rate schedule, the loss curve and
model files (shared by the trainers of notebooks 01 and 03).

A run folder holds, written atomically (`fileio.atomic_write_bytes`): ``checkpoint.pt`` (`CHECKPOINT`: a dict with
``format``, ``version``, ``config``, ``seed``, the model and optimizer state and ``history``), ``metrics.jsonl``
(`METRICS`: the history, one JSON record a line) and ``loss_curve.png`` (`CURVE`, `plot_curves`).  A model file
(`write_model`) keeps what inference needs: the weights (fp16 by default, `cast_weights`), config and ``info``.
Both are read with ``torch.load(weights_only=True)`` (plain tensors and containers, no pickled classes), by
`read_checkpoint` and `read_model`, whose errors say what to do.

A trainer reads like this::

    ckpt = open_run(out, FORMAT, VERSION, "mapping", "wordrobe train mapping --out RUN", resume)
    if ckpt is not None:
        check_resume(out, ckpt, config.to_dict(), seed, RESUMABLE_FIELDS)
    ...                                       # data, model, optimiser (state from ckpt)
    for step in range(start, steps):
        lr = learning_rate(step, config.lr, config.steps, config.warmup_steps, config.lr_final)
        ...
    save_run(out, state, plot)
"""
from __future__ import annotations

import io
import json
import math
import random
from pathlib import Path

import numpy as np
import torch
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from . import __version__, fileio
from .config import config_differences

CHECKPOINT = "checkpoint.pt"
METRICS = "metrics.jsonl"
CURVE = "loss_curve.png"
SCHEDULES = ("cosine", "constant")
DTYPES = ("float16", "float32")


class RunExists(FileExistsError, ValueError):
    """The output folder already holds a run and resuming was not asked for."""


# ------------------------------------------------------------------------------------------- learning rate
def learning_rate(step: int, lr: float, end: int, warmup: int = 0, lr_final: float = 0.0,
                  schedule: str = "cosine", overlap: bool = False) -> float:
    """Learning rate of step ``step``: a pure function of the step (no scheduler state), so a resumed run follows
    the same schedule.

    A linear warm-up over the first ``warmup`` steps (lr/warmup up to lr; Goyal et al. 2017), then ``schedule``
    "constant" (lr) or "cosine" (Loshchilov & Hutter, SGDR 2017) from lr at step ``warmup`` down to lr * lr_final
    at step ``end`` (held after it; constant when ``end <= warmup``).  ``overlap=True``: the cosine runs from
    step 0 to step ``end`` and the warm-up ramp ``min(1, (step + 1) / warmup)`` multiplies it.
    """
    lr = float(lr)
    if overlap:  # (numpy's cos, as the cycle stage and `latent.fit` always computed it: the same numbers)
        ramp = min(1.0, (step + 1) / max(int(warmup), 1))
        return lr * ramp * (lr_final + (1 - lr_final) * 0.5 * (1 + np.cos(np.pi * step / end)))
    if step < warmup:
        return lr * (step + 1) / warmup
    if schedule == "constant" or end - warmup <= 0:
        return lr
    if schedule != "cosine":
        raise ValueError(f"schedule must be one of {', '.join(SCHEDULES)}, got {schedule!r}")
    t = min(max((step - warmup) / (end - warmup), 0.0), 1.0)
    return lr * (lr_final + (1.0 - lr_final) * 0.5 * (1.0 + math.cos(math.pi * t)))


def adamw(parameters, lr: float, weight_decay: float):
    """AdamW with weight decay on the matrices only (biases, norms and scalars undecayed, as in nanoGPT)."""
    params = list(parameters)
    return torch.optim.AdamW([{"params": [p for p in params if p.ndim >= 2], "weight_decay": weight_decay},
                              {"params": [p for p in params if p.ndim < 2], "weight_decay": 0.0}], lr=lr)


# ------------------------------------------------------------------------------------------- random state
def seed_everything(seed: int) -> None:
    """Seed Python's, numpy's and torch's global generators."""
    random.seed(seed)
    np.random.seed(seed % 2**32)
    torch.manual_seed(seed)


def rng_state() -> dict:
    """The global generators' states as plain containers (`set_rng_state` restores them)."""
    np_state = np.random.get_state()
    state = {"torch": torch.get_rng_state(), "python": random.getstate(),
             "numpy": (np_state[0], np_state[1].tolist(), int(np_state[2]), int(np_state[3]), float(np_state[4]))}
    if torch.cuda.is_available():
        state["cuda"] = torch.cuda.get_rng_state_all()
    return state


def set_rng_state(state: dict) -> None:
    """Restore the global generators from `rng_state`."""
    torch.set_rng_state(state["torch"])
    random.setstate(tuple(tuple(x) if isinstance(x, list) else x for x in state["python"]))
    name, keys, pos, has_gauss, cached = state["numpy"]
    np.random.set_state((name, np.asarray(keys, dtype=np.uint32), pos, has_gauss, cached))
    if "cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])


# ------------------------------------------------------------------------------------------- run folder
def torch_bytes(state) -> bytes:
    """``torch.save(state)`` as bytes."""
    buf = io.BytesIO()
    torch.save(state, buf)
    return buf.getvalue()


def save_checkpoint(out, state: dict, name: str = CHECKPOINT) -> Path:
    """Write ``state`` to ``out/name`` atomically."""
    return fileio.atomic_write_bytes(Path(out) / name, torch_bytes(state))


def write_metrics(out, history: list[dict]) -> Path:
    """Write ``history`` to ``out/metrics.jsonl`` atomically, one JSON record a line."""
    lines = "".join(json.dumps(r, sort_keys=True) + "\n" for r in history)
    return fileio.atomic_write_bytes(Path(out) / METRICS, lines.encode("utf-8"))


def save_run(out, state: dict, plot=None) -> None:
    """Write a run: ``checkpoint.pt`` (``state``), ``metrics.jsonl`` (``state["history"]``) and, with
    ``plot(history, path)``, ``loss_curve.png``."""
    save_checkpoint(out, state)
    write_metrics(out, state["history"])
    if plot is not None:
        plot(state["history"], Path(out) / CURVE)


def _load(path: Path, what: str, map_location="cpu", weights_only: bool = True):
    try:
        return torch.load(path, map_location=map_location, weights_only=weights_only)
    except Exception as exc:  # truncated or foreign file
        raise ValueError(f"{path} is not a readable wordrobe_lite {what} file ({exc}); delete it and retrain") from exc


def _check_checkpoint(path: Path, ckpt, fmt: str, version: int, what: str) -> dict:
    if not isinstance(ckpt, dict) or ckpt.get("format") != fmt:
        raise ValueError(f"{path} is not a wordrobe_lite {what} checkpoint")
    if ckpt.get("version") != version:
        raise ValueError(f"{path} has {what} checkpoint version {ckpt.get('version')}, this wordrobe_lite reads "
                         f"{version}; retrain or use the matching package version")
    return ckpt


def read_checkpoint(path, fmt: str, version: int, what: str, command: str, map_location="cpu",
                    weights_only: bool = True) -> dict:
    """Load the checkpoint of a run (``path``: the run folder or its ``checkpoint.pt``), checking its ``format``
    and ``version``; errors name ``what`` the run is (e.g. "mapping") and the ``command`` that trains one."""
    path = Path(path)
    if path.is_dir():
        path = path / CHECKPOINT
    if not path.is_file():
        raise FileNotFoundError(f"{path} not found; train one first (`{command}`)")
    return _check_checkpoint(path, _load(path, what, map_location, weights_only), fmt, version, what)


def open_run(out, fmt: str, version: int, what: str, command: str, resume: bool, missing_ok: bool = False,
             continues=None, map_location="cpu", weights_only: bool = True) -> dict | None:
    """The checkpoint of the run in ``out`` to continue, or None for a new run.

    An existing run without ``resume`` raises `RunExists` (unless ``continues(checkpoint)`` is true: a run that
    goes on without resuming, such as a later stage); ``resume`` without a run raises FileNotFoundError (unless
    ``missing_ok``: then the run starts afresh)."""
    out = Path(out)
    if (out / CHECKPOINT).is_file():
        ckpt = read_checkpoint(out, fmt, version, what, command, map_location, weights_only)
        if not resume and not (continues is not None and continues(ckpt)):
            raise RunExists(f"{out} already holds a {what} run; pass --resume (resume=True) to continue it, "
                            "or choose another --out folder")
        return ckpt
    if resume and not missing_ok:
        raise FileNotFoundError(f"nothing to resume: {out / CHECKPOINT} does not exist; drop --resume")
    return None


def check_resume(out, ckpt: dict, config: dict, seed: int, resumable=(), legacy: dict | None = None,
                 **identity) -> None:
    """Refuse to resume the run ``ckpt`` of ``out`` with another config (but the ``resumable`` fields; fields
    missing in an older checkpoint take their ``legacy`` value), another seed or another of the ``identity``
    values (``name=(saved, now)``, e.g. the training data); the ValueError names what differs."""
    diff = config_differences({**(legacy or {}), **ckpt["config"]}, config, resumable)
    if diff:
        raise ValueError(f"cannot resume {out}: its config differs ({'; '.join(diff)}); use the same --preset and "
                         "options as that run, or another --out folder")
    if int(ckpt["seed"]) != int(seed):
        raise ValueError(f"cannot resume {out}: it was trained with seed {ckpt['seed']}, not {seed}; "
                         f"pass --seed {ckpt['seed']} or another --out folder")
    for name, (saved, now) in identity.items():
        if saved != now:
            raise ValueError(f"cannot resume {out}: it was trained with another {name.replace('_', ' ')}; "
                             "use the same as that run, or another --out folder")


# ------------------------------------------------------------------------------------------- loss curve
def plot_curves(path, title: str, curves, ylabel: str = "loss", right=(), right_label: str = "",
                right_ylim=None, log: bool = False, marks=(), size=(7, 3.2)) -> Path:
    """A PNG of training curves (atomically, no timestamp): ``curves`` and ``right`` (drawn on a second y axis
    labelled ``right_label``) are ``(x, y, label, style)`` with a matplotlib format string or a dict of line
    keywords as ``style``; ``marks`` are ``(x, text)`` vertical lines (e.g. where a stage starts)."""

    fig = Figure(figsize=size, dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)

    def draw(axis, rows):
        for x, y, label, style in rows:
            fmt, kw = ((style,), {}) if isinstance(style, str) else ((), dict(style))
            axis.plot(x, y, *fmt, label=label, **{"linewidth": 1.0, **kw})

    draw(ax, curves)
    if log:
        ax.set_yscale("log")
    for x, text in marks:
        ax.axvline(x, color="grey", linewidth=0.8)
        ax.text(x, ax.get_ylim()[1], f" {text}", va="top", fontsize=8)
    ax.set_xlabel("step")
    ax.set_ylabel(ylabel)
    handles, labels = ax.get_legend_handles_labels()
    if right:
        ax2 = ax.twinx()
        draw(ax2, right)
        if right_ylim is not None:
            ax2.set_ylim(*right_ylim)
        ax2.set_ylabel(right_label)
        h2, l2 = ax2.get_legend_handles_labels()
        handles, labels = handles + h2, labels + l2
    ax.set_title(title)
    if handles:
        ax.legend(handles, labels, fontsize=7, loc="upper right")
    fig.subplots_adjust(left=0.1, right=0.88 if right else 0.97, bottom=0.15, top=0.9)
    return fileio.write_figure(path, fig)


# ------------------------------------------------------------------------------------------- model files
def check_dtype(dtype: str) -> str:
    """``dtype`` if a model file may store its weights so ("float16" or "float32"), else a ValueError."""
    if dtype not in DTYPES:
        raise ValueError(f"dtype must be 'float16' or 'float32', got {dtype!r}")
    return dtype


def cast_weights(model: dict, dtype: str = "float16", keep=()) -> dict:
    """``model``'s floating-point tensors cast to ``dtype`` ("float16" or "float32"; those whose name starts with
    one of ``keep`` stay as they are), each a fresh copy."""
    tdt = getattr(torch, check_dtype(dtype))
    keep = tuple(keep)
    return {k: (v.to(tdt) if v.is_floating_point() and not (keep and k.startswith(keep)) else v).clone()
            for k, v in model.items()}


def write_model(out, fmt: str, version: int, state: dict) -> Path:
    """Write a model file ``{"format": fmt, "version": version, "package_version", **state}`` atomically."""

    return fileio.atomic_write_bytes(Path(out), torch_bytes(
        {"format": fmt, "version": version, "package_version": __version__, **state}))


def read_model(path, fmt: str, version: int, what: str, command: str, run_format: str | None = None,
               run_version: int | None = None, map_location="cpu", as_stored: bool = False) -> dict:
    """A model file of format ``fmt`` or, given ``run_format``, a run (its folder or ``checkpoint.pt``), as a
    dict with the weights (``"model"``) in float32 and ``"source"``: the file read (``as_stored``: the dict as
    the file holds it)."""
    path = Path(path)
    if path.is_dir():
        path = path / CHECKPOINT
    if not path.is_file():
        raise FileNotFoundError(f"{what} {path} not found; train one first (`{command}`)")
    state = _load(path, what, map_location)
    if isinstance(state, dict) and state.get("format") == fmt:
        if state.get("version") != version:
            raise ValueError(f"{path} has {what} model-file version {state.get('version')}; this wordrobe_lite "
                             f"reads {version}")
    elif run_format is None:
        raise ValueError(f"{path} is not a wordrobe_lite {what} model file")
    else:
        _check_checkpoint(path, state, run_format, run_version, what)
    if as_stored:
        return state
    model = {k: (v.float() if v.is_floating_point() else v) for k, v in state["model"].items()}
    return {**state, "model": model, "source": str(path)}
