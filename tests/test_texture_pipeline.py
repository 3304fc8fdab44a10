"""texture_mesh end to end: methods, determinism, export round trip, the CLI, bad inputs."""
from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh
from PIL import Image

from wordrobe_lite.cli import main
from wordrobe_lite.texture.export import export_result, load_mesh
from wordrobe_lite.config import TextureConfig
from wordrobe_lite.texture.pipeline import texture_mesh


TINY = TextureConfig.tiny()


def test_methods_compare_on_the_same_garment(fakes):
    mesh = fakes.tube()
    out = {}
    for method in ("composite", "composite4", "multiview"):
        gen = fakes.PositionGenerator(*mesh.bounds)
        res = texture_mesh(mesh, "position colours", backend=gen, method=method, resolution=128, config=TINY,
                           progress=False)
        out[method] = (res, gen.calls)
        assert res.texture.shape == (128, 128, 3)
        assert set(res.timings) >= {"atlas", "generate", "project", "inpaint", "total"}
        assert res.timings["total"] >= res.timings["generate"] > 0
    assert out["composite"][1] == 1 and out["composite4"][1] == 1 and out["multiview"][1] == TINY.n_views
    # four views see (nearly) everything the two miss on the sides
    assert out["composite4"][0].coverage >= out["composite"][0].coverage
    assert out["multiview"][0].coverage >= out["composite"][0].coverage
    assert len(out["multiview"][0].views) == TINY.n_views
    assert np.unique(out["multiview"][0].label).size > 3


def test_multiview_baseline_chooses_next_best_views_and_keeps_what_is_painted(fakes):
    from dataclasses import replace

    from wordrobe_lite.texture.multiview import candidate_views, paint_multiview
    from wordrobe_lite.texture.project import vertex_normals

    cands = candidate_views(12, (-20.0, 10.0, 40.0))
    assert len(cands) == 36 and cands[0] == (0.0, 10.0)   # the front-most candidate first
    mesh = fakes.tube()
    v, f = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    pts, nrm = v, vertex_normals(v, f)

    class Flat:   # view k paints the constant colour (k, k, k): tells which step painted what
        def __init__(self):
            self.calls = 0

        def generate(self, depth, mask, prompt, seed=0, surface=None, normals=None):
            from wordrobe_lite.texture.generators.base import GenerationResult

            img = np.zeros(depth.shape + (3,), np.uint8) + np.uint8(10 * self.calls)
            self.calls += 1
            return GenerationResult(image=img, understood={}, ignored=[], backend="flat", seed=seed)

    gen = Flat()
    col, seen, label, _, all_w, views, plan = paint_multiview(mesh, pts, nrm, gen, "x", 0, view_size=96, n_views=4)
    assert gen.calls == 4 == len(views) and plan.to_dict()["n_candidates"] == 36
    assert plan.selected[0][0] == 0.0                      # starts from the front
    assert abs(((plan.selected[1][0] - 180.0) + 180) % 360 - 180) <= 30   # then the view opposite, the most unpainted
    assert all(a >= b - 1e-9 for a, b in zip(plan.new_area[1:], plan.new_area[2:]))  # greedy: gains shrink
    assert seen.mean() > 0.95
    # only unpainted points take a new view's colour: every point keeps the colour of the step that painted it
    painted = label >= 0
    assert np.allclose(col[painted, 0], 10 * label[painted])
    front = all_w[:, 0] >= 0.25
    assert (label[front] == 0).all()
    # refinement: more generator calls, repaints only points seen clearly better
    gen2 = Flat()
    out = paint_multiview(mesh, pts, nrm, gen2, "x", 0, view_size=96, n_views=4, refine_views=2)
    assert gen2.calls == 6 and len(out[6].refined) == 2
    res = texture_mesh(mesh, "x", backend=fakes.PositionGenerator(*mesh.bounds), method="multiview", resolution=64,
                       config=replace(TINY, n_views=3, refine_views=1), progress=False)
    rep = res.report()
    assert rep["multiview"]["n_candidates"] == 36 and rep["multiview"]["n_generator_calls"] == 4
    assert rep["n_generator_calls"] == 4 and "select" in res.timings


def test_procedural_backend_is_deterministic_and_understands_the_prompt(fakes, tmp_path):
    mesh = fakes.tube()
    a = texture_mesh(mesh, "red and white vertical stripes", resolution=128, config=TINY, seed=3, progress=False)
    b = texture_mesh(mesh, "red and white vertical stripes", resolution=128, config=TINY, seed=3, progress=False)
    assert np.array_equal(a.texture, b.texture)
    assert a.backend == "procedural" and a.understood.get("pattern") == "stripes"
    reds = a.texture.reshape(-1, 3)[a.seen.reshape(-1)]
    assert (reds[:, 0].astype(int) - reds[:, 2] > 80).mean() > 0.2  # a good share of red texels
    pa = export_result(a, tmp_path / "a", preview_size=64)
    pb = export_result(b, tmp_path / "b", preview_size=64)
    for name in pa:
        if name != "report.json":
            assert pa[name].read_bytes() == pb[name].read_bytes(), name
    ra, rb = (json.loads(p.read_text()) for p in (pa["report.json"], pb["report.json"]))
    ra.pop("timings"), rb.pop("timings")
    assert ra == rb


def test_export_files_load_back_with_their_texture(fakes, tmp_path):
    mesh = fakes.tube()
    res = texture_mesh(mesh, "navy blue denim", resolution=128, config=TINY, progress=False)
    paths = export_result(res, tmp_path, preview_size=64)
    names = {"garment.obj", "garment.mtl", "texture.png", "garment.glb", "depth_composite.png",
             "rgb_composite.png", "preview.png", "report.json"}
    assert set(paths) == names and all((tmp_path / n).is_file() for n in names)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".tmp")]
    obj = trimesh.load(tmp_path / "garment.obj", process=False)
    assert isinstance(obj, trimesh.Trimesh) and len(obj.faces) == len(res.atlas.faces)
    img = np.asarray(obj.visual.material.image.convert("RGB"))
    assert np.array_equal(img, res.texture)
    # the OBJ is welded (one v per surface point, f v/vt); trimesh splits it again at the UV seams on load,
    # so compare corner by corner
    assert np.allclose(obj.visual.uv[obj.faces], res.atlas.uv[res.atlas.faces], atol=1e-6)
    assert np.allclose(obj.vertices[obj.faces], res.atlas.vertices[res.atlas.faces], atol=1e-6)
    glb = trimesh.load(tmp_path / "garment.glb")
    geom = list(glb.geometry.values())[0] if isinstance(glb, trimesh.Scene) else glb
    tex = geom.visual.material.baseColorTexture
    assert tex is not None and np.array_equal(np.asarray(tex.convert("RGB")), res.texture)
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["n_charts"] >= 1 and 0 < report["coverage_before_inpainting"] <= 1
    assert report["timings"]["total"] > 0 and "seam" in report and "understood" in report
    assert "denim" in json.dumps(report["understood"])
    preview = np.asarray(Image.open(tmp_path / "preview.png"))
    assert preview.shape == (64, 256, 3)


def test_cli_textures_a_real_garment(real_garments_dir, tmp_path, capsys):
    src = real_garments_dir / "mh_male_tshirt.obj"
    rc = main(["texture", str(src), "green and white gingham", "--out", str(tmp_path / "o"),
               "--resolution", "256", "--seed", "1", "--quiet"])
    assert rc == 0
    msg = capsys.readouterr().out
    assert "coverage" in msg
    report = json.loads((tmp_path / "o" / "report.json").read_text())
    assert report["uv_reused"] is True  # the MakeHuman UVs are sound and kept
    assert report["coverage_before_inpainting"] > 0.85 and report["seed"] == 1
    assert report["understood"]["pattern"] == "gingham"
    assert load_mesh(tmp_path / "o" / "garment.obj").visual.uv is not None


def test_bad_inputs(fakes, tmp_path, capsys):
    mesh = fakes.tube()
    with pytest.raises(ValueError, match="prompt is empty"):
        texture_mesh(mesh, "   ", config=TINY, progress=False)
    with pytest.raises(ValueError, match="prompt must be a string"):
        texture_mesh(mesh, None, config=TINY, progress=False)
    with pytest.raises(ValueError, match="unknown method"):
        texture_mesh(mesh, "red", method="text2tex", config=TINY, progress=False)
    with pytest.raises(ValueError, match="no faces"):
        texture_mesh(trimesh.Trimesh(np.zeros((3, 3)), np.zeros((0, 3), int), process=False), "red", progress=False)
    flat = trimesh.Trimesh(np.zeros((3, 3)), [[0, 1, 2]], process=False)
    with pytest.raises(ValueError, match="zero surface area"):
        texture_mesh(flat, "red", config=TINY, progress=False)
    with pytest.raises(ValueError, match="max_faces"):
        texture_mesh(mesh, "red", config=TextureConfig(resolution=64, view_size=32, max_faces=100), progress=False)
    with pytest.raises(ValueError, match="resolution"):
        texture_mesh(mesh, "red", resolution=4, progress=False)
    with pytest.raises(ValueError, match="unknown texture generator"):
        texture_mesh(mesh, "red", backend="dalle", config=TINY, progress=False)
    with pytest.raises(FileNotFoundError):
        load_mesh(tmp_path / "missing.obj")
    (tmp_path / "empty.obj").write_text("")
    with pytest.raises(ValueError, match="empty"):
        load_mesh(tmp_path / "empty.obj")
    (tmp_path / "points.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\n")
    with pytest.raises(ValueError, match="no triangle faces|point cloud"):
        load_mesh(tmp_path / "points.obj")
    rc = main(["texture", str(tmp_path / "missing.obj"), "red", "--out", str(tmp_path / "o")])
    assert rc == 2 and "does not exist" in capsys.readouterr().err


REAL = ("mh_F_Dress_01", "mh_Tank_Top_01", "mh_female_jacket", "mh_female_pencil_skirt", "mh_male_pants",
        "mh_male_tshirt")


@pytest.mark.parametrize("name", REAL)
def test_real_garments_sides_continue_the_pattern_without_seams(real_garments_dir, name):
    """The whole path on each real garment: no holes, stripes continue on the sides (where front and back
    graze the surface), no hard seam, and the mesh's winding does not matter."""
    from wordrobe_lite.texture.generators.procedural import ProceduralGenerator
    from wordrobe_lite.texture.generators.prompt import parse_prompt
    from wordrobe_lite.texture.project import texel_map

    path = real_garments_dir / f"{name}.obj"
    if not path.is_file():
        pytest.skip(f"{path} missing")
    mesh = load_mesh(path)
    prompt = "navy blue and white horizontal stripes cotton"
    res = texture_mesh(mesh, prompt, resolution=128, config=TINY, progress=False)
    assert res.coverage_after == 1.0 and res.coverage > 0.98 and res.coverage_well_seen < res.coverage
    tm = texel_map(res.atlas, 128)
    # the procedural backend paints a solid texture: its value at each texel's 3D point is the truth
    truth = ProceduralGenerator().albedo(tm.points.astype(np.float32), parse_prompt(prompt), np.random.default_rng(0),
                                         res.views[0][0].pixel_size) * 255
    got = res.texture.reshape(-1, 3)[tm.index].astype(float)
    side = (np.abs(tm.normals[:, 2]) < 0.2) & (np.abs(tm.normals[:, 1]) < 0.7)
    err = np.abs(got[side] - truth[side]).mean()
    err_blur = np.abs(truth[side] - truth.mean(axis=0)).mean()   # what an averaging fill would score
    assert err < 0.3 * err_blur
    assert res.seam["seam"] < 1.2 * res.seam["interior"]          # no hard front/back seam
    flipped = trimesh.Trimesh(mesh.vertices, mesh.faces[:, ::-1], visual=mesh.visual, process=False)
    res2 = texture_mesh(flipped, prompt, resolution=128, config=TINY, progress=False)
    assert np.abs(res2.texture.astype(int) - res.texture).mean() < 1.0
