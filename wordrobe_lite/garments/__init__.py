"""Garments (notebook 00): the canonical frame, the procedural T-pose generator and loaders for real meshes.

``build_garment(category, seed)`` builds one open, edge-manifold garment mesh of one of the 19 `CATEGORIES`
(12 `SEEN` for training, 7 `UNSEEN` for testing, as in the Korosteleva & Lee 2021 dataset used by WordRobe);
see `generator`, `builder` (geometry), `params` (design parameters), `captions`, `body` and `topology`;
`lexicon` holds the everyday garment words and `measure` reads kind, sleeves, hem and hood back from a mesh.
"""
from .frame import Frame, frame
from .generator import Garment, build_garment, generate_twin
from .params import CATEGORIES, SEEN, UNSEEN, param_space, sample_params

__all__ = [
    "Frame", "frame",
    "CATEGORIES", "SEEN", "UNSEEN", "Garment", "build_garment", "generate_twin", "param_space", "sample_params",
]
