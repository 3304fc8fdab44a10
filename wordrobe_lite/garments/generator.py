"""The procedural garment generator: ``build_garment(category, seed) -> Garment`` (introduced in notebook 00).

A stand-in for the Korosteleva & Lee (2021) dataset used by WordRobe: 19 categories of open, single-layer,
edge-manifold garment meshes in the canonical T-pose frame, each with JSON-able design parameters and
geometry-only captions.  Pipeline per garment:

1. ``params.sample_params`` draws the design (or ``overrides`` pin some of it);
2. ``builder.build`` turns it into a garment field, a keep field for the openings and a grid box;
3. marching cubes (scikit-image) extracts the field's zero level set on a grid restricted to that box; the
   voxel size is chosen from a quick coarse pass so that the final mesh has about `TARGET_FACES` faces;
4. ``topology.clip_by_field`` cuts the openings; the largest connected component is kept, coincident
   vertices merged and degenerate faces dropped;
5. ``captions.captions`` writes several descriptions from the parameters.

Grid values within 5 % of a voxel from zero are nudged away from it, so marching cubes never puts a vertex
on a grid node (no zero-area triangles); the grid's outer layer is forced outside, so the level set is
closed before the openings are cut.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import trimesh
from skimage.measure import marching_cubes

from . import builder
from ..geometry import topology
from ..geometry.mesh import weld
from .captions import captions as make_captions
from .frame import frame
from .params import apply_overrides, check_category, param_space, rng_for, sample_params

#: Face count the voxel size is tuned for (meshes land within about 5k-20k faces).
TARGET_FACES = 11_000
#: Voxel size (m) of the sizing pass, and bounds of the final voxel size.
COARSE_VOXEL = 0.03
MIN_VOXEL, MAX_VOXEL = 0.008, 0.03


@dataclass
class Garment:
    """One generated (or imported) garment in the canonical frame (metres, Y up, facing +Z, T-pose)."""

    category: str
    seed: int
    params: dict
    captions: list[str]
    mesh: "object" = field(repr=False)       # trimesh.Trimesh
    arm_angle_deg: float = 0.0

    @property
    def n_faces(self) -> int:
        return int(len(self.mesh.faces))


def _upsample(c: np.ndarray) -> np.ndarray:
    """Trilinear 2x upsampling of a grid of node values: shape (a, b, c) -> (2a-1, 2b-1, 2c-1)."""
    for axis in range(3):
        c = np.moveaxis(c, axis, 0)
        out = np.empty((2 * c.shape[0] - 1,) + c.shape[1:])
        out[::2] = c
        out[1::2] = 0.5 * (c[:-1] + c[1:])
        c = np.moveaxis(out, 0, axis)
    return c


def sample_grid(fn, lo: np.ndarray, hi: np.ndarray, voxel: float, levels: int = 2, band: float = 2.0):
    """Values of ``fn`` on the grid ``lo + voxel * index`` covering ``[lo, hi]``, evaluated coarse to fine.

    The field is evaluated everywhere on a grid ``2**levels`` times coarser, then each finer level is
    upsampled trilinearly and evaluated exactly only where the upsampled magnitude is below ``band`` coarse
    voxels (near the surface); far from the surface only the sign matters to marching cubes.
    Returns the (nx, ny, nz) array.
    """
    step = 2 ** levels
    n_fine = np.maximum(np.ceil((hi - lo) / voxel).astype(int), 4)
    n_fine = step * np.ceil(n_fine / step).astype(int) + 1
    n = (n_fine - 1) // step + 1
    h = voxel * step
    axes = [lo[i] + h * np.arange(n[i]) for i in range(3)]
    vals = fn(np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)).reshape(n)
    for _ in range(levels):
        coarse_h = h
        h *= 0.5
        vals = _upsample(vals)
        idx = np.nonzero(np.abs(vals) < band * coarse_h)
        if len(idx[0]):
            pts = lo + h * np.stack(idx, axis=1)
            vals[idx] = fn(pts)
    return vals


def _extract(design: builder.Design, voxel: float):
    """Marching cubes of the design's field on its box, then cut the openings; returns (vertices, faces)."""
    lo = design.lo
    vol = sample_grid(design.field, lo, design.hi, voxel, levels=2 if voxel < 0.02 else 1)
    eps = 0.05 * voxel
    near = np.abs(vol) < eps
    vol[near] = np.where(vol[near] >= 0, eps, -eps)
    vol[[0, -1], :, :] = voxel
    vol[:, [0, -1], :] = voxel
    vol[:, :, [0, -1]] = voxel
    if vol.min() >= 0:
        raise RuntimeError("garment field has no interior inside its box (generator bug)")
    verts, faces, _, _ = marching_cubes(vol, 0.0, spacing=(voxel, voxel, voxel), gradient_direction="descent",
                                        allow_degenerate=False)
    verts = verts.astype(np.float64) + lo
    faces = faces.astype(np.int64)
    verts, faces = topology.clip_by_field(verts, faces, design.keep(verts), min_abs=0.15 * voxel)
    verts, faces = topology.largest_component(verts, faces)
    verts, faces = weld(verts, faces)
    return verts, faces


def build_garment(category: str, seed: int, arm_angle_deg: float = 0.0, overrides: dict | None = None) -> Garment:
    """Generate one garment of ``category`` from ``seed`` (same inputs -> byte-identical mesh arrays).

    ``arm_angle_deg`` lowers the arms (0 = T-pose, about 45 = A-pose; sleeves follow ``frame.arm_direction``).
    Skirts and pants ignore the arms; other categories keep clear of them (checked from -10 to 70 degrees).
    ``overrides`` pins design parameters (see `params.param_space`); a bad category, parameter name or value
    raises ValueError listing the valid choices.
    """
    check_category(category)
    fr = frame(float(arm_angle_deg))
    P = apply_overrides(category, sample_params(category, seed), overrides)
    return _garment(category, seed, P, fr, rng_for(category, seed, stream=1), arm_angle_deg)


def generate_twin(category: str, seed: int, target: str, arm_angle_deg: float = 0.0) -> Garment:
    """The garment of category ``target`` that is garment ``(category, seed)`` with one part added or removed.

    Every design parameter the two categories share is copied from ``(category, seed)`` (clipped to
    ``target``'s range), the rest is drawn as for ``(target, seed)``, and the builder's fold noise is that of
    ``(category, seed)``: ``generate_twin("jacket_hood", s, "jacket")`` is the jacket of ``s`` without its hood.
    Such matched pairs show a model a part apart from the garment that wears it (`latent.cycle`).
    """
    check_category(category)
    check_category(target)
    fr = frame(float(arm_angle_deg))
    src = sample_params(category, seed)
    P = sample_params(target, seed)
    for name, spec in param_space(target).items():
        if name in src:
            v = src[name]
            if spec["type"] == "float":
                v = round(float(np.clip(v, spec["low"], spec["high"])), 4)
            elif v not in spec["choices"]:
                continue
            P[name] = v
    return _garment(target, seed, P, fr, rng_for(category, seed, stream=1), arm_angle_deg)


def _garment(category: str, seed: int, P: dict, fr, rng: np.random.Generator, arm_angle_deg: float) -> Garment:
    """Build, mesh and caption one design (`build_garment` steps 2-5)."""
    design = builder.build(category, P, fr, rng)
    v0, f0 = _extract(design, COARSE_VOXEL)
    voxel = float(np.clip(COARSE_VOXEL * np.sqrt(max(len(f0), 1) / TARGET_FACES), MIN_VOXEL, MAX_VOXEL))
    verts, faces = _extract(design, voxel)
    mesh = trimesh.Trimesh(verts, faces, process=False)
    caps = make_captions(category, P, seed)
    return Garment(category=category, seed=int(seed), params=P, captions=caps, mesh=mesh,
                   arm_angle_deg=float(arm_angle_deg))
