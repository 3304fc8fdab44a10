"""A trained garment latent space as one object: encode, decode, reconstruct, sample (notebook 01).

    >>> space = LatentSpace.load("runs/latent")          # a run folder of `wordrobe train latent`
    >>> z = space.encode(mesh)                           # a trimesh.Trimesh in canonical metres -> (32,)
    >>> out = space.decode(z, resolution=128)            # open mesh (MeshUDF extraction), canonical metres
    >>> z_fit = space.fit(mesh, steps=100)               # the code refined through the frozen decoders (latent.fit)
    >>> zs = space.sample(4, seed=0)                     # new garments from the training latents' Gaussian
    >>> path = edit.interpolation_path(z_a, z_b, 5)     # (5, 32) straight line (`wordrobe_lite.latent.edit`)

Decoding runs the network in eval mode (BatchNorm running statistics), one garment at a time, through
`wordrobe_lite.meshing.extract_mesh` in the network cube ``[-1, 1]^3``; meshes come back in canonical
metres (`wordrobe_lite.geometry.frame.from_network`).  Encoding samples the point cloud the encoder saw in
training (``config.n_points`` area-uniform surface points, seeded).

The shipped default model (`LatentSpace.pretrained`, file ``wordrobe_lite/assets/latent_default.pt``: fp16
weights, config, training-latent statistics, no optimizer state) is made by one script, seed 0::

    bash experiments/train_default_model.sh

which runs ``wordrobe data make --out data/default32 --per-category 32 --seed 0``, ``wordrobe train latent --data
data/default32 --out runs/latent_default --preset default --seed 0 --threads 2``, the cycle stage ``wordrobe train
cycle --model runs/latent_default --data data/default32 --out runs/latent_default/cycle`` (the encoder fine-tuned
to invert the frozen decoders beyond the training garments, `wordrobe_lite.latent.cycle`) and the
evaluation committed as ``results/latent_default_{unseen,seen}.json`` (summarised in
``results/latent_ablation.md``).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from ..geometry.mesh import from_network_mesh, sample_surface, to_network_mesh
from ..geometry.topology import drop_small_parts
from ..meshing import extract_mesh
from .checkpoint import DEFAULT_ASSET, config_from_dict, read_model
from .edit import covariance_eigen
from .fit import FIT_STEPS, fit_code, fit_garment
from .models import GarmentUDF, logits_to_udf

#: Queries per decoder call when decoding: a (4096, width) activation stays in the CPU caches, which made meshing
#: 2-3x faster than 65k-query calls on a 2-core Xeon (``python bench/train.py`` prints the ratio).
DECODE_CHUNK = 4096
#: Parts of a decoded mesh smaller than this share of its largest part are dropped (`LatentSpace.decode`).
MIN_PART_SHARE = 0.05
#: Point sets whose codes `LatentSpace.encode` averages (see its docstring).
ENCODE_SAMPLES = 16


@dataclass
class LatentSpace:
    """A trained `wordrobe_lite.latent.models.GarmentUDF` (eval mode) with its config and latent statistics."""

    model: object                 # GarmentUDF
    config: object                # LatentConfig
    latent_mean: np.ndarray       # (L,) mean of the training garments' latents
    latent_cov: np.ndarray        # (L, L) their covariance
    level: str = "fine"           # decoder used by default: "fine" once the fine stage has run
    device: object = "cpu"
    source: Path | None = None
    bf16: bool = False            # decode under bfloat16 autocast (~2.5x faster where the CPU has bf16 matmul)

    @classmethod
    def pretrained(cls, device: str = "cpu") -> "LatentSpace":
        """The shipped default latent space (``wordrobe_lite/assets/latent_default.pt``; module docstring).

        Raises FileNotFoundError when the asset is missing (a source checkout without it).
        """
        if not DEFAULT_ASSET.is_file():
            raise FileNotFoundError(f"the shipped latent model {DEFAULT_ASSET} is missing; reinstall wordrobe_lite "
                                    "or train your own (`wordrobe train latent`) and pass its run folder")
        return cls.load(DEFAULT_ASSET, device=device)

    @classmethod
    def load(cls, run, device: str = "cpu") -> "LatentSpace":
        """Load a run folder (or its ``checkpoint.pt``) of `wordrobe_lite.latent.train.train_latent`, or a model file
        written by `export_asset` (such as the shipped one)."""
        ckpt = read_model(run, map_location=device)
        config = config_from_dict(ckpt["config"])
        model = GarmentUDF(config)
        model.load_state_dict(ckpt["model"])
        model.to(device).eval()
        stats = ckpt.get("latent_stats")
        if stats is None:
            raise ValueError(f"{run} has no latent statistics yet (its coarse stage is not finished); "
                             "finish training with `wordrobe train latent --resume`")
        # the single-stage variant (Ours*) trains the fine output in its only stage
        fine = "fine" in ckpt["completed"] or bool(getattr(config, "single_stage", False))
        return cls(model, config, stats["mean"].cpu().numpy().astype(np.float64),
                   stats["cov"].cpu().numpy().astype(np.float64),
                   level="fine" if fine else "coarse", device=torch.device(device), source=Path(run))

    # ------------------------------------------------------------------------------------------- encode
    def encode_points(self, points) -> np.ndarray:
        """Latents ``(B, L)`` of point clouds ``(B, N, 3)`` (or one ``(N, 3)`` -> ``(L,)``) in network units."""
        p = np.asarray(points, dtype=np.float32)
        single = p.ndim == 2
        if single:
            p = p[None]
        if p.ndim != 3 or p.shape[-1] != 3:
            raise ValueError(f"points must have shape (N, 3) or (B, N, 3), got {p.shape}")
        with torch.no_grad():
            z = self.model.encode(torch.from_numpy(p).to(self.device)).cpu().numpy().astype(np.float64)
        return z[0] if single else z

    def encode(self, mesh, seed: int = 0, samples: int = ENCODE_SAMPLES) -> np.ndarray:
        """Latent ``(L,)`` of a garment mesh in canonical metres: the mean of the codes of ``samples`` seeded sets
        of ``config.n_points`` surface points.

        One set gives a noisy code: for the shipped model, codes of one garment from different point sets lie about
        as far apart as codes of different garments (``experiments/encoder_noise.py``); the mean of 16 sets
        reconstructs held-out garments better (CD 44e-4 -> 30e-4 on the seen categories).  ``samples=1`` gives
        the single-set code of the paper's protocol.
        """
        if int(samples) < 1:
            raise ValueError(f"samples must be >= 1 point sets, got {samples}")
        n = int(self.config.n_points)
        pts, _ = sample_surface(to_network_mesh(mesh), n * int(samples), np.random.default_rng(int(seed)))
        return self.encode_points(pts.reshape(int(samples), n, 3)).mean(0)

    # ------------------------------------------------------------------------------------------- decode
    def udf_function(self, z, level: str | None = None):
        """A torch callable ``(N, 3) -> (N,)``: the decoded UDF of latent ``z`` in network units."""
        zt = torch.as_tensor(np.asarray(z, dtype=np.float32).reshape(1, -1), device=self.device)
        lvl = level or self.level
        model = self.model

        with torch.no_grad():
            fn = model.logit_function(zt, lvl)

        def udf(q):
            q = torch.as_tensor(q, dtype=torch.float32, device=zt.device).reshape(1, -1, 3)
            with torch.autocast(zt.device.type, dtype=torch.bfloat16, enabled=bool(self.bf16)):
                parts = [fn(q[:, s : s + DECODE_CHUNK])[0].float() for s in range(0, q.shape[1], DECODE_CHUNK)]
            logits = torch.cat(parts) if parts else q.new_zeros(0)
            return logits_to_udf(logits, model.udf_clip)

        return udf

    def decode(self, z, resolution: int = 128, level: str | None = None, progress: bool = False,
               min_part: float = MIN_PART_SHARE):
        """Open mesh of latent ``z`` (MeshUDF extraction in the network cube), in canonical metres.

        Connected parts with less than ``min_part`` of the largest part's area are dropped (stray scraps of other
        garments' surfaces; a garment is one piece); ``min_part=0`` keeps everything MeshUDF extracts.
        """
        if int(resolution) < 8:
            raise ValueError(f"resolution must be at least 8, got {resolution}")
        mesh = extract_mesh(self.udf_function(z, level), bounds=((-1, -1, -1), (1, 1, 1)),
                            resolution=int(resolution), progress=progress, udf_clip=self.model.udf_clip)
        return from_network_mesh(drop_small_parts(mesh, min_part))

    def fit(self, mesh, seed: int = 0, steps: int | None = None, level: str | None = None, progress: bool = False,
            guard: bool = True):
        """The encoder's code of ``mesh``, refined by ``steps`` steps of gradient descent through the frozen
        decoders so that the decoded UDF fits the mesh's exact UDF (`wordrobe_lite.latent.fit.fit_code`; default
        ``FIT_STEPS``).  Closes much of the gap between what the encoder finds and what the decoders can
        represent, at a few seconds per garment.  ``guard``: keep the encoder's code when the fitted one decodes
        a surface farther from the mesh (`fit.surface_check`)."""
        steps = FIT_STEPS if steps is None else int(steps)
        return fit_code(self, mesh, steps=steps, seed=seed, level=level, progress=progress, guard=guard).code

    def reconstruct(self, mesh, resolution: int = 128, seed: int = 0, level: str | None = None, refine: int = 0,
                    align: bool = False, legs: bool = False):
        """Encode then decode a garment mesh (canonical metres in and out); ``refine`` > 0 fits the code first
        (that many steps, and more while the decoded mesh has more pieces than the input: `fit.fit_and_decode`);
        ``align`` (with ``refine``) also fits a similarity onto the model's body, and the mesh comes back in the
        input's place; ``legs`` (with ``refine``) also tries trousers at the body's leg stance (`fit.fit_garment`,
        as `wordrobe reconstruct` does).  The mesh is MeshUDF's (`wordrobe reconstruct` also applies
        `meshing.cleanup.finish_garment`)."""
        if refine:
            return fit_garment(self, mesh, steps=int(refine), resolution=resolution, seed=seed, level=level,
                               align=align, legs=legs).mesh
        return self.decode(self.encode(mesh, seed), resolution, level)

    # ------------------------------------------------------------------------------------------- explore
    def sample(self, n: int, seed: int = 0, temperature: float = 1.0) -> np.ndarray:
        """``n`` latents ``(n, L)`` from the Gaussian fitted to the training garments' latents.

        ``temperature`` scales the spread (below 1 stays closer to typical garments).
        """
        if int(n) < 1:
            raise ValueError(f"n must be >= 1, got {n}")
        rng = np.random.default_rng(int(seed))
        w, v = covariance_eigen(self.latent_cov)
        half = v * np.sqrt(np.clip(w, 0.0, None))
        eps = rng.standard_normal((int(n), len(self.latent_mean)))
        return self.latent_mean + float(temperature) * eps @ half.T
