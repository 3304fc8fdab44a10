"""The notebooks' lesson helpers: step timers and FLOP counts (viz.timing), the MeshUDF figures' exact bowl and
grid slices (viz.meshing_figures), the decode cache and the x = 0 field slices (viz.latent_figures)."""
from __future__ import annotations

from types import SimpleNamespace

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
import torch  # noqa: E402
import trimesh  # noqa: E402

from wordrobe_lite import config  # noqa: E402
from wordrobe_lite.latent.models import GarmentUDF  # noqa: E402
from wordrobe_lite.meshing import extract_mesh, refine_threshold  # noqa: E402
from wordrobe_lite.viz import latent_figures, meshing_figures, timing  # noqa: E402
from wordrobe_lite.viz.notebook import tile  # noqa: E402


def fake_clock(step=0.5):
    t = [0.0]

    def clock():
        t[0] += step
        return t[0]

    return clock


def test_timer_accumulates_named_steps(capsys):
    timer = timing.Timer(clock=fake_clock(0.5))
    with timer("encode"):
        pass
    with timer("encode"):
        pass
    with timer("decode"):
        pass
    assert timer.steps == {"encode": 1.0, "decode": 0.5}
    assert timer.total == 1.5
    assert "[time] decode: 0.5 s" in capsys.readouterr().out
    summary = timer.summary().splitlines()
    assert summary[0].startswith("encode") and summary[-1].split()[-2] == "1.5"


def test_timer_records_a_step_that_raises():
    timer = timing.Timer(verbose=False, clock=fake_clock(1.0))
    with pytest.raises(RuntimeError), timer("boom"):
        raise RuntimeError
    assert timer.steps == {"boom": 1.0}


def test_best_time_takes_the_minimum_and_no_autograd():
    calls = []

    def fn():
        calls.append(torch.is_grad_enabled())
        return torch.ones(2, requires_grad=True) * 2

    out, t = timing.best_time(fn, repeats=3, clock=fake_clock(0.25))
    assert calls == [False] * 3 and t == 0.25 and not out.requires_grad


def test_best_time_backward_returns_detached_output():
    w = torch.ones(3, requires_grad=True)
    out, t = timing.best_time_backward(lambda: w * 2, repeats=2)
    assert not out.requires_grad and torch.equal(out, torch.full((3,), 2.0)) and t >= 0
    assert torch.equal(w.grad, torch.full((3,), 4.0))          # two backward passes accumulated


def test_count_flops_of_a_matrix_product():
    lin = torch.nn.Linear(8, 4, bias=False)
    assert timing.count_flops(lambda: lin(torch.zeros(5, 8))) == 2 * 5 * 8 * 4


def test_bowl_distance_and_gradient():
    bowl = meshing_figures.Bowl(radius=0.5, centre=(0.0, 0.0, 0.0))
    p = np.array([[0.0, -0.5, 0.0],      # on the bottom of the bowl
                  [0.0, -0.8, 0.0],      # below it
                  [0.0, 0.0, 0.0],       # the centre: 0.5 from every point of the rim and of the bowl
                  [0.5, 0.3, 0.0]])      # above the rim
    d, g = bowl.distance_and_grad(p)
    np.testing.assert_allclose(d, [0.0, 0.3, 0.5, 0.3], atol=1e-12)
    np.testing.assert_allclose(g[1], [0, -1, 0], atol=1e-12)
    np.testing.assert_allclose(g[3], [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(g[[0, 1, 3]], axis=1), 1.0)
    assert bowl.area == pytest.approx(2 * np.pi * 0.25)


def synthetic_info(n=9):
    """A MeshingInfo-like object: vertex grids of n^3, cells of (n-1)^3, one level."""
    i = np.arange(n)
    udf = np.abs(i[None, None, :] - n // 2).astype(np.float32) * np.ones((n, n, 1), np.float32)
    cubes = np.zeros((n - 1,) * 3, bool)
    cubes[:, :, n // 2 - 1:n // 2 + 1] = True
    signs = np.sign(i[None, None, :] - n // 2 + 0.5).astype(np.int8) * np.ones((n, n, 1), np.int8)
    return SimpleNamespace(voxel_size=0.25, origin=np.array([-1.0, -1.0, -1.0]), shape=(n, n, n), levels=[n - 1],
                           udf=udf, pseudo_signs=signs, candidate_cubes=cubes, evaluations_per_level=[n ** 3])


def test_plane_slice_axes_and_positions():
    info = synthetic_info()
    s = meshing_figures.plane_slice(info, axis=1, value=0.0, horiz=2, vert=0)
    assert s["udf"].shape == (9, 9) and s["cells"].shape == (8, 8)
    np.testing.assert_array_equal(s["udf"][0], np.abs(np.arange(9) - 4))    # columns run along z (horiz)
    np.testing.assert_allclose(s["pts"][..., 1], 0.0)                       # the plane y = 0
    np.testing.assert_allclose(s["pts"][0, :, 2], -1 + 0.25 * np.arange(9))
    assert s["cells"][:, 3:5].all() and not s["cells"][:, :3].any()
    assert s["ext_v"] == pytest.approx((-1.125, 1.125, -1.125, 1.125))
    t = meshing_figures.plane_slice(info, axis=1, value=0.0, horiz=0, vert=2)  # transposed
    np.testing.assert_array_equal(t["udf"], s["udf"].T)


def test_refined_cells_one_level_is_dense():
    info = synthetic_info()
    assert meshing_figures.refined_cells(info).all()
    assert meshing_figures.evaluations_line(info) == "UDF evaluations per level: 8^3: 729 of 729 (100%)"


def test_refined_cells_match_the_refine_threshold():
    bowl = meshing_figures.Bowl(radius=0.6, centre=np.array([0.27, -0.19, 0.31]) * 2 / 64)  # notebook 01's bowl
    _, info = extract_mesh(bowl.udf, resolution=64, grad_fn=bowl.grad, return_info=True)
    assert info.levels == [32, 64]
    refined = meshing_figures.refined_cells(info)
    assert refined.shape == info.candidate_cubes.shape
    assert refined[info.candidate_cubes].all()               # every candidate cube was evaluated at 64^3
    assert 0 < refined.mean() < 0.5                          # and most of the empty space was not
    h = info.voxel_size
    centres = info.origin + h * (np.argwhere(np.ones(refined.shape, bool)) + 0.5)
    far = bowl.udf(centres) > refine_threshold(2 * h) + 2 * h * np.sqrt(3)   # every coarse corner above it
    assert far.any() and not refined.reshape(-1)[far].any()


def test_tile_marks_empty_meshes():
    box = trimesh.creation.box()
    assert tile("a", box) == ("a", box)
    assert tile("b", trimesh.Trimesh()) == ("b (empty)", None)


class CountingSpace:
    def __init__(self):
        self.calls = 0

    def decode(self, z, resolution=128, level=None):
        self.calls += 1
        return trimesh.creation.box(extents=(0.2 + float(z[0]), 0.4, 0.1))


def test_cached_decoder_decodes_each_code_once():
    space = CountingSpace()
    memo = latent_figures.CachedDecoder(space, resolution=32)
    a = memo.decode(np.zeros(3))
    assert memo.decode(np.zeros(3)) is a and space.calls == 1
    memo.decode(np.zeros(3), resolution=48)
    memo.decode(np.array([0.1, 0, 0]))
    assert space.calls == 3


def test_front_view_of_an_empty_mesh_is_white():
    img = latent_figures.front_view(trimesh.Trimesh(), size=16)
    assert img.shape == (16, 16, 3) and (img == 255).all()


def test_level_slices_are_udfs_of_the_two_levels():
    torch.manual_seed(0)
    model = GarmentUDF(config.LatentConfig.tiny()).eval()
    bounds = np.array([[-0.3, 0.8, -0.2], [0.3, 1.4, 0.2]])
    s = latent_figures.level_slices(model, np.zeros(model.latent_dim), bounds, n=12)
    assert s["udf_fine"].shape == (12, 12)
    assert 0 <= s["udf_coarse"].min() and s["udf_fine"].max() <= model.udf_clip + 1e-6
    np.testing.assert_allclose(s["logit_fine"], s["logit_coarse"], atol=1e-6)   # the fine residual starts at zero
    assert s["extent"][0] < s["extent"][1] and s["extent"][2] < s["extent"][3]


def test_project_front_view_is_x_right_y_up():
    from wordrobe_lite.viz.garment_figures import project

    u, v = project([[0.3, 1.2, -0.4]], "front")
    assert u[0] == pytest.approx(0.3) and v[0] == pytest.approx(1.2)


def test_expected_loops_follow_the_parts():
    from wordrobe_lite.viz.garment_figures import expected_loops

    assert [expected_loops(c) for c in ("tee", "skirt_2_panels", "pants_straight_sides", "jumpsuit")] == [4, 2, 3, 5]
    assert expected_loops("jacket") == 3                      # the front opening joins neckline and hem


def test_slice_grid_covers_the_mesh_on_its_plane():
    from wordrobe_lite.viz.garment_figures import slice_grid

    box = trimesh.creation.box(extents=(0.4, 0.8, 0.2))
    pts, shape, ext, step = slice_grid(box, axis=2, offset=0.05, pad=0.1, px=20)
    assert len(pts) == shape[0] * shape[1]
    np.testing.assert_allclose(pts[:, 2], 0.05)
    assert step == pytest.approx(1.0 / 20)                   # the longer side: 0.8 + 2 * 0.1
    assert ext[0] == pytest.approx(-0.3) and ext[2] == pytest.approx(-0.5) and ext[3] >= 0.5 - 1e-9
    side, _, _, _ = slice_grid(box, axis=0, px=10)
    np.testing.assert_allclose(side[:, 0], 0.0)


def test_to_uv_places_texel_values():
    from wordrobe_lite.viz.texture_figures import to_uv

    texels = SimpleNamespace(index=np.array([0, 5, 8]))
    img = to_uv(np.array([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]]), texels, 3, np.nan)
    assert img.shape == (3, 3, 2)
    np.testing.assert_array_equal(img[1, 2], [3.0, 4.0])
    np.testing.assert_array_equal(img[2, 2], [5.0, 6.0])
    assert np.isnan(img[0, 1]).all()
