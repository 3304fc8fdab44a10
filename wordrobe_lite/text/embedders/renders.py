"""Training images for the embedded embedder: textured "photos" and line "sketches" of garments, with captions
(notebook 03).

* `render_maps`: an exact orthographic view of a mesh from any direction (azimuth, elevation, roll; the camera
  convention of `wordrobe_lite.viz.render.view_basis`), rasterised with the texturing pipeline's numpy rasteriser
  (`wordrobe_lite.texture.raster.rasterize`): mask, face ids, canonical surface positions and camera-frame normals
  per pixel.  Two framings: ``"body"`` (a fixed 1.9 m window around the body, so where a hem sits on the body is
  visible) and ``"tight"`` (the garment fills the frame, as in most user pictures and sketches).
* `photo`: the view textured by the procedural texture generator of notebook 04 (`ProceduralGenerator`, solid
  textures evaluated on the canonical surface positions, shaded with the camera-frame normals), on white.
* `sketch`: black lines on white: the silhouette, occlusion contours (depth jumps), creases (normal jumps) and the
  garment's visible openings (its boundary loops: hems, neckline, cuffs), drawn at twice the size with a random line
  width, warped by a smooth random displacement (a hand's jitter) and downsampled.
* `sample_texture_prompt` draws a texture prompt from the procedural generator's vocabulary (colour names, patterns,
  materials) and `photo_caption` joins it with a garment's geometry-only caption
  (`wordrobe_lite.garments.captions`), e.g. "a loose tee with a v-neck in red and white gingham cotton".
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from PIL import Image, ImageDraw
from scipy import ndimage

from ...geometry.topology import boundary_loops
from ...texture.generators.procedural import ProceduralGenerator
from ...texture.raster import rasterize
from ...viz.render import view_basis

#: The body window of the "body" framing: centre (canonical metres) and half side.
BODY_CENTRE = np.array([0.0, 0.93, 0.0])
BODY_HALF = 0.95

#: Colour names of the texture prompts (all in matplotlib's XKCD/CSS4 tables, see `texture.generators.prompt`).
COLOURS = ("red", "navy blue", "black", "white", "grey", "beige", "pink", "olive green", "sky blue", "yellow",
           "orange", "purple", "brown", "burgundy", "teal", "khaki", "cream", "dark green", "light blue", "lavender",
           "mustard", "maroon", "turquoise", "charcoal")
#: Materials of the texture prompts (denim is a pattern and a material at once).
MATERIALS = ("silk", "cotton", "wool", "leather", "linen")
#: Pattern -> the words used for it in prompts (each recognised by `texture.generators.prompt.parse_prompt`).
PATTERNS = {"solid": "", "stripes": "striped", "pinstripe": "pinstriped", "plaid": "plaid", "checkered": "checkered",
            "gingham": "gingham", "dots": "polka dot", "floral": "floral", "camouflage": "camouflage",
            "leopard": "leopard print", "denim": "denim", "knit": "knitted", "houndstooth": "houndstooth"}
_TWO_COLOUR = ("stripes", "pinstripe", "checkered", "gingham", "houndstooth", "plaid")


@dataclass
class ViewMaps:
    """Per-pixel maps of one orthographic view (S, S): ``mask``, ``face`` (-1 outside), canonical ``positions``
    (metres), ``normals`` (camera frame: x right, y up, z towards the viewer), ``height`` (metres towards the camera,
    larger = nearer) and the pixel size ``pixel_m``."""

    mask: np.ndarray
    face: np.ndarray
    positions: np.ndarray
    normals: np.ndarray
    height: np.ndarray
    pixel_m: float
    project: object          # (V, 3) canonical points -> (col, row, height) arrays

    def depth01(self) -> np.ndarray:
        """ControlNet-style depth: 1 nearest .. 0.15 farthest garment point, 0 outside the mask."""
        d = np.zeros(self.mask.shape, np.float32)
        if self.mask.any():
            h = self.height[self.mask]
            d[self.mask] = 0.15 + 0.85 * (h - h.min()) / max(float(np.ptp(h)), 1e-9)
        return d


def camera_basis(azimuth: float, elevation: float = 0.0, roll: float = 0.0):
    """(right, up, toward) of a camera at (azimuth, elevation) degrees (`viz.render.view_basis`), turned by ``roll``
    degrees about the viewing direction."""
    right, up, toward = view_basis((float(azimuth), float(elevation)))
    a = np.radians(roll)
    return np.cos(a) * right + np.sin(a) * up, -np.sin(a) * right + np.cos(a) * up, toward


def render_maps(mesh, azimuth: float = 0.0, elevation: float = 0.0, roll: float = 0.0, size: int = 96,
                framing: str = "body", margin: float = 0.08, shift=(0.0, 0.0)) -> ViewMaps:
    """An exact orthographic view of ``mesh`` (canonical frame) as `ViewMaps` (see the module docstring).

    ``framing`` "body" or "tight" (``margin``: share of the garment's extent added around it); ``shift`` moves the
    window by that share of its half side (augmentation).
    """
    if framing not in ("body", "tight"):
        raise ValueError(f"framing must be 'body' or 'tight', got {framing!r}")
    v = np.asarray(mesh.vertices, dtype=np.float64)
    f = np.asarray(mesh.faces, dtype=np.int64)
    right, up, toward = camera_basis(azimuth, elevation, roll)
    u, w, t = v @ right, v @ up, v @ toward
    if framing == "body":
        cu, cv, half = float(BODY_CENTRE @ right), float(BODY_CENTRE @ up), BODY_HALF
    else:
        cu, cv = (u.min() + u.max()) / 2, (w.min() + w.max()) / 2
        half = max(float(np.ptp(u)), float(np.ptp(w)), 1e-3) / 2 * (1 + margin)
    cu, cv = cu + shift[0] * half, cv + shift[1] * half
    scale = size / (2 * half)

    def project(p):
        p = np.asarray(p, dtype=np.float64)
        return (p @ right - (cu - half)) * scale, ((cv + half) - p @ up) * scale, p @ toward

    col, row, _ = project(v)
    fid, bary = rasterize(np.stack([col, row], axis=1)[f], (size, size), z=-t[f])
    mask = fid >= 0
    positions = np.zeros((size, size, 3), np.float32)
    normals = np.zeros((size, size, 3), np.float32)
    height = np.zeros((size, size), np.float32)
    if mask.any():
        fm = fid[mask]
        pos = np.einsum("nk,nkc->nc", bary[mask], v[f[fm]])
        fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
        fn /= np.maximum(np.linalg.norm(fn, axis=1, keepdims=True), 1e-20)
        n = fn[fm]
        n = n * np.where(n @ toward < 0, -1.0, 1.0)[:, None]
        positions[mask] = pos
        normals[mask] = np.stack([n @ right, n @ up, n @ toward], axis=1)
        height[mask] = pos @ toward
    return ViewMaps(mask, fid, positions, normals, height, 1.0 / scale, project)


def random_view(rng: np.random.Generator, kind: str = "photo", tight_share: float = 0.5) -> dict:
    """Random camera and framing of a training view: photos from all around (mostly front and back), sketches
    mostly from the front."""
    if kind == "photo":
        r = rng.random()
        az = rng.normal(0, 30) if r < 0.45 else rng.normal(180, 30) if r < 0.8 else rng.uniform(-180, 180)
        el, roll = float(np.clip(rng.normal(5, 10), -20, 30)), rng.normal(0, 5)
    else:
        r = rng.random()
        az = rng.normal(0, 12) if r < 0.65 else rng.normal(180, 12) if r < 0.9 else rng.uniform(-60, 60)
        el, roll = float(np.clip(rng.normal(3, 5), -10, 15)), rng.normal(0, 3)
    tight = bool(rng.random() < tight_share)
    return {"azimuth": float(az), "elevation": float(el), "roll": float(roll),
            "framing": "tight" if tight else "body", "margin": float(rng.uniform(0.04, 0.2)),
            "shift": (float(rng.normal(0, 0.03)), float(rng.normal(0, 0.03)))}


def sample_texture_prompt(rng: np.random.Generator) -> str:
    """A random texture prompt from the procedural generator's vocabulary, e.g. "navy blue and white striped
    cotton", "burgundy silk", "black leather", "teal denim", "cream cotton with red polka dots"."""
    pattern = "solid" if rng.random() < 0.35 else str(rng.choice([p for p in PATTERNS if p != "solid"]))
    c1, c2 = (str(c) for c in rng.choice(COLOURS, size=2, replace=False))
    mat = str(rng.choice(MATERIALS))
    word = PATTERNS[pattern]
    if pattern == "solid":
        return f"{c1} {mat}"
    if pattern == "denim":
        return f"{c1} denim"
    if pattern == "knit":
        return f"{c1} knitted wool"
    if pattern == "dots":
        return f"{c1} {mat} with {c2} polka dots"
    if pattern in _TWO_COLOUR:
        return f"{c1} and {c2} {word} {mat}" if rng.random() < 0.7 else f"{c1} {word} {mat}"
    return f"{c1} {word} {mat}" if rng.random() < 0.6 else f"{word} {mat}"


def _drop_article(caption: str) -> str:
    for a in ("a pair of ", "an ", "a "):
        if caption.startswith(a):
            return caption[len(a):]
    return caption


def photo_caption(caption: str, texture: str, rng: np.random.Generator) -> str:
    """A garment's geometry caption joined with a texture prompt (one of three templates)."""
    k = int(rng.integers(3))
    if k == 0:
        return f"{caption} in {texture}"
    if k == 1:
        return f"{caption}, made of {texture}"
    return f"{texture} {_drop_article(caption)}"


def photo(mesh, prompt: str, view: dict, size: int = 96, seed: int = 0) -> np.ndarray:
    """A textured, shaded render (size, size, 3) uint8 of ``mesh`` on white: the procedural texture of ``prompt``
    (`wordrobe_lite.texture.generators.procedural`) evaluated on the surface points the view sees."""
    maps = render_maps(mesh, size=size, **view)
    gen = ProceduralGenerator(shaded=True, background=(255, 255, 255))
    res = gen.generate(maps.depth01(), maps.mask, prompt, seed, surface=maps.positions, normals=maps.normals)
    return res.image


def _edges(maps: ViewMaps, jump_m: float, crease_deg: float) -> np.ndarray:
    """Silhouette, depth-jump and crease pixels of a view (bool (S, S))."""
    m, h, n, face = maps.mask, maps.height, maps.normals, maps.face
    out = np.zeros_like(m)
    cos = np.cos(np.radians(crease_deg))
    for axis in (0, 1):
        a = [slice(None)] * 2
        b = [slice(None)] * 2
        a[axis], b[axis] = slice(1, None), slice(None, -1)
        a, b = tuple(a), tuple(b)
        sil = m[a] != m[b]
        both = m[a] & m[b]
        jump = both & (np.abs(h[a] - h[b]) > jump_m)
        crease = both & (face[a] != face[b]) & (np.einsum("ijk,ijk->ij", n[a], n[b]) < cos)
        hit = sil | jump | crease
        # mark the nearer pixel of a jump (the occluding side), both pixels otherwise
        near_a = np.where(jump, h[a] >= h[b], True) & (m[a] | ~m[b])
        near_b = np.where(jump, h[b] > h[a], True) & (m[b] | ~m[a])
        out[a] |= hit & near_a
        out[b] |= hit & near_b
    return out


def sketch(mesh, view: dict, rng: np.random.Generator, size: int = 96, supersample: int = 2,
           loops=None) -> np.ndarray:
    """A line drawing (size, size, 3) uint8 of ``mesh``: black strokes on white (see the module docstring).

    ``rng`` draws the line width, the jitter and the ink; ``loops`` (boundary loops of the mesh, as from
    `wordrobe_lite.geometry.topology.boundary_loops`) saves recomputing them for several views.
    """
    big = size * supersample
    maps = render_maps(mesh, size=big, **view)
    lines = _edges(maps, jump_m=max(0.03, 3 * maps.pixel_m), crease_deg=float(rng.uniform(35, 55)))
    radius = int(rng.integers(0, supersample + 1))                      # 0 .. supersample px
    if radius:
        lines = ndimage.binary_dilation(lines, iterations=radius)
    canvas = Image.fromarray((lines * 255).astype(np.uint8))
    draw = ImageDraw.Draw(canvas)
    width = 1 + 2 * radius
    v = np.asarray(mesh.vertices, dtype=np.float64)
    for loop in (boundary_loops(mesh) if loops is None else loops):
        col, row, t = maps.project(v[loop])
        ic = np.clip(col.astype(int), 0, big - 1)
        ir = np.clip(row.astype(int), 0, big - 1)
        vis = maps.mask[ir, ic] & (t >= maps.height[ir, ic] - max(0.02, 2 * maps.pixel_m))
        for k in range(len(loop)):
            j = (k + 1) % len(loop)
            if vis[k] and vis[j]:
                draw.line([(col[k], row[k]), (col[j], row[j])], fill=255, width=width)
    ink = np.asarray(canvas, dtype=np.float32) / 255.0
    amp = float(rng.uniform(0.0, 1.5 * supersample))                   # the hand's jitter, pixels at 2x
    if amp > 0:
        coarse = big // 12 + 2
        dx, dy = (ndimage.zoom(ndimage.gaussian_filter(rng.normal(size=(coarse, coarse)), 1.0), big / coarse, order=1)
                  for _ in range(2))
        dx, dy = (d[:big, :big] * amp / max(float(np.abs(d).max()), 1e-6) for d in (dx, dy))
        rr, cc = np.mgrid[0:big, 0:big].astype(np.float32)
        ink = ndimage.map_coordinates(ink, [rr + dy, cc + dx], order=1, mode="constant", cval=0.0)
    small = np.asarray(Image.fromarray(np.clip(ink * 255, 0, 255).astype(np.uint8)).resize((size, size), Image.BOX),
                       dtype=np.float32) / 255.0
    darkness = float(rng.uniform(0.8, 1.0))
    grey = np.clip(255.0 * (1.0 - darkness * np.clip(small * 1.5, 0, 1)), 0, 255).astype(np.uint8)
    return np.repeat(grey[..., None], 3, axis=2)
