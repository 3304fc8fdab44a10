"""Texture image generators: the embedded procedural backend and the real depth ControlNet (notebook 04).

Every backend implements `TextureGenerator.generate(depth, mask, prompt, seed, surface=None, normals=None)
-> GenerationResult`.  Pick one by name with `get_generator`:

* ``"procedural"`` (default, always available): `procedural.ProceduralGenerator`, text-driven solid
  textures evaluated on garment-surface coordinates.
* ``"controlnet"``: `controlnet.ControlNetGenerator`, Stable Diffusion 1.5 + ``lllyasviel/sd-controlnet-depth``
  loaded offline (needs diffusers and local weights; see that module for where it looks).

Heavy imports (torch, diffusers) happen only when the ControlNet backend is built.
"""
from __future__ import annotations

from .base import GenerationResult, TextureGenerator, check_inputs
from .controlnet import ControlNetGenerator
from .procedural import ProceduralGenerator

GENERATORS = ("procedural", "controlnet")

__all__ = ["GENERATORS", "GenerationResult", "TextureGenerator", "check_inputs", "get_generator"]


def get_generator(name: str = "procedural", **kwargs) -> TextureGenerator:
    """Build a texture generator by name: "procedural" or "controlnet"; kwargs go to its constructor.

    Raises ValueError for an unknown name (listing the known ones).  The ControlNet backend raises
    `controlnet.ControlNetWeightsNotFound` when its weights are not on this machine.
    """
    key = str(name).strip().lower()
    if key == "procedural":
        return ProceduralGenerator(**kwargs)
    if key == "controlnet":
        return ControlNetGenerator(**kwargs)
    raise ValueError(f"unknown texture generator {name!r}; choose one of {', '.join(GENERATORS)}")
