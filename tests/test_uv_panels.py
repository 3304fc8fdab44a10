"""Garment UV layouts like sewing patterns (texture.flatten, texture.uv.panel_atlas) and welded exports."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh

from wordrobe_lite.geometry.topology import boundary_loops, n_components
from wordrobe_lite.texture.export import GLB_WELD_ATTRIBUTE, export_summary, glb_bytes, obj_text, weld
from wordrobe_lite.texture.flatten import arap, distortion, lscm, panel_labels
from wordrobe_lite.texture.uv import check_uvs, make_atlas, panel_atlas


def _grid_patch(fn, nu=30, nv=20):
    """A (nu x nv) quad grid of the surface fn(s, t), s, t in [0, 1], split into counter-clockwise triangles."""
    s, t = np.meshgrid(np.linspace(0, 1, nu), np.linspace(0, 1, nv))
    v = fn(s.reshape(-1), t.reshape(-1))
    f = []
    for i in range(nv - 1):
        for j in range(nu - 1):
            a = i * nu + j
            f += [[a, a + 1, a + nu], [a + 1, a + nu + 1, a + nu]]
    return v, np.array(f)


def test_lscm_unrolls_a_half_cylinder_isometrically_and_keeps_orientation():
    v, f = _grid_patch(lambda s, t: np.stack([0.3 * np.cos(np.pi * s), t, 0.3 * np.sin(np.pi * s)], 1))
    uv = lscm(v, f)
    d = distortion(v, f, uv)
    assert d["flipped"] == 0 and d["stretch_p95"] < 1.01
    assert 0.99 < d["density_p10"] <= d["density_p90"] < 1.01
    # the pins keep the 3D scale: the unrolled panel is the half circumference by the height
    assert np.sort(np.ptp(uv, axis=0)) == pytest.approx([np.pi * 0.3, 1.0], rel=0.02)
    # a flat orthographic projection of the same patch is what a tailor would not cut: 10x stretch at its rims
    assert distortion(v, f, v[:, :2])["stretch_p95"] > 5


def test_arap_evens_out_the_density_a_conformal_map_lets_drift():
    # a doubly curved patch (a shoulder or a hood): no flat map is an isometry, a conformal one lets the
    # density drift towards the rims
    def cap(s, t):
        lon, lat = (s - 0.5) * 2.2, (t - 0.5) * 2.2
        return 0.2 * np.stack([np.cos(lat) * np.sin(lon), np.sin(lat), np.cos(lat) * np.cos(lon)], 1)

    v, f = _grid_patch(cap)
    conf = lscm(v, f)
    rel = arap(v, f, conf, iterations=10)
    d0, d1 = distortion(v, f, conf), distortion(v, f, rel)
    assert d1["flipped"] == 0
    assert d0["density_p90"] / d0["density_p10"] > 1.5
    assert d1["density_p90"] / d1["density_p10"] < 0.8 * d0["density_p90"] / d0["density_p10"]


def test_a_skirt_is_cut_at_its_side_seams_into_front_and_back(fakes):
    skirt = fakes.cone_tube(0.14, 0.3, 1.0, 0.5, n_theta=64, n_h=16)
    label, n = panel_labels(skirt.vertices, skirt.faces)
    assert n == 2
    # the cut runs at the silhouette seen from the front: every front face has z >= -eps
    c = skirt.triangles_center
    front = label == label[np.argmax(c[:, 2])]
    assert (c[front, 2] > -0.05).all() and (c[~front, 2] < 0.05).all()
    atlas = panel_atlas(skirt, resolution=256, padding=2)
    assert atlas.n_charts == 2 and atlas.reason.startswith("garment panels")
    ok, why, _ = check_uvs(atlas.uv, atlas.faces, len(atlas.vertices), 256, atlas.vertices)
    assert ok, why
    d = distortion(atlas.vertices, atlas.faces, atlas.uv)
    assert d["flipped"] == 0 and 0.8 < d["density_p10"] and d["density_p90"] < 1.2 and d["stretch_p95"] < 1.3


def test_make_atlas_tries_panels_first_and_names_its_unwraps(fakes):
    atlas = make_atlas(fakes.tube(), resolution=128)
    assert atlas.reason.startswith("garment panels (the mesh has no UVs") and atlas.n_charts <= 4
    with pytest.raises(ValueError, match="unwrap"):
        make_atlas(fakes.tube(), unwrap="cylinder")


def test_panels_overlapped_by_the_packer_are_packed_by_shelves_not_dropped(fakes, monkeypatch):
    """xatlas' packer can lay a panel with a few folded triangles over its neighbour; the garment then keeps its
    panels, packed by shelves, instead of falling back to dozens of projection charts."""
    import wordrobe_lite.texture.uv as uv

    skirt = fakes.cone_tube(0.14, 0.3, 1.0, 0.5, n_theta=64, n_h=16)
    real_pack = uv.xatlas_pack

    def overlapping_pack(*args, **kw):
        vmap, faces, packed = real_pack(*args, **kw)
        return vmap, faces, np.abs(packed - 0.5) + 0.25  # the layout folded onto itself: charts overlap

    monkeypatch.setattr(uv, "xatlas_pack", overlapping_pack)
    atlas = make_atlas(skirt, resolution=256, pack="xatlas")
    assert atlas.reason.startswith("garment panels") and "xatlas" not in atlas.reason and atlas.n_charts == 2
    ok, why, _ = check_uvs(atlas.uv, atlas.faces, len(atlas.vertices), 256, atlas.vertices)
    assert ok, why


def _split(mesh):
    """The mesh cut along its panel seams as a textured mesh is: one vertex per (position, chart)."""
    atlas = panel_atlas(mesh, resolution=128, padding=2)
    return atlas


def test_weld_is_exact_and_the_obj_loads_as_one_piece(fakes, tmp_path):
    tube = fakes.tube()
    atlas = _split(tube)
    assert n_components(trimesh.Trimesh(atlas.vertices, atlas.faces, process=False)) == atlas.n_charts == 2
    pos, idx = weld(atlas.vertices)
    assert np.array_equal(pos[idx], atlas.vertices) and len(pos) == len(trimesh.Trimesh(tube.vertices, tube.faces).vertices)
    path = tmp_path / "garment.obj"
    path.write_text(obj_text(atlas.vertices, atlas.faces, atlas.uv))
    lines = path.read_text().splitlines()
    assert sum(line.startswith("v ") for line in lines) == len(pos)
    assert sum(line.startswith("vt ") for line in lines) == len(atlas.vertices)
    # loaded without merging (trimesh keeps the file's v order): one piece, the tube's two openings
    raw = trimesh.load(path, process=False, maintain_order=True, force="mesh")
    assert len(raw.vertices) == len(pos) and n_components(raw) == 1 and len(boundary_loops(raw)) == 2
    s = export_summary(atlas.vertices, atlas.faces)
    assert s["pieces"] == 1 and s["openings"] == 2 and s["welded_vertices"] == len(pos)
    assert s["uv_vertices"] == len(atlas.vertices)


def test_the_glb_carries_the_weld_index(fakes):
    atlas = _split(fakes.tube())
    visual = trimesh.visual.TextureVisuals(uv=atlas.uv)
    mesh = trimesh.Trimesh(atlas.vertices, atlas.faces, visual=visual, process=False)
    glb = trimesh.load(trimesh.util.wrap_as_stream(glb_bytes(mesh)), file_type="glb", force="mesh", process=False)
    index = np.rint(np.asarray(glb.vertex_attributes[GLB_WELD_ATTRIBUTE])).astype(np.int64).reshape(-1)
    pos, _ = weld(atlas.vertices)
    assert np.allclose(pos[index], glb.vertices, atol=1e-6)
    welded = trimesh.Trimesh(pos, index[np.asarray(glb.faces)], process=False)
    assert n_components(welded) == 1
