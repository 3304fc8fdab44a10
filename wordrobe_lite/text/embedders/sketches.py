"""Hand-drawn-style garment sketches shipped with the package, drawn by code (notebook 03).

Five small PNGs (`SKETCHES`: a t-shirt, a sleeveless dress, a pair of trousers, a skirt and a hoodie) live in
``wordrobe_lite/assets/sketches/`` so that ``wordrobe image2garment`` and the notebooks have a picture to try
without a drawing of one's own.  Each is the front view of a garment outline written as polylines in the canonical
frame (`wordrobe_lite.garments.frame`: metres, Y up, T-pose with the arms along X), so the proportions are those of
the garments the models know: hems, sleeve ends and necklines sit at the body's landmarks.

**Drawing** (`draw_sketch`): the strokes are framed tightly on a square canvas (as a sketch fills its paper, and as
the "tight" sketch renders of `wordrobe_lite.text.embedders.renders` do), resampled every pixel or so and given a hand's
wobble: a smooth random offset across each stroke (a few low-frequency sines of seeded phase, about a pixel), a small
random shift and turn of the whole stroke, strokes that overshoot or stop short of where they close, and a line
width that swells and thins along the stroke (a pen's pressure) and tapers at the free ends.  The ink is rasterised
with numpy (distance to each segment, antialiased, at twice the size and box-downsampled), not with a drawing
library, so the same code gives the same pixels everywhere; all randomness comes from ``numpy.random.default_rng``
seeded by the sketch's name.  Black-grey lines on white, one grey channel.

`sketch_path` / `load_sketch` open the shipped files; ``python experiments/make_sketches.py`` (`write_sketches`)
rewrites them byte for byte.
"""
from __future__ import annotations

import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ... import fileio
from ...garments.frame import frame
from ...paths import ASSETS
from .images import load_image

#: Folder of the shipped sketches.
SKETCH_DIR = ASSETS / "sketches"
#: Side of the shipped PNGs, pixels.
SKETCH_SIZE = 256
#: The shipped sketches: name -> (garment category it draws, what it shows in words).
SKETCH_INFO = {
    "tee": ("tee", "a t-shirt with short sleeves"),
    "dress_sleeveless": ("dress_sleeveless", "a sleeveless dress"),
    "pants": ("pants_straight_sides", "a pair of trousers"),
    "skirt": ("skirt_4_panels", "a skirt"),
    "hoodie": ("tee_hood", "a hooded sweatshirt with long sleeves"),
}
#: The names of the shipped sketches.
SKETCHES: tuple[str, ...] = tuple(SKETCH_INFO)


@dataclass(frozen=True)
class Stroke:
    """One pen stroke: ``points`` (K, 2) in canonical metres (x right, y up), ``closed`` (the pen comes back to
    the start), ``width`` (a factor on the sketch's line width) and ``wobble`` (a factor on its jitter)."""

    points: np.ndarray
    closed: bool = False
    width: float = 1.0
    wobble: float = 1.0


# ------------------------------------------------------------------------------------------- shape helpers
def _bezier(p0, p1, p2, n: int = 8) -> list:
    """Points of the quadratic Bezier p0 -> p2 pulled towards p1 (p0 left out, p2 kept)."""
    t = np.linspace(0.0, 1.0, n + 1)[1:, None]
    p0, p1, p2 = (np.asarray(p, np.float64) for p in (p0, p1, p2))
    return list((1 - t) ** 2 * p0 + 2 * (1 - t) * t * p1 + t ** 2 * p2)


def _mirror(half: list) -> np.ndarray:
    """A closed outline from its right half (x >= 0), listed from the top centre down to the bottom centre: the
    half, then the same points mirrored to x < 0 in reverse order (the centre points are not doubled)."""
    right = np.asarray(half, np.float64)
    left = right[::-1] * np.array([-1.0, 1.0])
    if abs(right[-1, 0]) < 1e-9:
        left = left[1:]
    if abs(right[0, 0]) < 1e-9:
        left = left[:-1]
    return np.concatenate([right, left])


def _sym(points: list) -> np.ndarray:
    """An open stroke across the centre line from its right half listed from the centre outwards."""
    right = np.asarray(points, np.float64)
    left = right[::-1] * np.array([-1.0, 1.0])
    if abs(right[0, 0]) < 1e-9:
        right = right[1:]
    return np.concatenate([left, right])


def _strokes_tee(fr) -> list[Stroke]:
    neck_x, top_y = 0.1, fr.neck_y + 0.08              # side of the neck opening, top of the shoulder seam
    sleeve_x = fr.shoulder_half_width + 0.3 * fr.arm_length          # short sleeves: 30 % of the arm
    back_neck = [(0.0, fr.neck_y), *_bezier((0.07, fr.neck_y), (neck_x - 0.004, fr.neck_y + 0.01), (neck_x, top_y), 5)]
    half = [*back_neck, (fr.shoulder_half_width, top_y - 0.008), (sleeve_x, top_y - 0.025),  # shoulder, sleeve top
            (sleeve_x + 0.008, fr.shoulder_y - 0.1),                                      # sleeve end (the cuff)
            *_bezier((0.25, fr.shoulder_y - 0.105), (fr.shoulder_half_width + 0.01, fr.shoulder_y - 0.105),
                     (fr.shoulder_half_width + 0.005, fr.chest_y - 0.02), 3),              # under the arm
            *_bezier((0.2, fr.chest_y - 0.1), (0.19, fr.waist_y + 0.03), (0.2, fr.waist_y - 0.06), 4),
            (0.212, 0.955), (0.1, 0.948), (0.0, 0.95)]
    front_neck = _sym([(0.0, fr.neck_y - 0.04), *_bezier((0.075, fr.neck_y - 0.04), (neck_x - 0.003, fr.neck_y - 0.02),
                                                          (neck_x, top_y - 0.03), 5)])
    return [Stroke(_mirror(half), closed=True),
            Stroke(front_neck, width=0.9),
            Stroke(np.array([(0.195, 1.3), (0.16, 1.24)]), width=0.55, wobble=0.6),      # a fold under each arm
            Stroke(np.array([(-0.195, 1.295), (-0.165, 1.25)]), width=0.55, wobble=0.6)]


def _strokes_dress(fr) -> list[Stroke]:
    strap_in, strap_out, top_y = 0.095, 0.15, fr.neck_y + 0.04
    hem_y, hem_x = fr.knee_y, 0.35
    half = [(0.0, top_y - 0.07), *_bezier((0.07, top_y - 0.065), (strap_in, top_y - 0.05), (strap_in, top_y), 4),
            (strap_out, top_y - 0.005),                                                          # the strap
            *_bezier((strap_out, top_y - 0.005), (0.155, fr.chest_y - 0.01), (0.205, fr.chest_y + 0.005), 6),
            (0.19, fr.chest_y - 0.09), (0.18, fr.waist_y + 0.02), (0.2, fr.hip_y),              # bodice, waist
            (0.27, 0.75), (hem_x, hem_y),                                                       # the A-line skirt
            *_bezier((0.2, hem_y - 0.012), (0.08, hem_y - 0.016), (0.0, hem_y - 0.016), 4)]
    front_neck = _sym([(0.0, fr.chest_y + 0.06), *_bezier((0.06, fr.chest_y + 0.065),
                                                           (strap_in - 0.002, fr.chest_y + 0.09),
                                                           (strap_in, top_y - 0.04), 5)])
    return [Stroke(_mirror(half), closed=True),
            Stroke(front_neck, width=0.9),
            Stroke(np.array([(0.09, 0.86), (0.12, 0.7), (0.15, 0.56)]), width=0.5, wobble=0.7),   # folds of the skirt
            Stroke(np.array([(-0.06, 0.82), (-0.1, 0.62)]), width=0.5, wobble=0.7)]


def _strokes_pants(fr) -> list[Stroke]:
    top_y, hem_y = fr.waist_y - 0.01, fr.ankle_y + 0.02
    half = [(0.0, top_y), (0.165, top_y), (0.2, fr.hip_y + 0.02), (0.213, fr.crotch_y + 0.03),
            (0.195, 0.7), (0.205, fr.knee_y), (0.213, 0.3), (0.22, hem_y),            # outer leg
            (0.115, hem_y - 0.003), (0.03, hem_y),                                         # hem of the leg
            (0.02, 0.35), (0.012, 0.6),                                                     # inner leg, crotch
            *_bezier((0.006, fr.crotch_y - 0.06), (0.003, fr.crotch_y), (0.0, fr.crotch_y), 3)]
    waistband = _sym([(0.0, top_y - 0.045), (0.17, top_y - 0.04)])
    fly = np.array([(0.0, top_y - 0.045), (0.004, 0.93), *_bezier((0.005, 0.9), (0.03, 0.9), (0.035, 0.93), 3)])
    return [Stroke(_mirror(half), closed=True),
            Stroke(waistband, width=0.8),
            Stroke(fly, width=0.6, wobble=0.6),
            Stroke(np.array([(0.13, 0.55), (0.16, 0.46)]), width=0.5, wobble=0.6),        # creases at the knees
            Stroke(np.array([(-0.12, 0.56), (-0.155, 0.47)]), width=0.5, wobble=0.6)]


def _strokes_skirt(fr) -> list[Stroke]:
    top_y, hem_y, waist_x, hem_x = fr.waist_y - 0.06, fr.knee_y + 0.05, 0.185, 0.33
    half = [(0.0, top_y), (waist_x, top_y),
            *_bezier((0.205, top_y - 0.06), (0.215, top_y - 0.1), (0.23, top_y - 0.16), 3),      # over the hips
            (hem_x, hem_y), *_bezier((0.22, hem_y - 0.012), (0.1, hem_y - 0.018), (0.0, hem_y - 0.018), 4)]
    waist_front = _sym([(0.0, top_y - 0.022), *_bezier((0.1, top_y - 0.02), (0.17, top_y - 0.01), (waist_x, top_y), 3)])
    return [Stroke(_mirror(half), closed=True),
            Stroke(waist_front, width=0.9),
            Stroke(np.array([(0.085, top_y - 0.03), (0.12, 0.75), (0.15, hem_y - 0.012)]), width=0.55, wobble=0.7),
            Stroke(np.array([(-0.085, top_y - 0.03), (-0.115, 0.76), (-0.145, hem_y - 0.012)]), width=0.55,
                   wobble=0.7)]


def _strokes_hoodie(fr) -> list[Stroke]:
    wrist_x, hem_y = fr.shoulder_half_width + 0.95 * fr.arm_length, 0.9
    body = [(0.0, 1.51), (0.13, 1.525), (fr.shoulder_half_width, 1.515),
            (wrist_x, 1.485), (wrist_x + 0.005, 1.37),                                    # long sleeve, cuff
            (0.5, 1.365), (fr.shoulder_half_width + 0.01, fr.chest_y + 0.015),             # under the sleeve
            (0.19, 1.2), (0.178, fr.waist_y), (0.2, 0.95), (0.205, hem_y), (0.1, hem_y - 0.004), (0.0, hem_y)]
    hood = _sym([(0.0, 1.835), *_bezier((0.07, 1.835), (0.115, 1.78), (0.118, 1.69), 5),
                 *_bezier((0.12, 1.6), (0.15, 1.56), (0.16, 1.525), 3)])
    face = _mirror([(0.0, 1.795), *_bezier((0.065, 1.79), (0.075, 1.66), (0.05, 1.6), 5),
                    *_bezier((0.03, 1.565), (0.01, 1.565), (0.0, 1.565), 2)])
    # no ribbed cuffs or hem band: with them the image tower reads a plain t-shirt (the training sketches of
    # hooded tops have none), without them a hooded top
    return [Stroke(_mirror(body), closed=True),
            Stroke(hood, width=1.0),
            Stroke(face, closed=True, width=0.9),
            Stroke(np.array([(0.03, 1.57), (0.035, 1.47)]), width=0.55, wobble=0.5),     # the drawstrings
            Stroke(np.array([(-0.03, 1.57), (-0.033, 1.48)]), width=0.55, wobble=0.5)]


_SHAPES = {"tee": _strokes_tee, "dress_sleeveless": _strokes_dress, "pants": _strokes_pants,
           "skirt": _strokes_skirt, "hoodie": _strokes_hoodie}


def check_name(name: str) -> str:
    """``name`` if it is a shipped sketch, else a ValueError listing them."""
    if name not in SKETCH_INFO:
        raise ValueError(f"unknown sketch {name!r}; choose one of: {', '.join(SKETCHES)}")
    return name


def sketch_strokes(name: str) -> list[Stroke]:
    """The strokes of sketch ``name`` in canonical metres (before any wobble)."""
    return _SHAPES[check_name(name)](frame())


def sketch_seed(name: str) -> int:
    """The seed of a sketch's wobble: a CRC32 of its name (stable across runs and platforms)."""
    return zlib.crc32(f"wordrobe_lite.sketch.{name}".encode())


# --------------------------------------------------------------------------------------------------- drawing
def _resample(points: np.ndarray, closed: bool, step: float) -> tuple[np.ndarray, np.ndarray]:
    """Points every ``step`` (pixels) along the polyline, corners kept; and their arc length."""
    pts = np.concatenate([points, points[:1]]) if closed else points
    out = [pts[:1]]
    for a, b in zip(pts[:-1], pts[1:]):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / step)))
        t = np.arange(1, n + 1)[:, None] / n
        out.append(a + t * (b - a))
    p = np.concatenate(out)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    return p, s


def _smooth_noise(rng: np.random.Generator, s: np.ndarray, length: float, scale_px: float, n: int = 3) -> np.ndarray:
    """A smooth random function of arc length ``s``: ``n`` sines of wavelengths around ``scale_px`` pixels."""
    out = np.zeros_like(s)
    for k in range(n):
        wavelength = scale_px * (0.5 + rng.random()) / (k + 1)
        out += rng.normal(0.0, 1.0 / (k + 1)) * np.sin(2 * np.pi * s / wavelength + rng.uniform(0, 2 * np.pi))
    return out / 1.2


def _hand(stroke: Stroke, to_px, rng: np.random.Generator, jitter_px: float, unit: float):
    """A stroke as the hand draws it: (K, 2) pixel points and (K,) line widths relative to 1 (``unit``: canvas
    pixels per pixel of a 256-pixel sketch)."""
    pts = to_px(stroke.points)
    closed = stroke.closed
    if closed:                                     # the pen overshoots the start a little, or stops short
        pts = np.concatenate([pts, pts[:1]])
        closed = False
        end = rng.uniform(-0.015, 0.025) * float(np.ptp(pts, axis=0).max())
        d = pts[-1] - pts[-2]
        pts[-1] = pts[-1] + end * d / max(float(np.linalg.norm(d)), 1e-9)
    centre = pts.mean(axis=0)
    turn = np.radians(rng.normal(0.0, 0.6))
    rot = np.array([[np.cos(turn), -np.sin(turn)], [np.sin(turn), np.cos(turn)]])
    pts = (pts - centre) @ rot.T + centre + rng.normal(0.0, 0.6 * jitter_px, size=2)
    p, s = _resample(pts, closed, 1.5 * unit)
    length = max(float(s[-1]), 1.0)
    tangent = np.gradient(p, axis=0)
    tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-9)
    normal = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)
    amp = jitter_px * stroke.wobble
    wobble = amp * _smooth_noise(rng, s, length, 110.0 * unit) + 0.12 * amp * _smooth_noise(rng, s, length, 20.0 * unit)
    p = p + wobble[:, None] * normal
    width = 1.0 + 0.22 * _smooth_noise(rng, s, length, 90.0 * unit)
    taper = np.clip(np.minimum(s, length - s) / (6.0 * unit), 0.0, 1.0)        # thinner where the pen lands and lifts
    width = width * (0.55 + 0.45 * taper)
    return p, np.clip(width, 0.35, 1.6)


def _ink(canvas: np.ndarray, p: np.ndarray, radius: np.ndarray) -> None:
    """Add an antialiased polyline of varying radius (pixels) to ``canvas`` (max of the inks)."""
    h, w = canvas.shape
    for a, b, ra, rb in zip(p[:-1], p[1:], radius[:-1], radius[1:]):
        r = max(ra, rb) + 1.0
        x0, x1 = int(max(0, np.floor(min(a[0], b[0]) - r))), int(min(w, np.ceil(max(a[0], b[0]) + r) + 1))
        y0, y1 = int(max(0, np.floor(min(a[1], b[1]) - r))), int(min(h, np.ceil(max(a[1], b[1]) + r) + 1))
        if x0 >= x1 or y0 >= y1:
            continue
        yy, xx = np.mgrid[y0:y1, x0:x1].astype(np.float64) + 0.5
        d = b - a
        t = np.clip(((xx - a[0]) * d[0] + (yy - a[1]) * d[1]) / max(float(d @ d), 1e-12), 0.0, 1.0)
        dist = np.hypot(xx - (a[0] + t * d[0]), yy - (a[1] + t * d[1]))
        rad = ra + t * (rb - ra)
        np.maximum(canvas[y0:y1, x0:x1], np.clip(rad - dist + 0.5, 0.0, 1.0), out=canvas[y0:y1, x0:x1])


def draw_sketch(name: str, size: int = SKETCH_SIZE, seed: int | None = None, line_px: float = 3.4,
                jitter_px: float = 1.1, margin: float = 0.1) -> np.ndarray:
    """Sketch ``name`` as an (size, size) uint8 grey image, dark lines on white (module docstring).

    ``seed`` (default `sketch_seed`) draws the wobble; ``line_px`` is the mean line width and ``jitter_px`` the
    wobble's amplitude, in pixels of a 256-pixel sketch (both scale with ``size``); ``margin`` is the white border
    as a share of the garment's larger extent.
    """
    size = int(size)
    if size < 32:
        raise ValueError(f"a sketch needs at least 32 x 32 pixels, got {size}")
    strokes = sketch_strokes(name)
    rng = np.random.default_rng(sketch_seed(name) if seed is None else int(seed))
    ss = 2                                                          # drawn at twice the size, then box-filtered
    big = size * ss
    allp = np.concatenate([st.points for st in strokes])
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    centre, half = (lo + hi) / 2, float((hi - lo).max()) / 2 * (1 + margin)
    scale = big / (2 * half)
    unit = big / 256.0

    def to_px(xy):
        xy = np.asarray(xy, np.float64)
        return np.stack([(xy[:, 0] - centre[0]) * scale + big / 2, (centre[1] - xy[:, 1]) * scale + big / 2], axis=1)

    canvas = np.zeros((big, big), np.float64)
    for st in strokes:
        p, rel = _hand(st, to_px, rng, jitter_px * unit, unit)
        p = np.round(p * 8.0) / 8.0                                 # a coarse grid: the same pixels everywhere
        _ink(canvas, p, 0.5 * line_px * unit * st.width * rel)
    ink = canvas.reshape(size, ss, size, ss).mean(axis=(1, 3))
    darkness = 0.9
    return np.round(255.0 * (1.0 - darkness * ink)).astype(np.uint8)


# ----------------------------------------------------------------------------------------------------- files
def sketch_path(name: str) -> Path:
    """The shipped PNG of sketch ``name`` (ValueError for an unknown name)."""
    return SKETCH_DIR / f"{check_name(name)}.png"


def load_sketch(name: str) -> np.ndarray:
    """The shipped sketch ``name`` as an (H, W, 3) uint8 RGB array on white (`wordrobe_lite.text.embedders.images.load_image`);
    a missing file raises FileNotFoundError naming the command that writes it."""
    path = sketch_path(name)
    if not path.is_file():
        raise FileNotFoundError(f"sketch {path} does not exist; write it with `python experiments/make_sketches.py`")
    return load_image(path)


def write_sketches(out_dir=None, names=None) -> list[Path]:
    """Write the sketches (default all, into `SKETCH_DIR`) as PNGs, atomically; the same bytes on every run."""
    out = Path(SKETCH_DIR if out_dir is None else out_dir)
    return [fileio.write_png(out / f"{n}.png", draw_sketch(n)) for n in (names or SKETCHES)]
