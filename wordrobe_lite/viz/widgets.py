"""Jupyter widgets that wire sliders to the pure functions of `wordrobe_lite.latent.edit` (notebook 02).

The math lives in `wordrobe_lite.latent.edit` (interpolation) and `wordrobe_lite.latent` (decoding); a widget only
connects a slider to them and shows the rendered result.  `interpolation_frame` gives the same image without
any widget (scripts, tests, static notebooks).  ipywidgets is imported only when a widget is built.
"""
from __future__ import annotations

import numpy as np

from ..fileio import png_bytes
from ..latent import edit
from . import render
from .render import image_size

__all__ = ["interpolation_frame", "InterpolationSlider", "interpolation_slider"]


def _ipywidgets():
    try:
        import ipywidgets
    except ImportError as exc:  # pragma: no cover - ipywidgets is a declared dependency
        raise ImportError("the interpolation slider needs ipywidgets; install it with `pip install ipywidgets` "
                          "(or use wordrobe_lite.viz.widgets.interpolation_frame for a static image)") from exc
    return ipywidgets


def _check_space(space) -> None:
    if not callable(getattr(space, "decode", None)):
        raise ValueError(f"space must have a decode(z, resolution=...) method (a wordrobe_lite.latent.LatentSpace), "
                         f"got {type(space).__name__}")


def _blank(size, n_views: int) -> np.ndarray:
    h, w = image_size(size)
    img = np.full((h, w * n_views, 3), 255, np.uint8)
    img[h // 2 - 1: h // 2 + 1, :] = 200  # a thin grey rule: "decoded to nothing" rather than a missing image
    return img


def interpolation_frame(space, z_a, z_b, alpha: float, resolution: int = 64, size=192,
                        views=("front", "side"), mode: str = "linear") -> np.ndarray:
    """The rendered garment at ``alpha`` between codes ``z_a`` and ``z_b``: an ``(H, W * len(views), 3)`` image.

    ``edit.interpolate`` (``mode`` "linear" or "slerp") -> ``space.decode(z, resolution=resolution)`` ->
    `render.render_views`, views side by side.  A code that decodes to an empty mesh gives a white frame with
    a grey rule instead of an error, so a slider never breaks.  Introduced in notebook 02.
    """
    _check_space(space)
    views = tuple(views)
    if not views:
        raise ValueError("views must name at least one view, e.g. ('front', 'side')")
    z = edit.interpolate(z_a, z_b, alpha, mode=mode)
    mesh = space.decode(z, resolution=int(resolution))
    if mesh is None or len(getattr(mesh, "faces", ())) == 0:
        return _blank(size, len(views))
    return np.concatenate(render.render_views(mesh, views=views, size=size), axis=1)


class InterpolationSlider:
    """A FloatSlider for alpha and an Image showing `interpolation_frame` at that alpha (see `interpolation_slider`).

    Attributes: ``slider`` (ipywidgets.FloatSlider), ``image`` (ipywidgets.Image, PNG bytes), ``label``
    (ipywidgets.HTML), ``box`` (the VBox to display; displaying this object displays it).  ``frame(alpha)``
    returns the image array; frames are cached per alpha, so going back and forth decodes each alpha once.
    """

    def __init__(self, space, z_a, z_b, resolution: int = 64, size=192, views=("front", "side"),
                 steps: int = 10, mode: str = "linear", continuous_update: bool = False):
        _check_space(space)
        if int(steps) < 1:
            raise ValueError(f"steps (slider positions between the two garments, minus one) must be >= 1, got {steps}")
        edit.interpolate(z_a, z_b, 0.0, mode=mode)  # validates the codes and the mode before any widget exists
        w = _ipywidgets()
        self.space, self.z_a, self.z_b = space, z_a, z_b
        self.resolution, self.size, self.views, self.mode = int(resolution), size, tuple(views), mode
        self._cache: dict[float, np.ndarray] = {}
        self.slider = w.FloatSlider(value=0.0, min=0.0, max=1.0, step=1.0 / int(steps), description="alpha",
                                    continuous_update=continuous_update, readout_format=".2f")
        self.image = w.Image(format="png")
        self.label = w.HTML()
        self.box = w.VBox([self.slider, self.image, self.label])
        self.slider.observe(self._on_change, names="value")
        self._show(self.slider.value)

    def frame(self, alpha: float) -> np.ndarray:
        """`interpolation_frame` at ``alpha`` (cached)."""
        key = round(float(alpha), 6)
        if key not in self._cache:
            self._cache[key] = interpolation_frame(self.space, self.z_a, self.z_b, key, self.resolution, self.size,
                                                   self.views, self.mode)
        return self._cache[key]

    def _show(self, alpha: float) -> None:
        self.image.value = png_bytes(self.frame(alpha))
        self.label.value = f"alpha = {float(alpha):.2f}: {1 - float(alpha):.0%} garment A, {float(alpha):.0%} garment B"

    def _on_change(self, change) -> None:
        self._show(change["new"])

    def _repr_mimebundle_(self, **kwargs):
        return self.box._repr_mimebundle_(**kwargs)


def interpolation_slider(space, z_a, z_b, resolution: int = 64, size=192, views=("front", "side"),
                         steps: int = 10, mode: str = "linear", continuous_update: bool = False) -> InterpolationSlider:
    """A slider interpolating between two garment codes, showing the decoded garment (notebook 02).

    ``space``: anything with ``decode(z, resolution=...) -> trimesh.Trimesh`` (a `LatentSpace`); ``resolution``:
    the meshing grid; ``size``: pixels per view; ``steps``: slider positions are ``0, 1/steps, ..., 1``.
    Display the returned object (or its ``.box``) in a notebook; it renders the frame at alpha 0 right away.
    """
    return InterpolationSlider(space, z_a, z_b, resolution=resolution, size=size, views=views, steps=steps,
                               mode=mode, continuous_update=continuous_update)
