"""CLIP-arithmetic editing of a garment: "longer", "sleeveless", "with a hood" (notebook 03_text_to_garment).

WordRobe (Srivastava et al., ECCV 2024, §3.4) edits a garment with a *feature prompt* in three steps:

1. mix the garment's embedding ψ with the feature prompt's text embedding ψ_feature:
   ``ψ_edit = w ψ + (1 - w) ψ_feature`` (then made a unit vector again, as every embedding is);
2. map the mix to a latent, ``φ_mod = MLP_map(ψ_edit)``;
3. change only the ``k`` dimensions of the garment's latent φ where ``|φ_mod - φ|`` is largest
   (`wordrobe_lite.latent.edit.top_k_dimensions`), so that the rest of the garment stays as it was.  ``amount``
   scales the step on those dimensions (1 = all the way to φ_mod, 0.5 = half-way, > 1 exaggerates).

Where ψ comes from: a garment made from a prompt has the prompt's text embedding; a garment that comes as a mesh
(or a latent without its embedding) is rendered from the front and the back, textured from the template prompt
as the mapping's training pairs are (`wordrobe_lite.text.pairs`), and ψ is the mean image embedding of those
renders (`garment_embedding`): the very kind of embedding MLP_map was trained on.  φ of a mesh is its latent from
`wordrobe_lite.latent.space.LatentSpace.encode` (the mean code of several point sets).

How well it works is measured by ``experiments/edit_eval.py`` (results/text_editing.md): how often "longer" moves
a skirt's or dress's hem down and "sleeveless" shortens a tee's sleeves, and how much the rest of the garment moves.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..latent.edit import top_k_dimensions
from ..prompts import check_prompt
from .pairs import template_prompt, texture_generator, textured_render

#: Views (azimuth, degrees) of the renders `garment_embedding` embeds: front and back, as most training views.
EMBED_VIEWS = (0.0, 180.0, 20.0, 160.0)


@dataclass(frozen=True)
class Edit:
    """An edit's result: the edited latent ``z``, the mapped target ``z_mod``, the changed ``dims`` (largest change
    first), the mixed embedding ``psi_edit`` and the settings."""

    z: np.ndarray
    z_mod: np.ndarray
    dims: np.ndarray
    psi_edit: np.ndarray
    feature_prompt: str
    w: float
    k: int
    amount: float

    def record(self) -> dict:
        """JSON-ready settings and indices (what ``garment.json`` keeps of the edit)."""
        return {"feature_prompt": self.feature_prompt, "w": self.w, "k": self.k, "amount": self.amount,
                "dims": [int(d) for d in self.dims], "target_latent": [float(x) for x in self.z_mod]}


def _unit(v: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    if not np.isfinite(n) or n == 0.0:
        raise ValueError("the embedding is zero or not finite; embed a real prompt or picture")
    return v / n


def check_settings(w, k, amount, latent_dim: int) -> tuple[float, int, float]:
    """(w, k, amount) validated: ``w`` in [0, 1], ``k`` in 1..latent_dim, ``amount`` finite in [-3, 3]."""
    w = float(w)
    if not np.isfinite(w) or not 0.0 <= w <= 1.0:
        raise ValueError(f"w must be in [0, 1] (1 keeps the garment's embedding, 0 takes the feature prompt's), got {w}")
    if isinstance(k, (bool, np.bool_)) or int(k) != k or not 1 <= int(k) <= int(latent_dim):
        raise ValueError(f"k must be an integer in 1..{latent_dim} (the latent size), got {k!r}")
    amount = float(amount)
    if not np.isfinite(amount) or abs(amount) > 3.0:
        raise ValueError(f"amount must be a number in [-3, 3] (1 = all the way to the mapped target), got {amount}")
    return w, int(k), amount


def garment_embedding(embedder, mesh, image_size: int = 96, seed: int = 0, views=EMBED_VIEWS) -> np.ndarray:
    """ψ (D,) of a garment mesh (canonical metres): the normalised mean image embedding of template-textured
    renders from ``views`` (module docstring).  Seeded: the same mesh and seed give the same ψ."""
    rng = np.random.default_rng(int(seed))
    gen = texture_generator("procedural")
    images = []
    for i, az in enumerate(views):
        template, prompt = template_prompt(rng)
        view = {"azimuth": float(az), "elevation": 5.0, "roll": 0.0, "framing": "body", "margin": 0.1,
                "shift": (0.0, 0.0)}
        images.append(textured_render(mesh, template, prompt, view, int(image_size), int(seed) + i, gen))
    psi = np.asarray(embedder.embed_image(images), np.float64)
    return _unit(psi.mean(0))


def edit_latent(t2g, z, psi, feature_prompt: str, w: float = 0.5, k: int = 7, amount: float = 1.0) -> Edit:
    """Edit latent ``z`` (L,) of a garment with embedding ``psi`` (D,) by ``feature_prompt`` (module docstring).

    ``t2g`` is a `wordrobe_lite.text.garment.Text2Garment` (the mapping, its embedder and latent model).
    """
    feature = check_prompt(feature_prompt)
    z = np.asarray(z, np.float64).reshape(-1)
    L = int(t2g.space.config.latent_dim)
    if z.shape != (L,) or not np.all(np.isfinite(z)):
        raise ValueError(f"the latent must be {L} finite numbers (this latent model's size), got shape {z.shape}")
    w, k, amount = check_settings(w, k, amount, L)
    psi = np.asarray(psi, np.float64).reshape(-1)
    psi_f = np.asarray(t2g.embedder.embed_text([feature]), np.float64)[0]
    if psi.shape != psi_f.shape:
        raise ValueError(f"the garment's embedding has {psi.size} numbers but the embedder gives {psi_f.size}: "
                         "it was made with another embedder")
    psi_edit = _unit(w * _unit(psi) + (1.0 - w) * psi_f)
    z_mod = np.asarray(t2g.mapping(psi_edit[None]), np.float64)[0]
    dims = top_k_dimensions(z_mod - z, k)
    out = z.copy()
    out[dims] += amount * (z_mod[dims] - z[dims])
    return Edit(out, z_mod, dims, psi_edit, feature, w, k, amount)
