"""View-composited texturing: rasteriser, composite, UV atlas, projection, inpainting, metrics."""
from __future__ import annotations


import numpy as np
import pytest
import trimesh

from wordrobe_lite.viz import render
from wordrobe_lite.texture import composite as C
from wordrobe_lite.texture.inpaint import harmonic_fill
from wordrobe_lite.texture.metrics import cross_view_consistency, seam_discontinuity
from wordrobe_lite.config import TextureConfig
from wordrobe_lite.texture.pipeline import texture_mesh
from wordrobe_lite.texture.project import texel_map
from wordrobe_lite.texture.raster import coverage_count, rasterize
from wordrobe_lite.texture.uv import check_uvs, make_atlas



def test_rasterize_depth_test_and_coverage_count():
    xy = np.array([[[0, 0], [8, 0], [0, 8]], [[8, 0], [8, 8], [0, 8]], [[0, 0], [8, 0], [0, 8]]], float)
    z = np.array([[1, 1, 1], [1, 1, 1], [0, 0, 0.0]])
    face, bary = rasterize(xy, (8, 8), z=z)
    assert (face >= 0).all()
    upper_left = np.add.outer(np.arange(8), np.arange(8)) < 7
    assert (face[upper_left] == 2).all() and (face[~upper_left & (np.add.outer(np.arange(8), np.arange(8)) > 7)] == 1).all()
    assert np.allclose(bary.sum(axis=2), 1)
    # barycentrics reproduce the pixel centre
    pts = (bary[..., None] * xy[face]).sum(axis=2)
    jj, ii = np.meshgrid(np.arange(8) + 0.5, np.arange(8) + 0.5)
    assert np.allclose(pts[..., 0], jj) and np.allclose(pts[..., 1], ii)
    count = coverage_count(xy, (8, 8))
    assert (count[upper_left] == 2).all() and count.max() == 2
    # degenerate triangles draw nothing
    f2, _ = rasterize(np.array([[[0, 0], [4, 4], [8, 8]]], float), (8, 8))
    assert (f2 == -1).all()


def test_composite_layout_mirroring_and_exact_positions(fakes):
    mesh = fakes.tube()
    marker = trimesh.creation.box(extents=(0.04, 0.04, 0.04))
    marker.apply_translation((0.15, 1.3, 0.0))  # on the garment's left (+X), visible from front and back
    mesh = trimesh.util.concatenate([mesh, marker])
    comp = C.make_composite(mesh, size=(128, 256))
    assert comp.depth.shape == (128, 256) and comp.positions.dtype == np.float32
    assert comp.view.dtype == np.int8 and set(np.unique(comp.view)) == {-1, 0, 1}
    assert (comp.view[:, :128] != 1).all() and (comp.view[:, 128:] != 0).all()
    assert (comp.depth[~comp.mask] == 0).all() and (comp.depth[comp.mask] >= C.DEPTH_FLOOR - 1e-6).all()
    assert comp.depth.max() <= 1 + 1e-6
    # one framing: the same world x lands in the same column offset in both halves (back is mirrored)
    front, back = comp.tiles
    assert front.extent == back.extent and front.pixel_size == back.pixel_size
    r0, c0, _ = front.world_to_pixel(np.array([[0.15, 1.3, 0.05]]))
    r1, c1, _ = back.world_to_pixel(np.array([[0.15, 1.3, -0.05]]))
    assert r0 == r1 and abs((c1 - 128) - c0) < 1e-9 and c0 > 64
    # the marker pixels (x > 0.13 at y ~ 1.3) are right of centre in BOTH halves
    sel = comp.mask & (comp.positions[..., 0] > 0.13)
    cols = np.nonzero(sel)[1]
    assert (cols[cols < 128] > 64).all() and (cols[cols >= 128] - 128 > 64).all()
    # front half sees the +Z side, back half the -Z side
    assert np.median(comp.positions[comp.view == 0][:, 2]) > 0 > np.median(comp.positions[comp.view == 1][:, 2])
    # positions are exact: pixel centre maps back to the same x, y
    ii, jj = np.nonzero(comp.view == 0)
    world = front.pixel_to_world(ii, jj, comp.positions[ii, jj] @ np.array(front.toward))
    assert np.abs(world - comp.positions[ii, jj]).max() < 1e-5
    ii, jj = np.nonzero(comp.view == 1)
    world = back.pixel_to_world(ii, jj, comp.positions[ii, jj] @ np.array(back.toward))
    assert np.abs(world - comp.positions[ii, jj]).max() < 1e-5
    # normals face each tile's camera
    assert (np.einsum("ij,j->i", comp.normals[comp.view == 1], back.toward) >= 0).all()
    assert np.allclose(comp.camera_normals()[comp.view == 1][:, 2], np.einsum("ij,j->i", comp.normals[comp.view == 1], back.toward), atol=1e-5)


def test_composite_depth_agrees_with_the_renderer(fakes):
    mesh = fakes.tube()
    comp = C.make_composite(mesh, size=(96, 192))
    tile = comp.tiles[0]
    depth, mask = render.orthographic_depth(mesh, "front", size=tile.shape, extent=tile.extent)
    vf = render.view_frame(mesh, "front", size=tile.shape, extent=tile.extent)
    from scipy.ndimage import binary_erosion

    inner = binary_erosion(comp.mask[:, :96], iterations=2) & mask
    assert inner.sum() > 1000
    z_render = vf.camera_offset - depth[inner]
    assert np.abs(z_render - comp.positions[:, :96][inner][:, 2]).max() < 2e-3
    assert (comp.mask[:, :96] != mask).mean() < 0.02


def test_composite4_and_single_views(fakes):
    mesh = fakes.tube()
    comp = C.make_composite4(mesh, size=(128, 128))
    assert [t.name for t in comp.tiles] == ["front", "back", "left", "right"]
    assert set(np.unique(comp.view)) == {-1, 0, 1, 2, 3}
    left = comp.positions[comp.view == 2]
    right = comp.positions[comp.view == 3]
    assert np.median(left[:, 0]) > 0 > np.median(right[:, 0])
    view = C.make_view(mesh, 90.0, size=(64, 64))
    assert np.median(view.positions[view.mask][:, 0]) > 0
    with pytest.raises(ValueError, match="faces"):
        C.make_composite(trimesh.Trimesh(np.zeros((3, 3)), np.zeros((0, 3), int), process=False))


def _plane_with_uvs(uv_fn):
    g = np.linspace(0, 1, 9)
    X, Y = np.meshgrid(g, g)
    v = np.stack([X.ravel() * 0.5, 1 + Y.ravel() * 0.5, np.zeros(81)], axis=1)
    f = []
    for i in range(8):
        for j in range(8):
            p = i * 9 + j
            f += [[p, p + 1, p + 10], [p, p + 10, p + 9]]
    uv = uv_fn(np.stack([X.ravel(), Y.ravel()], axis=1))
    return trimesh.Trimesh(v, np.array(f), process=False,
                           visual=trimesh.visual.TextureVisuals(uv=uv))


def test_uv_reuse_versus_xatlas(fakes):
    good = _plane_with_uvs(lambda uv: 0.1 + 0.8 * uv)
    ok, reason, stats = check_uvs(good.visual.uv, good.faces, len(good.vertices))
    assert ok, reason
    atlas = make_atlas(good, resolution=128)
    assert atlas.reused and atlas.n_charts == 1 and np.allclose(atlas.uv, good.visual.uv)
    # mirrored halves sharing UV space overlap -> rejected, re-unwrapped
    folded = _plane_with_uvs(lambda uv: np.stack([0.1 + 0.8 * np.abs(uv[:, 0] - 0.5) * 2, uv[:, 1]], axis=1) * 0.9)
    ok, reason, stats = check_uvs(folded.visual.uv, folded.faces, len(folded.vertices))
    assert not ok and "overlap" in reason
    atlas = make_atlas(folded, resolution=128, unwrap="xatlas")
    assert not atlas.reused and "overlap" in atlas.reason and atlas.reason.startswith("xatlas")
    ok, reason, _ = check_uvs(atlas.uv, atlas.faces, len(atlas.vertices), resolution=256)
    assert ok, reason
    # tiled UVs and missing UVs
    tiled = _plane_with_uvs(lambda uv: uv * 3)
    assert not check_uvs(tiled.visual.uv, tiled.faces, len(tiled.vertices))[0]
    assert make_atlas(fakes.tube(), resolution=128).reason.startswith("garment panels (the mesh has no UVs")
    with pytest.raises(ValueError, match="unwrap"):
        make_atlas(fakes.tube(), unwrap="lscm")


def _mc_hemisphere(n=40):
    from skimage.measure import marching_cubes

    g = np.mgrid[-1:1:n * 1j, -1:1:n * 1j, -1:1:n * 1j]
    verts, faces, _, _ = marching_cubes(np.linalg.norm(g, axis=0) - 0.7, 0)
    mc = trimesh.Trimesh(verts, faces, process=False)
    mc.update_faces(mc.triangles_center[:, 1] > n / 2)  # an open hemisphere, like a UDF extraction
    mc.remove_unreferenced_vertices()
    return mc


@pytest.mark.parametrize("unwrap, max_charts", [("xatlas", 12), ("projection", 40), ("panels", 2)])
def test_unwraps_keep_a_marching_cubes_mesh_in_few_sound_charts(unwrap, max_charts):
    mc = _mc_hemisphere()
    atlas = make_atlas(mc, resolution=256, padding=2, unwrap=unwrap)
    assert not atlas.reused and atlas.reason.startswith({"panels": "garment panels"}.get(unwrap, unwrap))
    assert atlas.n_charts <= max_charts
    big = np.bincount(atlas.chart)
    assert big.max() > 0.1 * len(atlas.faces)  # the bulk lies in large charts, not splinters
    assert len(atlas.faces) >= 0.99 * len(mc.faces)
    ok, reason, stats = check_uvs(atlas.uv, atlas.faces, len(atlas.vertices), resolution=256)
    assert ok, reason
    # charts are padded: texels of different charts never touch
    from wordrobe_lite.texture.project import texel_map

    tm = texel_map(atlas, 256)
    ch = np.where(tm.face >= 0, atlas.chart[np.maximum(tm.face, 0)], -1)
    a, b = ch[:, :-1], ch[:, 1:]
    assert not ((a >= 0) & (b >= 0) & (a != b)).any()
    a, b = ch[:-1], ch[1:]
    assert not ((a >= 0) & (b >= 0) & (a != b)).any()


def test_projection_recovers_a_position_coloured_surface(fakes):
    mesh = fakes.tube()
    gen = fakes.PositionGenerator(*mesh.bounds)
    res = texture_mesh(mesh, "position colours", backend=gen, resolution=256, progress=False,
                       config=TextureConfig.tiny())
    assert gen.calls == 1
    tm = texel_map(res.atlas, 256)
    expected = gen.colour(tm.points)
    got = res.texture.reshape(-1, 3)[tm.index].astype(float)
    seen = res.seen.reshape(-1)[tm.index]
    err = np.abs(got - expected).max(axis=1)
    # front and back (grazing samples included, with their small weights) see the whole tube
    assert 0.8 < res.coverage_well_seen <= res.coverage <= res.coverage_after == 1.0
    # one composite pixel spans ~4 colour units here; grazing texels near the silhouette are the worst
    assert err[seen].mean() < 2.0 and np.percentile(err[seen], 95) < 8.0
    if (~seen).any():
        assert err[~seen].mean() < 12.0  # inpainted along the surface, close to the truth
    # textured result: every texel is filled (no holes), including the padding
    assert res.texture.shape == (256, 256, 3) and res.texture.dtype == np.uint8


def test_inpainting_fills_everything_along_the_surface(fakes):
    # a closed box: the composite cannot see the top and bottom faces well -> coverage < 1 before inpainting
    box = trimesh.creation.box(extents=(0.3, 0.3, 0.3))
    box.apply_translation((0, 1.0, 0))
    box = box.subdivide().subdivide()
    gen_box = fakes.PositionGenerator(*box.bounds)
    res = texture_mesh(box, "x", backend=gen_box, resolution=128, config=TextureConfig.tiny(), progress=False)
    assert res.coverage < 0.8  # top and bottom are unseen by front/back
    assert res.coverage_after == 1.0  # ... and inpainting leaves no hole
    tm = texel_map(res.atlas, 128)
    seen = res.seen.reshape(-1)[tm.index]
    got = res.texture.reshape(-1, 3)[tm.index].astype(float)
    expected = gen_box.colour(tm.points)
    # unseen texels are filled from the surface around them: far better than a constant fill
    err_fill = np.abs(got[~seen] - expected[~seen]).mean()
    err_const = np.abs(expected[~seen] - expected[seen].mean(axis=0)).mean()
    assert err_fill < 0.6 * err_const
    # harmonic fill reproduces a linear function on a path graph
    faces = np.array([[0, 1, 2], [1, 2, 3], [2, 3, 4]])
    vals = np.array([[0.0], [0], [0], [0], [4.0]])
    known = np.array([True, False, False, False, True])
    out = harmonic_fill(vals, known, faces)
    assert out[0, 0] == 0 and out[4, 0] == 4 and 0 < out[2, 0] < 4
    # padding: texels outside the charts copy a chart colour, so nothing is left black
    outside = ~tm.inside
    assert outside.any() and (res.texture[outside].sum(axis=1) > 0).mean() > 0.99


def test_seam_metric_separates_consistent_from_inconsistent_views(fakes):
    mesh = fakes.tube()
    good = texture_mesh(mesh, "x", backend=fakes.PositionGenerator(*mesh.bounds), resolution=128,
                        config=TextureConfig.tiny(), progress=False)
    class ViewDependentGenerator(fakes.PositionGenerator):
        """Deliberately inconsistent: each half of the image gets a different colour scheme."""

        def generate(self, depth, mask, prompt, seed=0, surface=None, normals=None):
            res = super().generate(depth, mask, prompt, seed, surface, normals)
            w = depth.shape[1]
            res.image[:, w // 2:] = 255 - res.image[:, w // 2:]
            return res

    bad = texture_mesh(mesh, "x", backend=ViewDependentGenerator(*mesh.bounds), resolution=128,
                       config=TextureConfig.tiny(), progress=False)
    assert good.seam["n_seam_edges"] > 0
    assert good.seam["seam"] < 0.3 * bad.seam["seam"]
    assert good.consistency["value"] < 0.5 * bad.consistency["value"]
    # cross-view consistency on synthetic colours
    colors = np.zeros((3, 2, 3), np.float32)
    colors[:, 1] = [3, 4, 0]
    weights = np.array([[1, 1], [1, 0], [0, 1]], np.float32)
    cv = cross_view_consistency(colors, weights)
    assert cv["n_points"] == 1 and abs(cv["value"] - 5.0) < 1e-6
    assert np.isnan(seam_discontinuity(good.atlas, good.texture, np.zeros(len(good.atlas.faces)))["seam"])


def test_nearest_fill_continues_stripes_across_an_unseen_band_whatever_the_winding():
    from wordrobe_lite.texture.inpaint import nearest_fill

    # a 20 x 20 cm patch with horizontal stripes (period 4 cm); a 2 cm wide vertical band is unseen
    x, y = np.meshgrid(np.linspace(0, 0.2, 101), np.linspace(0, 0.2, 101))
    pts = np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], axis=1)
    nrm = np.tile([0.0, 0.0, 1.0], (len(pts), 1))
    colour = np.where((pts[:, 1] % 0.04) < 0.02, 0.0, 255.0)[:, None] * np.ones(3)
    band = np.abs(pts[:, 0] - 0.1) < 0.01
    fill, dist = nearest_fill(pts[band], nrm[band], pts[~band], nrm[~band], colour[~band])
    err = np.abs(fill - colour[band]).mean()
    err_mean = np.abs(colour[~band].mean(axis=0) - colour[band]).mean()
    assert err < 0.25 * err_mean  # the stripes run on across the band instead of averaging to grey
    assert dist.max() <= 0.0105
    # inward-facing source normals (flipped winding) give the same fill
    fill2, _ = nearest_fill(pts[band], nrm[band], pts[~band], -nrm[~band], colour[~band])
    assert np.allclose(fill, fill2)


def test_vertex_normals_survive_inconsistent_winding(fakes):
    from wordrobe_lite.texture.project import vertex_normals

    mesh = fakes.tube()
    v, f = np.asarray(mesh.vertices), np.asarray(mesh.faces).copy()
    ref = vertex_normals(v, f)
    f[::2] = f[::2, ::-1]   # every other face wound inwards: plain normal sums would nearly cancel
    mixed = vertex_normals(v, f)
    assert np.allclose(np.linalg.norm(mixed, axis=1), 1.0)
    assert np.abs(np.einsum("nc,nc->n", ref, mixed)).min() > 0.98
