"""Training ``MLP_map`` (``wordrobe train mapping``, notebook 03_text_to_garment).

WordRobe §3.2 and §Implementation: AdamW, an L1 loss between the predicted and the encoder's latent, trained on
the weak-supervision pairs (image embedding ψ of a textured render, latent φ of its garment; `wordrobe_lite.text.
pairs`).  The loop follows `wordrobe_lite.text.embedders.lit`: a step's batch depends only on ``(seed, step)``, so a resumed
run gives the weights of an uninterrupted one; checkpoints are written atomically.

* **Inputs** by ``config.supervision``: "weak" (the paper) draws ``batch_size`` training garments and one render
  embedding of each; "text" (beyond the paper) one caption embedding instead; "mixed" a caption for a
  ``text_share`` of the batch and a render for the rest.  ``input_noise`` > 0 adds Gaussian noise to the unit
  inputs and renormalises them.
* **Targets** are the latents standardised by the training garments' mean and standard deviation (the network
  un-standardises its output, `wordrobe_lite.text.map_net.MLPMap`).  Losses: "l1" (mean absolute error, the paper's
  choice), "l2" (mean squared error) and "l1_cos" (L1 + ``cos_weight`` x (1 - cosine similarity)).
* **Evaluation** (`evaluate`) on the held-out garments, in the latent model's own units: ``mse_image`` (every render
  of every held-out garment: the paper's MSE test), ``mse_text`` (every caption of them: what inference feeds the
  network), and ``mse_const`` (always predicting the training mean: the baseline a mapping must beat).

``out`` receives, every ``checkpoint_every`` steps and at the end: ``checkpoint.pt`` (config, seed, step, network
and optimizer state, history, identities of the embedder and the latent model, the pairs' key and, once finished,
``result``), ``metrics.jsonl`` and ``loss_curve.png``.
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from tqdm.auto import tqdm

from .. import runs
from ..config import MappingConfig
from ..latent.space import LatentSpace
from ..runs import CHECKPOINT
from .embedders.factory import load_embedder
from .embedders.renders import random_view
from .map_net import build_network
from .pairs import (
    build_pairs,
    default_pairs_dir,
    template_prompt,
    texture_generator,
    textured_render,
)

COMMAND = "wordrobe train mapping --out RUN"
CKPT_FORMAT = "wordrobe_lite.mapping_checkpoint"
CKPT_VERSION = 1
#: Config fields that may change on resume; every other field must match the checkpoint.
RESUMABLE_FIELDS = ("steps", "checkpoint_every", "eval_every")


def mapping_loss(pred, target, loss: str = "l1", cos_weight: float = 1.0):
    """The training loss between standardised predictions and targets (B, L): "l1", "l2" or "l1_cos"."""
    if loss == "l1":
        return F.l1_loss(pred, target)
    if loss == "l2":
        return F.mse_loss(pred, target)
    if loss == "l1_cos":
        return F.l1_loss(pred, target) + cos_weight * (1.0 - F.cosine_similarity(pred, target, dim=-1)).mean()
    raise ValueError(f"unknown mapping loss {loss!r}; choose l1, l2 or l1_cos")


def sample_batch(train, config: MappingConfig, rng: np.random.Generator):
    """(inputs (B, D) float32, garment indices (B,), text flags (B,)) of one step (module docstring)."""
    g = rng.integers(len(train), size=int(config.batch_size))
    if config.supervision == "weak":
        use_text = np.zeros(len(g), bool)
    elif config.supervision == "text":
        use_text = np.ones(len(g), bool)
    else:
        use_text = rng.random(len(g)) < float(config.text_share)
    v = rng.integers(train.psi.shape[1], size=len(g))
    c = rng.integers(train.text.shape[1], size=len(g))
    x = np.where(use_text[:, None], train.text[g, c], train.psi[g, v]).astype(np.float32)
    if config.input_noise > 0:
        x = x + float(config.input_noise) * rng.standard_normal(x.shape).astype(np.float32)
        x /= np.maximum(np.linalg.norm(x, axis=1, keepdims=True), 1e-8)
    return x, g, use_text


def evaluate(net, held_out, train_mean) -> dict:
    """MSEs on the held-out garments in latent units (module docstring) and their counts."""
    if len(held_out) == 0:
        return {"n_garments": 0, "mse_image": None, "mse_text": None, "mse_const": None}
    G, V, D = held_out.psi.shape
    C = held_out.text.shape[1]
    was = net.training
    net.eval()
    with torch.no_grad():
        zi = net(torch.from_numpy(held_out.psi.reshape(G * V, D))).numpy().reshape(G, V, -1)
        zt = net(torch.from_numpy(held_out.text.reshape(G * C, D))).numpy().reshape(G, C, -1)
    net.train(was)
    phi = held_out.phi.astype(np.float64)
    return {"n_garments": int(G), "n_renders": int(G * V), "n_captions": int(G * C),
            "mse_image": float(((zi - phi[:, None]) ** 2).mean()),
            "mse_text": float(((zt - phi[:, None]) ** 2).mean()),
            "mse_const": float(((phi - np.asarray(train_mean, np.float64)) ** 2).mean())}


def read_checkpoint(path) -> dict:
    """Load a mapping training checkpoint (a run folder or its ``checkpoint.pt``), checking its format."""
    return runs.read_checkpoint(path, CKPT_FORMAT, CKPT_VERSION, "mapping", COMMAND)


def plot_curve(history: list[dict], path) -> Path:
    """Training loss per step and the held-out MSEs at each evaluation, as a PNG (atomically)."""
    steps = [r for r in history if r.get("event") == "step"]
    evals = [r for r in history if r.get("event") == "eval" and r.get("mse_image") is not None]
    x = [r["step"] for r in evals]
    right = [(x, [r["mse_image"] for r in evals], "held-out MSE (renders)", {"color": "tab:orange", "marker": "o"}),
             (x, [r["mse_text"] for r in evals], "held-out MSE (captions)",
              {"color": "tab:green", "marker": "s", "linestyle": "--"}),
             (x, [r["mse_const"] for r in evals], "mean-latent MSE", {"color": "grey", "linestyle": ":"})]
    loss = ([r["step"] for r in steps], [r["loss"] for r in steps], "training loss", {"linewidth": 0.8})
    return runs.plot_curves(path, "MLP_map training", [loss], ylabel="loss (standardised latents)",
                            right=right if evals else (), right_label="MSE (latent units)")


def train_mapping(out, pairs, config: MappingConfig | None = None, seed: int = 0, resume: bool = False,
                  progress: bool = True, callbacks=()) -> Path:
    """Train ``MLP_map`` on ``pairs`` (`wordrobe_lite.text.pairs.Pairs`) into the run folder ``out``.

    ``resume=True`` continues the run in ``out`` from its last checkpoint (``steps`` may be raised); the pairs
    (their key and identities) and every other config field must be the same.  ``callbacks``: functions
    ``f(step, record)`` called after every step.  Returns the checkpoint path.
    """
    config = config or MappingConfig.default()
    out = Path(out)
    train, held = pairs.train(), pairs.held_out()
    if len(train) < 2:
        raise ValueError(f"the mapping needs at least 2 training garments, the pairs have {len(train)}")
    pairs_info = {"key": pairs.info.get("key"), "settings": pairs.info.get("settings"),
                  "n_train": len(train), "n_test": len(held)}
    state = runs.open_run(out, CKPT_FORMAT, CKPT_VERSION, "mapping", COMMAND, resume)
    if state is not None:  # the pairs must be the same: same embedder, latent model and render settings
        runs.check_resume(out, state, config.to_dict(), seed, RESUMABLE_FIELDS,
                          pairs=(state.get("pairs"), pairs_info), latent_model=(state["latent"]["digest"],
                                                                                pairs.info["latent"]["digest"]),
                          embedder=(state["embedder"], pairs.info["embedder"]))
    out.mkdir(parents=True, exist_ok=True)

    mean = train.phi.astype(np.float64).mean(0)
    std = np.maximum(train.phi.astype(np.float64).std(0), 1e-6)
    torch.manual_seed(int(seed))
    net = build_network(config, pairs.psi.shape[-1], pairs.phi.shape[-1], mean, std)
    opt = runs.adamw(net.parameters(), config.lr, config.weight_decay)
    history, start, train_s = [], 0, 0.0
    if state is not None:
        net.load_state_dict(state["model"])
        opt.load_state_dict(state["optimizer"])
        history, start, train_s = list(state["history"]), int(state["step"]), float(state.get("train_s", 0.0))
        if start >= config.steps and state.get("result") is not None:
            return out / CHECKPOINT
    targets = torch.from_numpy(((train.phi - mean) / std).astype(np.float32))

    def snapshot(step, result=None):
        return {"format": CKPT_FORMAT, "version": CKPT_VERSION, "config": config.to_dict(), "seed": int(seed),
                "step": int(step), "model": {k: v.detach().clone() for k, v in net.state_dict().items()},
                "optimizer": opt.state_dict(), "history": history, "train_s": float(train_s),
                "embedder": dict(pairs.info["embedder"]), "latent": dict(pairs.info["latent"]), "pairs": pairs_info,
                "in_dim": int(pairs.psi.shape[-1]), "latent_dim": int(pairs.phi.shape[-1]), "result": result}

    net.train()
    bar = tqdm(range(start, config.steps), initial=start, total=config.steps, desc="MLP_map", unit="step",
               disable=not progress)
    for step in bar:
        t0 = time.perf_counter()
        rng = np.random.default_rng([int(seed), 0x3AF, step])
        for g in opt.param_groups:
            g["lr"] = runs.learning_rate(step, config.lr, config.steps, config.warmup_steps, config.lr_final)
        x, gi, _ = sample_batch(train, config, rng)
        loss = mapping_loss(net.standardised(torch.from_numpy(x)), targets[gi], config.loss, config.cos_weight)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        train_s += time.perf_counter() - t0
        rec = {"event": "step", "step": step + 1, "loss": float(loss.detach()), "lr": opt.param_groups[0]["lr"]}
        history.append(rec)
        if (step + 1) % config.eval_every == 0 or step + 1 == config.steps:
            history.append({"event": "eval", "step": step + 1, **evaluate(net, held, mean)})
            bar.set_postfix(loss=f"{rec['loss']:.3f}", mse=f"{history[-1]['mse_image'] or 0:.4f}")
        if (step + 1) % config.checkpoint_every == 0 and step + 1 < config.steps:
            runs.save_run(out, snapshot(step + 1), plot_curve)
        for cb in callbacks:
            cb(step + 1, rec)
    bar.close()
    result = evaluate(net, held, mean)
    result.update(steps=int(config.steps), train_s=round(train_s, 2), supervision=config.supervision,
                  loss=config.loss, seed=int(seed))
    runs.save_run(out, snapshot(config.steps, result), plot_curve)
    return out / CHECKPOINT


def open_models(latent="pretrained", embedder: str = "minilm-lit", embedder_weights=None):
    """(LatentSpace, Embedder) by the names ``wordrobe train mapping`` takes."""
    space = LatentSpace.pretrained() if latent in (None, "pretrained") else LatentSpace.load(latent)
    kwargs = {}
    if embedder_weights is not None:
        kwargs["weights" if embedder == "minilm-lit" else "model_dir"] = embedder_weights
    return space, load_embedder(embedder, **kwargs)


def train_from_models(out, latent="pretrained", embedder: str = "minilm-lit", embedder_weights=None,
                      config: MappingConfig | None = None, seed: int = 0, data_dir=None, pairs_dir=None,
                      resume: bool = False, progress: bool = True, callbacks=()) -> Path:
    """What ``wordrobe train mapping`` runs: open the models, build (or reuse) the pairs, train.

    ``pairs_dir`` defaults to `wordrobe_lite.text.pairs.default_pairs_dir` (shared by runs with the same render
    settings, so that retraining against a new latent model re-encodes cached renders instead of re-rendering).
    """
    config = config or MappingConfig.default()
    space, emb = open_models(latent, embedder, embedder_weights)
    pairs_dir = Path(pairs_dir) if pairs_dir else default_pairs_dir(config, seed, data_dir)
    pairs = build_pairs(pairs_dir, config, seed, emb, space, data_dir=data_dir, progress=progress)
    return train_mapping(out, pairs, config, seed=seed, resume=resume, progress=progress, callbacks=callbacks)


def pairs_for_mapping(mapping, embedder, space, pairs_dir=None, progress: bool = False):
    """The pairs a `wordrobe_lite.text.mapping.Mapping` was trained on (rebuilt from its recorded render settings;
    cached renders are reused), embedded with ``embedder`` and encoded by ``space``."""
    settings = dict((mapping.info.get("pairs") or {}).get("settings") or {})
    if not settings:
        raise ValueError(f"{mapping.source} records no pairs settings; it was not trained by `wordrobe train mapping`")
    source = settings.get("source")
    data_dir = source["dataset"] if isinstance(source, dict) else None
    seed = int(settings["seed"])
    config = mapping.config
    pairs_dir = Path(pairs_dir) if pairs_dir else default_pairs_dir(config, seed, data_dir)
    return build_pairs(pairs_dir, config, seed, embedder, space, data_dir=data_dir, progress=progress)


def fresh_garment_mse(t2g, meshes, views: int = 2, seed: int = 0, image_size: int = 96) -> dict:
    """The paper's mapping MSE test on garments no pair was made from (notebook 05's quick re-check of Table 3).

    Each mesh is rendered ``views`` times from random views (`renders.random_view`), textured from a random
    template prompt (`pairs.template_prompt`), embedded by the image tower and mapped (``t2g``: a
    `wordrobe_lite.text.garment.Text2Garment`); the target is the encoder's latent of the mesh
    (`LatentSpace.encode`).  Returns ``{"mse_image", "mse_const", "n_garments", "n_renders"}`` in latent units;
    ``mse_const`` is the mapping's own training mean as the prediction (the baseline it must beat).
    """
    meshes = list(meshes)
    if not meshes or int(views) < 1:
        raise ValueError("fresh_garment_mse needs at least one mesh and one view")
    rng = np.random.default_rng(seed)
    gen = texture_generator("procedural")
    images, owner = [], []
    phi = np.stack([np.asarray(t2g.space.encode(m, seed=seed), np.float64) for m in meshes])
    for i, m in enumerate(meshes):
        for _ in range(int(views)):
            _, prompt = template_prompt(rng)
            images.append(textured_render(m, "", prompt, random_view(rng, "photo"), int(image_size),
                                          int(rng.integers(2**31)), gen))
            owner.append(i)
    psi = np.asarray(t2g.embedder.embed_image(images), np.float32)
    with torch.no_grad():
        z = np.asarray(t2g.mapping(psi), np.float64)
    target = phi[np.asarray(owner)]
    mean = t2g.mapping.net.latent_mean.numpy().astype(np.float64) if hasattr(t2g.mapping, "net") else None
    return {"mse_image": float(((z - target) ** 2).mean()),
            "mse_const": None if mean is None else float(((phi - mean) ** 2).mean()),
            "n_garments": len(meshes), "n_renders": len(images)}
