"""The garment latent space (notebooks 01 and 02).

* `models` (DGCNN encoder, CBN decoders), `losses`, `train` (the two-stage loop), `checkpoint` (run and model
  files, config (de)serialisation), `space` (`LatentSpace`: encode, decode, sample), `edit`
  (interpolation, traversal, top-k editing, latent statistics), `evaluate` (reconstruction and interpolation
  numbers).

Only `LatentSpace` is re-exported here; importing this package does not import torch.
"""
from .space import LatentSpace

__all__ = ["LatentSpace"]
