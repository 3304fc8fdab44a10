"""The interpolation slider (wordrobe_lite.viz.widgets): frames, headless construction, slider -> image wiring."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh

pytest.importorskip("ipywidgets")

from wordrobe_lite.viz import render, widgets  # noqa: E402
from wordrobe_lite.fileio import png_bytes  # noqa: E402


class BoxSpace:
    """A stand-in latent space: code z decodes to a box whose width is 0.2 + z[0] (empty when z[1] > 0.5)."""

    def __init__(self):
        self.calls = []

    def decode(self, z, resolution=128):
        z = np.asarray(z, dtype=float)
        self.calls.append((z.copy(), resolution))
        if z[1] > 0.5:
            return trimesh.Trimesh()
        return trimesh.creation.box(extents=(0.2 + z[0], 0.4, 0.1))


Z_A = np.zeros(4)
Z_B = np.array([0.8, 0.0, 0.0, 0.0])


def test_frame_is_the_render_of_the_interpolated_code():
    space = BoxSpace()
    f0 = widgets.interpolation_frame(space, Z_A, Z_B, 0.0, resolution=24, size=48)
    f1 = widgets.interpolation_frame(space, Z_A, Z_B, 1.0, resolution=24, size=48)
    mid = widgets.interpolation_frame(space, Z_A, Z_B, 0.5, resolution=24, size=48)
    assert f0.shape == (48, 96, 3) and f0.dtype == np.uint8      # front | side
    assert not np.array_equal(f0, f1)                             # a wider box looks different
    np.testing.assert_allclose(space.calls[2][0], [0.4, 0, 0, 0])  # decoded the code at alpha 0.5
    assert all(res == 24 for _, res in space.calls)
    expected = np.concatenate(render.render_views(trimesh.creation.box(extents=(0.6, 0.4, 0.1)), size=48), axis=1)
    np.testing.assert_array_equal(mid, expected)
    one = widgets.interpolation_frame(space, Z_A, Z_B, 0.5, resolution=24, size=48, views=("front",))
    np.testing.assert_array_equal(one, mid[:, :48])


def test_frame_of_an_empty_decode_is_blank_not_an_error():
    f = widgets.interpolation_frame(BoxSpace(), Z_A, np.array([0.0, 1.0, 0, 0]), 1.0, size=32)
    assert f.shape == (32, 64, 3)
    assert (f == 255).mean() > 0.9


def test_bad_input_is_explained():
    with pytest.raises(ValueError, match="decode"):
        widgets.interpolation_frame(object(), Z_A, Z_B, 0.5)
    with pytest.raises(ValueError, match=r"alpha must be in \[0, 1\]"):
        widgets.interpolation_frame(BoxSpace(), Z_A, Z_B, 1.5)
    with pytest.raises(ValueError, match="differ in shape"):
        widgets.interpolation_slider(BoxSpace(), Z_A, Z_B[:2])
    with pytest.raises(ValueError, match="steps"):
        widgets.interpolation_slider(BoxSpace(), Z_A, Z_B, steps=0)


def test_slider_builds_headless_and_moving_it_updates_the_image():
    import ipywidgets

    space = BoxSpace()
    w = widgets.interpolation_slider(space, Z_A, Z_B, resolution=16, size=40, steps=4)
    assert isinstance(w.slider, ipywidgets.FloatSlider) and isinstance(w.image, ipywidgets.Image)
    assert (w.slider.min, w.slider.max, w.slider.step, w.slider.value) == (0.0, 1.0, 0.25, 0.0)
    start = w.image.value
    assert start == png_bytes(widgets.interpolation_frame(BoxSpace(), Z_A, Z_B, 0.0, resolution=16, size=40))
    w.slider.value = 1.0                                   # what dragging the slider does: the observer fires
    assert w.image.value != start
    assert w.image.value == png_bytes(widgets.interpolation_frame(BoxSpace(), Z_A, Z_B, 1.0, resolution=16, size=40))
    np.testing.assert_allclose(space.calls[-1][0], Z_B)
    assert "100% garment B" in w.label.value
    n = len(space.calls)
    w.slider.value = 0.0                                    # back again: cached, no new decode
    assert w.image.value == start and len(space.calls) == n
    bundle = w._repr_mimebundle_()
    assert "application/vnd.jupyter.widget-view+json" in bundle
