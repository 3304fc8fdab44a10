"""The shipped garment sketches (notebook 03): the files are there, read like any user picture, are exactly what
the code draws, and the shipped embedder reads each as its own garment."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from wordrobe_lite.text.embedders import sketches
from wordrobe_lite.text.embedders.images import load_image

#: Short prompts naming each sketch's garment (same order as `sketches.SKETCHES`).
SKETCH_OF = {"tee": "a sketch of a t-shirt", "dress_sleeveless": "a sketch of a sleeveless dress",
             "pants": "a sketch of a pair of pants", "skirt": "a sketch of a skirt", "hoodie": "a sketch of a hoodie"}


def test_shipped_sketches_exist_and_load_as_pictures():
    assert sketches.SKETCHES == tuple(SKETCH_OF)
    for name in sketches.SKETCHES:
        path = sketches.sketch_path(name)
        assert path.is_file() and path.parent == sketches.SKETCH_DIR
        assert 500 < path.stat().st_size < 20_000                        # a few KB each
        rgb = load_image(path)
        assert rgb.shape == (sketches.SKETCH_SIZE, sketches.SKETCH_SIZE, 3) and rgb.dtype == np.uint8
        assert np.array_equal(rgb, sketches.load_sketch(name))
        grey = rgb[..., 0].astype(int)
        ink = grey < 128
        assert (rgb == rgb[..., :1]).all()                               # grey lines on white
        assert 0.02 < ink.mean() < 0.2 and np.median(grey) == 255
        assert not ink[:8].any() and not ink[-8:].any() and not ink[:, :8].any() and not ink[:, -8:].any()
    with pytest.raises(ValueError, match="unknown sketch"):
        sketches.sketch_path("ballgown")


def test_sketches_are_deterministic():
    from wordrobe_lite import fileio

    for name in sketches.SKETCHES:
        a, b = sketches.draw_sketch(name), sketches.draw_sketch(name)
        assert np.array_equal(a, b)
        assert np.array_equal(np.repeat(a[..., None], 3, axis=2), sketches.load_sketch(name))
        assert fileio.png_bytes(a) == sketches.sketch_path(name).read_bytes()   # the shipped bytes
    other = sketches.draw_sketch("tee", seed=1)                           # the seed is the wobble
    assert not np.array_equal(other, sketches.draw_sketch("tee")) and np.mean(other < 128) > 0.02


def test_each_sketch_is_nearest_to_its_own_garment_words():
    """Measured with the shipped embedder: every sketch is top-1 among the five for both prompt sets, in both
    directions (sketch -> words and words -> sketch), by a cosine margin of 0.12 or more; 0.03 is asserted."""
    from wordrobe_lite.text.embedders.factory import load_embedder

    torch.set_num_threads(1)
    emb = load_embedder("minilm-lit")
    names = sketches.SKETCHES
    images = emb.embed_image([sketches.load_sketch(n) for n in names])
    for texts in ([SKETCH_OF[n] for n in names], [sketches.SKETCH_INFO[n][1] for n in names]):
        sim = (images @ emb.embed_text(texts).T).numpy()
        own = np.diag(sim)
        assert (sim.argmax(axis=1) == np.arange(len(names))).all(), (texts, sim.round(3))
        assert (sim.argmax(axis=0) == np.arange(len(names))).all(), (texts, sim.round(3))
        off = np.where(np.eye(len(names), dtype=bool), -np.inf, sim)
        assert (own - off.max(axis=1)).min() > 0.03, sim.round(3)
