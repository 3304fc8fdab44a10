"""The studio's callbacks (wordrobe_lite.studio), without a browser: the shipped models, loaded once for the module,
one generated garment (48 cells, 128 texels) that every test starts from."""
from __future__ import annotations

import io
import re
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
import trimesh

from wordrobe_lite import studio as S

PROMPT = "a red silk sleeveless knee-length dress"
PROMPT_B = "a pair of full-length trousers"
SKIRT = "a grey cotton knee-length skirt"


@pytest.fixture(scope="module")
def generated():
    """A Studio that has generated `PROMPT` (its models are the process-wide `cached_models`)."""
    st = S.Studio(resolution=48, texture_resolution=128)
    assert st.generate(PROMPT), st.message
    return st


@pytest.fixture
def st(generated):
    """A fresh Studio on the same models, showing the generated garment (tests may change its state freely)."""
    s = S.Studio(models=generated.models, resolution=48, texture_resolution=128)
    s.use(generated.base)
    return s


def test_generate_reports_the_prompt(generated):
    res = generated.current
    assert generated.ok and "generated" in generated.message
    assert res is generated.base and generated.operation == "generate"
    text = S.report_text(res.report)
    assert PROMPT in text and "decode" in text and f"{res.report['mesh']['faces']} faces" in text
    assert res.report["resolution"] == 48 and res.texture.shape == (128, 128, 3)


def test_bad_input_is_a_message_not_a_traceback(st):
    shown = st.current
    for bad in ("", "   ", "12345"):
        assert st.generate(bad) is False
        assert st.message.startswith("could not generate:") and "prompt" in st.message
        assert st.current is shown                      # the garment on screen stays
    assert not st.edit("longer", k=0) and "k must be" in st.message
    assert not st.move_along([0.0, 1.0]) and "slider values" in st.message
    assert not st.interpolate(PROMPT_B, 1.5) and "alpha" in st.message
    empty = S.Studio(models=st.models)
    assert not empty.edit("longer") and "Generate first" in empty.message
    assert not empty.retexture("blue denim") and "Generate first" in empty.message
    with pytest.raises(ValueError, match="Generate first"):
        empty.glb_bytes()


def test_edit_changes_only_k_dimensions(st):
    base = st.base
    assert st.edit("longer", k=3, amount=1.0, w=0.5, method="clip"), st.message
    changed = np.flatnonzero(st.current.latent != base.latent)
    expected = st.edit_latent("longer", k=3, amount=1.0, w=0.5)
    assert 0 < len(changed) <= 3 and set(changed) <= set(expected.dims.tolist())
    np.testing.assert_array_equal(st.current.latent, expected.z)
    assert st.operation == "edit" and st.current.report["studio"]["k"] == 3
    assert st.current.report["studio"]["method"] == "clip"
    assert "'longer'" in S.report_text(st.current.report) and "CLIP arithmetic" in S.report_text(st.current.report)
    assert st.edit("tighter waist", k=3), st.message      # not a direction phrase: CLIP arithmetic in auto
    assert st.current.report["studio"]["method"] == "clip" and st.edit_method("tighter waist") == "clip"
    assert st.base is base                              # shape controls still start from the generated garment


def test_retexture_keeps_the_geometry(st):
    before = st.current
    assert st.retexture("blue denim with white stripes"), st.message
    after = st.current
    assert after.geometry is before.geometry
    np.testing.assert_array_equal(after.mesh.vertices, before.mesh.vertices)
    np.testing.assert_array_equal(after.mesh.faces, before.mesh.faces)
    assert not np.array_equal(after.texture, before.texture)
    assert after.report["texture_prompt"] == "blue denim with white stripes"
    assert "decode" in after.report["timings"] and "generate" in after.report["timings"]


def test_interpolation_ends_are_the_two_prompts(st):
    z_b = st.t2g.latent_from_text(PROMPT_B)
    np.testing.assert_array_equal(st.interpolation_latent(PROMPT_B, 0.0), st.base.latent)
    np.testing.assert_allclose(st.interpolation_latent(PROMPT_B, 1.0), z_b, atol=1e-12)
    assert st.interpolate(PROMPT_B, 0.0) and st.current.geometry is st.base.geometry   # no decoding needed
    assert st.interpolate(PROMPT_B, 1.0), st.message
    np.testing.assert_allclose(st.current.latent, z_b, atol=1e-12)
    assert st.current.report["studio"]["alpha"] == 1.0


def test_principal_directions_at_zero_give_the_base(st):
    dirs, sigma, share = st.directions, st.sigma, st.share
    np.testing.assert_allclose(dirs @ dirs.T, np.eye(len(dirs)), atol=1e-9)
    assert np.all(np.diff(sigma) <= 0) and 0 < share.sum() <= 1
    np.testing.assert_array_equal(st.direction_latent([0.0] * len(dirs)), st.base.latent)
    np.testing.assert_allclose(st.direction_latent([1.0] + [0.0] * (len(dirs) - 1)) - st.base.latent,
                               sigma[0] * dirs[0], atol=1e-12)
    assert st.move_along([0.0] * len(dirs)), st.message
    np.testing.assert_array_equal(st.current.latent, st.base.latent)
    assert st.current.geometry is st.base.geometry


def test_keep_makes_the_current_garment_the_base(st):
    assert st.edit("sleeveless", k=2)
    edited = st.current
    assert st.keep() and st.base is edited
    assert st.move_along([0.0] * len(st.directions))
    np.testing.assert_array_equal(st.current.latent, edited.latent)


def test_glb_bytes_load_back(st):
    data = st.glb_bytes()
    assert data == st.current.files()[0]["garment.glb"]          # what Result.write saves
    scene = trimesh.load(io.BytesIO(data), file_type="glb")
    (mesh,) = scene.geometry.values()
    assert len(mesh.vertices) == len(st.current.mesh.vertices) and len(mesh.faces) == len(st.current.mesh.faces)
    assert st.glb_filename().endswith(".glb") and "dress" in st.glb_filename()
    assert 'download="' in S.glb_link_html(data) and "base64," in S.glb_link_html(data)


def test_app_wires_the_callbacks(st):
    pytest.importorskip("ipywidgets")
    app = S.build_app(st)
    assert PROMPT in app.report.value and "data:model/gltf-binary;base64," in app.download.value
    assert app.viewer_box.children                      # a 3D view of the garment
    app.prompt.value = "   "
    app.generate_button.click()
    assert "prompt is empty" in app.status.value and app.progress.bar_style == "danger"
    assert not any(c.disabled for c in app.controls)    # controls come back after the step
    if "plotly" in S.available_viewers():
        app.viewer_choice.value = "plotly"
        assert type(app.viewer_box.children[0]).__name__ == "FigureWidget"
    app.texture_prompt.value = "green wool"
    app.retexture_button.click()
    assert st.ok and "green wool" in app.report.value


def test_vertex_colours_sample_the_texture():
    tex = np.zeros((4, 4, 3), np.uint8)
    tex[:2] = 200                                      # row 0 (top) is v = 1
    mesh = trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]], process=False)
    mesh.visual = trimesh.visual.TextureVisuals(uv=np.array([[0.1, 0.05], [0.9, 0.05], [0.1, 0.95]]))
    col = S.vertex_colours(mesh, tex)
    assert col.shape == (3, 3) and col[2, 0] == 200 and col[0, 0] == 0


def _hem(result) -> float:
    """The lowest point of the decoded garment (metres, y up): a skirt's hem."""
    return float(np.asarray(result.geometry.vertices)[:, 1].min())


def test_direction_edit_lowers_the_hem_of_a_skirt(generated):
    st = S.Studio(models=generated.models, resolution=48, texture_resolution=128)
    assert st.generate(SKIRT), st.message
    base = st.base
    assert st.edit_method("longer") == "directions" and st.edit_method("make it a bit longer") == "directions"
    assert st.edit("longer", amount=1.0), st.message
    op = st.current.report["studio"]
    assert op["method"] == "directions" and op["edit"] == "longer" and op["group"] == "skirt"
    assert _hem(st.current) < _hem(base) - 0.05, (_hem(base), _hem(st.current))   # one step: ~0.15 m of hem
    assert "attribute direction" in st.message and "latent attribute direction" in S.report_text(st.current.report)
    # the amount slider scales the step; "shorter" raises the hem
    full, half = st.direction_edit_latent("longer", 1.0), st.direction_edit_latent("longer", 0.5)
    np.testing.assert_allclose(half.step, 0.5 * full.step, atol=1e-12)
    assert st.edit("shorter", amount=1.0) and _hem(st.current) > _hem(base)
    assert st.base is base                              # direction edits start from the base too


def test_an_edit_that_does_not_apply_is_a_message(st):
    shown = st.current
    assert st.edit("add a hood") is False               # a hood on a dress
    assert st.message.startswith("could not edit:") and "does not apply to this garment" in st.message
    assert "edits that apply" in st.message and "\n" not in st.message
    assert st.current is shown and st.operation == "generate"
    assert not st.edit("tighter waist", method="directions") and "not one of the direction edits" in st.message
    assert not st.edit("longer", method="sideways") and "unknown edit method" in st.message
    pytest.importorskip("ipywidgets")
    app = S.build_app(st)
    app.feature.value = "add a hood"
    app.edit_button.click()
    assert "does not apply" in app.status.value and "internal error" not in app.status.value
    assert app.progress.bar_style == "danger" and not any(c.disabled for c in app.controls)


def _hide_newton(monkeypatch):
    """Make ``import newton`` / ``import warp`` fail, as without the [sim] extra."""
    for name in ("newton", "warp"):
        monkeypatch.setitem(sys.modules, name, None)


def test_drape_without_the_simulator_says_what_to_install(st, monkeypatch):
    _hide_newton(monkeypatch)
    shown = st.current
    assert st.drape() is False
    assert st.message.startswith("could not drape:") and "pip install" in st.message and "[sim]" in st.message
    assert "Traceback" not in st.message and "\n" not in st.message
    assert st.current is shown
    assert st.edit("longer"), st.message                 # the rest of the studio is unaffected
    pytest.importorskip("ipywidgets")
    app = S.build_app(st)
    app.drape_button.click()
    assert "pip install" in app.status.value and "internal error" not in app.status.value
    assert app.progress.bar_style == "danger" and not any(c.disabled for c in app.controls)


def test_the_install_hint_names_the_sim_extra():
    extra = tomllib.loads((Path(__file__).resolve().parents[1] / "pyproject.toml").read_text())
    assert sorted(extra["project"]["optional-dependencies"]["sim"]) == sorted(S.SIM_PACKAGES.split())


def test_tiny_drape(st):
    pytest.importorskip("newton", reason="newton (the optional [sim] extra) is not installed")
    pytest.importorskip("warp", reason="warp-lang (the optional [sim] extra) is not installed")
    before = st.current
    assert st.drape(), st.message
    after = st.current
    assert st.operation == "drape" and S._draped(after)
    assert np.array_equal(after.mesh.faces, before.mesh.faces) and len(after.mesh.vertices) == len(before.mesh.vertices)
    np.testing.assert_array_equal(after.mesh.visual.uv, before.mesh.visual.uv)
    assert not np.allclose(after.mesh.vertices, before.mesh.vertices)    # the cloth moved
    d = after.report["studio"]["drape"]
    assert d["preset"] == S.DRAPE_PRESET and d["frames"] >= 1 and np.isfinite(d["p99_depth_m"])
    assert re.search(r"p99 penetration [0-9.]+ mm, p99 stretch [0-9.]+ %", st.message)
    assert "wall" in st.message and ("settled at" in st.message or "not settled" in st.message)
    assert "drape" in S.report_text(after.report) and st.glb_filename().endswith("-draped.glb")
    assert st.drape() and st.current.mesh.vertices.shape == after.mesh.vertices.shape   # drapes the garment again
