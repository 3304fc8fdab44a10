"""The view composite: front and back orthographic views of a garment side by side in ONE image.

WordRobe (Srivastava et al., ECCV 2024, §3.3) renders the garment's front and back depth maps next to each
other and asks a depth-conditioned generator for a single image of both: since both views are one sample of
the image model, colours, pattern scale and lighting agree between them, and one pass textures almost the
whole garment.  Notebook 04 walks through it.

Conventions here:

* the back view is mirrored so the garment's left (+X) stays on the image right in BOTH halves; a point
  ``(x, y, z)`` of the garment lands in the same column offset in the front and in the back half;
* both halves share one orthographic framing (same pixel size, same x/y window);
* ``depth`` follows the ControlNet depth convention: 1 = nearest, smaller = farther, 0 outside the mask;
* positions/normals are exact: they come from a barycentric rasteriser (`raster.rasterize`), not from colour
  read-back.

A composite is a list of *tiles* (one orthographic view each), so the same code builds the 2x2 four-view
variant (`make_composite4`) and the single views of the multiview baseline (`make_view`).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .raster import rasterize

VIEW_IDS = {"front": 0, "back": 1, "left": 2, "right": 3}
DEPTH_FLOOR = 0.15  # depth value of the farthest garment point (0 is reserved for background)


@dataclass(frozen=True)
class Tile:
    """One orthographic view placed in the composite image.

    ``right``, ``up``: world unit vectors of the tile's image axes (already mirrored where the tile is),
    ``toward``: unit vector from the garment towards the camera.  ``extent = (umin, umax, vmin, vmax)`` in
    metres along ``right``/``up``; ``origin = (row0, col0)`` and ``shape = (h, w)`` place it in the image.
    """

    name: str
    right: tuple
    up: tuple
    toward: tuple
    extent: tuple
    origin: tuple
    shape: tuple
    mirrored: bool = False

    @property
    def pixel_size(self) -> float:
        """Metres per pixel (the same along both axes)."""
        return (self.extent[1] - self.extent[0]) / self.shape[1]

    def world_to_pixel(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(row, col, t) of world points: continuous image coordinates (pixel centres at integers) and the
        height ``t = p . toward`` (larger = nearer the camera)."""
        p = np.asarray(points, dtype=np.float64)
        s = self.pixel_size
        u, v, t = p @ np.array(self.right), p @ np.array(self.up), p @ np.array(self.toward)
        col = (u - self.extent[0]) / s - 0.5 + self.origin[1]
        row = (self.extent[3] - v) / s - 0.5 + self.origin[0]
        return row, col, t

    def pixel_to_world(self, row, col, t) -> np.ndarray:
        """Inverse of `world_to_pixel`."""
        s = self.pixel_size
        u = self.extent[0] + (np.asarray(col, dtype=np.float64) - self.origin[1] + 0.5) * s
        v = self.extent[3] - (np.asarray(row, dtype=np.float64) - self.origin[0] + 0.5) * s
        return (u[..., None] * np.array(self.right) + v[..., None] * np.array(self.up)
                + np.asarray(t, dtype=np.float64)[..., None] * np.array(self.toward))


@dataclass
class Composite:
    """Maps of a composite image (H, W): what a depth-conditioned generator sees and what projection needs.

    ``depth`` float32 (1 near .. DEPTH_FLOOR far, 0 outside ``mask``), ``mask`` bool, ``normals`` float32
    unit face normals turned towards the tile's camera, ``positions`` float32 world point per pixel (0 outside),
    ``view`` int8 tile index per pixel (0 front, 1 back, [2 left, 3 right], -1 none), ``face`` int32 face id
    (-1 none), ``tiles`` the framing (pixel <-> world mapping of each view).
    """

    depth: np.ndarray
    mask: np.ndarray
    normals: np.ndarray
    positions: np.ndarray
    view: np.ndarray
    face: np.ndarray
    tiles: list = field(default_factory=list)

    @property
    def size(self) -> tuple[int, int]:
        """(H, W) of the composite image."""
        return tuple(self.depth.shape)

    @property
    def extent(self) -> tuple:
        """(umin, umax, vmin, vmax) metres of the first view; front and back share it exactly."""
        return self.tiles[0].extent

    @property
    def pixel_size(self) -> float:
        """Metres per pixel, common to all views of the composite."""
        return self.tiles[0].pixel_size

    def camera_normals(self) -> np.ndarray:
        """Normals in each pixel's camera frame (x = tile right, y = up, z towards the viewer), 0 outside."""
        out = np.zeros_like(self.normals)
        for k, tile in enumerate(self.tiles):
            (r0, c0), (th, tw) = tile.origin, tile.shape
            sl = (slice(r0, r0 + th), slice(c0, c0 + tw))
            basis = np.stack([tile.right, tile.up, tile.toward], axis=1).astype(np.float32)
            out[sl] = (self.normals[sl].reshape(-1, 3) @ basis).reshape(th, tw, 3)
        return out

    def depth_image(self) -> np.ndarray:
        """The depth map as an (H, W, 3) uint8 image (white near, black background)."""
        d = np.clip(self.depth * 255.0 + 0.5, 0, 255).astype(np.uint8)
        return np.repeat(d[..., None], 3, axis=2)


def _check(mesh):
    if mesh is None or len(getattr(mesh, "faces", ())) == 0:
        raise ValueError("the mesh has no faces; texturing needs a triangle mesh")
    v = np.asarray(mesh.vertices, dtype=np.float64)
    if not np.isfinite(v).all():
        raise ValueError("the mesh has non-finite vertex coordinates (NaN/inf); repair or re-export it")
    if float(mesh.area) <= 1e-12:
        raise ValueError("the mesh has zero surface area (all faces degenerate); nothing to texture")


def _basis(name: str):
    """(right, up, toward) of the named view, with the mirroring of the composite applied."""
    x, y, z = np.eye(3)
    if name == "front":
        return x, y, z, False
    if name == "back":   # seen from behind the natural right is -X; mirrored so +X stays right
        return x, y, -z, True
    if name == "left":   # from +X; natural right is -Z (front on the image left)
        return -z, y, x, False
    if name == "right":  # from -X; natural right is +Z, mirrored so the front stays on the image left
        return -z, y, -x, True
    raise ValueError(f"unknown composite view {name!r}; use one of {', '.join(VIEW_IDS)}")


def _tiles(vertices, names, grid, size, margin=0.04):
    """Tiles of equal pixel size on a (rows, cols) grid of an image of `size`, sharing one framing."""
    h, w = size
    rows, cols = grid
    th, tw = h // rows, w // cols
    if th < 4 or tw < 4:
        raise ValueError(f"composite size {size} is too small for a {rows}x{cols} layout")
    bases = [_basis(n) for n in names]
    # one pixel size for every tile: the largest needed by any tile
    half_v = max(np.ptp(vertices @ b[1]) for b in bases) / 2
    half_u = max(np.ptp(vertices @ b[0]) for b in bases) / 2
    s = max(2 * half_u / tw, 2 * half_v / th, 1e-9) * (1 + margin)
    tiles = []
    for k, (name, (r, up, t, mir)) in enumerate(zip(names, bases)):
        u, v = vertices @ r, vertices @ up
        cu, cv = (u.min() + u.max()) / 2, (v.min() + v.max()) / 2
        extent = (cu - s * tw / 2, cu + s * tw / 2, cv - s * th / 2, cv + s * th / 2)
        origin = ((k // cols) * th, (k % cols) * tw)
        tiles.append(Tile(name, tuple(r), tuple(up), tuple(t), tuple(float(e) for e in extent), origin,
                          (th, tw), mir))
    if len(names) >= 2 and names[:2] == ["front", "back"]:
        # front and back share the exact same x/y window so a point has the same offset in both halves
        tiles[1] = Tile("back", tiles[1].right, tiles[1].up, tiles[1].toward, tiles[0].extent,
                        tiles[1].origin, tiles[1].shape, True)
    return tiles


def _render_tiles(mesh, tiles, size) -> Composite:
    h, w = size
    v = np.asarray(mesh.vertices, dtype=np.float64)
    f = np.asarray(mesh.faces, dtype=np.int64)
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    fn /= np.maximum(np.linalg.norm(fn, axis=1, keepdims=True), 1e-20)
    depth = np.zeros((h, w), np.float32)
    mask = np.zeros((h, w), bool)
    normals = np.zeros((h, w, 3), np.float32)
    positions = np.zeros((h, w, 3), np.float32)
    view = np.full((h, w), -1, np.int8)
    face = np.full((h, w), -1, np.int32)
    for k, tile in enumerate(tiles):
        row, col, t = tile.world_to_pixel(v)
        r0, c0 = tile.origin
        th, tw = tile.shape
        xy = np.stack([col - c0 + 0.5, row - r0 + 0.5], axis=1)[f]
        fid, bary = rasterize(xy, (th, tw), z=-t[f])
        m = fid >= 0
        fm, bm = fid[m], bary[m]
        pos = np.einsum("nk,nkc->nc", bm, v[f[fm]])
        tt = pos @ np.array(tile.toward)
        tmin, tmax = t.min(), t.max()
        n = fn[fm]
        n = n * np.where((n @ np.array(tile.toward)) < 0, -1.0, 1.0)[:, None]
        sl = (slice(r0, r0 + th), slice(c0, c0 + tw))
        depth[sl][m] = DEPTH_FLOOR + (1 - DEPTH_FLOOR) * (tt - tmin) / max(tmax - tmin, 1e-9)
        mask[sl] = m
        normals[sl][m] = n
        positions[sl][m] = pos
        view[sl][m] = k
        face[sl] = fid
    return Composite(depth, mask, normals, positions, view, face, tiles)


def make_composite(mesh, size=(512, 1024)) -> Composite:
    """Front | mirrored back composite of a mesh in one (H, W) image (notebook 04).

    Each half is an orthographic view (H, W/2); both share one framing.  See the module docstring.
    """
    _check(mesh)
    size = (int(size[0]), int(size[1]))
    tiles = _tiles(np.asarray(mesh.vertices, dtype=np.float64), ["front", "back"], (1, 2), size)
    return _render_tiles(mesh, tiles, size)


def make_composite4(mesh, size=(1024, 1024)) -> Composite:
    """2x2 composite: front | back (mirrored) on top, left | right (mirrored) below (notebook 04)."""
    _check(mesh)
    size = (int(size[0]), int(size[1]))
    tiles = _tiles(np.asarray(mesh.vertices, dtype=np.float64), ["front", "back", "left", "right"], (2, 2), size)
    return _render_tiles(mesh, tiles, size)


def make_view(mesh, azimuth_deg: float, elevation_deg: float = 0.0, size=(512, 512), scale_from=None) -> Composite:
    """A single orthographic view as a one-tile composite (the multiview baseline's views).

    The camera direction is ``(sin az cos el, sin el, cos az cos el)`` (azimuth 0 = front, 90 = left side).
    ``scale_from`` (a mesh's vertices) fixes the pixel size so all views share one scale.
    """
    _check(mesh)
    size = (int(size[0]), int(size[1]))
    v = np.asarray(mesh.vertices, dtype=np.float64)
    az, el = np.radians(azimuth_deg), np.radians(elevation_deg)
    t = np.array([np.sin(az) * np.cos(el), np.sin(el), np.cos(az) * np.cos(el)])
    up0 = np.array([0.0, 1.0, 0.0])
    r = np.cross(up0, t)
    r /= np.linalg.norm(r)
    up = np.cross(t, r)
    ref = v if scale_from is None else np.asarray(scale_from, dtype=np.float64)
    radius = np.linalg.norm(ref - ref.mean(axis=0), axis=1).max()
    h, w = size
    s = 2 * radius * 1.02 / min(h, w)
    u, vv = v @ r, v @ up
    cu, cv = (u.min() + u.max()) / 2, (vv.min() + vv.max()) / 2
    extent = (cu - s * w / 2, cu + s * w / 2, cv - s * h / 2, cv + s * h / 2)
    tile = Tile(f"az{azimuth_deg:g}_el{elevation_deg:g}", tuple(r), tuple(up), tuple(t),
                tuple(float(e) for e in extent), (0, 0), size)
    return _render_tiles(mesh, [tile], size)
