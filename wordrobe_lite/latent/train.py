"""Two-stage training of the garment latent space, with exact resume and a torchrun scale-out path (notebook 01).

Follows DrapeNet (De Luigi et al., CVPR 2023) as used by WordRobe (Srivastava et al., ECCV 2024):

* stage ``"coarse"``: the DGCNN encoder and the coarse decoder on the coarse ground truth (UDF of the
  decimated, smoothed mesh) with ``lambda_dist L_dist + lambda_grad L_grad + lambda_latent L_latent``;
* stage ``"fine"``: the fine residual decoder on the fine ground truth with ``L_dist + L_grad``, the stage-1
  weights frozen (encoder and coarse decoder in eval mode, no parameter gradients; gradients w.r.t. the query
  still flow through D_coarse because the fine UDF is ``f(coarse_logit + fine_logit)``).

AdamW, garments of group ``config.group`` / split ``config.split`` (default: seen / train).  Each step draws,
for each garment of the batch, ``n_points`` encoder points and ``queries_per_garment`` UDF queries from its
stored samples with a generator seeded by ``(seed, stage, epoch, garment)``: the data a step sees depends on
nothing else (not on the process count, not on an interruption).  The learning rate follows a per-step
cosine schedule within each stage (`wordrobe_lite.runs.learning_rate`: warm-up over the first ``lr_warmup`` share of
the stage's steps, then cosine from lr to lr * lr_final at its last step).  Every ``bn_calibration_every`` epochs and at the end of
each stage, BatchNorm statistics of the trained modules are re-estimated on the whole train set ("precise BN",
`calibrate_batchnorm`), so eval mode (running statistics, used to decode one garment at a time) matches the
trained weights.

``out_dir`` receives, atomically after every epoch: ``checkpoint.pt`` (model, optimizer, RNG states, config,
stage, epoch, history, package version), ``metrics.jsonl`` (one JSON record per step and per epoch) and
``loss_curve.png``.  ``resume=True`` continues an interrupted run exactly where its last checkpoint left it.

Scale out with ``torchrun --nproc_per_node N -m wordrobe_lite.cli train latent ...``: the same function
detects the torchrun environment, initialises ``torch.distributed`` (gloo on CPU, nccl on GPU), shards the
garments with a `DistributedSampler`, averages gradients with `DistributedDataParallel` and writes files on
rank 0 only.  BatchNorm and the latent covariance use each process's local batch (as plain DDP does).
"""
from __future__ import annotations

import math
import os
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import torch
import torch.distributed as dist
from torch.nn.parallel import DistributedDataParallel as DDP
from torch.utils.data import DistributedSampler
from tqdm.auto import tqdm

from .. import __version__, runs
from .. import config as _config
from ..config import LatentConfig
from ..data.dataset import open_dataset
from ..data.udf import UDF_CLIP
from ..geometry.frame import to_network
from ..geometry.udf import unsigned_distance
from .checkpoint import (
    CKPT_FORMAT,
    CKPT_VERSION,
    COMMAND,
    RESUMABLE_FIELDS,
    config_to_dict,
    legacy_config,
    plot_loss_curve,
)
from .losses import consistency_loss, dist_loss, grad_loss, latent_loss
from .models import GarmentUDF, udf_and_grad

STAGES = _config.STAGES
PLOT_EVERY_S = 60.0
#: The per-step losses `training_step` returns, in order ("consist" is recorded only when L_consist is on).
LOSS_NAMES = ("loss", "dist", "grad", "latent", "consist")
LR_SCHEDULES = _config.LR_SCHEDULES


def stage_level(config: LatentConfig, stage: str) -> str:
    """Decoder output a stage trains: ``"fine"`` in stage 2 and in the single-stage variant, else ``"coarse"``."""
    return "fine" if stage == "fine" or config.single_stage else "coarse"


def stage_target(config: LatentConfig, stage: str) -> str:
    """Ground truth a stage fits: the fine GT in stage 2 / single stage, else ``config.stage1_target``."""
    return "fine" if stage == "fine" or config.single_stage else config.stage1_target


# ----------------------------------------------------------------------------------------------- data
class TrainSet:
    """The training garments' arrays in memory (float32, network units) and seeded per-step sampling."""

    def __init__(self, data_dir, config: LatentConfig, stages=STAGES, progress: bool = False):
        self.dataset = open_dataset(data_dir)
        self.entries = self.dataset.select(group=config.group, split=config.split)
        if not self.entries:
            raise ValueError(f"{self.dataset.root} has no garments of group {config.group!r} and split "
                             f"{config.split!r}; build a dataset with seen categories (`wordrobe data make`)")
        self.ids = [e["id"] for e in self.entries]
        self.config = config
        dc = self.dataset.config
        #: stored queries per group, in storage order: surface, one per Gaussian sigma, uniform (data/udf.py)
        self.group_sizes = [int(dc.n_surface), *(int(c) for c in dc.n_near), int(dc.n_uniform)]
        if config.query_mix and (len(config.query_mix) != len(self.group_sizes) or min(config.query_mix) < 0
                                 or not math.isclose(sum(config.query_mix), 1.0, abs_tol=1e-6)):
            raise ValueError(f"LatentConfig.query_mix needs {len(self.group_sizes)} non-negative shares summing to 1 "
                             f"(surface, each Gaussian sigma, uniform), got {config.query_mix}")
        targets = sorted({stage_target(config, s) for s in stages})
        keys = ["points"] + [f"{t}_{a}" for t in targets for a in ("queries", "udf", "grad")]
        self.arrays = []
        for e in tqdm(self.entries, desc="loading garments", unit="garment", disable=not progress):
            a = self.dataset.arrays(e)
            missing = [k for k in keys if k not in a]
            if missing:
                raise ValueError(f"{self.dataset.folder(e)}/udf.npz lacks {missing}; rebuild the dataset")
            if len(a["points"]) < config.n_points:
                raise ValueError(f"garment {e['id']} stores {len(a['points'])} encoder points but the config asks "
                                 f"for n_points = {config.n_points}; use a smaller preset or rebuild the dataset "
                                 "with more points (DataConfig.n_points)")
            self.arrays.append({k: np.ascontiguousarray(a[k], dtype=np.float32) for k in keys})
        #: network-unit (vertices, faces) of each garment's target meshes, for the hard and mined negatives' exact UDF
        self.meshes = {t: [] for t in targets} if (config.hard_negatives or config.mined_negatives) else {}
        if self.meshes:
            for e in self.entries:
                for t in targets:
                    m = self.dataset.mesh(e, coarse=(t == "coarse"))
                    self.meshes[t].append((np.ascontiguousarray(to_network(m.vertices)),
                                           np.ascontiguousarray(m.faces, dtype=np.int64)))

    def __len__(self) -> int:
        return len(self.entries)

    def _query_indices(self, rng, n_stored: int) -> np.ndarray:
        """Indices of one garment's ``queries_per_garment`` queries: stratified by ``config.query_mix``."""
        cfg, total = self.config, int(self.config.queries_per_garment)
        if not cfg.query_mix:
            return rng.choice(n_stored, total, replace=n_stored < total)
        sizes = self.group_sizes
        if sum(sizes) != n_stored:
            raise ValueError(f"{self.dataset.root}: a garment stores {n_stored} queries but the dataset config says "
                             f"{sum(sizes)}; rebuild the dataset or train with query_mix=()")
        counts = np.floor(np.asarray(cfg.query_mix, dtype=np.float64) * total).astype(int)
        counts[np.argmax(cfg.query_mix)] += total - counts.sum()  # exactly ``total`` queries
        starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
        out = [s + rng.choice(n, c, replace=n < c) for s, n, c in zip(starts, sizes, counts) if c > 0]
        return np.concatenate(out)

    def batch(self, indices, stage: str, seed: int, epoch: int, salt: int = 0) -> dict:
        """Stacked torch tensors for garments ``indices``: points (B,N,3), queries (B,Q,3), udf (B,Q), grad."""
        cfg = self.config
        target = stage_target(cfg, stage)
        pts, pts2, qs, us, gs = [], [], [], [], []
        two = cfg.latent_consistency > 0 and stage == "coarse"
        for i in indices:
            a = self.arrays[int(i)]
            rng = np.random.default_rng([int(seed), STAGES.index(stage), int(epoch), int(i), int(salt)])
            p = a["points"]
            if two:  # two disjoint point sets of the same garment (L_consist); fewer stored points: overlapping
                sel = rng.permutation(len(p))
                pts.append(p[sel[: cfg.n_points]])
                pts2.append(p[sel[-cfg.n_points:]])
            else:
                pts.append(p[rng.choice(len(p), cfg.n_points, replace=False)])
            q = a[f"{target}_queries"]
            sel = self._query_indices(rng, len(q))
            qs.append(q[sel])
            us.append(a[f"{target}_udf"][sel])
            gs.append(a[f"{target}_grad"][sel])
        if cfg.hard_negatives and len(indices) > 1:
            self._add_hard_negatives(indices, target, seed, epoch, salt, qs, us, gs)
        out = {k: torch.from_numpy(np.stack(v)) for k, v in
               (("points", pts), ("queries", qs), ("udf", us), ("grad", gs))}
        if two:
            out["points2"] = torch.from_numpy(np.stack(pts2))
        return out

    def _add_hard_negatives(self, indices, target, seed, epoch, salt, qs, us, gs) -> None:
        """Append ``hard_negatives`` queries per garment: points on the *other* garments' surfaces (plus a
        little noise), labelled with this garment's exact UDF (clipped) and gradient."""
        n = int(self.config.hard_negatives)
        ids = [int(i) for i in indices]
        surf = self.group_sizes[0]
        for j, i in enumerate(ids):
            rng = np.random.default_rng([int(seed), 7, int(epoch), i, int(salt)])
            others = [o for o in ids if o != i]
            pick = rng.choice(len(others), n)
            pts = np.empty((n, 3), dtype=np.float64)
            for o in np.unique(pick):
                m = pick == o
                src = self.arrays[others[o]][f"{target}_queries"][:surf]
                pts[m] = src[rng.integers(0, len(src), int(m.sum()))]
            pts += rng.normal(0.0, 0.01, pts.shape)
            u, g = self._exact_labels(target, i, pts)
            qs[j] = np.concatenate([qs[j], pts.astype(np.float32)])
            us[j] = np.concatenate([us[j], u])
            gs[j] = np.concatenate([gs[j], g])

    def _exact_labels(self, target: str, i: int, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Garment ``i``'s exact UDF (clipped) and its gradient at ``pts``, float32: the labels of extra queries."""
        v, f = self.meshes[target][i]
        d, g = unsigned_distance(SimpleNamespace(vertices=v, faces=f), pts)
        return np.minimum(d, UDF_CLIP).astype(np.float32), g.astype(np.float32)

    def add_mined_negatives(self, model, batch: dict, indices, stage: str, seed: int, epoch: int) -> dict:
        """``batch`` with ``mined_negatives`` more queries per garment: where ``model`` now predicts surface.

        The codes come from a gradient-free encoder pass over the batch's point clouds (BatchNorm running
        statistics untouched); of ``mined_pool`` uniform points of the cube per garment, those with the smallest
        predicted UDF at the stage's level join the queries with this garment's exact (clipped) UDF and gradient.
        Surface the garment really has is labelled ~0 and costs nothing; surface it lacks (a ghost hood or sleeve)
        is labelled with its true distance, which is what the random queries rarely hit.
        """
        cfg = self.config
        n, pool_n = int(cfg.mined_negatives), int(cfg.mined_pool)
        if not n:
            return batch
        target, level = stage_target(cfg, stage), stage_level(cfg, stage)
        ids = [int(i) for i in indices]
        pools = np.stack([np.random.default_rng([int(seed), 11, STAGES.index(stage), int(epoch), i]).uniform(
            -1.0, 1.0, (pool_n, 3)) for i in ids]).astype(np.float32)
        dev = batch["points"].device
        bns = [m for m in model.modules() if isinstance(m, torch.nn.modules.batchnorm._BatchNorm)]
        saved = [(bn.momentum, None if bn.num_batches_tracked is None else bn.num_batches_tracked.clone())
                 for bn in bns]
        try:
            for bn in bns:
                bn.momentum = 0.0  # a train-mode forward that leaves the running statistics as they are
            with torch.no_grad():
                z = model.encode(batch["points"])
                logits = model.logits(z, torch.from_numpy(pools).to(dev), level)
        finally:
            for bn, (m, tracked) in zip(bns, saved):
                bn.momentum = m
                if tracked is not None:
                    bn.num_batches_tracked.copy_(tracked)
        # the largest logits are the smallest predicted UDFs (u = clip * sigmoid(-logit))
        top = torch.topk(logits.float(), n, dim=1).indices.cpu().numpy()
        qs, us, gs = [], [], []
        for j, i in enumerate(ids):
            pts = pools[j][top[j]].astype(np.float64)
            u, g = self._exact_labels(target, i, pts)
            qs.append(pts.astype(np.float32))
            us.append(u)
            gs.append(g)
        out = dict(batch)
        for k, extra in (("queries", qs), ("udf", us), ("grad", gs)):
            out[k] = torch.cat([batch[k], torch.from_numpy(np.stack(extra)).to(dev)], dim=1)
        return out


# ----------------------------------------------------------------------------------------------- helpers
def _dist_env() -> tuple[int, int, int]:
    """(rank, world size, local rank) from the torchrun environment (0, 1, 0 outside torchrun)."""
    if dist.is_available() and dist.is_initialized():
        return dist.get_rank(), dist.get_world_size(), int(os.environ.get("LOCAL_RANK", 0))
    return int(os.environ.get("RANK", 0)), int(os.environ.get("WORLD_SIZE", 1)), int(os.environ.get("LOCAL_RANK", 0))


def _stage_modules(model, stage: str, single_stage: bool = False):
    if single_stage:
        return [model.encoder, model.coarse, model.fine]
    return [model.encoder, model.coarse] if stage == "coarse" else [model.fine]


def _set_stage_mode(model, stage: str, single_stage: bool = False) -> None:
    """Train mode and gradients for the stage's modules; eval mode and frozen weights for the others."""
    trained = _stage_modules(model, stage, single_stage)
    for m in (model.encoder, model.coarse, model.fine):
        on = any(m is t for t in trained)
        m.train(on)
        for p in m.parameters():
            p.requires_grad_(on)


def calibrate_batchnorm(model, trainset: TrainSet, stage: str, seed: int, epoch: int, device) -> None:
    """Re-estimate running statistics of the stage's BatchNorm layers over the whole train set ("precise BN").

    Every garment is seen once, in batches of ``batch_size`` with fixed sampling, in train mode without
    gradients; running statistics become the average of the batch statistics (momentum ``None``).  Every
    process computes the same thing, so ranks stay identical under torchrun.
    """
    bns = [m for mod in _stage_modules(model, stage, trainset.config.single_stage) for m in mod.modules()
           if isinstance(m, torch.nn.modules.batchnorm._BatchNorm)]
    saved = [bn.momentum for bn in bns]
    for bn in bns:
        bn.reset_running_stats()
        bn.momentum = None
    try:
        with torch.no_grad():
            bs = trainset.config.batch_size
            for s in range(0, len(trainset), bs):
                b = trainset.batch(range(s, min(s + bs, len(trainset))), stage, seed, epoch, salt=1)
                z = model.encode(b["points"].to(device))
                model.logits(z, b["queries"].to(device), stage_level(trainset.config, stage))
    finally:
        for bn, m in zip(bns, saved):
            bn.momentum = m


def latent_statistics(model, trainset: TrainSet, seed: int, device) -> dict:
    """Mean ``(L,)`` and covariance ``(L, L)`` of the train garments' latents (eval mode), for sampling."""
    model.eval()
    zs = []
    with torch.no_grad():
        bs = trainset.config.batch_size
        for s in range(0, len(trainset), bs):
            b = trainset.batch(range(s, min(s + bs, len(trainset))), "coarse", seed, 0, salt=2)
            zs.append(model.encode(b["points"].to(device)).float().cpu())
    z = torch.cat(zs)
    cov = torch.cov(z.t()) if len(z) > 1 else torch.zeros(z.shape[1], z.shape[1])
    return {"mean": z.mean(0), "cov": cov.reshape(z.shape[1], z.shape[1]), "n": len(z)}


def stage_forward(model, stage: str, level: str | None = None):
    """The forward pass of one training stage as an ``nn.Module`` (so DistributedDataParallel can wrap it).

    ``forward(points, queries, points2=None) -> (z, logits, grad, z2)``: latents (with gradients in stage
    "coarse", without in "fine"), the stage's logits, the UDF gradient w.r.t. the queries (kept in the graph for
    L_grad) and, in stage "coarse" when ``points2`` is given, the latents of those second point sets (else None).
    ``level``: decoder output trained (default: the stage's own; ``"fine"`` for the single-stage variant).
    """
    class StageForward(torch.nn.Module):
        def __init__(self):
            super().__init__()
            self.model = model

        def forward(self, points, queries, points2=None):
            z2 = None
            if stage == "coarse" and points2 is not None:
                # both point sets in one encoder call: one set of BatchNorm statistics for 2B clouds
                z, z2 = self.model.encode(torch.cat([points, points2])).split(len(points))
            elif stage == "coarse":
                z = self.model.encode(points)
            else:
                with torch.no_grad():
                    z = self.model.encode(points)
            logits, _, grad = udf_and_grad(self.model, z, queries, level or stage, create_graph=True)
            return z, logits, grad, z2

    return StageForward()


def training_step(step_module, opt, batch: dict, config: LatentConfig, stage: str, device, queue=None):
    """One optimisation step; returns the detached ``[loss, dist, grad, latent, consist]`` (fp32 tensor).

    ``queue``: a list holding the ``(M, L)`` tensor of earlier codes for L_latent (``config.latent_queue > 0``);
    it is updated in place with this batch's codes (newest first, at most ``latent_queue`` rows).

    ``lambda_dist L_dist + lambda_grad L_grad (+ lambda_latent L_latent + latent_consistency L_consist in stage
    "coarse")``; the forward runs
    under bfloat16 autocast when ``config.bf16`` (losses in fp32).  Raises FloatingPointError on a
    non-finite loss.
    """
    device = torch.device(device)
    with torch.autocast(device.type, dtype=torch.bfloat16, enabled=bool(config.bf16)):
        z, logits, pred_grad, z2 = step_module(batch["points"], batch["queries"], batch.get("points2"))
    l_dist = dist_loss(logits, batch["udf"], config.udf_clip)
    l_grad = grad_loss(pred_grad, batch["grad"], batch["udf"], config.udf_clip)
    lam_latent = config.lambda_latent if stage == "coarse" else 0.0
    # L_consist: one garment, two disjoint point sets, one code
    l_cons = consistency_loss(z, z2) if z2 is not None else torch.zeros((), device=device)
    # a batch of fewer than 4 garments (only on datasets smaller than 4 garments per step) cannot carry the
    # unbiased estimate; it falls back to the paper's batch formula
    estimator = config.latent_estimator if z.shape[0] >= 4 else "batch"
    bank = queue[0] if queue else None
    l_lat = latent_loss(z, estimator, bank) if lam_latent > 0 else torch.zeros((), device=device)
    loss = (config.lambda_dist * l_dist + config.lambda_grad * l_grad + lam_latent * l_lat
            + config.latent_consistency * l_cons)
    if not torch.isfinite(loss):
        raise FloatingPointError("non-finite loss (lower --lr or disable --bf16)")
    opt.zero_grad(set_to_none=True)
    loss.backward()
    opt.step()
    if queue is not None and config.latent_queue > 0 and stage == "coarse":
        new = z.detach().float().cpu()
        queue[:] = [torch.cat([new, queue[0]])[: config.latent_queue] if queue else new[: config.latent_queue]]
    return torch.stack([loss, l_dist, l_grad, l_lat, l_cons]).detach().float()


# ----------------------------------------------------------------------------------------------- train
def train_latent(data_dir, out_dir, config: LatentConfig | None = None, stage: str = "both",
                 resume: bool = False, seed: int = 0, progress: bool = True, callbacks=None, device=None):
    """Train the garment latent space (encoder + coarse and fine decoders); returns the model in eval mode.

    ``stage``: ``"both"`` (coarse then fine), ``"coarse"``, or ``"fine"`` (continues a run folder whose coarse
    stage is complete).  ``resume=True`` continues the run in ``out_dir`` from its last checkpoint, exactly
    (same weights as an uninterrupted run); without it an existing run in ``out_dir`` is an error.
    ``callbacks``: callables receiving one dict per step and per epoch (``event``, ``stage``, ``epoch``,
    ``step``, losses, and ``model``); raising from a callback stops training (the last checkpoint stays).
    ``device``: torch device (default CUDA when available, else CPU).  Under torchrun each process trains
    on its shard of the garments and rank 0 writes the files.  Introduced in notebook 01.
    """
    config = LatentConfig.default() if config is None else config  # checked when built (__post_init__)
    if stage not in ("both",) + STAGES:
        raise ValueError(f"stage must be 'both', 'coarse' or 'fine', got {stage!r}")
    plan = list(STAGES) if stage == "both" else [stage]
    seed = int(seed)
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ValueError(f"{out} exists and is not a folder; choose another --out")

    # -- distributed setup (torchrun) ----------------------------------------------------------------------
    rank, world, local_rank = _dist_env()
    own_group = False
    if world > 1 and not dist.is_initialized():
        backend = "nccl" if torch.cuda.is_available() else "gloo"
        dist.init_process_group(backend=backend)
        own_group = True
    if device is None:
        device = torch.device(f"cuda:{local_rank}" if torch.cuda.is_available() else "cpu")
    device = torch.device(device)
    if device.type == "cuda":
        torch.cuda.set_device(device)
    is_main = rank == 0

    try:
        # -- existing run? -------------------------------------------------------------------------------
        # stage "fine" continues a run whose coarse stage is complete without --resume
        ckpt = runs.open_run(out, CKPT_FORMAT, CKPT_VERSION, "latent", COMMAND, resume, continues=lambda c: (
            stage == "fine" and c["completed"] == ["coarse"] and c["stage"] == "coarse"))
        if ckpt is not None:
            runs.check_resume(out, ckpt, config_to_dict(config), seed, RESUMABLE_FIELDS, legacy_config())
            if ckpt["world_size"] != world:
                raise ValueError(f"{out} was trained with {ckpt['world_size']} process(es), now {world}; resume "
                                 "with the same number of processes (torchrun --nproc_per_node)")
        elif stage == "fine":
            raise ValueError(f"stage 'fine' needs a run whose coarse stage is complete in {out}; "
                             "train --stage coarse (or both) first")

        trainset = TrainSet(data_dir, config, stages=plan if ckpt is None else STAGES, progress=progress and is_main)
        if ckpt is not None and ckpt["data"]["ids"] != trainset.ids:
            raise ValueError(f"{data_dir} holds other training garments than the run in {out} was trained on "
                             f"({len(trainset.ids)} vs {len(ckpt['data']['ids'])}); use the same --data")

        # -- model, state ----------------------------------------------------------------------------------
        runs.seed_everything(seed)
        model = GarmentUDF(config).to(device)
        history: list[dict] = []
        completed: list[str] = []
        latent_stats = None
        queue: list = []  # L_latent's queue of earlier codes (config.latent_queue), saved with the checkpoint
        cur_stage, cur_epoch, opt_state = None, 0, None
        if ckpt is not None:
            model.load_state_dict(ckpt["model"])
            history, completed = list(ckpt["history"]), list(ckpt["completed"])
            latent_stats = ckpt.get("latent_stats")
            queue = [ckpt["latent_queue"]] if ckpt.get("latent_queue") is not None else []
            cur_stage, cur_epoch, opt_state = ckpt["stage"], int(ckpt["epoch"]), ckpt.get("optimizer")
            runs.set_rng_state(ckpt["rng"])
        if "fine" in plan and "coarse" not in plan and "coarse" not in completed:
            raise ValueError(f"the coarse stage of {out} is not complete; resume it with --stage coarse or both")

        last_plot = time.monotonic()
        cbs = list(callbacks or [])

        for st in plan:
            n_epochs = config.epochs_coarse if st == "coarse" else config.epochs_fine
            start = cur_epoch if st == cur_stage else 0
            if st in completed and (st != cur_stage or start >= n_epochs):
                continue  # finished earlier (a later stage may have started since)
            if st == "fine" and "coarse" not in completed:
                raise ValueError("the fine stage needs a finished coarse stage (epochs_coarse is 0?); "
                                 "train the coarse stage first")
            _set_stage_mode(model, st, config.single_stage)
            params = [p for m in _stage_modules(model, st, config.single_stage) for p in m.parameters()]
            opt = torch.optim.AdamW(params, lr=config.lr, weight_decay=config.weight_decay)
            if st == cur_stage and opt_state is not None:
                opt.load_state_dict(opt_state)
            step_module = stage_forward(model, st, stage_level(config, st))
            if world > 1:
                step_module = DDP(step_module, device_ids=[device.index] if device.type == "cuda" else None)
            sampler = DistributedSampler(range(len(trainset)), num_replicas=world, rank=rank, shuffle=True,
                                         seed=seed + 1000 * STAGES.index(st), drop_last=False)
            steps_per_epoch = math.ceil(len(sampler) / config.batch_size)
            total = n_epochs * steps_per_epoch
            warm = int(round(float(config.lr_warmup) * total))
            bar = tqdm(total=(n_epochs - start) * steps_per_epoch, desc=f"latent {st}", unit="step",
                       disable=not (progress and is_main))
            try:
                for epoch in range(start, n_epochs):
                    sampler.set_epoch(epoch)
                    # near-equal batches (5 garments, batch 4 -> 3 + 2): the latent covariance needs >= 2
                    batches = np.array_split(np.asarray(list(sampler)), steps_per_epoch)
                    _set_stage_mode(model, st, config.single_stage)
                    sums: dict[str, float] = {}
                    for step in range(steps_per_epoch):
                        idx = batches[step]
                        lr = runs.learning_rate(epoch * steps_per_epoch + step, config.lr, total - 1, warm,
                                                config.lr_final, config.lr_schedule)
                        for group in opt.param_groups:
                            group["lr"] = lr
                        b = {k: v.to(device) for k, v in trainset.batch(idx, st, seed, epoch).items()}
                        b = trainset.add_mined_negatives(model, b, idx, st, seed, epoch)
                        try:
                            vals = training_step(step_module, opt, b, config, st, device, queue)
                        except FloatingPointError as exc:
                            raise FloatingPointError(f"{exc} at {st} epoch {epoch} step {step}") from None
                        if world > 1:
                            dist.all_reduce(vals)
                            vals /= world
                        rec = {"event": "step", "stage": st, "epoch": epoch, "step": step,
                               **{k: float(v) for k, v in zip(LOSS_NAMES, vals.tolist())}}
                        if st == "fine":
                            rec.pop("latent")
                        if st == "fine" or not config.latent_consistency:
                            rec.pop("consist")
                        history.append(rec)
                        for k in LOSS_NAMES:
                            if k in rec:
                                sums[k] = sums.get(k, 0.0) + rec[k]
                        bar.update()
                        bar.set_postfix(epoch=epoch, loss=f"{rec['loss']:.4f}")
                        for cb in cbs:
                            cb(dict(rec, model=model))
                    done = epoch + 1 == n_epochs
                    if config.bn_calibration and (done or (epoch + 1) % config.bn_calibration_every == 0):
                        calibrate_batchnorm(model, trainset, st, seed, epoch, device)
                    erec = {"event": "epoch", "stage": st, "epoch": epoch, "lr": lr,
                            **{k: v / steps_per_epoch for k, v in sums.items()}}
                    history.append(erec)
                    if done and st not in completed:
                        completed.append(st)
                    if done and st == "coarse":
                        latent_stats = latent_statistics(model, trainset, seed, device)
                        _set_stage_mode(model, st, config.single_stage)
                    if is_main:
                        out.mkdir(parents=True, exist_ok=True)
                        state = {
                            "format": CKPT_FORMAT, "version": CKPT_VERSION, "package_version": __version__,
                            "config": config_to_dict(config), "seed": seed, "world_size": world,
                            "data": {"root": str(Path(data_dir).resolve()), "ids": trainset.ids},
                            "stage": st, "epoch": epoch + 1, "completed": list(completed),
                            "model": model.state_dict(), "optimizer": opt.state_dict(), "rng": runs.rng_state(),
                            "history": history, "latent_stats": latent_stats,
                            "latent_queue": queue[0] if queue else None}
                        # the plot costs ~0.3 s: draw it at the end of a stage and at most once a minute
                        plot = done or time.monotonic() - last_plot > PLOT_EVERY_S
                        runs.save_run(out, state, plot_loss_curve if plot else None)
                        if plot:
                            last_plot = time.monotonic()
                    if world > 1:
                        dist.barrier()
                    for cb in cbs:
                        cb(dict(erec, model=model))
            finally:
                bar.close()
            cur_stage, cur_epoch, opt_state = None, 0, None
        model.eval()
        return model
    finally:
        if own_group and dist.is_initialized():
            dist.destroy_process_group()
