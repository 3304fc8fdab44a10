"""Renderer: exact orthographic depth, view orientation, shaded/textured previews, galleries."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh
from PIL import Image

from wordrobe_lite.viz import render


def _quad(z, x0=-0.2, x1=0.2, y0=0.8, y1=1.2):
    v = np.array([[x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z]], float)
    return trimesh.Trimesh(v, [[0, 1, 2], [0, 2, 3]], process=False)


def test_orthographic_depth_of_planes_at_known_distances():
    # two parallel planes 0.3 m apart, side by side: orthographic depth is linear, so the difference is exact
    near = _quad(0.3, x0=-0.4, x1=-0.05)
    far = _quad(0.0, x0=0.05, x1=0.4)
    mesh = trimesh.util.concatenate([near, far])
    depth, mask = render.orthographic_depth(mesh, "front", size=(64, 96))
    vf = render.view_frame(mesh, "front", size=(64, 96))
    assert depth.dtype == np.float32 and depth.shape == (64, 96) and mask.shape == (64, 96)
    assert np.isinf(depth[~mask]).all()
    left, right = depth[20:44, 10:30], depth[20:44, 66:86]
    assert np.allclose(left, vf.camera_offset - 0.3, atol=1e-4)
    assert np.allclose(right, vf.camera_offset - 0.0, atol=1e-4)
    assert abs(np.median(right) - np.median(left) - 0.3) < 1e-4


def test_orthographic_depth_of_a_box_from_three_sides():
    box = trimesh.creation.box(extents=(0.4, 0.6, 0.3))
    box.apply_translation((0.1, 1.0, 0.05))
    for view, face in (("front", 0.05 + 0.15), ("side", 0.1 + 0.2), ("back", -(0.05 - 0.15))):
        depth, mask = render.orthographic_depth(box, view, size=64)
        vf = render.view_frame(box, view, size=64)
        assert mask[32, 32]
        assert abs(depth[32, 32] - (vf.camera_offset - face)) < 1e-4, view
    # the box fills the tight frame: mask area matches the projected extent ratio
    depth, mask = render.orthographic_depth(box, "front", size=(120, 80))
    assert 0.8 < mask.mean() < 1.0


def test_explicit_extent_and_pixel_footprint():
    quad = _quad(0.0, -0.25, 0.25, 0.75, 1.25)
    depth, mask = render.orthographic_depth(quad, "front", size=(100, 100), extent=(-0.5, 0.5, 0.5, 1.5))
    # the quad covers half the window in each direction -> a quarter of the pixels
    assert abs(mask.mean() - 0.25) < 0.01
    rows, cols = np.nonzero(mask)
    assert (rows.min(), rows.max(), cols.min(), cols.max()) == (25, 74, 25, 74)
    with pytest.raises(ValueError, match="extent"):
        render.orthographic_depth(quad, "front", size=32, extent=(1, 0, 0, 1))


def test_views_look_at_the_right_side():
    # a body box with a marker sticking out on the garment's left (+X), low down
    body = trimesh.creation.box(extents=(0.4, 0.6, 0.2))
    marker = trimesh.creation.box(extents=(0.1, 0.1, 0.1))
    marker.apply_translation((0.25, -0.2, 0.0))
    mesh = trimesh.util.concatenate([body, marker])
    h = w = 64
    _, front = render.orthographic_depth(mesh, "front", size=(h, w))
    _, back = render.orthographic_depth(mesh, "back", size=(h, w))
    rows, cols = np.nonzero(front)
    assert (rows[cols == cols.max()] > h // 2).all(), "front view: +X (the garment's left) on the image right"
    assert not (rows[cols == cols.min()] > h * 0.75).all()
    rows, cols = np.nonzero(back)
    assert (rows[cols == cols.min()] > h // 2).all(), "back view: seen from behind, +X is on the image left"
    assert np.abs(back.sum(axis=1) - front.sum(axis=1)).max() <= 1  # same silhouette, mirrored
    left_depth, left_mask = render.orthographic_depth(mesh, "side", size=(h, w))
    right_depth, right_mask = render.orthographic_depth(mesh, "right", size=(h, w))
    vf_l = render.view_frame(mesh, "side", size=(h, w))
    vf_r = render.view_frame(mesh, "right", size=(h, w))
    # from +X the marker's face (x = 0.3) is the nearest surface; from -X the body's face (x = -0.2)
    assert abs(left_depth[left_mask].min() - (vf_l.camera_offset - 0.3)) < 1e-4
    assert abs(right_depth[right_mask].min() - (vf_r.camera_offset - 0.2)) < 1e-4


def test_render_views_shaded_and_textured():
    sphere = trimesh.creation.icosphere(subdivisions=2, radius=0.3)
    ims = render.render_views(sphere, views=("front", "side", (30.0, 20.0)), size=(48, 64))
    assert len(ims) == 3
    for im in ims:
        assert im.shape == (48, 64, 3) and im.dtype == np.uint8
        assert (im[24, 32] < 250).any()          # the garment is drawn (not background)
        assert (im[0, 0] == 255).all()           # white background
    # textured mesh: a pure red texture shows red
    uv = np.random.default_rng(0).uniform(0.2, 0.8, (len(sphere.vertices), 2))
    tex = np.zeros((8, 8, 3), np.uint8)
    tex[..., 0] = 255
    img = Image.fromarray(tex)
    mat = trimesh.visual.material.SimpleMaterial(image=img, diffuse=[255, 255, 255, 255])
    textured = trimesh.Trimesh(sphere.vertices, sphere.faces, process=False,
                               visual=trimesh.visual.TextureVisuals(uv=uv, image=img, material=mat))
    im = render.render_views(textured, views=("front",), size=48)[0]
    centre = im[20:28, 20:28].reshape(-1, 3).astype(int)
    assert (centre[:, 0] > 100).all() and (centre[:, 0] > 2 * centre[:, 1] + 20).all()


def test_gallery_writes_a_labelled_grid(tmp_path):
    items = [("sphere", trimesh.creation.icosphere(subdivisions=1)), ("box", trimesh.creation.box()),
             ("quad", _quad(0.0))]
    out = render.gallery(items, tmp_path / "sub" / "g.png", views=("front", "side"), size=40, ncols=2)
    im = np.asarray(Image.open(out))
    assert im.shape == (2 * (40 + 18), 2 * 2 * 40, 3)
    assert not any(p.name.startswith(".tmp") for p in out.parent.iterdir())
    with pytest.raises(ValueError):
        render.gallery([], tmp_path / "x.png")


def test_renderers_are_reused_and_released():
    box = trimesh.creation.box()
    render.render_views(box, views=("front",), size=(20, 30))
    n = len(render._RENDERERS)
    first = render._RENDERERS[(30, 20)]
    render.orthographic_depth(box, size=(20, 30))
    assert len(render._RENDERERS) == n and render._RENDERERS[(30, 20)] is first
    render.close_renderers()
    assert not render._RENDERERS
    assert render.render_views(box, views=("front",), size=(20, 30))[0].shape == (20, 30, 3)


def test_bad_inputs():
    empty = trimesh.Trimesh(np.zeros((3, 3)), np.zeros((0, 3), int), process=False)
    with pytest.raises(ValueError, match="faces"):
        render.render_views(empty)
    with pytest.raises(ValueError, match="faces"):
        render.orthographic_depth(empty)
    with pytest.raises(ValueError, match="unknown view"):
        render.render_views(trimesh.creation.box(), views=("above",))
    with pytest.raises(ValueError, match="size"):
        render.orthographic_depth(trimesh.creation.box(), size=(0, 10))


def test_lighting_shows_shape_and_ignores_winding():
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=0.3)
    flipped = trimesh.Trimesh(sphere.vertices, sphere.faces[:, ::-1], process=False)
    a = render.render_views(sphere, views=("front",), size=64)[0]
    b = render.render_views(flipped, views=("front",), size=64)[0]
    mask = (a != 255).any(axis=2)
    grey = a[mask].astype(float).mean(axis=1)
    assert grey.std() > 12 and grey.max() - grey.min() > 50   # key + fill: shading varies over the shape
    assert np.abs(a.astype(int) - b.astype(int)).max() <= 2     # inward-wound mesh: same image
    assert grey.max() < 250                                       # nothing blown out
    # textured previews stay faithful: a surface facing the camera shows about its own colour
    tex = Image.fromarray(np.full((4, 4, 3), 200, np.uint8))
    mat = trimesh.visual.material.SimpleMaterial(image=tex, diffuse=[255, 255, 255, 255])
    textured = trimesh.Trimesh(sphere.vertices, sphere.faces, process=False, visual=trimesh.visual.TextureVisuals(
        uv=np.full((len(sphere.vertices), 2), 0.5), image=tex, material=mat))
    im = render.render_views(textured, views=("front",), size=64)[0].astype(float)
    inside = (im != 255).any(axis=2)
    assert 0.8 * 200 < im[32, 32].mean() < 1.05 * 200 and np.percentile(im[inside], 95) < 1.1 * 200
