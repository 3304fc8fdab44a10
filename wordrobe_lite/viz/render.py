"""Headless rendering of garments: shaded previews, exact orthographic depth and labelled galleries.

Built on pyrender with the EGL platform (no display needed).  Introduced in notebook 00 (the garment gallery)
and used by every notebook that shows a garment.

Three things about pyrender 0.1.45 are handled here, once, when the backend is first needed:

* PyOpenGL picks its platform at import time, so ``PYOPENGL_PLATFORM`` is set to ``"egl"`` before pyrender
  is imported *if it is not already set* (set it yourself, e.g. to ``"osmesa"``, to override);
* pyrender still uses ``np.infty``, removed in numpy 2: it is aliased to ``np.inf`` when missing;
* pyrender converts the depth buffer with the *perspective* formula even for an orthographic camera.
  ``orthographic_depth`` undoes that conversion and applies the orthographic one (NDC depth is linear in
  eye depth), so the depth it returns is exact to float precision.

Views: garments face +Z with Y up (``wordrobe_lite.garments.frame``).  ``"front"`` looks along -Z at the
+Z face, ``"back"`` looks along +Z from behind, ``"side"``/``"left"`` look from +X (the garment's left),
``"right"`` from -X and ``"top"`` down along -Y.  A view can also be ``(azimuth_deg, elevation_deg)``: the
camera direction is ``(sin az cos el, sin el, cos az cos el)``, so azimuth 0 is the front, 90 the left side.
"""
from __future__ import annotations

import atexit
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh
from PIL import Image, ImageDraw

from ..fileio import write_png
from ..geometry.mesh import check_mesh

VIEW_ANGLES = {
    "front": (0.0, 0.0),
    "back": (180.0, 0.0),
    "side": (90.0, 0.0),
    "left": (90.0, 0.0),
    "right": (-90.0, 0.0),
    "top": (0.0, 89.999),
}

PLAIN_COLOR = (150, 150, 160)   # untextured meshes: light grey with a hint of blue
# three-point-style lighting in the camera frame (right, up, towards camera): (direction, intensity).
# An oblique key light from the upper left, a weaker fill from the lower right and a faint rim from behind;
# with the ambient term a textured surface facing the camera shows ~0.85 of its albedo, none more than ~1.1:
# textures stay faithful while folds and the garment's shape read.
LIGHTS = (((-0.60, 0.60, 0.53), 2.3), ((0.60, -0.20, 0.77), 0.9), ((0.0, 0.3, -1.0), 0.4))
AMBIENT = 0.25
_RENDERERS: dict = {}   # (width, height) -> pyrender.OffscreenRenderer, reused (creating one is slow)
_ATEXIT = False


def _pyrender():
    """Import pyrender headless (EGL) with the numpy-2 alias it needs; see the module docstring."""
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    if not hasattr(np, "infty"):
        np.infty = np.inf  # pyrender 0.1.45 uses the alias removed in numpy 2
    import pyrender

    return pyrender


def _renderer(width: int, height: int):
    """One shared OffscreenRenderer per image size; all are released at exit or by `close_renderers`."""
    global _ATEXIT
    key = (int(width), int(height))
    if key not in _RENDERERS:
        pyrender = _pyrender()
        _RENDERERS[key] = pyrender.OffscreenRenderer(viewport_width=key[0], viewport_height=key[1])
        if not _ATEXIT:
            atexit.register(close_renderers)
            _ATEXIT = True
    return _RENDERERS[key]


def close_renderers() -> None:
    """Release every cached offscreen renderer (and its GL context)."""
    while _RENDERERS:
        _, r = _RENDERERS.popitem()
        try:
            r.delete()
        except Exception:  # pragma: no cover - context already gone at interpreter exit
            pass


def image_size(size) -> tuple[int, int]:
    """``(height, width)`` of an image size given as one int (square) or a ``(height, width)`` pair."""
    if isinstance(size, (int, np.integer)):
        h = w = int(size)
    else:
        h, w = (int(s) for s in size)
    if h < 1 or w < 1:
        raise ValueError(f"image size must be positive, got {size!r}")
    return h, w


def view_direction(view) -> np.ndarray:
    """Unit vector from the garment towards the camera for a named view or (azimuth_deg, elevation_deg)."""
    if isinstance(view, str):
        if view not in VIEW_ANGLES:
            raise ValueError(f"unknown view {view!r}; use one of {', '.join(VIEW_ANGLES)} or (azimuth, elevation)")
        az, el = VIEW_ANGLES[view]
    else:
        az, el = (float(v) for v in view)
    az, el = np.radians(az), np.radians(el)
    return np.array([np.sin(az) * np.cos(el), np.sin(el), np.cos(az) * np.cos(el)])


def view_basis(view) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(right, up, towards_camera) unit vectors of the image plane of a view (right-handed, like OpenGL)."""
    d = view_direction(view)
    up0 = np.array([0.0, 1.0, 0.0]) if abs(d[1]) < 0.99 else np.array([0.0, 0.0, -1.0])
    right = np.cross(up0, d)
    right /= np.linalg.norm(right)
    up = np.cross(d, right)
    return right, up, d


@dataclass(frozen=True)
class ViewFrame:
    """Where an orthographic camera sits: image-plane extent (u: right, v: up, metres) and the camera plane.

    ``depth = camera_offset - dot(p, towards_camera)`` for a world point ``p``.
    """

    extent: tuple[float, float, float, float]  # umin, umax, vmin, vmax
    camera_offset: float
    znear: float
    zfar: float


def _half_height(vertices: np.ndarray, view, size_hw, margin: float = 0.05) -> float:
    """Half the image-plane height (metres) that frames the mesh tightly in a view."""
    right, up, _ = view_basis(view)
    u, v = vertices @ right, vertices @ up
    h, wpx = size_hw
    return max(max(np.ptp(u) / 2 / wpx * h, np.ptp(v) / 2) * (1 + margin), 1e-6)


def _frame_view(vertices: np.ndarray, view, size_hw, extent=None, margin: float = 0.05,
                half: float | None = None) -> ViewFrame:
    right, up, d = view_basis(view)
    u, v, w = vertices @ right, vertices @ up, vertices @ d
    if extent is None:
        h, wpx = size_hw
        cu, cv = (u.min() + u.max()) / 2, (v.min() + v.max()) / 2
        half = _half_height(vertices, view, size_hw, margin) if half is None else half
        extent = (cu - half * wpx / h, cu + half * wpx / h, cv - half, cv + half)
    extent = tuple(float(e) for e in extent)
    if not (extent[1] > extent[0] and extent[3] > extent[2]):
        raise ValueError(f"extent must be (umin, umax, vmin, vmax) with umax > umin and vmax > vmin, got {extent}")
    span = max(float(w.max() - w.min()), 1e-3)
    offset = float(w.max()) + span + 0.1
    return ViewFrame(extent, offset, znear=max(offset - float(w.max()) - 0.05, 1e-3),
                     zfar=offset - float(w.min()) + 0.05)


def _camera_pose(view, vf: ViewFrame) -> np.ndarray:
    right, up, d = view_basis(view)
    cu, cv = (vf.extent[0] + vf.extent[1]) / 2, (vf.extent[2] + vf.extent[3]) / 2
    pose = np.eye(4)
    pose[:3, 0], pose[:3, 1], pose[:3, 2] = right, up, d
    pose[:3, 3] = cu * right + cv * up + vf.camera_offset * d
    return pose


def _check_mesh(mesh) -> None:
    check_mesh(mesh, purpose="rendering")


def _scene_mesh(mesh, pyrender, toward=None):
    """pyrender mesh with a double-sided material (garments are open surfaces) keeping textures/colours.

    With ``toward`` (unit vector to the camera), faces whose normal points away from the camera are
    flipped (winding reversed): pyrender lights back faces as if unlit, so this makes the shading of an
    open garment, seen from inside or wound inwards, independent of the mesh's winding.
    """
    kind = getattr(mesh.visual, "kind", None)
    plain = kind in (None, "face") or (kind == "vertex" and not mesh.visual.defined)
    if plain or toward is not None:
        m = mesh.copy()
        if plain:
            m.visual = trimesh.visual.ColorVisuals(m, vertex_colors=np.tile(list(PLAIN_COLOR) + [255],
                                                                            (len(m.vertices), 1)))
        if toward is not None:
            f = np.asarray(m.faces)
            v = np.asarray(m.vertices, dtype=np.float64)
            n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
            away = n @ np.asarray(toward, dtype=np.float64) < 0
            if away.any():
                f = f.copy()
                f[away] = f[away][:, ::-1]
                visual = m.visual
                m = trimesh.Trimesh(v, f, visual=visual, process=False)
        mesh = m
    pm = pyrender.Mesh.from_trimesh(mesh, smooth=False)
    for prim in pm.primitives:
        prim.material.doubleSided = True
        if hasattr(prim.material, "alphaMode"):
            prim.material.alphaMode = "OPAQUE"
        if hasattr(prim.material, "metallicFactor"):   # matte cloth: no metallic sheen that over-brightens
            prim.material.metallicFactor = 0.0
            prim.material.roughnessFactor = 1.0
    return pm


def _light_pose(direction: np.ndarray) -> np.ndarray:
    """Pose of a directional light shining along ``-direction`` (pyrender lights shine along their -Z)."""
    z = direction / np.linalg.norm(direction)
    helper = np.array([0.0, 1.0, 0.0]) if abs(z[1]) < 0.95 else np.array([1.0, 0.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    pose = np.eye(4)
    pose[:3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
    return pose


def orthographic_depth(mesh, view="front", size=(256, 256), extent=None):
    """Exact orthographic depth of a mesh seen from a view (notebook 04).

    Returns ``(depth_m, mask)``: ``depth_m`` (H, W) float32 metres from the camera plane (``inf`` where the
    pixel sees nothing), ``mask`` (H, W) bool.  ``extent = (umin, umax, vmin, vmax)`` fixes the image plane
    window in metres (u right, v up in the view, see `view_basis`); by default the mesh is framed tightly.
    The camera plane is described by `view_frame` with the same arguments.
    """
    depth, mask, _ = _depth(mesh, view, size, extent)
    return depth, mask


def view_frame(mesh, view="front", size=(256, 256), extent=None) -> ViewFrame:
    """The `ViewFrame` that `orthographic_depth` uses for these arguments."""
    _check_mesh(mesh)
    return _frame_view(np.asarray(mesh.vertices, dtype=np.float64), view, image_size(size), extent)


def _depth(mesh, view, size, extent):
    _check_mesh(mesh)
    pyrender = _pyrender()
    h, w = image_size(size)
    vf = _frame_view(np.asarray(mesh.vertices, dtype=np.float64), view, (h, w), extent)
    scene = pyrender.Scene(bg_color=[0, 0, 0, 0])
    scene.add(_scene_mesh(mesh, pyrender))
    xmag, ymag = (vf.extent[1] - vf.extent[0]) / 2, (vf.extent[3] - vf.extent[2]) / 2
    cam = pyrender.OrthographicCamera(xmag=xmag, ymag=ymag, znear=vf.znear, zfar=vf.zfar)
    scene.add(cam, pose=_camera_pose(view, vf))
    r = _renderer(w, h)
    dp = r.render(scene, flags=pyrender.RenderFlags.DEPTH_ONLY | pyrender.RenderFlags.SKIP_CULL_FACES)
    dp = np.asarray(dp, dtype=np.float64)
    mask = dp > 0
    n, f = vf.znear, vf.zfar
    depth = np.full((h, w), np.inf, dtype=np.float32)
    # pyrender returned d_p = 2nf / (f + n - z (f - n)); the orthographic eye depth is (f + n + z (f - n)) / 2,
    # which simplifies to n + f - n f / d_p.
    depth[mask] = (n + f - n * f / dp[mask]).astype(np.float32)
    return depth, mask, vf


def render_views(mesh, views=("front", "side"), size=256, extent=None, bg=(255, 255, 255),
                 light_intensity: float = 1.0, same_scale: bool = True) -> list[np.ndarray]:
    """Shaded orthographic previews of a mesh, one (H, W, 3) uint8 image per view (notebook 04).

    Textured (trimesh ``TextureVisuals``) and vertex-coloured meshes keep their colours; plain meshes are
    light grey.  Lighting follows the camera (`LIGHTS`: key from the upper left, fill from the lower right,
    a faint rim, plus `AMBIENT`), flat-shaded per face so folds read on untextured garments, calibrated so
    a textured surface facing the camera shows about its own colour (``light_intensity`` scales the lights).
    Faces are turned towards each camera before shading, so the mesh's winding does not matter.  Each view
    is centred on the mesh; with ``same_scale`` all views share one pixel size (the one that fits the widest
    view), otherwise each is framed tightly.  ``extent`` fixes the window instead (see `orthographic_depth`).
    """
    _check_mesh(mesh)
    pyrender = _pyrender()
    h, w = image_size(size)
    verts = np.asarray(mesh.vertices, dtype=np.float64)
    half = max(_half_height(verts, vw, (h, w)) for vw in views) if same_scale and views else None
    out = []
    for view in views:
        vf = _frame_view(verts, view, (h, w), extent, half=half if same_scale else None)
        right, up, d = view_basis(view)
        scene = pyrender.Scene(bg_color=[c / 255 for c in bg] + [1.0], ambient_light=[AMBIENT] * 3)
        scene.add(_scene_mesh(mesh, pyrender, toward=d))
        xmag, ymag = (vf.extent[1] - vf.extent[0]) / 2, (vf.extent[3] - vf.extent[2]) / 2
        pose = _camera_pose(view, vf)
        scene.add(pyrender.OrthographicCamera(xmag=xmag, ymag=ymag, znear=vf.znear, zfar=vf.zfar), pose=pose)
        for (a, b, c), intensity in LIGHTS:
            ld = a * right + b * up + c * d
            scene.add(pyrender.DirectionalLight(color=np.ones(3), intensity=intensity * light_intensity),
                      pose=_light_pose(ld))
        color, _ = _renderer(w, h).render(scene, flags=pyrender.RenderFlags.SKIP_CULL_FACES)
        out.append(np.array(color[..., :3], dtype=np.uint8))
    return out


def gallery(items, out_path, views=("front", "side"), size=192, ncols=None) -> Path:
    """Save a labelled PNG grid: one cell per ``(label, mesh)`` with its views side by side (notebook 04).

    ``ncols`` cells per row (default: up to 4).  The file is written atomically; returns its path.
    """
    items = list(items)
    if not items:
        raise ValueError("gallery needs at least one (label, mesh) item")
    h, w = image_size(size)
    ncols = int(ncols or min(4, len(items)))
    if ncols < 1:
        raise ValueError(f"ncols must be >= 1, got {ncols}")
    nrows = (len(items) + ncols - 1) // ncols
    label_h = 18
    cell_w, cell_h = w * len(views), h + label_h
    canvas = Image.new("RGB", (ncols * cell_w, nrows * cell_h), (255, 255, 255))
    draw = ImageDraw.Draw(canvas)
    for k, (label, mesh) in enumerate(items):
        r, c = divmod(k, ncols)
        x0, y0 = c * cell_w, r * cell_h
        for j, img in enumerate(render_views(mesh, views=views, size=(h, w))):
            canvas.paste(Image.fromarray(img), (x0 + j * w, y0 + label_h))
        draw.text((x0 + 4, y0 + 3), str(label), fill=(0, 0, 0))
    return write_png(out_path, canvas)
