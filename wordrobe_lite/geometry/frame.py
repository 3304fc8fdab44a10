"""The network units: ONE fixed similarity transform of the canonical frame into the cube [-1, 1]^3.

``x_net = (x - NET_CENTER) * NET_SCALE`` (no per-garment rescaling, so garment size stays meaningful to the latent
space).  UDF values and sigmas of the DrapeNet sampling are expressed in network units: 1 network unit =
``1 / NET_SCALE`` = 0.95 m.  The canonical frame itself (metres, Y up, floor at y = 0) and the reference body's
landmarks are `wordrobe_lite.garments.frame`.  Introduced in notebook 00.
"""
from __future__ import annotations

import numpy as np

#: Centre of the network cube in canonical metres (mid-height of the body, on its axis).
NET_CENTER = np.array([0.0, 0.9, 0.0])
#: Network units per metre: the cube [-1, 1]^3 covers x, z in [-0.95, 0.95] m and y in [-0.05, 1.85] m.
NET_SCALE = 1.0 / 0.95


def to_network(points: np.ndarray) -> np.ndarray:
    """Canonical metres -> network cube [-1, 1]^3 (the one fixed transform)."""
    return (np.asarray(points, dtype=np.float64) - NET_CENTER) * NET_SCALE


def from_network(points: np.ndarray) -> np.ndarray:
    """Network cube -> canonical metres."""
    return np.asarray(points, dtype=np.float64) / NET_SCALE + NET_CENTER
