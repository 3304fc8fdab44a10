"""MeshUDF-style extraction on analytic UDFs with exact gradients (and a real garment)."""
from __future__ import annotations

import warnings

import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree

from wordrobe_lite.meshing import (MeshingConfig, UDFFunction, candidate_cubes, candidate_graph, evaluate_grid,
                                   extract_mesh, grid_layout, march_shared_signs, marching_cubes_step,
                                   pseudo_signs_bfs)
from wordrobe_lite.geometry.mesh import sample_surface
from wordrobe_lite.geometry.topology import boundary_loops as _boundary_loops, face_components
from wordrobe_lite.geometry.udf import unsigned_distance

RES = 64
H = 2.0 / RES  # voxel size in the default bounds [-1, 1]^3


# --------------------------------------------------------------------------------------
# analytic open surfaces: exact distances and exact gradients (grad udf, away from surface)


def _unit(v):
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)


def _side(d, zero_sign):
    """Sign used for the gradient of |d|: at d == 0 pick +1, or 0 (no gradient) if asked."""
    return np.where(d > 0, 1.0, np.where(d < 0, -1.0, zero_sign))


def _ring(p, radius, z0):
    """Distance and gradient to the circle rho = radius in the plane z = z0."""
    rho = np.hypot(p[:, 0], p[:, 1])
    radial = np.stack([p[:, 0], p[:, 1], np.zeros(len(p))], 1) / np.maximum(rho, 1e-12)[:, None]
    dr, dz = rho - radius, p[:, 2] - z0
    return np.hypot(dr, dz), _unit(radial * dr[:, None] + np.array([0.0, 0.0, 1.0]) * dz[:, None])


class Disc:
    """Disc of radius R in the plane z = z0, normal +z."""

    def __init__(self, radius=0.6, z0=0.0, zero_sign=1.0):
        self.r, self.z0, self.zs = radius, z0, zero_sign
        self.area = np.pi * radius**2
        self.loops, self.components = 1, 1

    def both(self, p):
        p = np.asarray(p, float)
        rho = np.hypot(p[:, 0], p[:, 1])
        dz = p[:, 2] - self.z0
        d, g = _ring(p, self.r, self.z0)
        inside = rho <= self.r
        g[inside] = np.array([0.0, 0.0, 1.0]) * _side(dz[inside], self.zs)[:, None]
        return np.where(inside, np.abs(dz), d), g

    def udf(self, p):
        return self.both(p)[0]

    def grad(self, p):
        return self.both(p)[1]

    def sample(self, n, rng, margin=0.0):
        r = (self.r - margin) * np.sqrt(rng.random(n))
        t = 2 * np.pi * rng.random(n)
        return np.stack([r * np.cos(t), r * np.sin(t), np.full(n, self.z0)], 1)

    def area_range(self, h):
        """Open boundaries may recede by up to a voxel or overshoot by half a voxel."""
        return np.pi * (self.r - h) ** 2, np.pi * (self.r + 0.5 * h) ** 2


class Hemisphere:
    """Lower half (z <= 0) of the sphere of radius R centred at the origin (one rim)."""

    def __init__(self, radius=0.6, zero_sign=1.0):
        self.r, self.zs = radius, zero_sign
        self.area = 2 * np.pi * radius**2
        self.loops, self.components = 1, 1

    def both(self, p):
        p = np.asarray(p, float)
        n = np.linalg.norm(p, axis=1)
        d_s, g_s = np.abs(n - self.r), _unit(p) * _side(n - self.r, self.zs)[:, None]
        d_r, g_r = _ring(p, self.r, 0.0)
        low = p[:, 2] <= 0
        return np.where(low, d_s, d_r), np.where(low[:, None], g_s, g_r)

    def udf(self, p):
        return self.both(p)[0]

    def grad(self, p):
        return self.both(p)[1]

    def sample(self, n, rng, margin=0.0):
        v = _unit(rng.normal(size=(n, 3)))
        v[:, 2] = -np.abs(v[:, 2])
        v = v[v[:, 2] < -margin / self.r]
        return v * self.r

    def area_range(self, h):
        return 2 * np.pi * self.r * (self.r - h), 2 * np.pi * self.r * (self.r + 0.5 * h)


class Cylinder:
    """Open cylinder: radius R around the z axis, |z| <= L/2 (two rims)."""

    def __init__(self, radius=0.5, length=1.0, zero_sign=1.0):
        self.r, self.l, self.zs = radius, length, zero_sign
        self.area = 2 * np.pi * radius * length
        self.loops, self.components = 2, 1

    def both(self, p):
        p = np.asarray(p, float)
        rho = np.hypot(p[:, 0], p[:, 1])
        radial = np.stack([p[:, 0], p[:, 1], np.zeros(len(p))], 1) / np.maximum(rho, 1e-12)[:, None]
        d_s, g_s = np.abs(rho - self.r), radial * _side(rho - self.r, self.zs)[:, None]
        d_r, g_r = _ring(p, self.r, np.where(p[:, 2] > 0, self.l / 2, -self.l / 2))
        side = np.abs(p[:, 2]) <= self.l / 2
        return np.where(side, d_s, d_r), np.where(side[:, None], g_s, g_r)

    def udf(self, p):
        return self.both(p)[0]

    def grad(self, p):
        return self.both(p)[1]

    def sample(self, n, rng, margin=0.0):
        t = 2 * np.pi * rng.random(n)
        z = (rng.random(n) - 0.5) * (self.l - 2 * margin)
        return np.stack([self.r * np.cos(t), self.r * np.sin(t), z], 1)

    def area_range(self, h):
        return 2 * np.pi * self.r * (self.l - 2 * h), 2 * np.pi * self.r * (self.l + h)


class TwoSheets:
    """Two parallel discs ``gap`` apart (a few voxels): must not merge or double up."""

    def __init__(self, gap, radius=0.6, z0=0.0):
        self.a, self.b = Disc(radius, z0 - gap / 2), Disc(radius, z0 + gap / 2)
        self.area = 2 * self.a.area
        self.loops, self.components = 2, 2

    def both(self, p):
        da, ga = self.a.both(p)
        db, gb = self.b.both(p)
        first = da <= db
        return np.where(first, da, db), np.where(first[:, None], ga, gb)

    def udf(self, p):
        return self.both(p)[0]

    def grad(self, p):
        return self.both(p)[1]

    def sample(self, n, rng, margin=0.0):
        return np.vstack([self.a.sample(n // 2, rng, margin), self.b.sample(n - n // 2, rng, margin)])

    def area_range(self, h):
        lo, hi = self.a.area_range(h)
        return 2 * lo, 2 * hi


def _n_components(mesh):
    return len(np.unique(face_components(mesh, "edge")))


def _check_surface(mesh, shape, h):
    """Area, topology (no double layers, no holes, right loops) and two-sided Hausdorff."""
    lo, hi = shape.area_range(h)
    assert lo <= mesh.area <= hi, (mesh.area, lo, hi, shape.area)
    loops = _boundary_loops(mesh)
    assert len(loops) == shape.loops, [len(loop) for loop in loops]
    assert _n_components(mesh) == shape.components
    # mesh -> truth: vertices and samples on the faces
    pts = np.vstack([mesh.vertices, sample_surface(mesh, 20000, 1)[0]])
    assert shape.udf(pts).max() < h
    # truth -> mesh, away from the (receding) open boundary
    truth = shape.sample(20000, np.random.default_rng(0), margin=1.5 * h)
    dense = np.vstack([mesh.vertices, sample_surface(mesh, 200000, 2)[0]])
    assert cKDTree(dense).query(truth)[0].max() < h


# a quarter-voxel shift so that no grid vertex lies exactly on the surfaces
OFF = np.array([0.27, -0.19, 0.31]) * H


def _shifted(shape):
    return (lambda p: shape.udf(np.asarray(p) - OFF)), (lambda p: shape.grad(np.asarray(p) - OFF))


@pytest.mark.parametrize("shape", [Disc(), Hemisphere(), Cylinder(), TwoSheets(gap=3 * H)],
                         ids=["disc", "hemisphere", "cylinder", "two_sheets_3_voxels"])
def test_analytic_open_surfaces(shape):
    f, g = _shifted(shape)
    mesh, info = extract_mesh(f, resolution=RES, grad_fn=g, return_info=True)
    _check_surface(mesh.copy().apply_translation(-OFF), shape, H)
    assert info.n_candidate_cubes > 0 and info.evaluations < info.dense_evaluations


@pytest.mark.parametrize("shape", [Cylinder(zero_sign=0.0), Disc(zero_sign=0.0), TwoSheets(gap=4 * H)],
                         ids=["cylinder", "disc", "two_sheets_4_voxels"])
def test_surfaces_through_grid_vertices_with_zero_gradient(shape):
    # vertices exactly on the surface get a zero gradient (as normalize(q - closest) does)
    mesh = extract_mesh(shape.udf, resolution=RES, grad_fn=shape.grad)
    _check_surface(mesh, shape, H)


def test_two_sheets_two_and_a_half_voxels_apart():
    shape = TwoSheets(gap=2.5 * H)
    f, g = _shifted(shape)
    mesh = extract_mesh(f, resolution=RES, grad_fn=g)
    _check_surface(mesh.copy().apply_translation(-OFF), shape, H)


def _max_vertex_distance(a, b):
    return max(cKDTree(b.vertices).query(a.vertices)[0].max(), cKDTree(a.vertices).query(b.vertices)[0].max())


def test_steps_one_at_a_time_match_extract_mesh():
    f, g = _shifted(Hemisphere())
    mesh, info = extract_mesh(f, resolution=64, grad_fn=g, return_info=True)
    layout = grid_layout(((-1, -1, -1), (1, 1, 1)), 64)
    h = layout.voxel_size
    fn = UDFFunction(f, g, batch_size=65536, autograd=None)
    vals, per_level = evaluate_grid(fn, layout)                      # step 1
    assert np.array_equal(vals, info.udf) and per_level == info.evaluations_per_level
    cand = candidate_cubes(vals, h)                                  # step 2
    assert np.array_equal(cand, info.candidate_cubes)
    signs, n_postponed = pseudo_signs_bfs(candidate_graph(fn, vals, cand, layout.origin, h), h)  # step 3
    assert np.array_equal(signs, info.pseudo_signs) and n_postponed == info.n_postponed
    verts, faces = march_shared_signs(vals, signs, cand, layout.origin, h)  # step 4
    mc = marching_cubes_step(info)
    assert np.array_equal(verts, mc.vertices) and np.array_equal(faces, mc.faces)
    assert len(faces) == info.n_faces_marching_cubes > len(mesh.faces) > 0


def test_meshing_config_presets_and_checks():
    assert MeshingConfig().project and not MeshingConfig.published().project
    assert MeshingConfig.published(variant="per_cube").variant == "per_cube"
    with pytest.raises(ValueError, match="variant"):
        MeshingConfig(variant="dense")


def test_coarse_to_fine_matches_dense_and_evaluates_a_fraction():
    shape = Hemisphere()
    f, g = _shifted(shape)
    fine, info = extract_mesh(f, resolution=128, grad_fn=g, return_info=True)
    dense, dinfo = extract_mesh(f, resolution=128, grad_fn=g, config=MeshingConfig(coarse_to_fine=False),
                                return_info=True)
    assert info.levels == [32, 64, 128] and dinfo.levels == [128]
    assert dinfo.evaluations == dinfo.dense_evaluations == 129**3
    assert info.evaluations == sum(info.evaluations_per_level)
    assert info.evaluated_fraction < 0.15
    h = 2.0 / 128
    assert _max_vertex_distance(fine, dense) < 0.5 * h
    # the copied-down values far from the surface never create candidate cubes
    assert info.n_candidate_cubes == dinfo.n_candidate_cubes


@pytest.mark.parametrize("shape", [Hemisphere(), Cylinder()], ids=["hemisphere", "cylinder"])
def test_bfs_has_no_more_cracks_than_per_cube(shape):
    f, g = _shifted(shape)
    bfs = extract_mesh(f, resolution=RES, grad_fn=g, config=MeshingConfig(variant="bfs"))
    per_cube, info = extract_mesh(f, resolution=RES, grad_fn=g, config=MeshingConfig(variant="per_cube"),
                                  return_info=True)
    assert info.variant == "per_cube" and len(per_cube.faces) > 0
    n_bfs, n_pc = len(_boundary_loops(bfs)), len(_boundary_loops(per_cube))
    assert n_bfs == shape.loops
    assert n_bfs <= n_pc
    # per-cube signs disagree between neighbouring cubes: cracks are the known failure
    assert n_pc > shape.loops


def test_torch_module_uses_autograd_and_matches_numpy():
    torch = pytest.importorskip("torch")

    class TorchHemisphere(torch.nn.Module):
        def forward(self, x):
            n = x.norm(dim=1)
            rho = torch.sqrt(x[:, 0] ** 2 + x[:, 1] ** 2)
            rim = torch.sqrt((rho - 0.6) ** 2 + x[:, 2] ** 2)
            return torch.where(x[:, 2] <= 0, (n - 0.6).abs(), rim)

    shift = torch.as_tensor(OFF, dtype=torch.float32)
    module = TorchHemisphere()
    wrapped = torch.nn.Sequential()  # a Module whose forward shifts the input
    wrapped.forward = lambda x: module(x - shift)
    mesh_t, info = extract_mesh(wrapped, resolution=48, return_info=True)
    f, g = _shifted(Hemisphere())
    mesh_n = extract_mesh(f, resolution=48, grad_fn=g)
    assert info.grad_points > 0
    assert len(_boundary_loops(mesh_t)) == 1
    assert _max_vertex_distance(mesh_t, mesh_n) < 0.05 * (2.0 / 48)


def test_torch_only_callable_and_tensor_output():
    torch = pytest.importorskip("torch")
    disc = Disc()

    def udf(x):  # needs a tensor (x.norm), returns a tensor of shape (N, 1)
        rho = x[:, :2].norm(dim=1)
        return torch.sqrt(torch.clamp(rho - 0.6, min=0) ** 2 + (x[:, 2] - OFF[2]) ** 2)[:, None]

    mesh = extract_mesh(udf, resolution=48, config=MeshingConfig(autograd=True))
    assert len(_boundary_loops(mesh)) == 1
    lo, hi = disc.area_range(2.0 / 48)
    assert lo <= mesh.area <= hi


def test_finite_difference_gradients_when_no_grad_fn():
    shape = Cylinder()
    f, _ = _shifted(shape)
    mesh = extract_mesh(f, resolution=RES)
    lo, hi = shape.area_range(H)
    assert lo <= mesh.area <= hi
    assert len(_boundary_loops(mesh)) == 2


def test_gradient_pointing_to_the_surface_is_detected():
    shape = Disc()
    f, g = _shifted(shape)
    with pytest.warns(UserWarning, match="towards the surface"):
        flipped = extract_mesh(f, resolution=48, grad_fn=lambda p: -g(p))
    ref = extract_mesh(f, resolution=48, grad_fn=g)
    assert _max_vertex_distance(flipped, ref) < 1e-9


def test_deterministic_and_info_grids():
    f, g = _shifted(Disc())
    a, info = extract_mesh(f, resolution=48, grad_fn=g, return_info=True)
    b = extract_mesh(f, resolution=48, grad_fn=g)
    assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.faces, b.faces)
    assert info.udf.shape == info.pseudo_signs.shape == info.shape == (49, 49, 49)
    assert info.candidate_cubes.shape == (48, 48, 48)
    assert info.candidate_cubes.sum() == info.n_candidate_cubes
    assert set(np.unique(info.pseudo_signs)) <= {-1, 0, 1}
    assert info.n_faces_removed_by_filter > 0  # spurious faces beyond the rim
    assert info.timings["total"] > 0


def test_anisotropic_bounds_and_smoothing_flag():
    shape = Disc(radius=0.3)
    bounds = ((-0.4, -0.4, -0.1), (0.4, 0.4, 0.1))
    f, g = _shifted(shape)
    mesh, info = extract_mesh(f, bounds=bounds, resolution=64, grad_fn=g, return_info=True)
    h = info.voxel_size
    assert h == pytest.approx(0.8 / 64)
    lo, hi = shape.area_range(h)
    assert lo <= mesh.area <= hi
    raw = extract_mesh(f, bounds=bounds, resolution=64, grad_fn=g, config=MeshingConfig(smooth_boundary=False))
    assert not np.allclose(np.sort(raw.vertices, 0), np.sort(mesh.vertices, 0))


def test_empty_surface_warns_and_returns_empty_mesh():
    with pytest.warns(UserWarning, match="empty mesh"):
        mesh = extract_mesh(lambda p: np.full(len(p), 0.5), resolution=16)
    assert isinstance(mesh, trimesh.Trimesh) and len(mesh.faces) == 0


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(bounds=((1, 1, 1), (-1, -1, -1))), "min < max"),
        (dict(bounds=(0, 1)), "bounds"),
        (dict(resolution=4), "resolution"),
        (dict(resolution=32.5), "resolution"),
        (dict(config=dict(variant="dense")), "variant"),
        (dict(config=dict(filter_voxels=0)), "filter_voxels"),
        (dict(udf_fn=lambda p: np.zeros((len(p), 2))), r"shape \(N,\)"),
        (dict(udf_fn=lambda p: np.full(len(p), np.nan)), "NaN"),
        (dict(udf_fn="sphere"), "callable"),
        (dict(grad_fn=lambda p: np.zeros(len(p))), r"shape \(N, 3\)"),
    ],
)
def test_bad_input_raises_clear_errors(kwargs, match):
    args = dict(udf_fn=Disc().udf, resolution=16)
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            if "config" in args:  # a MeshingConfig checks its fields when it is made
                args["config"] = MeshingConfig(**args["config"])
            extract_mesh(**args)


def test_real_garment_through_exact_udf(real_garments_dir):
    gt = trimesh.load(real_garments_dir / "mh_female_pencil_skirt.obj", process=False, force="mesh")
    res = 64
    pad = 3 * gt.extents.max() / res
    bounds = (gt.bounds[0] - pad, gt.bounds[1] + pad)
    mesh, info = extract_mesh(lambda p: unsigned_distance(gt, p)[0], bounds=bounds, resolution=res,
                              grad_fn=lambda p: unsigned_distance(gt, p)[1], return_info=True)
    h = info.voxel_size
    assert len(_boundary_loops(mesh)) == 2  # waist and hem (README of real_garments)
    assert _n_components(mesh) == 1
    assert abs(mesh.area / gt.area - 1) < 0.03
    assert unsigned_distance(gt, mesh.vertices)[0].max() < h


def test_network_like_udf_with_a_floor_and_no_gradients():
    # decoders' UDFs bottom out above 0 on the surface; the filter adapts to that floor
    shape = Cylinder()
    f, _ = _shifted(shape)
    mesh, info = extract_mesh(lambda p: np.sqrt(f(p) ** 2 + (0.3 * H) ** 2), resolution=RES, return_info=True)
    assert info.filter_threshold > 0.7 * H
    assert len(_boundary_loops(mesh)) == 2 and _n_components(mesh) == 1
    lo, hi = shape.area_range(H)
    assert lo <= mesh.area <= 1.03 * hi
    assert shape.udf(mesh.vertices - OFF).max() < H


def test_real_tshirt_sleeves_without_cracks(real_garments_dir):
    # thin sleeve tubes with open cuffs: a regression case for the pseudo-sign propagation
    gt = trimesh.load(real_garments_dir / "mh_male_tshirt.obj", process=False, force="mesh")
    gt.apply_translation(-gt.bounds.mean(0))
    gt.apply_scale(1.9 / gt.extents.max())  # about the network frame's [-1, 1] box
    mesh, info = extract_mesh(lambda p: unsigned_distance(gt, p)[0], resolution=128,
                              grad_fn=lambda p: unsigned_distance(gt, p)[1], return_info=True)
    assert len(_boundary_loops(mesh)) == 4  # neck, waist, two cuffs
    assert _n_components(mesh) == 1
    assert abs(mesh.area / gt.area - 1) < 0.02
    assert info.evaluated_fraction < 0.3


def test_drop_small_parts_removes_scraps_relative_to_the_largest_part():
    """A decoded garment keeps its big pieces and loses scraps under the share of the largest piece's area."""
    import trimesh

    from wordrobe_lite.geometry.topology import drop_small_parts, n_components

    big = trimesh.creation.box(extents=(1.0, 1.0, 1.0))                      # area 6
    scrap = trimesh.creation.box(extents=(0.2, 0.2, 0.2)).apply_translation((3, 0, 0))   # area 0.24 = 4 %
    half = trimesh.creation.box(extents=(0.8, 0.8, 0.8)).apply_translation((-3, 0, 0))   # area 3.84 = 64 %
    mesh = trimesh.util.concatenate([big, scrap, half])
    kept = drop_small_parts(mesh, 0.05)
    assert n_components(kept) == 2 and abs(kept.area - 6 - 3.84) < 1e-9
    assert n_components(drop_small_parts(mesh, 0.03)) == 3 and n_components(drop_small_parts(mesh, 0.0)) == 3
    assert n_components(drop_small_parts(mesh, 0.7)) == 1
    assert len(mesh.faces) == 36                                              # the input is unchanged


def test_major_parts_counts_pieces_above_a_share_of_the_total_area():
    """The ghost-part count of the evaluation: pieces of more than 1 % of the whole area (a scrap below is no part,
    a detached sleeve is)."""
    import trimesh

    from wordrobe_lite.geometry.topology import major_parts

    big = trimesh.creation.box(extents=(1.0, 1.0, 1.0))                                  # area 6
    speck = trimesh.creation.box(extents=(0.05, 0.05, 0.05)).apply_translation((3, 0, 0))  # 0.015: 0.25 %
    sleeve = trimesh.creation.box(extents=(0.5, 0.5, 0.5)).apply_translation((-3, 0, 0))   # 1.5: 20 %
    assert major_parts(big) == 1 and major_parts(trimesh.util.concatenate([big, speck])) == 1
    assert major_parts(trimesh.util.concatenate([big, speck, sleeve])) == 2
    assert major_parts(trimesh.util.concatenate([big, speck]), share=0.001) == 2
    assert major_parts(trimesh.Trimesh(np.zeros((0, 3)), np.zeros((0, 3), dtype=int))) == 0


@pytest.mark.parametrize("floor_voxels", [0.0, 0.5])
def test_vertex_projection_removes_the_floor_bias(floor_voxels):
    """A network's UDF rarely reaches 0; with a floor, marching cubes slides vertices towards edge midpoints (the
    "voxel steps" of decoded garments).  Projection to the UDF's minimum along the normal puts them back on the
    surface, and leaves an exact UDF's mesh where it was."""
    radius, res = 0.55, 64
    h = 2.0 / res
    floor = floor_voxels * h

    def udf(p):  # open cylinder, rounded floor like a network's: sqrt(d^2 + floor^2)
        p = np.asarray(p)
        d = np.hypot(np.abs(np.hypot(p[:, 0], p[:, 2]) - radius), np.maximum(np.abs(p[:, 1]) - 0.5, 0.0))
        return np.sqrt(d * d + floor * floor)

    def err(mesh):
        v = mesh.vertices[np.abs(mesh.vertices[:, 1]) < 0.45]
        return np.abs(np.hypot(v[:, 0], v[:, 2]) - radius).mean() / h

    plain, info = extract_mesh(udf, resolution=res, config=MeshingConfig.published(), return_info=True)
    projected, info_p = extract_mesh(udf, resolution=res, return_info=True)
    assert len(projected.faces) == len(plain.faces)  # topology unchanged
    assert info_p.n_projected > 0.9 * len(projected.vertices) and info.n_projected == 0
    assert err(projected) <= err(plain) + 1e-3
    assert err(projected) < 0.03  # measured 0.000 / 0.014 voxels (plain: 0.002 / 0.105)
    if floor_voxels:
        assert err(projected) < 0.25 * err(plain)
