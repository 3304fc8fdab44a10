"""Configuration dataclasses with presets, and fast mode.

Each config has three presets: ``tiny()`` (CI and ``WORDROBE_FAST=1``: seconds), ``default()`` (a laptop CPU)
and ``paper()`` (the paper's sizes, for a GPU).  Notebooks choose with ``preset(fast_mode())``.
"""
from __future__ import annotations

import os
from dataclasses import dataclass


def fast_mode() -> bool:
    """True when the environment variable ``WORDROBE_FAST`` is set to 1/true/yes (CI sets it)."""
    return os.environ.get("WORDROBE_FAST", "").strip().lower() in {"1", "true", "yes", "on"}


@dataclass(frozen=True)
class DataConfig:
    """How a garment dataset and its UDF ground truth are built (see ``wordrobe_lite.data.dataset``)."""

    per_category: int = 8          # garments per category
    n_surface: int = 20_000        # on-surface queries (udf = 0)
    n_near: tuple = (20_000, 20_000, 10_000)   # Gaussian offsets with sigma 0.003, 0.01, 0.1 (network units)
    n_uniform: int = 10_000        # uniform queries in the cube [-1, 1]^3
    n_points: int = 4_096          # surface point cloud stored for the encoder
    coarse_faces: int = 1_500      # target face count of the decimated coarse mesh
    coarse_smooth_iters: int = 10  # Laplacian smoothing iterations of the coarse mesh
    test_fraction: float = 0.2     # share of each seen category held out as seen-category test garments

    @classmethod
    def tiny(cls) -> "DataConfig":
        return cls(per_category=2, n_surface=2_000, n_near=(2_000, 2_000, 1_000), n_uniform=1_000,
                   n_points=1_024, coarse_faces=800, coarse_smooth_iters=5)

    @classmethod
    def default(cls) -> "DataConfig":
        return cls()

    @classmethod
    def paper(cls) -> "DataConfig":
        return cls(per_category=100, n_surface=50_000, n_near=(50_000, 50_000, 25_000), n_uniform=25_000,
                   n_points=20_000, coarse_faces=3_000)

    @classmethod
    def preset(cls, name: str) -> "DataConfig":
        return _preset(cls, name)


def _preset(cls, name: str):
    """Look up a preset by name, with an error listing the valid ones."""
    names = ("tiny", "default", "paper")
    if name not in names:
        raise ValueError(f"unknown preset {name!r} for {cls.__name__}; choose one of {', '.join(names)}")
    return getattr(cls, name)()


@dataclass(frozen=True)
class LatentConfig:
    """The garment latent space: DGCNN encoder, coarse/fine CBN decoders and their two-stage training.

    Architecture and loss weights follow DrapeNet (De Luigi et al., CVPR 2023) as used by WordRobe
    (Srivastava et al., CVPR 2024); see ``wordrobe_lite.latent.models`` and ``wordrobe_lite.latent.train`` (notebook 01).
    """

    latent_dim: int = 32                         # garment code size
    n_points: int = 1_024                        # encoder point cloud per garment (subsampled each step)
    k: int = 10                                  # neighbours of the static kNN graph (DrapeNet: 20)
    encoder_widths: tuple = (64, 64, 128, 256)   # EdgeConv widths (DGCNN)
    latent_norm: bool = True                     # BatchNorm (no affine) on the pooled code (models.DGCNNEncoder);
                                                 # needs batches of >= 6 garments (tiny() turns it off)
    decoder_width: int = 256                     # width of the residual CBN MLPs (DrapeNet: 512)
    decoder_blocks: int = 4                      # residual blocks per decoder (DrapeNet: 5)
    n_freqs: int = 10                            # NeRF positional-encoding frequencies (10 -> 63 dims)
    udf_clip: float = 0.1                        # UDF clip distance, network units
    batch_size: int = 8                          # garments per step (per process under torchrun)
    queries_per_garment: int = 1_024             # UDF queries drawn per garment per step
    # shares of those queries drawn from each stored group (surface, Gaussian sigma 0.003 / 0.01 / 0.1,
    # uniform); () draws uniformly over all stored queries.  More far-field queries than stored (25% vs
    # 12.5% uniform) carve away the "mean garment" ghost surfaces a short training otherwise leaves.
    query_mix: tuple = (0.15, 0.2, 0.2, 0.2, 0.25)
    lr: float = 1e-3                             # AdamW learning rate (peak)
    lr_schedule: str = "cosine"                  # per step within each stage: "cosine" (to lr * lr_final) or "constant"
    lr_final: float = 0.05                       # final learning rate of the cosine schedule, as a fraction of lr
    weight_decay: float = 1e-4                   # AdamW weight decay
    epochs_coarse: int = 30                      # stage 1: encoder + coarse decoder (one epoch = one pass over the garments)
    epochs_fine: int = 5                         # stage 2: fine decoder (stage-1 weights frozen)
    lambda_dist: float = 1.0                     # WordRobe loss weights
    lambda_grad: float = 0.3
    lambda_latent: float = 0.2
    # how L_latent estimates ||cov(Z) - I||^2 from a batch (losses.latent_loss): "batch" (the paper's formula;
    # biased towards shrinking codes when batch_size - 1 < latent_dim) or "unbiased" (the population value;
    # needs batch_size >= 4; measured no better in results/latent_ablation.md, so not the default)
    latent_estimator: str = "batch"
    bn_calibration: bool = True                  # re-estimate BatchNorm statistics on the train set ("precise BN")
    bn_calibration_every: int = 10               # ... every this many epochs and at the end of each stage
    group: str = "seen"                          # which garments train the latent space
    split: str = "train"
    bf16: bool = False                           # bfloat16 autocast (CPU or GPU); fp32 master weights
    # -- ablation switches (experiments/latent_ablation.py); the defaults are WordRobe's two-stage method
    stage1_target: str = "coarse"                # ground truth stage 1 fits: "coarse" (WordRobe) or "fine"
    single_stage: bool = False                   # Ours*: ONE stage trains encoder + both decoders on the fine GT

    @classmethod
    def tiny(cls) -> "LatentConfig":
        return cls(n_points=256, k=8, encoder_widths=(32, 32, 64, 64), decoder_width=64, decoder_blocks=2,
                   n_freqs=6, batch_size=4, queries_per_garment=512, query_mix=(), lr=1e-3, epochs_coarse=2,
                   epochs_fine=1, bn_calibration_every=1, latent_norm=False)

    @classmethod
    def default(cls) -> "LatentConfig":
        # about 1170 + 195 steps on the shipped model's dataset (32 garments per category: 312 training garments,
        # 39 steps per epoch): ~50 min on two cores of a 2 GHz Xeon without bf16 hardware, fp32 (bench/train.py);
        # WordRobe's 20 + 10 epochs assume ~2000 garments per epoch
        return cls()

    @classmethod
    def paper(cls) -> "LatentConfig":
        # DrapeNet's sizes and WordRobe's 20 + 10 epochs; batch, queries and lr are our choices for one GPU
        return cls(n_points=20_000, k=20, decoder_width=512, decoder_blocks=5, batch_size=16,
                   queries_per_garment=20_000, lr=1e-4, epochs_coarse=20, epochs_fine=10, bn_calibration_every=1,
                   latent_norm=False)

    @classmethod
    def ablation(cls) -> "LatentConfig":
        """The reduced budget shared by every variant of the latent ablation (``experiments/latent_ablation.py``).

        The ``default()`` recipe with half the queries and 55 epochs (~440 steps on a 6-per-category dataset),
        bf16 autocast (about 10 minutes per variant on one core of a CPU with bf16 matrix units; on one without,
        bf16 is about 2x slower than fp32: ``python bench/train.py``) and the paper's literal batch formula for
        L_latent, so that the paper's variants are the paper's method; the variants change only the switches
        below and the loss weights.
        """
        return cls(queries_per_garment=512, epochs_coarse=40, epochs_fine=15, bf16=True, latent_estimator="batch")

    @classmethod
    def preset(cls, name: str) -> "LatentConfig":
        return _preset(cls, name)
