"""The embedded texture backend: a text-driven, depth-aware procedural generator (notebook 04).

It stands in for the depth ControlNet of WordRobe (Srivastava et al., ECCV 2024) on machines without
Stable Diffusion weights and produces the same kind of image (same size as the depth render, garment
inside the mask, neutral background outside), so the projection code is identical for both backends.

How it works:

1. `prompt.parse_prompt` turns the text into colours, a pattern, scale/orientation words and a material.
2. Every pattern is a function of the garment-surface position (`surface`, canonical metres: u = x
   across, v = y up, w = z), i.e. a *solid texture* (Peachey 1985; Perlin 1985): two pixels that see the
   same garment point get the same colour, wherever they are in the image, so front and back agree where
   they meet.  Without `surface` the image coordinates are used instead (image height = `image_height_m`
   metres, documented fallback; front and back then agree only by chance).
3. Stripes, plaid, gingham, pinstripes, checks and houndstooth are evaluated with an exact box filter of
   one pixel footprint (analytic antialiasing, as in Ebert et al., "Texturing & Modeling", ch. 2), so
   fine weaves average to the right colour instead of aliasing.  Tartan, gingham and houndstooth are
   built like the real cloth: a warp and a weft colour sequence (the "sett") interlaced in a 2/2 twill.
4. Noise (camouflage, leopard rosettes, fibre noise of the material) is vectorised value noise / fractal
   noise on 3D positions; octaves finer than half a pixel are dropped.
5. The output is albedo (no baked lighting, a limitation the paper names for ControlNet textures);
   ``shaded=True`` adds simple Lambert + Blinn-Phong shading with the material's sheen from the normals or
   the depth gradient.

Patterns use u = x and v = y of the surface (w = z only enters the 3D noise), which is exact on the front and
the back; on the sides of the garment (seen only at grazing angles in the front | back composite) a
pattern periodic in u is stretched, as a solid texture cut by a surface parallel to it.

Deterministic per seed: all randomness comes from ``numpy.random.default_rng(seed)``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .base import GenerationResult, check_inputs
from .prompt import TextureSpec, lookup_colour, modify_colour, parse_prompt

#: Background colour outside the mask (neutral grey; the texturing pipeline ignores it).
BACKGROUND = (128, 128, 128)

#: Base pattern periods in metres (multiplied by the prompt's scale words).
PERIODS_M = {
    "stripes": 0.045, "pinstripe": 0.022, "plaid": 0.13, "checkered": 0.06, "gingham": 0.022,
    "dots": 0.05, "floral": 0.10, "camouflage": 0.16, "leopard": 0.055, "denim": 0.0032,
    "knit": 0.0055, "houndstooth": 0.032,
}
#: Default stripe direction per pattern when the prompt names none.
DEFAULT_ORIENTATION = {"stripes": "horizontal", "pinstripe": "vertical", "denim": "diagonal",
                       "knit": "vertical"}
PATTERNS = ("solid", "stripes", "pinstripe", "plaid", "checkered", "gingham", "dots", "floral",
            "camouflage", "leopard", "denim", "knit", "houndstooth")


@dataclass(frozen=True)
class Material:
    """Albedo fibre noise and shading sheen of a material (all dimensionless except `fibre_m`)."""

    name: str
    fibre_amp: float        # relative brightness variation of the fibre noise
    fibre_m: float          # cell size of the finest fibre noise octave, metres
    octaves: int
    stretch: tuple[float, float, float]   # anisotropy of the fibre noise (u, v, w cell multipliers)
    sheen: float            # specular strength (shaded=True only)
    shininess: float        # Blinn-Phong exponent


MATERIALS: dict[str, Material] = {
    "silk": Material("silk", 0.025, 0.03, 2, (1.0, 1.0, 1.0), 0.85, 45.0),
    "cotton": Material("cotton", 0.05, 0.004, 2, (1.0, 1.0, 1.0), 0.08, 8.0),
    "wool": Material("wool", 0.14, 0.003, 3, (1.0, 1.0, 1.0), 0.03, 4.0),
    "leather": Material("leather", 0.09, 0.0025, 2, (1.0, 1.0, 1.0), 0.4, 22.0),
    "denim": Material("denim", 0.10, 0.003, 2, (0.6, 8.0, 1.0), 0.05, 6.0),
    "linen": Material("linen", 0.11, 0.003, 2, (12.0, 0.6, 1.0), 0.06, 6.0),
}


# ----- noise -----------------------------------------------------------------------------------------
class ValueNoise:
    """Seeded 3D value noise on a periodic lattice table (vectorised over points and channels).

    ``noise(p)`` with p (N, 3) in lattice units returns (N, channels) values in [-1, 1], smooth (C1,
    smoothstep interpolation); `channels` independent fields cost little more than one (same lattice
    look-ups).  The table has ``size**3`` random vectors; octaves of `fractal` use random offsets and a
    random rotation so that neither the lattice axes nor its period line up with the garment.
    """

    def __init__(self, rng: np.random.Generator, size: int = 64, channels: int = 1):
        if size & (size - 1):
            raise ValueError("ValueNoise size must be a power of two")
        self.size = size
        self.channels = int(channels)
        self.table = rng.random((size ** 3, self.channels), dtype=np.float32) * 2.0 - 1.0
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        self.rotation = q.astype(np.float32)

    def __call__(self, p: np.ndarray) -> np.ndarray:
        s, m = self.size, self.size - 1
        fl = np.floor(p)
        f = p - fl
        i = fl.astype(np.int32) & m
        j = (i + 1) & m
        w = f * f * (3.0 - 2.0 * f)
        x0, x1 = i[:, 0] * (s * s), j[:, 0] * (s * s)
        y0, y1 = i[:, 1] * s, j[:, 1] * s
        z0, z1 = i[:, 2], j[:, 2]
        t = self.table
        wx, wy, wz = w[:, :1], w[:, 1:2], w[:, 2:3]
        a, b = x0 + y0, x1 + y0
        c00 = t[a + z0]
        c00 += wx * (t[b + z0] - c00)
        c01 = t[a + z1]
        c01 += wx * (t[b + z1] - c01)
        a, b = x0 + y1, x1 + y1
        c10 = t[a + z0]
        c10 += wx * (t[b + z0] - c10)
        c11 = t[a + z1]
        c11 += wx * (t[b + z1] - c11)
        c00 += wy * (c10 - c00)
        c01 += wy * (c11 - c01)
        c00 += wz * (c01 - c00)
        return c00

    def cell_random(self, i: np.ndarray, j: np.ndarray, k: int) -> np.ndarray:
        """A uniform [0, 1) random number per integer 2D cell (i, j) and index k (deterministic)."""
        s, m = self.size, self.size - 1
        return 0.5 * (self.table[((i & m) * s + (j & m)) * s + (k & m), 0] + 1.0)

    def fractal(self, p: np.ndarray, cell_m: float, octaves: int, rng: np.random.Generator,
                pixel_m: float = 0.0, stretch=(1.0, 1.0, 1.0)) -> np.ndarray:
        """Fractal (fBm) noise (N, channels) of points p (N, 3) in metres, coarsest cell `cell_m`.

        Values lie in about [-1, 1] (rescaled so the standard deviation is about 0.5).  Octave k has
        cells ``cell_m / 2**k``; octaves with cells under half a pixel (`pixel_m`) are skipped (band
        limiting).  `rng` draws the per-octave offsets, so call it in a fixed order.
        """
        p = p.astype(np.float32) / np.asarray(stretch, dtype=np.float32)
        r = self.rotation
        q = p[:, :1] * r[0] + p[:, 1:2] * r[1] + p[:, 2:3] * r[2]
        total = None
        norm = 0.0
        for k in range(octaves):
            offset = (rng.random(3) * self.size).astype(np.float32)
            cell = cell_m / 2 ** k
            if k > 0 and cell < 0.5 * pixel_m:
                continue
            amp = 0.5 ** k
            val = self(q * np.float32(1.0 / cell) + offset)
            total = val * np.float32(amp) if total is None else total + np.float32(amp) * val
            norm += amp
        return total * np.float32(1.6 / max(norm, 1e-6))   # fBm of value noise has std about 0.3


# ----- antialiased 1D primitives --------------------------------------------------------------------
def interval_coverage(t: np.ndarray, a: float, b: float, fw: float) -> np.ndarray:
    """Fraction of the box [t - fw/2, t + fw/2] inside the periodic interval [a, b) of period 1.

    Exact box filter of a pixel footprint `fw` (in period units) via the integral of the indicator.
    """
    fw = max(float(fw), 1e-4)
    width = b - a

    def integral(s):
        k = np.floor(s)
        return k * width + np.clip(s - k - a, 0.0, width)

    return (integral(t + 0.5 * fw) - integral(t - 0.5 * fw)) / fw


def sett_colour(t: np.ndarray, sett: list[tuple[float, float, np.ndarray]], fw: float) -> np.ndarray:
    """Box-filtered colour of a periodic colour sequence: sett = [(a, b, rgb)] tiling [0, 1)."""
    out = np.zeros((len(t), 3), dtype=np.float32)
    for a, b, rgb in sett:
        out += interval_coverage(t, a, b, fw)[:, None].astype(np.float32) * np.asarray(rgb, np.float32)
    return out


def _smooth_edge(d: np.ndarray, width: float) -> np.ndarray:
    """Antialiased step: 1 where d < 0, 0 where d > 0, linear over `width` around 0."""
    return np.clip(0.5 - d / max(width, 1e-9), 0.0, 1.0)


def _lum(rgb) -> float:
    r, g, b = rgb
    return 0.2126 * r + 0.7152 * g + 0.0722 * b


def contrast_colour(rgb) -> np.ndarray:
    """A colour that reads against `rgb`: near white on dark grounds, a dark shade on light ones."""
    rgb = np.asarray(rgb, dtype=np.float32)
    if _lum(rgb) < 0.5:
        return np.array([0.96, 0.96, 0.94], np.float32)
    return (0.22 * rgb).astype(np.float32)


def _named(name: str) -> np.ndarray:
    return np.asarray(lookup_colour(name), dtype=np.float32)


# ----- the generator ---------------------------------------------------------------------------------
class ProceduralGenerator:
    """Text-driven procedural texture backend (always available, fast, deterministic per seed).

    Args:
        shaded: bake simple shading (Lambert + material sheen) from `normals` or the depth gradient;
            False (default) returns albedo.
        image_height_m: metres spanned by the image height when no `surface` is given.
        depth_range_m: metres spanned by the depth range [0, 1] (used to estimate normals from depth).
        background: RGB uint8 colour outside the mask.
    """

    name = "procedural"

    def __init__(self, shaded: bool = False, image_height_m: float = 1.0, depth_range_m: float = 0.4,
                 background: tuple[int, int, int] = BACKGROUND):
        if image_height_m <= 0 or depth_range_m <= 0:
            raise ValueError("image_height_m and depth_range_m must be positive")
        self.shaded = bool(shaded)
        self.image_height_m = float(image_height_m)
        self.depth_range_m = float(depth_range_m)
        self.background = tuple(int(c) for c in background)

    # -- public API -----------------------------------------------------------------------------------
    def generate(self, depth, mask, prompt: str, seed: int = 0, surface=None, normals=None,
                 shaded: bool | None = None) -> GenerationResult:
        """Texture image for `prompt` over the garment pixels of `mask` (introduced in notebook 04).

        Args:
            depth: (H, W) float in [0, 1], near = 1, far = 0, 0 outside the mask.
            mask: (H, W) bool, the garment pixels.
            prompt: free text; see `prompt.parse_prompt` for the grammar and the empty-prompt fallback
                (solid neutral grey cotton, ``understood["fallback"] = True``, a UserWarning).
            seed: integer seed; same seed -> same image.
            surface: optional (H, W, 3) canonical-frame positions (metres) of the visible garment point;
                patterns are evaluated on them.  None: image coordinates (image height = image_height_m).
            normals: optional (H, W, 3) unit normals in each pixel's camera frame (z towards the viewer),
                used only when shading; None: estimated from the depth gradient.
            shaded: override the constructor's `shaded`.
        Returns:
            `GenerationResult` with an (H, W, 3) uint8 image, what was understood and the ignored words.
        """
        depth, mask, surface, normals, seed = check_inputs(depth, mask, prompt, seed, surface, normals)
        spec = parse_prompt(prompt)
        shaded = self.shaded if shaded is None else bool(shaded)
        H, W = depth.shape
        image = np.empty((H, W, 3), dtype=np.uint8)
        image[:] = np.asarray(self.background, dtype=np.uint8)
        if mask.any():
            rng = np.random.default_rng(seed)
            points, pixel_m = self._coordinates(depth, mask, surface)
            albedo = self.albedo(points, spec, rng, pixel_m)
            if shaded:
                albedo = self._shade(albedo, depth, mask, normals, spec, pixel_m)
            image[mask] = np.clip(np.rint(albedo * 255.0), 0, 255).astype(np.uint8)
        understood = spec.understood()
        understood["orientation_used"] = (spec.orientation or DEFAULT_ORIENTATION.get(spec.pattern)
                                          if spec.pattern in ("stripes", "pinstripe", "denim", "knit")
                                          else spec.orientation)
        understood["shaded"] = shaded
        understood["coordinates"] = "surface" if surface is not None else "image"
        return GenerationResult(image=image, understood=understood, ignored=list(spec.ignored),
                                backend=self.name, seed=seed)

    def albedo(self, points: np.ndarray, spec: TextureSpec, rng: np.random.Generator,
               pixel_m: float) -> np.ndarray:
        """Albedo (N, 3) in [0, 1] of surface points (N, 3) in metres for a parsed prompt."""
        noise = ValueNoise(rng)
        pattern = spec.pattern
        fn = getattr(self, f"_pattern_{pattern}", None)
        if fn is None:  # pragma: no cover - parse_prompt only returns known patterns
            raise ValueError(f"unknown pattern {pattern!r}; known: {PATTERNS}")
        colour = fn(points, spec, noise, rng, pixel_m)
        mat = MATERIALS[spec.material]
        fibre = noise.fractal(points, mat.fibre_m * 2 ** (mat.octaves - 1), mat.octaves, rng, pixel_m,
                              stretch=mat.stretch)[:, 0]
        colour = colour * (1.0 + mat.fibre_amp * fibre)[:, None]
        if spec.material == "leather":   # large soft creases
            crease = noise.fractal(points, 0.08, 2, rng, pixel_m)[:, 0]
            colour = colour * (1.0 - 0.05 * np.abs(crease))[:, None]
        return np.clip(colour, 0.0, 1.0)

    # -- coordinates ----------------------------------------------------------------------------------
    def _coordinates(self, depth, mask, surface):
        """Points (N, 3) in metres for the mask pixels and the pixel footprint in metres."""
        H, W = depth.shape
        if surface is not None:
            pts = surface[mask].astype(np.float32)
            steps = []
            # Median distance between neighbouring garment pixels (every 4th row/column is plenty;
            # the median ignores the jumps at silhouettes and between the views of a composite).
            sub_r, msub_r = surface[::4], mask[::4]
            sub_c, msub_c = surface[:, ::4], mask[:, ::4]
            for a, b, ma, mb in ((sub_r[:, 1:], sub_r[:, :-1], msub_r[:, 1:], msub_r[:, :-1]),
                                 (sub_c[1:], sub_c[:-1], msub_c[1:], msub_c[:-1])):
                both = ma & mb
                if both.any():
                    steps.append(np.linalg.norm(a[both] - b[both], axis=1))
            if steps:
                d = np.concatenate(steps)
                d = d[d > 0]
                pixel_m = float(np.median(d)) if d.size else 1e-3
            else:
                pixel_m = 1e-3
            return pts, pixel_m
        pixel_m = self.image_height_m / H
        rows, cols = np.nonzero(mask)
        x = (cols + 0.5) * pixel_m - 0.5 * W * pixel_m
        y = (H - rows - 0.5) * pixel_m
        z = depth[rows, cols] * self.depth_range_m
        return np.stack([x, y, z], axis=1).astype(np.float32), pixel_m

    @staticmethod
    def _stripe_coord(points, orientation):
        u, v = points[:, 0], points[:, 1]
        if orientation == "vertical":      # lines run vertically: the colour changes across (u)
            return u
        if orientation == "diagonal":
            return (u + v) * np.float32(1 / math.sqrt(2))
        return v

    @staticmethod
    def _plane(points, orientation):
        """2D pattern coordinates (u, v); 'diagonal' turns the lattice by 45 degrees."""
        u, v = points[:, 0], points[:, 1]
        if orientation == "diagonal":
            c = np.float32(1 / math.sqrt(2))
            return (u + v) * c, (v - u) * c
        return u, v

    @staticmethod
    def _palette(spec: TextureSpec) -> list[np.ndarray]:
        return [np.asarray(rgb, np.float32) for _, rgb in spec.colours]

    @staticmethod
    def _accents(spec: TextureSpec) -> list[np.ndarray]:
        return [np.asarray(rgb, np.float32) for _, rgb in spec.accent_colours]

    # -- patterns -------------------------------------------------------------------------------------
    def _pattern_solid(self, points, spec, noise, rng, pixel_m):
        return np.broadcast_to(self._palette(spec)[0], (len(points), 3)).astype(np.float32)

    def _pattern_stripes(self, points, spec, noise, rng, pixel_m, period=None, share=None):
        cols = self._palette(spec) + self._accents(spec)
        if len(cols) == 1:
            cols.append(contrast_colour(cols[0]))
        period = (period or PERIODS_M[spec.pattern]) * spec.scale
        orientation = spec.orientation or DEFAULT_ORIENTATION.get(spec.pattern, "horizontal")
        t = self._stripe_coord(points, orientation) / period
        if share is None:   # equal bands for several colours; thin/bold change the stripes' share
            share = 0.5 if len(cols) == 2 else (len(cols) - 1) / len(cols)
            share = float(np.clip(share * spec.line_weight, 0.05, 0.9))
        ground = 1.0 - share
        sett = [(0.0, ground, cols[0])]
        k = len(cols) - 1
        for j, c in enumerate(cols[1:]):
            sett.append((ground + j * share / k, ground + (j + 1) * share / k, c))
        return sett_colour(t, sett, pixel_m / period)

    def _pattern_pinstripe(self, points, spec, noise, rng, pixel_m):
        share = float(np.clip(0.09 * spec.line_weight, 0.02, 0.4))
        return self._pattern_stripes(points, spec, noise, rng, pixel_m, share=share)

    def _woven(self, u, v, sett, period, pixel_m):
        """Warp sett along u, weft sett along v, interlaced in a 2/2 twill (tartan, gingham)."""
        fw = pixel_m / period
        warp = sett_colour(u / period, sett, fw)
        weft = sett_colour(v / period, sett, fw)
        # Threads are about period/48 wide: the twill is finer than a pixel almost always, so the visible
        # colour is the 50/50 mix of warp and weft; resolve it when a pixel is smaller than a thread.
        thread = period / 48.0
        mix = np.full(len(u), 0.5, np.float32)
        if pixel_m < thread:
            up = interval_coverage((u + v) / (4 * thread), 0.0, 0.5, pixel_m / (4 * thread))
            mix = up.astype(np.float32)
        return warp * mix[:, None] + weft * (1.0 - mix)[:, None]

    def _pattern_plaid(self, points, spec, noise, rng, pixel_m):
        cols = self._palette(spec)
        accents = self._accents(spec)
        ground = cols[0]
        band = cols[1] if len(cols) > 1 else modify_colour(ground, "dark")
        if accents:
            line = accents[0]
        elif len(cols) > 3:
            line = cols[3]
        elif len(cols) > 2:
            line = cols[2]
        else:
            line = contrast_colour(ground)
        second = cols[2] if len(cols) > 3 else band   # a thin second band in the 4th colour's sett
        lw = float(np.clip(0.035 * spec.line_weight, 0.01, 0.15))
        sett = [(0.0, 0.34, band), (0.34, 0.62, ground), (0.62, 0.62 + lw, line),
                (0.62 + lw, 0.80, ground), (0.80, 0.80 + 0.6 * lw, second), (0.80 + 0.6 * lw, 1.0, ground)]
        u, v = self._plane(points, spec.orientation)
        return self._woven(u, v, sett, PERIODS_M["plaid"] * spec.scale, pixel_m)

    def _pattern_gingham(self, points, spec, noise, rng, pixel_m):
        cols = self._palette(spec) + self._accents(spec)
        other = cols[1] if len(cols) > 1 else np.array([0.97, 0.97, 0.95], np.float32)
        share = float(np.clip(0.5 * spec.line_weight, 0.1, 0.9))
        sett = [(0.0, share, cols[0]), (share, 1.0, other)]
        u, v = self._plane(points, spec.orientation)
        return self._woven(u, v, sett, PERIODS_M["gingham"] * spec.scale, pixel_m)

    def _pattern_checkered(self, points, spec, noise, rng, pixel_m):
        cols = self._palette(spec) + self._accents(spec)
        other = cols[1] if len(cols) > 1 else contrast_colour(cols[0])
        period = PERIODS_M["checkered"] * spec.scale
        u, v = self._plane(points, spec.orientation)
        cu = interval_coverage(u / period, 0.0, 0.5, pixel_m / period)
        cv = interval_coverage(v / period, 0.0, 0.5, pixel_m / period)
        frac = (cu * (1 - cv) + (1 - cu) * cv).astype(np.float32)[:, None]   # exact for the box filter
        return cols[0] * (1 - frac) + other * frac

    def _pattern_houndstooth(self, points, spec, noise, rng, pixel_m):
        # Real houndstooth: 4 dark + 4 light threads in warp and weft, woven in a 2/2 twill.
        cols = self._palette(spec) + self._accents(spec)
        dark_c, light_c = cols[0], (cols[1] if len(cols) > 1 else contrast_colour(cols[0]))
        thread = PERIODS_M["houndstooth"] * spec.scale / 8.0
        u, v = self._plane(points, spec.orientation)
        j = np.floor(u / thread).astype(np.int64)
        i = np.floor(v / thread).astype(np.int64)
        warp_up = ((i + j) % 4) < 2
        dark = np.where(warp_up, (j % 8) < 4, (i % 8) < 4).astype(np.float32)
        blur = float(np.clip((pixel_m / thread - 0.5) / 1.5, 0.0, 1.0))   # unresolved -> the mean
        dark = (1 - blur) * dark + blur * 0.5
        return dark_c * dark[:, None] + light_c * (1 - dark)[:, None]

    def _pattern_dots(self, points, spec, noise, rng, pixel_m):
        cols = self._palette(spec) + self._accents(spec)
        ground = cols[0]
        dot_cols = cols[1:] if len(cols) > 1 else [contrast_colour(ground)]
        s = PERIODS_M["dots"] * spec.scale
        r = float(np.clip(0.22 * spec.line_weight, 0.06, 0.45)) * s
        u, v = self._plane(points, spec.orientation)
        row_h = s * math.sqrt(3) / 2
        best = np.full(len(u), np.inf, np.float32)
        best_id = np.zeros(len(u), np.int64)
        r0 = np.floor(v / row_h).astype(np.int64)
        for dr in (0, 1):
            row = r0 + dr
            off = (row & 1) * 0.5
            col = np.rint(u / s - off).astype(np.int64)
            d = np.hypot(u - (col + off) * s, v - row * row_h).astype(np.float32)
            closer = d < best
            best = np.where(closer, d, best)
            best_id = np.where(closer, row * 7 + col, best_id)
        cover = _smooth_edge(best - r, pixel_m)[:, None]
        dot = np.stack(dot_cols)[best_id % len(dot_cols)] if len(dot_cols) > 1 else dot_cols[0]
        return ground * (1 - cover) + dot * cover

    def _pattern_floral(self, points, spec, noise, rng, pixel_m):
        cols = self._palette(spec) + self._accents(spec)
        ground = cols[0]
        if len(cols) > 1:
            petals = cols[1:]
        elif "colours" in spec.defaults_used:
            petals = [_named("rose"), _named("golden yellow"), _named("light purple")]
        else:
            petals = [contrast_colour(ground), np.asarray(modify_colour(ground, "dark"), np.float32)]
        centre_c = _named("golden yellow") if _lum(petals[0]) < 0.8 else _named("orange")
        leaf_c = _named("leaf green")
        c = PERIODS_M["floral"] * spec.scale
        u, v = self._plane(points, spec.orientation)
        row = np.floor(v / c).astype(np.int64)
        off = (row & 1) * 0.5
        col = np.floor(u / c - off).astype(np.int64)
        r1 = noise.cell_random(col, row, 1)
        r2 = noise.cell_random(col, row, 2)
        r3 = noise.cell_random(col, row, 3)
        r4 = noise.cell_random(col, row, 4)
        cu = (col + off + 0.5 + 0.16 * (r1 - 0.5)) * c
        cv = (row + 0.5 + 0.16 * (r2 - 0.5)) * c
        du, dv = u - cu, v - cv
        rad = np.hypot(du, dv)
        ang = np.arctan2(dv, du) + r3 * 2 * np.pi
        R = c * (0.22 + 0.08 * r4) * float(np.clip(spec.line_weight, 0.6, 1.4))
        n_pet = np.where(r4 > 0.5, 5, 6)
        petal_r = R * (0.45 + 0.55 * np.abs(np.cos(0.5 * n_pet * ang)))
        flower = _smooth_edge(rad - petal_r, pixel_m)
        centre = _smooth_edge(rad - 0.22 * R, pixel_m)
        # Two leaves: ellipses pointing away from the flower at a random angle.
        leaf = np.zeros(len(u), np.float32)
        for k, a0 in enumerate((0.0, 2.4)):
            a = r1 * 2 * np.pi + a0
            lx = du * np.cos(a) + dv * np.sin(a) - 1.25 * R
            ly = -du * np.sin(a) + dv * np.cos(a)
            e = np.hypot(lx / (0.55 * R), ly / (0.22 * R)) - 1.0
            leaf = np.maximum(leaf, _smooth_edge(e * 0.22 * R, pixel_m))
        pid = np.floor(r2 * len(petals)).astype(np.int64) % len(petals)
        petal = np.stack(petals)[pid]
        out = ground * (1 - leaf)[:, None] + leaf_c * leaf[:, None]
        out = out * (1 - flower)[:, None] + petal * flower[:, None]
        return out * (1 - centre)[:, None] + centre_c * centre[:, None]

    def _pattern_camouflage(self, points, spec, noise, rng, pixel_m):
        cols = self._palette(spec) + self._accents(spec)
        if len(cols) < 3:
            base = cols[0]
            extra = [np.asarray(modify_colour(base, "dark"), np.float32),
                     np.asarray(modify_colour(base, "light"), np.float32), (0.35 * base).astype(np.float32)]
            cols = cols + extra[: 4 - len(cols)]
        cell = PERIODS_M["camouflage"] * spec.scale
        out = np.broadcast_to(cols[0], (len(points), 3)).astype(np.float32)
        edge = 0.06 + pixel_m / cell
        fields = ValueNoise(rng, channels=3).fractal(points, cell, 3, rng, pixel_m)
        for k, c in enumerate(cols[1:4]):
            w = np.clip((fields[:, k] - (0.15 + 0.1 * k)) / edge + 0.5, 0.0, 1.0)[:, None]
            out = out * (1 - w) + c * w
        return out

    def _pattern_leopard(self, points, spec, noise, rng, pixel_m):
        cols = self._palette(spec) + self._accents(spec)
        ground = cols[0]
        inner = cols[1] if len(cols) > 2 else np.asarray(modify_colour(ground, "dark"), np.float32) * 0.9
        ring_c = cols[-1] if len(cols) > 1 else _named("black")
        c = PERIODS_M["leopard"] * spec.scale
        u, v = self._plane(points, spec.orientation)
        fields = ValueNoise(rng, channels=3).fractal(points, 0.6 * c, 2, rng, pixel_m)
        warp, warp2, broken = fields[:, 0], fields[:, 1], fields[:, 2]
        uu, vv = u + 0.12 * c * warp, v + 0.12 * c * warp2
        fu, fv = uu / c, vv / c
        iu, iv = np.floor(fu).astype(np.int64), np.floor(fv).astype(np.int64)
        # Worley distance to jittered feature points (one per cell, jitter in [0.15, 0.85]).  Only
        # distances under 0.65 cells matter (the largest rosette is 0.37 cells), so the 2 x 2 cells
        # towards the nearest cell corner suffice: any other feature is at least 0.65 cells away.
        su = np.where(fu - iu < 0.5, -1, 1)
        sv = np.where(fv - iv < 0.5, -1, 1)
        d1 = np.full(len(u), np.inf, np.float32)
        best_i, best_j = iu, iv
        for di in (0, 1):
            for dj in (0, 1):
                ci, cj = iu + di * su, iv + dj * sv
                fx = ci + 0.15 + 0.7 * noise.cell_random(ci, cj, 5)
                fy = cj + 0.15 + 0.7 * noise.cell_random(ci, cj, 6)
                d = (np.hypot(fu - fx, fv - fy) * c).astype(np.float32)
                closer = d < d1
                d1 = np.where(closer, d, d1)
                best_i, best_j = np.where(closer, ci, best_i), np.where(closer, cj, best_j)
        cid_r = noise.cell_random(best_i, best_j, 7)
        size = (0.75 + 0.5 * cid_r) * float(np.clip(spec.line_weight, 0.6, 1.5))
        r_in, r_out = 0.17 * c * size, 0.29 * c * size
        ring = np.minimum(_smooth_edge(r_in - d1, pixel_m), _smooth_edge(d1 - r_out, pixel_m))
        ring = ring * np.clip((broken + 0.55) * 3.0, 0.0, 1.0)
        solid_spot = (cid_r < 0.3).astype(np.float32) * _smooth_edge(d1 - 0.18 * c * size, pixel_m)
        centre = _smooth_edge(d1 - r_in, pixel_m) * (cid_r >= 0.3)
        out = ground * (1 - centre)[:, None] + inner * centre[:, None]
        dark = np.maximum(ring, solid_spot)[:, None]
        return out * (1 - dark) + ring_c * dark

    def _pattern_denim(self, points, spec, noise, rng, pixel_m):
        cols = self._palette(spec) + self._accents(spec)
        warp = cols[0]
        weft = np.array([0.86, 0.86, 0.84], np.float32)
        period = PERIODS_M["denim"] * spec.scale
        orientation = spec.orientation or "diagonal"
        t = self._stripe_coord(points, orientation) / period
        up = interval_coverage(t, 0.0, 0.72, pixel_m / period).astype(np.float32)[:, None]  # 3/1 twill
        out = warp * up + (0.55 * warp + 0.45 * weft) * (1 - up)
        # Worn look: vertical slub streaks and large soft fading.
        streak = noise.fractal(points, 0.01, 2, rng, pixel_m, stretch=(0.25, 6.0, 1.0))[:, 0]
        fade = noise.fractal(points, 0.25, 2, rng, pixel_m)[:, 0]
        light = np.clip(0.10 * streak + 0.12 * fade, -0.2, 0.3)[:, None]
        return np.clip(out + light * (weft - out), 0.0, 1.0)

    def _pattern_knit(self, points, spec, noise, rng, pixel_m):
        cols = self._palette(spec) + self._accents(spec)
        w = PERIODS_M["knit"] * spec.scale
        h = 0.8 * w
        u, v = self._plane(points, None)
        if spec.orientation == "horizontal":
            u, v = v, u
        a = u / w - np.floor(u / w)
        b = v / h
        chevron = 0.5 + 0.5 * np.cos(2 * np.pi * (np.abs(a - 0.5) * 1.2 + b))   # V-shaped stitches
        groove = 1.0 - 0.5 * np.exp(-((a - 0.5) / 0.08) ** 2)                # between stitch columns
        amp = float(np.clip(1.0 - (pixel_m / h - 0.35) / 0.6, 0.0, 1.0))
        shade = 1.0 + amp * (0.18 * (chevron - 0.5) - 0.12 * (1 - groove))
        if len(cols) > 1:   # colour-work: horizontal bands of each colour, 8 rows high
            band = (np.floor(v / (8 * h)).astype(np.int64)) % len(cols)
            base = np.stack(cols)[band]
        else:
            base = np.broadcast_to(cols[0], (len(u), 3))
        return base * shade[:, None].astype(np.float32)

    # -- shading (optional) ---------------------------------------------------------------------------
    def _shade(self, albedo, depth, mask, normals, spec, pixel_m):
        H, W = depth.shape
        if normals is not None:
            n = normals[mask].astype(np.float32)
            n[:, 2] = np.abs(n[:, 2])
        else:
            z = depth * (self.depth_range_m / max(pixel_m, 1e-6))   # depth in pixel units
            gy, gx = np.gradient(z)
            n = np.stack([-gx[mask], gy[mask], np.ones(int(mask.sum()), np.float32)], axis=1)
        n = n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-6)
        light = np.array([-0.35, 0.5, 0.8], np.float32)
        light /= np.linalg.norm(light)
        half = light + np.array([0, 0, 1], np.float32)
        half /= np.linalg.norm(half)
        mat = MATERIALS[spec.material]
        diffuse = np.clip(n @ light, 0.0, 1.0)
        spec_term = mat.sheen * np.clip(n @ half, 0.0, 1.0) ** mat.shininess
        occlusion = 0.85 + 0.15 * depth[mask]
        out = albedo * ((0.3 + 0.7 * diffuse) * occlusion)[:, None] + 0.8 * spec_term[:, None]
        return np.clip(out, 0.0, 1.0)
