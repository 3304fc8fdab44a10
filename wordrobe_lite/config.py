"""Every configuration dataclass of the package, with its presets, and fast mode (notebooks 00, 01 and 04).

* `DataConfig` (dataset and UDF ground truth, notebook 00), `LatentConfig` (latent space and its training,
  notebook 01), `TextureConfig` (texturing, notebook 04), `EmbedderConfig` (the embedded text/image embedder,
  notebook 03), `MappingConfig` (the embedding -> latent mapping MLP_map, notebook 03).
* Every config has the presets `PRESETS`: ``tiny()`` (CI and ``WORDROBE_FAST=1``: seconds), ``default()`` (a
  laptop CPU) and ``paper()`` (the paper's sizes, for a GPU); a config may add named extras (``EXTRA_PRESETS``,
  e.g. ``LatentConfig.ablation()``).  ``Cls.preset(name)`` knows all of them, ``Cls.preset_names()`` lists them.
  Notebooks choose with ``Cls.preset(preset_name())``: ``"tiny"`` in fast mode, else ``"default"``.
* ``cfg.to_dict()`` gives plain JSON values (tuples become lists); ``Cls.from_dict(d)`` is its inverse
  (``strict=True`` refuses unknown keys, so a newer file is not misread silently).
* Values are checked when a config is built (``__post_init__``): a bad value raises ValueError naming the field.
"""
from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass

#: The presets every config has.
PRESETS = ("tiny", "default", "paper")
#: Frame presets of imported meshes (`wordrobe_lite.garments.io.align_to_canonical`).
FRAME_PRESETS = ("auto", "canonical", "korosteleva", "makehuman", "smpl")
#: Arm pose handling of imported meshes (`wordrobe_lite.garments.io.align_to_canonical`, `garments.pose`).
POSE_MODES = ("auto", "keep")


def config_differences(saved: dict, now: dict, ignore=()) -> list[str]:
    """``"field: checkpoint X vs now Y"`` for every field where a checkpoint's saved config differs from ``now``
    (both as dicts), except the ``ignore`` fields (those a resumed run may change); what resume refuses on."""
    return [f"{k}: checkpoint {saved.get(k)!r} vs now {now.get(k)!r}" for k in sorted(set(saved) | set(now))
            if k not in ignore and saved.get(k) != now.get(k)]


def fast_mode() -> bool:
    """True when the environment variable ``WORDROBE_FAST`` is set to 1/true/yes (CI sets it)."""
    return os.environ.get("WORDROBE_FAST", "").strip().lower() in {"1", "true", "yes", "on"}


def preset_name(fast: bool | None = None) -> str:
    """The preset notebooks use: ``"tiny"`` in fast mode (``fast=None`` reads `fast_mode`), else ``"default"``."""
    return "tiny" if (fast_mode() if fast is None else fast) else "default"


class _Presets:
    """Preset lookup and dict conversion shared by every config dataclass."""

    #: named presets beyond `PRESETS` (classmethods of the same name)
    EXTRA_PRESETS: tuple = ()
    #: fields added after files were first written, with the value that reproduces what older files meant
    LEGACY_DEFAULTS: dict = {}

    @classmethod
    def preset_names(cls) -> tuple:
        return PRESETS + tuple(cls.EXTRA_PRESETS)

    @classmethod
    def preset(cls, name: str):
        """The preset called ``name`` (one of `preset_names`), with an error listing the valid ones."""
        names = cls.preset_names()
        if name not in names:
            raise ValueError(f"unknown preset {name!r} for {cls.__name__}; choose one of {', '.join(names)}")
        return getattr(cls, name)()

    def to_dict(self, **overrides) -> dict:
        """Plain JSON values (tuples become lists), with ``overrides`` applied."""
        d = dataclasses.asdict(dataclasses.replace(self, **overrides) if overrides else self)
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()}

    @classmethod
    def from_dict(cls, d: dict, strict: bool = True):
        """Inverse of `to_dict`.  Missing fields of `LEGACY_DEFAULTS` take their legacy value; unknown keys raise
        with ``strict=True`` and are ignored otherwise."""
        d = {**cls.LEGACY_DEFAULTS, **dict(d)}
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown and strict:
            raise ValueError(f"{cls.__name__} has no fields {unknown}; the file was written by a newer wordrobe_lite")
        return cls(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in d.items() if k in names})


def _at_least(cfg, minimum: int, *names: str) -> None:
    for name in names:
        if int(getattr(cfg, name)) < minimum:
            raise ValueError(f"{type(cfg).__name__}.{name} must be >= {minimum}, got {getattr(cfg, name)}")


@dataclass(frozen=True)
class DataConfig(_Presets):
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

    def __post_init__(self):
        _at_least(self, 0, "per_category", "n_surface", "n_uniform", "n_points", "coarse_smooth_iters")
        if len(self.n_near) != 3 or min(int(c) for c in self.n_near) < 0:
            raise ValueError(f"DataConfig.n_near needs one count >= 0 per sigma (0.003, 0.01, 0.1), got {self.n_near}")
        if int(self.coarse_faces) < 4:
            raise ValueError(f"DataConfig.coarse_faces must be >= 4, got {self.coarse_faces}")
        if not 0.0 <= float(self.test_fraction) < 1.0:
            raise ValueError(f"DataConfig.test_fraction is a share in [0, 1), got {self.test_fraction}")

    @property
    def n_queries(self) -> int:
        """UDF queries per garment and ground truth (surface + Gaussian offsets + uniform)."""
        return int(self.n_surface) + sum(int(c) for c in self.n_near) + int(self.n_uniform)


#: learning-rate schedules of `LatentConfig.lr_schedule`
LR_SCHEDULES = ("cosine", "constant")
#: training stages (`wordrobe_lite.latent.train`)
STAGES = ("coarse", "fine")
DECODERS = ("cbn", "grid")


@dataclass(frozen=True)
class LatentConfig(_Presets):
    """The garment latent space: DGCNN encoder, coarse/fine CBN decoders and their two-stage training.

    Architecture and loss weights follow DrapeNet (De Luigi et al., CVPR 2023) as used by WordRobe
    (Srivastava et al., ECCV 2024); see ``wordrobe_lite.latent.models`` and ``wordrobe_lite.latent.train`` (notebook 01).
    """

    latent_dim: int = 32                         # garment code size
    n_points: int = 1_024                        # encoder point cloud per garment (subsampled each step)
    k: int = 10                                  # neighbours of the static kNN graph (DrapeNet: 20)
    encoder_widths: tuple = (64, 64, 128, 256)   # EdgeConv widths (DGCNN)
    encoder_head: int = 0                        # width of a residual MLP head on the pooled code (0: the paper's
                                                 # linear readout; added by the cycle stage, CycleConfig.head)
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
    lr_warmup: float = 0.0                       # share of each stage's steps with a linear warm-up from 0 to lr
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
    # codes of earlier steps (detached) that join the batch's codes in L_latent's covariance: 0 = the batch only.
    # With a queue of M codes, L_latent = ||cov([Z; queue]) - I||^2 over B + M codes (MoCo-style memory, He et
    # al. 2020): far less variance than any estimate from 8 codes (results/latent_diagnosis.md, fit probes)
    latent_queue: int = 0
    # weight of L_consist (latent.losses.consistency_loss): the codes of two disjoint point sets of one garment
    # should agree; 0 = off (the paper).  Costs a second encoder pass per step
    latent_consistency: float = 0.0
    bn_calibration: bool = True                  # re-estimate BatchNorm statistics on the train set ("precise BN")
    bn_calibration_every: int = 10               # ... every this many epochs and at the end of each stage
    group: str = "seen"                          # which garments train the latent space
    split: str = "train"
    bf16: bool = False                           # bfloat16 autocast (CPU or GPU); fp32 master weights
    # -- ablation switches (experiments/latent_ablation.py); the defaults are WordRobe's two-stage method
    stage1_target: str = "coarse"                # ground truth stage 1 fits: "coarse" (WordRobe) or "fine"
    single_stage: bool = False                   # Ours*: ONE stage trains encoder + both decoders on the fine GT
    # -- decoder architecture: "cbn" (DrapeNet/WordRobe's conditional-BatchNorm MLP, latent.models.UDFDecoder) or
    # "grid" (the latent decoded once per garment into a 3D feature grid + a tiny MLP per query,
    # latent.models.GridUDFDecoder: ~50x cheaper per query, what a 2-core CPU can train; results/latent_diagnosis.md)
    decoder: str = "cbn"
    grid_res: tuple = (32, 64)                   # feature-grid resolution of the coarse and fine grid decoders
    grid_channels: tuple = (16, 8)               # feature channels of the finest level of each grid decoder
    grid_width: int = 64                         # width of the per-query MLP
    grid_freqs: int = 4                          # positional-encoding frequencies of the per-query MLP
    # hard negatives: queries drawn on the surfaces of the OTHER garments of the batch, labelled with this garment's
    # exact UDF computed on the fly; they carve the "ghost" parts (sleeves, legs) a code-blind decoder leaves
    hard_negatives: int = 0                      # such queries per garment per step (on top of queries_per_garment)
    # mined negatives: of ``mined_pool`` uniform points per garment, the ``mined_negatives`` where the model being
    # trained currently predicts the smallest UDF under this garment's code, labelled with its exact UDF (online
    # hard-example mining; the training-time twin of the code fit's predicted-surface queries, latent/fit.py)
    mined_negatives: int = 0                     # such queries per garment per step (on top of the others)
    mined_pool: int = 4_096                      # uniform candidates per garment per step they are chosen from

    EXTRA_PRESETS = ("ablation",)
    # fields added later, with the value that reproduces what older checkpoints trained
    LEGACY_DEFAULTS = {"latent_norm": False, "query_mix": [], "lr_schedule": "constant", "bn_calibration_every": 1,
                       "latent_estimator": "batch", "decoder": "cbn", "hard_negatives": 0,
                       "lr_warmup": 0.0, "latent_queue": 0, "latent_consistency": 0.0,
                       "mined_negatives": 0, "mined_pool": 4_096, "encoder_head": 0}

    def __post_init__(self):
        _at_least(self, 1, "latent_dim", "n_points", "k", "decoder_width", "decoder_blocks", "batch_size",
                  "queries_per_garment")
        _at_least(self, 0, "epochs_coarse", "epochs_fine", "n_freqs")
        if self.lr_schedule not in LR_SCHEDULES:
            raise ValueError(f"LatentConfig.lr_schedule must be one of {', '.join(LR_SCHEDULES)}, got {self.lr_schedule!r}")
        if not 0.0 <= float(self.lr_final) <= 1.0:
            raise ValueError(f"LatentConfig.lr_final is a fraction of lr in [0, 1], got {self.lr_final}")
        if not 0.0 <= float(self.lr_warmup) < 1.0:
            raise ValueError(f"LatentConfig.lr_warmup is a share of the steps in [0, 1), got {self.lr_warmup}")
        if int(self.bn_calibration_every) < 1:
            raise ValueError(f"LatentConfig.bn_calibration_every must be >= 1, got {self.bn_calibration_every}")
        if self.latent_norm and self.batch_size < 6:
            raise ValueError(f"LatentConfig.latent_norm normalises each batch of codes, which needs batch_size >= 6 "
                             f"(got {self.batch_size}); raise batch_size or set latent_norm=False")
        if self.latent_estimator not in ("batch", "unbiased"):
            raise ValueError(f"LatentConfig.latent_estimator must be 'batch' or 'unbiased', got {self.latent_estimator!r}")
        if self.latent_estimator == "unbiased" and self.lambda_latent > 0 and self.batch_size < 4:
            raise ValueError(f"LatentConfig.latent_estimator='unbiased' needs batch_size >= 4 (got {self.batch_size}); "
                             "raise batch_size or set latent_estimator='batch'")
        if self.decoder not in DECODERS:
            raise ValueError(f"LatentConfig.decoder must be one of {', '.join(DECODERS)}, got {self.decoder!r}")
        _at_least(self, 0, "hard_negatives", "latent_queue", "mined_negatives", "encoder_head")
        if self.mined_negatives and int(self.mined_pool) < int(self.mined_negatives):
            raise ValueError(f"LatentConfig.mined_pool ({self.mined_pool}) must be at least mined_negatives "
                             f"({self.mined_negatives}): the mined queries are chosen among the pool")
        if not float(self.latent_consistency) >= 0.0:
            raise ValueError(f"LatentConfig.latent_consistency is a loss weight >= 0, got {self.latent_consistency}")
        if self.decoder == "grid":
            if len(self.grid_res) != 2 or len(self.grid_channels) != 2:
                raise ValueError("LatentConfig.grid_res and grid_channels need two values (coarse, fine decoder), "
                                 f"got {self.grid_res} and {self.grid_channels}")
            for r in self.grid_res:
                if int(r) < 16 or int(r) & (int(r) - 1):
                    raise ValueError(f"LatentConfig.grid_res must be powers of two >= 16, got {self.grid_res}")
        if self.k > self.n_points:
            raise ValueError(f"LatentConfig.k = {self.k} exceeds n_points = {self.n_points}")
        if self.stage1_target not in STAGES:
            raise ValueError(f"LatentConfig.stage1_target must be 'coarse' or 'fine', got {self.stage1_target!r}")
        if self.single_stage and self.epochs_fine != 0:
            raise ValueError("LatentConfig.single_stage trains everything in stage 1: set epochs_fine = 0 "
                             f"(got {self.epochs_fine}) and give its budget to epochs_coarse")

    @classmethod
    def tiny(cls) -> "LatentConfig":
        # CI and fast mode: a small grid decoder trained ~1 minute on one core; it decodes garment-sized open
        # surfaces (rough, with ghost parts: the lesson's starting point, not a usable model), and tests and
        # notebook 01 use it unchanged
        return cls(n_points=256, k=8, encoder_widths=(32, 32, 64, 64), decoder="grid", grid_res=(32, 32),
                   grid_channels=(8, 8), grid_width=32, batch_size=4, queries_per_garment=512, hard_negatives=128,
                   query_mix=(), lr=5e-3, lr_schedule="constant", epochs_coarse=80, epochs_fine=4,
                   bn_calibration_every=1, latent_norm=False)

    @classmethod
    def default(cls) -> "LatentConfig":
        # The shipped model's recipe (experiments/train_default_model.sh; why in results/latent_diagnosis.md): the
        # grid decoder, hard negatives, L_latent at 0.05 over the batch plus a queue of the 248 most recent codes
        # (a low-noise covariance estimate: the 8-code estimates' noise halved how well the decoders fit, fit
        # probes), and L_consist at 0.2 (two point sets of one garment get one code: it halved the encoder's
        # point-set noise and the unseen-category error).  60 + 6 epochs on 312 training garments (39 steps per
        # epoch) are ~2600 steps, ~35 min on one core of a 2 GHz Xeon (a second thread adds little).
        return cls(decoder="grid", encoder_widths=(32, 32, 64, 128), queries_per_garment=2048, hard_negatives=512,
                   grid_res=(32, 64), grid_channels=(16, 8), lambda_latent=0.05, latent_queue=248,
                   latent_estimator="unbiased",  # used only on the first step, before the queue holds codes
                   latent_consistency=0.2, epochs_coarse=60, epochs_fine=6)

    @classmethod
    def paper(cls) -> "LatentConfig":
        # DrapeNet's sizes and WordRobe's 20 + 10 epochs; batch, queries and lr are our choices for one GPU
        return cls(decoder="cbn", n_points=20_000, k=20, decoder_width=512, decoder_blocks=5, batch_size=16,
                   queries_per_garment=20_000, lr=1e-4, epochs_coarse=20, epochs_fine=10, bn_calibration_every=1,
                   latent_norm=False)

    @classmethod
    def ablation(cls) -> "LatentConfig":
        """The reduced budget shared by every variant of the latent ablation (``experiments/latent_ablation.py``).

        The ``default()`` recipe (grid decoder, hard negatives, fp32) with 30 + 6 epochs instead of the default's:
        ~1400 steps on the shipped model's 312 training garments, about 17 minutes per variant (plus ~2 minutes of
        evaluation) on one core of a 2 GHz Xeon running two variants at once.  The variants change only the
        switches below and the loss weights.
        """
        return dataclasses.replace(cls.default(), epochs_coarse=30, epochs_fine=6)


@dataclass(frozen=True)
class CycleConfig(_Presets):
    """The cycle stage: the encoder fine-tuned, decoders frozen, so that decoded surfaces of codes drawn beyond the
    training garments encode to codes decoding the same UDF, while the training garments keep fitting their exact
    UDF (`wordrobe_lite.latent.cycle`)."""

    samples: int = 3_000        # synthetic codes (and their decoded surfaces)
    # how they are drawn: "gaussian" (the training codes' Gaussian at temperature T, below), "analogy" (z_i + z_j -
    # z_k of three training garments, latent.cycle.analogy_codes), "parts" (half analogies, half one part moved onto
    # or off a garment, latent.cycle.part_analogy_codes) or "mixed" (gaussian or analogy, even odds)
    sampling: str = "analogy"
    part_delta: str = "pair"    # "parts": the part moved is two garments' difference ("pair") or two categories' means'
    sets: int = 2               # point sets of n_points drawn on each decoded surface
    t_min: float = 0.3          # codes are drawn from the training codes' Gaussian at temperature T ~ U(t_min, t_max):
    t_max: float = 2.5          # fitted codes of unseen categories lie 1.5-2.3 standard deviations out
    steps: int = 1_600          # Adam steps
    batch_size: int = 8         # training garments AND synthetic garments per step
    queries: int = 2_048        # UDF queries per garment per step
    lr: float = 3e-4            # peak learning rate (linear warm-up, cosine decay to 0)
    warmup: int = 50            # warm-up steps
    weight: float = 1.0         # weight of the synthetic (cycle) term against the training garments' L_dist
    head: int = 0               # > 0: give the encoder a residual MLP head of this width first (LatentConfig.encoder_head;
                                # kept if the model already has one), trained with the rest of the encoder
    twins: bool = False         # add each training garment's part twin (data.dataset.make_twins: the same design with a
                                # hood, sleeves or a waistband added or removed) to the training-garment term
    contrast: float = 0.5       # with twins: the share of a paired garment's queries drawn where its twin differs
                                # (latent.cycle.twin_contrast: a hoodless jacket queried at its twin's hood); 0.5 kept
                                # the fresh hooded tee's hood where 0.25 did not (results/latent_diagnosis.md, s. 16-17)

    def __post_init__(self):
        _at_least(self, 1, "samples", "sets", "steps", "batch_size", "warmup", "queries")
        _at_least(self, 0, "head")
        if not 0.0 <= float(self.t_min) <= float(self.t_max):
            raise ValueError(f"CycleConfig needs 0 <= t_min <= t_max, got {self.t_min} and {self.t_max}")
        if not (float(self.lr) > 0 and float(self.weight) >= 0):
            raise ValueError(f"CycleConfig needs lr > 0 and weight >= 0, got {self.lr} and {self.weight}")
        if self.sampling not in ("gaussian", "analogy", "parts", "mixed"):
            raise ValueError("CycleConfig.sampling must be 'gaussian', 'analogy', 'parts' or 'mixed', got "
                             f"{self.sampling!r}")
        if self.part_delta not in ("pair", "category"):
            raise ValueError(f"CycleConfig.part_delta must be 'pair' or 'category', got {self.part_delta!r}")
        if not 0.0 <= float(self.contrast) < 1.0:
            raise ValueError(f"CycleConfig.contrast must be in [0, 1), got {self.contrast}")
        if int(self.samples) < int(self.batch_size):
            raise ValueError(f"CycleConfig.samples ({self.samples}) must be at least batch_size ({self.batch_size})")

    @classmethod
    def tiny(cls) -> "CycleConfig":
        return cls(samples=16, steps=12, batch_size=4, warmup=4, queries=256)

    @classmethod
    def default(cls) -> "CycleConfig":
        # the shipped model's encoder (experiments/train_default_model.sh): ~13 min of decoding 3000 analogy
        # garments and ~28 min of fine-tuning (1.05 s per step) on one core (results/latent_diagnosis.md, "Why do unseen categories fail?")
        return cls()

    @classmethod
    def paper(cls) -> "CycleConfig":
        # not in the paper (WordRobe uses the encoder as trained); the default's recipe
        return cls()


@dataclass(frozen=True)
class TextureConfig(_Presets):
    """Sizes of the texturing pipeline (`wordrobe_lite.texture.pipeline.texture_mesh`, notebook 04); the
    ``resolution`` argument of `texture_mesh` overrides the texture size."""

    resolution: int = 1024        # texture is resolution x resolution
    view_size: int = 512          # pixel height of one view in the composite (front|back is view_size x 2 view_size)
    padding: int = 4              # texels between UV charts (xatlas)
    n_views: int = 8              # steps (generated views) of the multiview baseline
    n_azimuths: int = 12          # multiview candidates: n_azimuths x elevations (Text2Tex: 36 candidates)
    elevations: tuple = (-20.0, 10.0, 40.0)
    refine_views: int = 0         # multiview refinement views after the K steps (Text2Tex's refinement)
    max_faces: int = 500_000      # larger meshes are refused (decimate first)

    def __post_init__(self):
        _at_least(self, 1, "resolution", "view_size", "n_views", "n_azimuths", "max_faces")
        _at_least(self, 0, "padding", "refine_views")

    @classmethod
    def tiny(cls) -> "TextureConfig":
        return cls(resolution=256, view_size=128, padding=2, n_views=8)

    @classmethod
    def default(cls) -> "TextureConfig":
        return cls()

    @classmethod
    def paper(cls) -> "TextureConfig":
        # Text2Tex: 36 candidate views, a longer generation schedule and a refinement pass
        return cls(resolution=2048, view_size=512, padding=8, n_views=20, refine_views=6)


@dataclass(frozen=True)
class EmbedderConfig(_Presets):
    """The embedded CLIP-like embedder "minilm-lit": a locked MiniLM text tower and a small CNN image tower trained
    to meet it (LiT, Zhai et al. 2022), on renders of procedural garments (``wordrobe_lite.text.embedders.lit``, notebook 03).

    ``categories`` = () means all 19.  Every garment gets ``photo_views`` textured renders and ``sketch_views``
    sketch renders (random views, random texture prompts, ``caption_variants`` captions each); held-out garments
    (other seeds) make the evaluation pool.  ``steps`` steps of ``batch_size`` distinct garments.
    """

    image_size: int = 96                  # image tower input (pixels, square)
    widths: tuple = (24, 48, 96, 192)     # CNN stage widths (each stage halves the resolution)
    head_width: int = 512                 # hidden width of the projection head (-> 384, the text tower's size)
    categories: tuple = ()                # garment categories of the training renders (() = all 19)
    garments_per_category: int = 24       # training garments per category
    photo_views: int = 6                  # textured renders per training garment
    sketch_views: int = 3                 # sketch renders per training garment
    caption_variants: int = 3             # captions per render (one drawn per step)
    eval_garments_per_category: int = 4   # held-out garments per category (evaluation)
    eval_photo_views: int = 2
    eval_sketch_views: int = 1
    tight_share: float = 0.5              # share of views framed tightly on the garment (else on the whole body)
    batch_size: int = 128                 # garments (one render each) per step: the InfoNCE batch
    steps: int = 1500
    lr: float = 2e-3                      # AdamW peak learning rate (linear warm-up, cosine decay to lr * lr_final)
    lr_final: float = 0.05
    warmup_steps: int = 50
    weight_decay: float = 0.05
    temperature: float = 0.07             # initial softmax temperature (learned, CLIP's initialisation)
    checkpoint_every: int = 100           # steps between atomic checkpoints

    def __post_init__(self):
        _at_least(self, 16, "image_size")
        _at_least(self, 1, "head_width", "garments_per_category", "caption_variants", "eval_garments_per_category",
                  "steps", "checkpoint_every")
        _at_least(self, 0, "photo_views", "sketch_views", "eval_photo_views", "eval_sketch_views", "warmup_steps")
        _at_least(self, 2, "batch_size")
        if not self.widths or min(int(w) for w in self.widths) < 1:
            raise ValueError(f"EmbedderConfig.widths needs positive stage widths, got {self.widths}")
        if int(self.image_size) % 2 ** len(self.widths):
            raise ValueError(f"EmbedderConfig.image_size ({self.image_size}) must be divisible by 2**len(widths) "
                             f"= {2 ** len(self.widths)}")
        if int(self.photo_views) + int(self.sketch_views) < 1:
            raise ValueError("EmbedderConfig needs at least one photo or sketch view per training garment")
        if not 0.0 <= float(self.tight_share) <= 1.0:
            raise ValueError(f"EmbedderConfig.tight_share is a share in [0, 1], got {self.tight_share}")
        if float(self.lr) <= 0 or not 0.0 <= float(self.lr_final) <= 1.0:
            raise ValueError(f"EmbedderConfig needs lr > 0 and lr_final in [0, 1], got {self.lr}, {self.lr_final}")
        if not 0.0 < float(self.temperature) < 1.0:
            raise ValueError(f"EmbedderConfig.temperature must lie in (0, 1), got {self.temperature}")

    @classmethod
    def tiny(cls) -> "EmbedderConfig":
        # CI and fast mode: 6 categories, seconds of rendering and about 10 s of training on one core
        return cls(image_size=64, widths=(8, 16, 32, 64), head_width=128,
                   categories=("tee", "tee_sleeveless", "dress", "skirt_4_panels", "pants_straight_sides", "jacket_hood"),
                   garments_per_category=4, photo_views=3, sketch_views=1, caption_variants=2,
                   eval_garments_per_category=2, eval_photo_views=2, eval_sketch_views=1, batch_size=24, steps=80,
                   lr=3e-3, warmup_steps=5, checkpoint_every=20)

    @classmethod
    def default(cls) -> "EmbedderConfig":
        # the shipped weights (experiments/train_embedder.sh): 456 training garments, 4104 renders.  Measured at ONE
        # thread, niced, beside two other training jobs on a 2-core 2 GHz Xeon: 5.5 min rendering + captioning and
        # 37 min for the 1500 steps (0.9-1.5 s per step); two free cores take roughly half of that
        return cls()

    @classmethod
    def paper(cls) -> "EmbedderConfig":
        # a larger version for a GPU (CLIP itself is far beyond this; use the "clip" backend for the real thing)
        return cls(image_size=128, widths=(32, 64, 128, 256), head_width=1024, garments_per_category=96,
                   photo_views=10, sketch_views=4, eval_garments_per_category=8, batch_size=256, steps=20_000,
                   lr=1e-3, warmup_steps=500, checkpoint_every=500)


#: Losses and supervisions of the text/image -> latent mapping (`MappingConfig`).
MAPPING_LOSSES = ("l1", "l2", "l1_cos")
MAPPING_SUPERVISIONS = ("weak", "text", "mixed")


@dataclass(frozen=True)
class MappingConfig(_Presets):
    """The mapping network ``MLP_map``: embedding -> garment latent (WordRobe §3.2, ``wordrobe_lite.text.mapping``,
    notebook 03).

    Pairs (``wordrobe_lite.text.pairs``): every garment of ``categories`` (() = all 19) is rendered
    ``views_per_garment`` times from random views, textured from the template prompt; ``garments_per_category``
    garments per category train the mapping and ``test_garments_per_category`` more are held out for its MSE test
    (garments, not categories, are held out).  With ``--data DIR`` the dataset's garments are used instead and
    ``test_fraction`` of each category is held out.  ``supervision``: "weak" (image embeddings, the paper), "text"
    (caption embeddings) or "mixed" (a ``text_share`` of each batch from captions).  ``loss``: "l1" (the paper's
    choice), "l2" or "l1_cos" (L1 + ``cos_weight`` x (1 - cosine)), on standardised latents.
    """

    # pairs (what `wordrobe_lite.text.pairs` renders and caches)
    categories: tuple = ()                # () = all 19
    garments_per_category: int = 80       # procedural garments per category that train the mapping
    test_garments_per_category: int = 4   # procedural garments per category held out for the MSE test
    test_fraction: float = 0.15           # share of each category held out when garments come from a dataset
    views_per_garment: int = 4            # random views (and template textures) per garment
    image_size: int = 96                  # render size (pixels); the embedder resizes to its own input
    tight_share: float = 0.5              # share of views framed tightly on the garment (else on the body)
    surface_points: int = 4096            # surface samples stored per garment (split into latent_samples point sets)
    latent_samples: int = 4               # φ = mean of the encoder's latents of this many disjoint point sets
    caption_variants: int = 5             # geometry captions per garment (text supervision, evaluation)
    texture_backend: str = "procedural"   # "procedural" (embedded) or "controlnet" (real weights)
    # the network (paper §Implementation: 10 layers, skip from the input to the 4th hidden layer)
    width: int = 128
    layers: int = 10
    skip_layer: int = 4
    # training
    loss: str = "l1"
    cos_weight: float = 1.0
    supervision: str = "weak"
    text_share: float = 0.5
    input_noise: float = 0.03             # Gaussian noise (per dimension) added to unit inputs, then renormalised
    batch_size: int = 256
    steps: int = 2000
    lr: float = 1e-3                      # AdamW peak (linear warm-up, cosine to lr * lr_final)
    lr_final: float = 0.05
    warmup_steps: int = 50
    weight_decay: float = 0.3
    eval_every: int = 250                 # steps between held-out MSE evaluations
    checkpoint_every: int = 250           # steps between atomic checkpoints

    def __post_init__(self):
        _at_least(self, 1, "garments_per_category", "views_per_garment", "caption_variants", "width", "steps",
                  "batch_size", "eval_every", "checkpoint_every", "latent_samples")
        _at_least(self, 0, "test_garments_per_category", "warmup_steps")
        _at_least(self, 16, "image_size", "surface_points")
        if int(self.layers) < 2 or not 1 <= int(self.skip_layer) < int(self.layers):
            raise ValueError(f"MappingConfig needs layers >= 2 and 1 <= skip_layer < layers, got {self.layers}, "
                             f"{self.skip_layer}")
        for name, value, allowed in (("loss", self.loss, MAPPING_LOSSES),
                                     ("supervision", self.supervision, MAPPING_SUPERVISIONS),
                                     ("texture_backend", self.texture_backend, ("procedural", "controlnet"))):
            if value not in allowed:
                raise ValueError(f"MappingConfig.{name} must be one of {', '.join(allowed)}, got {value!r}")
        for name in ("test_fraction", "tight_share", "text_share"):
            if not 0.0 <= float(getattr(self, name)) <= 1.0:
                raise ValueError(f"MappingConfig.{name} is a share in [0, 1], got {getattr(self, name)}")
        if float(self.lr) <= 0 or not 0.0 <= float(self.lr_final) <= 1.0:
            raise ValueError(f"MappingConfig needs lr > 0 and lr_final in [0, 1], got {self.lr}, {self.lr_final}")
        if float(self.cos_weight) < 0 or float(self.input_noise) < 0 or float(self.weight_decay) < 0:
            raise ValueError("MappingConfig.cos_weight, input_noise and weight_decay must be >= 0")

    @classmethod
    def tiny(cls) -> "MappingConfig":
        # CI and fast mode: the tiny embedder's 6 categories, a few garments, seconds of training on one core
        return cls(categories=("tee", "tee_sleeveless", "dress", "skirt_4_panels", "pants_straight_sides",
                               "jacket_hood"),
                   garments_per_category=4, test_garments_per_category=1, views_per_garment=2, image_size=64,
                   surface_points=2048, latent_samples=2, caption_variants=3, width=64, batch_size=32, steps=150,
                   warmup_steps=10, eval_every=50, checkpoint_every=50)

    @classmethod
    def default(cls) -> "MappingConfig":
        # the shipped mapping (experiments/train_mapping.sh): 19 x (80 + 4) procedural garments, 4 views each.
        # Rendering them took 14 min on one niced core beside a training job (cached, and independent of the latent
        # model); the 2000 steps about 25 s.  With 20 garments per category, or without weight decay 0.3 and the
        # input noise, the MLP memorised the training garments (held-out MSE above the mean latent's)
        return cls()

    @classmethod
    def paper(cls) -> "MappingConfig":
        # closer to the paper's data (about 100 garments per category, many textured views) for a GPU
        return cls(garments_per_category=100, test_garments_per_category=10, views_per_garment=10, width=512,
                   batch_size=512, steps=20_000, warmup_steps=500, eval_every=1000, checkpoint_every=1000)
