"""The garment latent space (notebooks 01 and 02).

* `models` (DGCNN encoder, CBN or grid decoders), `losses`, `train` (the two-stage loop), `cycle` (the encoder's
  cycle stage), `checkpoint` (run files, config (de)serialisation, RNG state), `space` (`LatentSpace`: encode,
  decode, sample), `fit` (test-time fitting of a code), `edit` (interpolation, traversal, top-k editing, latent
  statistics), `evaluate` (reconstruction and interpolation numbers), `compose` (two garments worn together, layer
  order handled before meshing: ``wordrobe compose``).

Only `LatentSpace` is re-exported here.
"""
from .space import LatentSpace

__all__ = ["LatentSpace"]
