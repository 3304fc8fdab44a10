"""LiT training of the image tower against the locked MiniLM text tower (``wordrobe train embedder``, notebook 03).

LiT (Zhai et al. 2022) keeps one pretrained tower fixed and trains the other to meet it with CLIP's symmetric
InfoNCE loss (Radford et al. 2021): for a batch of B (image, caption) pairs with unit embeddings z_i (image tower)
and t_j (text tower), ``logits = exp(s) z_i . t_j``, and the loss is the mean of the cross-entropies of each image
against all captions and of each caption against all images; the log inverse temperature ``s`` is learned
(initialised at 1/0.07, clamped at 100 as in CLIP).  The text tower is locked, so every caption's embedding is
computed once, when the data is built.

**Data** (`build_pool`, cached in ``DATA/train`` and ``DATA/eval``, one ``.npz`` per category written atomically, so
an interrupted build resumes): for each training garment of each category (procedural garments, seeds derived from
the training seed) ``photo_views`` textured renders and ``sketch_views`` sketches (`wordrobe_lite.text.embedders.renders`),
each with ``caption_variants`` captions: the garment's geometry captions joined with the render's texture prompt for
photos, the geometry captions alone for sketches (a sketch shows shape, not colour).  Held-out garments (other seeds,
all categories) with fresh views make the evaluation pool.

**A step** draws ``batch_size`` distinct garments, one render and one caption of each (distinct garments: two
renders of one garment would be false negatives), with a generator seeded by ``(seed, step)``; augmentation (scale,
shift, mirror, on white) draws from the same generator.  The data of a step depends on nothing else, so a resumed run
continues exactly (same weights as an uninterrupted run with the same thread count).

``out`` receives atomically, every ``checkpoint_every`` steps and at the end: ``checkpoint.pt`` (config, seed, step,
image-tower and optimizer state, logit scale, history, training time and, once finished, the modality means of the
training pool), ``metrics.jsonl`` and ``loss_curve.png``.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from tqdm.auto import tqdm

from ... import fileio, runs
from ...config import EmbedderConfig
from ...data.dataset import derive_seed
from ...garments import CATEGORIES
from ...garments import build_garment
from ...garments.params import check_category
from ...geometry.topology import boundary_loops
from ...runs import CHECKPOINT
from .renders import photo, photo_caption, random_view, sample_texture_prompt, sketch
from .towers import image_tower_from_config, text_tower

COMMAND = "wordrobe train embedder --out RUN"
CKPT_FORMAT = "wordrobe_lite.embedder_checkpoint"
CKPT_VERSION = 1
POOL_FORMAT = "wordrobe_lite.embedder_pool"
POOL_VERSION = 1
#: Config fields that may change on resume; every other field must match the checkpoint.
RESUMABLE_FIELDS = ("steps", "checkpoint_every")
#: Config fields that decide the rendered data (a data folder is refused when they differ).
DATA_FIELDS = ("image_size", "categories", "garments_per_category", "photo_views", "sketch_views",
               "caption_variants", "eval_garments_per_category", "eval_photo_views", "eval_sketch_views",
               "tight_share")
SPLITS = ("train", "eval")
PHOTO, SKETCH = 0, 1


# ----------------------------------------------------------------------------------------------------- data
def pool_categories(config: EmbedderConfig) -> list[str]:
    """The categories of the renders: ``config.categories`` or all 19."""
    cats = list(config.categories) or list(CATEGORIES)
    for c in cats:
        check_category(c)
    return cats


def garment_seed(seed: int, split: str, category: str, index: int) -> int:
    """Seed of garment ``index`` of ``category`` in the ``split`` pool of a run with ``seed``."""
    return derive_seed(int(seed), "embedder", split, category, int(index))


def render_garment(category: str, gseed: int, n_photo: int, n_sketch: int, variants: int, size: int,
                   tight_share: float) -> dict:
    """Renders of one garment: ``images`` (list of (S, S, 3) uint8), ``kind``, ``captions`` (lists of ``variants``
    strings) and ``prompts`` (the texture prompt of each photo, "" for sketches)."""
    g = build_garment(category, gseed)
    loops = boundary_loops(g.mesh)
    out = {"images": [], "kind": [], "captions": [], "prompts": []}

    def pick(rng):
        return rng.choice(len(g.captions), size=variants, replace=variants > len(g.captions))

    for v in range(n_photo):
        rng = np.random.default_rng([gseed, 1, v])
        view = random_view(rng, "photo", tight_share)
        prompt = sample_texture_prompt(rng)
        caps = [photo_caption(g.captions[c], prompt, rng) for c in pick(rng)]
        out["images"].append(photo(g.mesh, prompt, view, size, seed=int(rng.integers(2**31))))
        out["kind"].append(PHOTO)
        out["captions"].append(caps)
        out["prompts"].append(prompt)
    for v in range(n_sketch):
        rng = np.random.default_rng([gseed, 2, v])
        view = random_view(rng, "sketch", tight_share)
        caps = [g.captions[c] for c in pick(rng)]
        out["images"].append(sketch(g.mesh, view, rng, size, loops=loops))
        out["kind"].append(SKETCH)
        out["captions"].append(caps)
        out["prompts"].append("")
    return out


def _split_sizes(config: EmbedderConfig, split: str) -> tuple[int, int, int]:
    if split == "train":
        return config.garments_per_category, config.photo_views, config.sketch_views
    return config.eval_garments_per_category, config.eval_photo_views, config.eval_sketch_views


def build_shard(path, split: str, category: str, config: EmbedderConfig, seed: int, progress=None) -> Path:
    """Render and caption the garments of one category of one split and write them to ``path`` (atomic .npz)."""
    n_garments, n_photo, n_sketch = _split_sizes(config, split)
    images, kind, captions, prompts, garment, seeds = [], [], [], [], [], []
    for i in range(n_garments):
        gseed = garment_seed(seed, split, category, i)
        r = render_garment(category, gseed, n_photo, n_sketch, config.caption_variants, config.image_size,
                           config.tight_share)
        images += r["images"]
        kind += r["kind"]
        captions += r["captions"]
        prompts += r["prompts"]
        garment += [i] * len(r["images"])
        seeds.append(gseed)
        if progress is not None:
            progress.update(1)
    flat = [c for caps in captions for c in caps]
    tower = text_tower()
    text = np.concatenate([tower(flat[k:k + 256]).numpy() for k in range(0, len(flat), 256)])
    v = config.caption_variants
    return fileio.write_npz(path, {
        "images": np.stack(images).astype(np.uint8), "kind": np.asarray(kind, np.int8),
        "garment": np.asarray(garment, np.int32), "seeds": np.asarray(seeds, np.int64),
        "captions": np.asarray(captions, dtype=str).reshape(len(images), v), "prompts": np.asarray(prompts, dtype=str),
        "text": text.astype(np.float32).reshape(len(images), v, -1)})


@dataclass
class Pool:
    """Renders of one split: ``images`` (N, S, S, 3) uint8, ``kind`` (N,) PHOTO/SKETCH, ``garment`` (N,) global garment
    index, ``category`` (N,) index into ``categories``, ``captions`` (N, V) str, ``prompts`` (N,) str and the locked
    tower's ``text`` embeddings (N, V, 384) float32."""

    images: np.ndarray
    kind: np.ndarray
    garment: np.ndarray
    category: np.ndarray
    captions: np.ndarray
    prompts: np.ndarray
    text: np.ndarray
    categories: list

    def __len__(self) -> int:
        return int(len(self.images))

    @property
    def n_garments(self) -> int:
        return int(self.garment.max()) + 1 if len(self) else 0

    def select(self, mask) -> "Pool":
        """The renders where ``mask`` holds."""
        m = np.asarray(mask)
        return Pool(self.images[m], self.kind[m], self.garment[m], self.category[m], self.captions[m],
                    self.prompts[m], self.text[m], self.categories)


def data_settings(config: EmbedderConfig, seed: int) -> dict:
    """What the rendered data depends on (stored in ``DATA/pool.json`` and checked on reuse)."""
    d = config.to_dict()
    return {"seed": int(seed), **{k: d[k] for k in DATA_FIELDS}}


def build_pool(data_dir, config: EmbedderConfig, seed: int, split: str = "train", progress: bool = False) -> Pool:
    """The ``split`` pool ("train" or "eval") in ``data_dir``: shards already there are reused, missing ones are
    rendered (see the module docstring).  A folder built with other data settings is refused (ValueError)."""
    if split not in SPLITS:
        raise ValueError(f"split must be one of {SPLITS}, got {split!r}")
    data_dir = Path(data_dir)
    settings = data_settings(config, seed)
    manifest = data_dir / "pool.json"
    if manifest.is_file():
        saved = fileio.read_json(manifest)
        if saved.get("format") != POOL_FORMAT or saved.get("settings") != settings:
            diff = sorted(k for k in settings if (saved.get("settings") or {}).get(k) != settings[k])
            raise ValueError(f"{data_dir} holds embedder data built with other settings (differs in {diff}); "
                             "use another data folder or delete it")
    else:
        fileio.write_json(manifest, {"format": POOL_FORMAT, "version": POOL_VERSION, "settings": settings})
    cats = pool_categories(config)
    n_garments = _split_sizes(config, split)[0]
    todo = [c for c in cats if not (data_dir / split / f"{c}.npz").is_file()]
    if todo:
        with tqdm(total=len(todo) * n_garments, desc=f"rendering {split} garments", unit="garment",
                  disable=not progress) as bar:
            for c in todo:
                build_shard(data_dir / split / f"{c}.npz", split, c, config, seed, progress=bar)
    parts = {k: [] for k in ("images", "kind", "garment", "category", "captions", "prompts", "text")}
    offset = 0
    for ci, c in enumerate(cats):
        with np.load(data_dir / split / f"{c}.npz", allow_pickle=False) as z:
            for k in ("images", "kind", "captions", "prompts", "text"):
                parts[k].append(z[k])
            parts["garment"].append(z["garment"].astype(np.int64) + offset)
            parts["category"].append(np.full(len(z["kind"]), ci, np.int64))
            offset += int(len(z["seeds"]))
    return Pool(**{k: np.concatenate(v) for k, v in parts.items()}, categories=cats)


# ------------------------------------------------------------------------------------------------- training
def augment(images: np.ndarray, rng: np.random.Generator):
    """(B, S, S, 3) uint8 -> (B, 3, S, S) float tensor in [0, 1]: random scale (0.9-1.1), shift (6 %) and mirror,
    resampled bilinearly on white."""
    x = torch.from_numpy(np.ascontiguousarray(images)).permute(0, 3, 1, 2).float() / 255.0
    b = len(images)
    s = rng.uniform(0.9, 1.1, b)
    flip = np.where(rng.random(b) < 0.5, -1.0, 1.0)
    tx, ty = rng.uniform(-0.06, 0.06, (2, b))
    theta = np.zeros((b, 2, 3), np.float32)
    theta[:, 0, 0], theta[:, 1, 1], theta[:, 0, 2], theta[:, 1, 2] = s * flip, s, tx, ty
    grid = F.affine_grid(torch.from_numpy(theta), list(x.shape), align_corners=False)
    return 1.0 - F.grid_sample(1.0 - x, grid, mode="bilinear", padding_mode="zeros", align_corners=False)


def sample_batch(pool: Pool, by_garment: list, batch_size: int, rng: np.random.Generator):
    """Indices of one render of each of ``batch_size`` distinct garments and a caption variant for each."""
    gs = rng.choice(len(by_garment), size=min(batch_size, len(by_garment)), replace=False)
    idx = np.array([by_garment[g][rng.integers(len(by_garment[g]))] for g in gs])
    return idx, rng.integers(pool.text.shape[1], size=len(idx))


def info_nce(z, t, logit_scale):
    """CLIP's symmetric InfoNCE loss of matched unit embeddings z (images) and t (texts), and the batch accuracy."""
    logits = logit_scale.exp() * z @ t.T
    labels = torch.arange(len(z))
    loss = 0.5 * (F.cross_entropy(logits, labels) + F.cross_entropy(logits.T, labels))
    acc = 0.5 * ((logits.argmax(1) == labels).float().mean() + (logits.argmax(0) == labels).float().mean())
    return loss, acc


def modality_means(tower, pool: Pool, batch_size: int = 256) -> dict:
    """Means of the raw unit embeddings of all renders (image tower, eval mode) and of all captions (text tower)."""
    tower.eval()
    with torch.no_grad():
        z = torch.cat([tower(torch.from_numpy(pool.images[i:i + batch_size]).permute(0, 3, 1, 2).float() / 255.0)
                       for i in range(0, len(pool), batch_size)])
    t = torch.from_numpy(pool.text.reshape(-1, pool.text.shape[-1]))
    return {"text": t.mean(0).clone(), "image": z.mean(0).clone()}


def read_checkpoint(path) -> dict:
    """Load an embedder training checkpoint (a run folder or its ``checkpoint.pt``), checking its format."""
    return runs.read_checkpoint(path, CKPT_FORMAT, CKPT_VERSION, "embedder", COMMAND)


def plot_curve(history: list[dict], path) -> Path:
    """The InfoNCE loss and the batch retrieval accuracy per step, as a PNG (atomically)."""
    steps = [r for r in history if r.get("event") == "step"]
    x = [r["step"] for r in steps]
    return runs.plot_curves(path, "LiT: image tower vs locked MiniLM", [(x, [r["loss"] for r in steps],
                                                                         "InfoNCE loss", "-")],
                            right=[(x, [r["acc"] for r in steps], "batch accuracy",
                                    {"color": "tab:orange", "linewidth": 0.8})],
                            right_label="batch accuracy", right_ylim=(0, 1))


def train_embedder(out, config: EmbedderConfig | None = None, seed: int = 0, resume: bool = False,
                   progress: bool = True, data_dir=None, callbacks=()) -> Path:
    """Train the image tower of "minilm-lit" into the run folder ``out`` (see the module docstring).

    ``data_dir`` (default ``out/data``) caches the rendered pools; runs with the same data settings and seed may
    share it.  ``resume=True`` continues the run in ``out`` from its last checkpoint (``steps`` may be raised).
    ``callbacks``: functions ``f(step, record)`` called after every step.  Returns the checkpoint path.
    """
    config = config or EmbedderConfig.default()
    out = Path(out)
    state = runs.open_run(out, CKPT_FORMAT, CKPT_VERSION, "embedder", COMMAND, resume)
    if state is not None:
        runs.check_resume(out, state, config.to_dict(), seed, RESUMABLE_FIELDS)
    out.mkdir(parents=True, exist_ok=True)
    t_data = time.perf_counter()
    pool = build_pool(Path(data_dir) if data_dir else out / "data", config, seed, "train", progress)
    t_data = time.perf_counter() - t_data

    torch.manual_seed(seed)
    tower = image_tower_from_config(config)
    logit_scale = torch.nn.Parameter(torch.tensor(math.log(1.0 / config.temperature)))
    opt = runs.adamw([*tower.parameters(), logit_scale], config.lr, config.weight_decay)
    history, start, train_s = [], 0, 0.0
    if state is not None:
        tower.load_state_dict(state["model"])
        opt.load_state_dict(state["optimizer"])
        with torch.no_grad():
            logit_scale.fill_(float(state["logit_scale"]))
        history, start, train_s = list(state["history"]), int(state["step"]), float(state.get("train_s", 0.0))
        t_data += float(state.get("data_s", 0.0))      # times add up over sessions
        if start >= config.steps and state.get("means") is not None:
            return out / CHECKPOINT
    by_garment = [np.nonzero(pool.garment == g)[0] for g in range(pool.n_garments)]
    max_scale = math.log(100.0)

    def snapshot(step, means=None):
        return {"format": CKPT_FORMAT, "version": CKPT_VERSION, "config": config.to_dict(), "seed": int(seed),
                "step": int(step), "model": {k: v.detach().clone() for k, v in tower.state_dict().items()},
                "optimizer": opt.state_dict(), "logit_scale": float(logit_scale.detach()), "history": history,
                "train_s": float(train_s), "data_s": float(t_data), "n_train_renders": len(pool),
                "n_train_garments": pool.n_garments, "means": means}

    tower.train()
    bar = tqdm(range(start, config.steps), initial=start, total=config.steps, desc="LiT image tower", unit="step",
               disable=not progress)
    for step in bar:
        t0 = time.perf_counter()
        rng = np.random.default_rng([int(seed), 0x11A, step])
        for g in opt.param_groups:
            g["lr"] = runs.learning_rate(step, config.lr, config.steps, config.warmup_steps, config.lr_final)
        idx, var = sample_batch(pool, by_garment, config.batch_size, rng)
        z = tower(augment(pool.images[idx], rng))
        loss, acc = info_nce(z, torch.from_numpy(pool.text[idx, var]), logit_scale)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        with torch.no_grad():
            logit_scale.clamp_(0.0, max_scale)
        train_s += time.perf_counter() - t0
        rec = {"event": "step", "step": step + 1, "loss": float(loss.detach()), "acc": float(acc),
               "lr": opt.param_groups[0]["lr"], "temperature": float(1.0 / logit_scale.detach().exp())}
        history.append(rec)
        bar.set_postfix(loss=f"{rec['loss']:.3f}", acc=f"{rec['acc']:.2f}")
        if (step + 1) % config.checkpoint_every == 0 and step + 1 < config.steps:
            runs.save_run(out, snapshot(step + 1), plot_curve)
        for cb in callbacks:
            cb(step + 1, rec)
    bar.close()
    means = modality_means(tower, pool)
    runs.save_run(out, snapshot(config.steps, means), plot_curve)
    return out / CHECKPOINT
