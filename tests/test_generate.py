"""The product path: ``wordrobe generate`` and ``wordrobe_lite.generate` (`wordrobe_lite.generation.generate`)` (prompt -> textured garment).

Small meshing (48 cells) and texture (256 texels) resolutions keep it fast; the models load once per module and the
CLI tests reuse them (``load_models`` patched), except where the point is that no model loads at all.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import trimesh

import wordrobe_lite.generation as G
from wordrobe_lite.commands import generate as cmd

try:
    import torch

    torch.set_num_threads(1)
except ImportError:  # pragma: no cover
    pass

RES, TEX = 48, 256
PROMPT = "a red and white striped long-sleeve t-shirt"
SKETCH = Path(G.__file__).parent / "assets" / "sketches" / "skirt.png"
FAST = ["--resolution", str(RES), "--texture-resolution", str(TEX), "--quiet"]


def run(argv: list[str]) -> int:
    """The CLI: ``wordrobe generate ARGV``."""
    import wordrobe_lite.cli

    return wordrobe_lite.cli.main(["generate", *argv])


@pytest.fixture(scope="module")
def models():
    return G.load_models()


@pytest.fixture(scope="module")
def first(models):
    return G.generate(PROMPT, seed=0, resolution=RES, models=models, texture_resolution=TEX)


@pytest.fixture
def preloaded(models, monkeypatch):
    """CLI runs reuse the module's models; returns the list of load_models calls."""
    calls = []

    def load(backend="procedural", embedder=None, **kw):
        calls.append((backend, embedder))
        return models

    monkeypatch.setattr(G, "load_models", load)
    return calls


def _no_models(monkeypatch):
    def refuse(*a, **k):
        raise AssertionError("models must not load for a bad input")

    monkeypatch.setattr(G, "load_models", refuse)


def _listing(root: Path) -> list[str]:
    return sorted(str(p.relative_to(root)) for p in root.rglob("*"))


def test_generate_writes_loadable_files(first, tmp_path):
    res = first
    import wordrobe_lite

    assert isinstance(res, G.Result) and callable(wordrobe_lite.generate)
    assert res.texture.shape == (TEX, TEX, 3) and res.texture.dtype == np.uint8
    assert res.latent.shape == (32,) and isinstance(res.mesh, trimesh.Trimesh)
    out = res.write(tmp_path / "tee")
    assert sorted(p.name for p in out.iterdir()) == sorted(G.FILES)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]
    # OBJ + MTL + PNG: trimesh finds the material and its texture
    obj = trimesh.load(out / "garment.obj", process=False)
    assert len(obj.faces) == len(res.mesh.faces) and obj.visual.uv.shape == (len(obj.vertices), 2)
    assert obj.visual.material.image.size == (TEX, TEX)
    assert "map_Kd texture.png" in (out / "garment.mtl").read_text()
    # welded: loaded without merging (the file's own v order), the garment has the pieces and openings of the
    # mesh it was made from, not one piece per UV chart
    from wordrobe_lite.geometry.topology import boundary_loops, n_components

    raw = trimesh.load(out / "garment.obj", process=False, maintain_order=True, force="mesh")
    rep = json.loads((out / "report.json").read_text())
    assert len(raw.vertices) == rep["export"]["welded_vertices"] < rep["export"]["uv_vertices"]
    assert n_components(raw) == rep["export"]["pieces"] == rep["mesh"]["components"]
    assert len(boundary_loops(raw)) == rep["export"]["openings"] == rep["mesh"]["boundary_loops"]
    assert rep["texture"]["n_charts"] <= 8 and rep["texture"]["uv_distortion"]["flipped"] < 0.01
    # GLB: a glTF viewer's view of it
    glb = trimesh.load(out / "garment.glb")
    geom = list(glb.geometry.values()) if isinstance(glb, trimesh.Scene) else [glb]
    assert len(geom) == 1 and len(geom[0].faces) == len(res.mesh.faces)
    assert geom[0].visual.uv is not None and geom[0].visual.material.baseColorTexture.size == (TEX, TEX)
    from PIL import Image

    assert np.array_equal(np.asarray(Image.open(out / "texture.png")), res.texture)
    preview = np.asarray(Image.open(out / "preview.png"))
    assert preview.shape == (276, 3 * 256, 3) and (preview[20:] < 200).any(axis=2).mean() > 0.05
    from wordrobe_lite.text.garment import read_latent

    saved = read_latent(out)
    assert np.array_equal(saved["latent"], res.latent) and saved["psi"].shape == (384,)
    rep = json.loads((out / "report.json").read_text())
    assert rep["prompt"] == rep["geometry_prompt"] == rep["texture_prompt"] == PROMPT
    assert rep["seed"] == 0 and rep["resolution"] == RES and rep["texture_resolution"] == TEX
    assert set(rep["models"]) >= {"embedder", "mapping", "latent_model", "texture_generator"}
    assert rep["models"]["embedder"]["name"] == "minilm-lit"
    assert rep["models"]["texture_generator"]["name"] == "procedural"
    assert set(rep["timings"]) == set(G.STEPS) | {"total"} and all(v >= 0 for v in rep["timings"].values())
    assert rep["timings"]["total"] == pytest.approx(sum(v for k, v in rep["timings"].items() if k != "total"), abs=1e-3)
    m = rep["mesh"]
    assert m["faces"] == len(res.geometry.faces) and m["boundary_loops"] >= 3 and m["watertight"] is False
    assert 0.3 < m["area_m2"] < 5 and m["components"] >= 1 and m["textured_vertices"] >= m["vertices"]
    assert rep["texture"]["understood"]["pattern"] == "stripes"
    assert rep["texture"]["coverage_after_inpainting"] == 1.0


def test_same_prompt_and_seed_give_byte_identical_files(first, models, tmp_path):
    a = first.write(tmp_path / "a")
    again = G.generate(PROMPT, seed=0, resolution=RES, models=models, texture_resolution=TEX)
    b = again.write(tmp_path / "b")
    for name in G.FILES:
        if name == "report.json":   # identical except the wall-clock timings
            ra, rb = (json.loads((d / name).read_text()) for d in (a, b))
            for r in (ra, rb):
                r.pop("timings"), r.pop("models_load_s")
            assert ra == rb
        else:
            assert (a / name).read_bytes() == (b / name).read_bytes(), name
    other = G.generate(PROMPT, seed=1, resolution=RES, models=models, texture_resolution=TEX)
    assert np.array_equal(other.latent, first.latent)          # the shape follows the prompt
    assert not np.array_equal(other.texture, first.texture)    # the seed changes the texture


def test_geometry_and_texture_prompts_split_shape_and_texture(preloaded, models, first, tmp_path):
    dress, gingham = "a sleeveless knee-length dress", "red and white gingham cotton"
    out = tmp_path / "split"
    assert run(["--geometry-prompt", dress, "--texture-prompt", gingham, "--out", str(out), *FAST]) == 0
    rep = json.loads((out / "report.json").read_text())
    assert rep["geometry_prompt"] == dress and rep["texture_prompt"] == gingham and rep["prompt"] is None
    assert rep["texture"]["understood"]["pattern"] == "gingham"
    z = np.load(out / "latent.npz")["latent"]
    assert np.allclose(z, models.garment.latent_from_text(dress)) and not np.allclose(z, first.latent)
    assert preloaded == [("procedural", None)]


def test_sketch_gives_the_shape_and_the_prompt_the_texture(models):
    res = G.generate("blue denim", sketch=SKETCH, resolution=RES, models=models, texture_resolution=TEX)
    from wordrobe_lite.text.embedders.images import load_image

    t2g = models.garment
    assert np.allclose(res.latent, t2g.mapping.image_code(t2g.embed_picture(load_image(SKETCH))).z)
    assert res.report["geometry_prompt"] is None and res.report["texture_prompt"] == "blue denim"
    assert res.report["sketch"] == str(SKETCH.resolve()) and res.report["texture"]["understood"]["pattern"] == "denim"
    assert res.preview().shape[1] == 4 * 256      # sketch | front | back | 3/4


def test_prompts_file_writes_one_folder_each_and_a_sheet(preloaded, tmp_path):
    prompts = tmp_path / "prompts.txt"
    prompts.write_text("# two garments\na navy blue hoodie\n\nblack leather trousers\n")
    out = tmp_path / "many"
    assert run(["--prompts", str(prompts), "--out", str(out), *FAST]) == 0
    assert len(preloaded) == 1                       # the models load once
    subs = sorted(p.name for p in out.iterdir() if p.is_dir())
    assert subs == ["001-a-navy-blue-hoodie", "002-black-leather-trousers"]
    for s in subs:
        assert sorted(p.name for p in (out / s).iterdir()) == sorted(G.FILES)
    assert json.loads((out / subs[1] / "report.json").read_text())["prompt"] == "black leather trousers"
    from PIL import Image

    sheet = Image.open(out / "sheet.png")
    assert sheet.size == (2 * 2 * 160, 160 + 30)
    index = json.loads((out / "index.json").read_text())
    assert [r["folder"] for r in index["prompts"]] == subs
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


@pytest.mark.parametrize("argv, says", [
    (["", "--out", "{out}"], "empty"),
    (["!!! ??? 123", "--out", "{out}"], "no letters"),
    (["a dress " * 80, "--out", "{out}"], "characters"),
    (["a dress\x07", "--out", "{out}"], "control"),
    (["a dress", "--out", "{out}", "--resolution", "4"], "resolution"),
    (["a dress", "--out", "{out}", "--resolution", "100000"], "resolution"),
    (["a dress", "--out", "{out}", "--seed", "-1"], "seed"),
    (["a dress", "--out", "{out}", "--threads", "0"], "threads"),
    (["a dress", "--out", "{out}", "--sketch", "{tmp}/missing.png"], "does not exist"),
    (["a dress", "--out", "{out}", "--sketch", "{tmp}/notes.txt"], "not a readable image"),
    (["a dress", "--out", "{out}", "--sketch", str(SKETCH), "--geometry-prompt", "a skirt"], "not both"),
    (["--out", "{out}", "--texture-prompt", "red"], "no prompt"),
    (["a dress", "--out", "{out}", "--prompts", "{tmp}/notes.txt"], "not both"),
    (["--out", "{out}", "--prompts", "{tmp}/missing.txt"], "does not exist"),
    (["--out", "{out}", "--prompts", "{tmp}/bad_prompts.txt"], "line 2"),
    (["a dress", "--out", "{tmp}/notes.txt/garment"], "is a file"),
    (["a dress", "--out", "{tmp}/full"], "--overwrite"),
])
def test_bad_inputs_exit_2_with_one_line_and_write_nothing(argv, says, tmp_path, capsys, monkeypatch):
    _no_models(monkeypatch)
    (tmp_path / "notes.txt").write_text("not an image\n")
    (tmp_path / "bad_prompts.txt").write_text("a dress\n\x01\x02\n")
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "keep.txt").write_text("mine")
    before = _listing(tmp_path)
    argv = [a.format(out=tmp_path / "out", tmp=tmp_path) for a in argv]
    assert run(argv + ["--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("wordrobe generate: error:") and "\n" not in err and says in err, err
    assert _listing(tmp_path) == before
    assert (tmp_path / "full" / "keep.txt").read_text() == "mine"


def test_controlnet_without_weights_is_one_line_before_any_model_loads(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("WORDROBE_SD_MODEL", str(tmp_path / "no_weights"))
    monkeypatch.setattr("wordrobe_lite.text.garment.Text2Garment.load",
                        classmethod(lambda *a, **k: pytest.fail("the text models must not load first")))
    assert run(["a red dress", "--out", str(tmp_path / "out"), "--backend", "controlnet", "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert "weights not found" in err and "--backend procedural" in err and "\n" not in err
    assert _listing(tmp_path) == []


def test_a_failure_midway_leaves_nothing_and_overwrite_replaces(first, preloaded, tmp_path, capsys, monkeypatch):
    calls = []

    def flaky(prompt, **kw):
        calls.append(prompt)
        if len(calls) == 2:
            raise ValueError("the decoded surface is empty (the UDF never gets close to 0)")
        return first

    monkeypatch.setattr(G, "generate", flaky)
    prompts = tmp_path / "p.txt"
    prompts.write_text("a tee\na dress\na skirt\n")
    out = tmp_path / "deep" / "many"
    assert run(["--prompts", str(prompts), "--out", str(out), *FAST]) == 2
    assert "prompt 002 ('a dress')" in capsys.readouterr().err and len(calls) == 2
    assert _listing(tmp_path) == ["p.txt"]           # no half-written folder, no temporary, no parent left
    old = tmp_path / "old"
    old.mkdir()
    (old / "stale.txt").write_text("x")
    monkeypatch.setattr(G, "generate", lambda prompt, **kw: first)
    assert run(["a tee", "--out", str(old), *FAST]) == 2        # not without --overwrite
    assert run(["a tee", "--out", str(old), "--overwrite", *FAST]) == 0
    assert sorted(p.name for p in old.iterdir()) == sorted(G.FILES)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old", "p.txt"]


def test_prepare_geometry_keeps_the_openings_and_drops_specks(fakes):
    tube = fakes.tube().subdivide().subdivide()
    speck = trimesh.creation.icosphere(subdivisions=1, radius=0.005)
    speck.apply_translation((0, 2.0, 0))
    mesh = trimesh.util.concatenate([tube, speck])
    from wordrobe_lite.geometry.topology import boundary_loops

    out, info = G.prepare_geometry(mesh, max_faces=3000)
    assert info["components_dropped"] == 1 and len(out.faces) < 0.5 * len(tube.faces)
    loops_in, loops_out = boundary_loops(G.prepare_geometry(tube, None)[0]), boundary_loops(out)
    # every boundary vertex kept
    assert len(loops_in) == 2 and sorted(map(len, loops_out)) == sorted(map(len, loops_in))
    assert abs(out.area - tube.area) / tube.area < 0.01
    stats = G.mesh_statistics(out)
    assert stats["boundary_loops"] == 2 and stats["watertight"] is False and stats["components"] == 1


def test_models_and_requests_are_checked(models):
    with pytest.raises(ValueError, match="backend"):
        G.generate(PROMPT, models=models, backend="controlnet")
    with pytest.raises(ValueError, match="embedder"):
        G.generate(PROMPT, models=models, embedder="clip")
    with pytest.raises(ValueError, match="unknown texture backend"):
        G.generate(PROMPT, models=models, backend="dalle")
    assert (cmd.BACKENDS, cmd.RESOLUTION_RANGE, cmd.TEXTURE_RESOLUTION) == (G.BACKENDS, G.RESOLUTION_RANGE,
                                                                           G.TEXTURE_RESOLUTION)
    req, pic = G.check_request(None, "a skirt", "red plaid")
    assert pic is None and req.title == "shape: a skirt | texture: red plaid"


def test_prepare_geometry_closes_pinholes_but_no_opening(fakes):
    """A decoded UDF that misses zero over a few cm leaves a pinhole; the garment keeps its real openings."""
    tube = fakes.tube().subdivide().subdivide()
    c = tube.triangles_center
    # punch a pinhole of about 3 cm through the side of the tube (radius 0.11-0.16 m: openings ~0.7-1.0 m)
    hole = np.linalg.norm(c - (0.0, 1.1, c[:, 2].max()), axis=1) < 0.015
    punched = trimesh.Trimesh(tube.vertices, tube.faces[~hole], process=False)
    from wordrobe_lite.geometry.topology import boundary_loops

    assert len(boundary_loops(punched)) == 3
    out, info = G.prepare_geometry(punched, None)
    assert info["holes_filled"] == 1 and len(boundary_loops(out)) == 2
    assert abs(out.area - tube.area) / tube.area < 0.01
    # the fan follows the winding: the filled surface stays consistently oriented (every edge shared twice
    # is traversed once each way)
    e = np.asarray(out.faces)[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    assert len({tuple(x) for x in e.tolist()}) == len(e)
    # the tube's own openings are never closed
    out2, info2 = G.prepare_geometry(tube, None)
    assert info2["holes_filled"] == 0 and len(boundary_loops(out2)) == 2


def test_everyday_words_come_back_as_their_garment_and_odd_words_are_warned_about(models, tmp_path, capsys):
    """The retrieval prior keeps a prompt among the training garments of one category: "a pair of jeans" is
    trousers with parted legs (not the webbed mean of trousers and skirts the paper's MLP_map gives), and a word
    for something the categories cannot make gets a warning that names the nearest garment."""
    from wordrobe_lite.garments.measure import shape_attributes

    res = G.generate("a pair of jeans", resolution=64, models=models, texture_resolution=TEX)
    cats = {g["category"] for g in res.report["prior"]["garments"]}
    assert res.report["prior"]["mode"] == "retrieval" and cats <= {"pants_straight_sides", "wb_pants_straight"}
    assert shape_attributes(res.decoded)["kind"] == "trousers"
    paper = G.generate("a pair of jeans", resolution=64, models=models, texture_resolution=TEX, prior="none")
    assert paper.report["prior"]["garments"] == [] and not np.allclose(paper.latent, res.latent)
    assert run(["a red bikini", "--out", str(tmp_path / "b"), *FAST]) == 0
    assert "'bikini' is not a garment this model can make" in capsys.readouterr().out
    assert "the nearest is a crop top" in json.loads((tmp_path / "b" / "report.json").read_text())["warnings"][0]


def test_a_prompt_naming_no_garment_gets_the_default_garment_and_says_so(models, tmp_path, capsys):
    """"something red" is a red t-shirt, not whatever training caption lies nearest; nonsense says which words
    were not understood; the report records the text the shape came from."""
    from wordrobe_lite.text.reading import DEFAULT_GARMENT

    red = G.generate("something red", resolution=64, models=models, texture_resolution=TEX)
    tee = G.generate(DEFAULT_GARMENT, resolution=64, models=models, texture_resolution=TEX)
    assert red.report["shape"] == {"shape_prompt": DEFAULT_GARMENT, "default_shape": True}
    assert np.allclose(red.latent, tee.latent) and "default garment" in red.report["warnings"][0]
    assert tee.report["shape"]["default_shape"] is False and tee.report["warnings"] == []
    assert run(["xkcd blorp quux", "--out", str(tmp_path / "n"), *FAST]) == 0
    out = capsys.readouterr().out
    assert "'blorp'" in out and "English" in out


def test_a_garment_missing_what_the_words_ask_is_mended_and_the_report_says_so(models, tmp_path, capsys):
    """"strappy" asks for no sleeves: the retrieved dress decodes with long ones, so generate removes them with
    the edit directions and records it; --no-check keeps the garment as decoded; what cannot be mended is a
    warning."""
    from wordrobe_lite.garments.measure import shape_attributes

    prompt = "a strappy bodycon wedding dress"
    res = G.generate(prompt, resolution=RES, models=models, texture_resolution=TEX)
    chk = res.report["check"]
    assert chk["measured"]["sleeve"] == "long" and chk["final"]["sleeve"] == "none"
    assert [e["edit"] for e in chk["edits"]] == ["remove the sleeves"] and "check" in res.report["timings"]
    assert shape_attributes(res.decoded)["sleeve"] == "none"
    plain = G.generate(prompt, resolution=RES, models=models, texture_resolution=TEX, check=False)
    assert plain.report["check"] is None and shape_attributes(plain.decoded)["sleeve"] == "long"
    assert run(["a flared cap-sleeved maxi dress", "--out", str(tmp_path / "c"), *FAST]) == 0
    assert "the words ask for short sleeves; the garment has long sleeves" in capsys.readouterr().out
