"""The image-generator protocol shared by every texture backend (notebook 04).

A generator turns a rendered depth image of a garment plus a text prompt into an RGB image of the same
size.  WordRobe renders one side-by-side composite (front | mirrored back) and makes ONE depth-conditioned
ControlNet call so that both sides agree (Srivastava et al., ECCV 2024, Sec. 3.4); generators must not
rely on that layout, though: they receive an optional per-pixel `surface` position instead, and they work
for any image size (single views, 2x2 composites of the multiview baseline).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np


@dataclass
class GenerationResult:
    """Output of `TextureGenerator.generate`.

    image: (H, W, 3) uint8, the generated texture image (background outside the mask is neutral).
    understood: what the backend took from the prompt (colours with RGB, pattern, scale, orientation,
        material, ...); JSON-able.
    ignored: prompt words the backend did not use.
    backend: "procedural" or "controlnet".
    seed: the seed used.
    """

    image: np.ndarray
    understood: dict = field(default_factory=dict)
    ignored: list[str] = field(default_factory=list)
    backend: str = ""
    seed: int = 0


@runtime_checkable
class TextureGenerator(Protocol):
    """Anything with ``generate(depth, mask, prompt, seed, surface=None, normals=None)``."""

    name: str

    def generate(self, depth: np.ndarray, mask: np.ndarray, prompt: str, seed: int = 0,
                 surface: np.ndarray | None = None, normals: np.ndarray | None = None
                 ) -> GenerationResult:
        """Return a `GenerationResult` whose image has the shape of `depth`."""
        ...


def check_inputs(depth, mask, prompt, seed, surface=None, normals=None):
    """Validate generator inputs; return (depth float32, mask bool, surface|None, normals|None, seed int).

    Raises ValueError naming the problem: depth must be a finite (H, W) array in [0, 1] (near = 1,
    far = 0); mask a boolean (H, W) array (0/1 integers are accepted); surface and normals (H, W, 3)
    arrays, finite inside the mask; prompt a string; seed a non-negative integer.
    """
    depth = np.asarray(depth)
    if depth.ndim != 2 or depth.shape[0] < 1 or depth.shape[1] < 1:
        raise ValueError(f"depth must be a 2D (H, W) array, got shape {depth.shape}")
    if not np.issubdtype(depth.dtype, np.number) or np.issubdtype(depth.dtype, np.complexfloating):
        raise ValueError(f"depth must be a real-valued array, got dtype {depth.dtype}")
    depth = depth.astype(np.float32, copy=False)
    if not np.all(np.isfinite(depth)):
        raise ValueError("depth contains NaN or inf; normalise it to [0, 1] (near = 1, far = 0, "
                         "0 outside the mask) before calling the generator")
    if depth.size and (depth.min() < -1e-4 or depth.max() > 1 + 1e-4):
        raise ValueError(f"depth must lie in [0, 1] (near = 1, far = 0), got range "
                         f"[{depth.min():.4g}, {depth.max():.4g}]")
    depth = np.clip(depth, 0.0, 1.0)
    mask = np.asarray(mask)
    if mask.shape != depth.shape:
        raise ValueError(f"mask shape {mask.shape} does not match depth shape {depth.shape}")
    if mask.dtype != bool:
        if not np.issubdtype(mask.dtype, np.integer) or not np.isin(mask, (0, 1)).all():
            raise ValueError(f"mask must be a boolean array (or 0/1 integers), got dtype {mask.dtype}")
        mask = mask.astype(bool)
    if not isinstance(prompt, str):
        raise ValueError(f"prompt must be a string, got {type(prompt).__name__}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise ValueError(f"seed must be an integer, got {seed!r}")
    if seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed}")
    out = []
    for name, arr in (("surface", surface), ("normals", normals)):
        if arr is None:
            out.append(None)
            continue
        arr = np.asarray(arr, dtype=np.float32)
        if arr.shape != depth.shape + (3,):
            raise ValueError(f"{name} must have shape (H, W, 3) = {depth.shape + (3,)}, got {arr.shape}")
        if not np.all(np.isfinite(arr[mask])):
            raise ValueError(f"{name} contains NaN or inf inside the mask")
        out.append(arr)
    return depth, mask, out[0], out[1], int(seed)
