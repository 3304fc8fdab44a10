"""Geometry metrics against analytic values, latent covariance diagnostics."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh

from wordrobe_lite.geometry import metrics as M
from wordrobe_lite.geometry.mesh import sample_surface
from wordrobe_lite.geometry.topology import boundary_loops
from wordrobe_lite.latent import edit


def _grid_sheet(width=1.0, height=1.0, n=20, z=0.0):
    """Flat rectangle [0,w]x[0,h] at height z, triangulated on an n x n grid."""
    u, v = np.meshgrid(np.linspace(0, width, n + 1), np.linspace(0, height, n + 1), indexing="ij")
    verts = np.stack([u.ravel(), v.ravel(), np.full(u.size, z)], 1)
    idx = np.arange(verts.shape[0]).reshape(n + 1, n + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    faces = np.vstack([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    return trimesh.Trimesh(verts, faces, process=False)


def _open_cylinder(radius=0.5, length=1.2, sections=128, rings=8):
    t = np.linspace(0, 2 * np.pi, sections, endpoint=False)
    z = np.linspace(-length / 2, length / 2, rings + 1)
    verts = np.array([[radius * np.cos(a), radius * np.sin(a), zz] for zz in z for a in t])
    faces = []
    for r in range(rings):
        for s in range(sections):
            a, b = r * sections + s, r * sections + (s + 1) % sections
            faces += [[a, b, b + sections], [a, b + sections, a + sections]]
    return trimesh.Trimesh(verts, np.array(faces), process=False)


def _hemisphere(radius=0.7, sections=128, rings=32):
    """Lower half-sphere as a UV mesh: south pole, rings up to the equator (the open rim)."""
    verts = [[0.0, 0.0, -radius]]
    for k in range(1, rings + 1):
        th = 0.5 * np.pi * k / rings
        for s in range(sections):
            a = 2 * np.pi * s / sections
            verts.append([radius * np.sin(th) * np.cos(a), radius * np.sin(th) * np.sin(a), -radius * np.cos(th)])
    faces = [[0, 1 + (s + 1) % sections, 1 + s] for s in range(sections)]
    for k in range(rings - 1):
        for s in range(sections):
            a, b = 1 + k * sections + s, 1 + k * sections + (s + 1) % sections
            faces += [[a, b, b + sections], [a, b + sections, a + sections]]
    return trimesh.Trimesh(np.array(verts), np.array(faces), process=False)


def test_sampling_is_deterministic_and_uniform():
    sheet = _grid_sheet(2.0, 1.0)
    a = sample_surface(sheet, 5000, 3)[0]
    b = sample_surface(sheet, 5000, 3)[0]
    c = sample_surface(sheet, 5000, 4)[0]
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert abs(a[:, 0].mean() - 1.0) < 0.03 and abs(a[:, 1].mean() - 0.5) < 0.02
    assert np.all((a[:, 0] >= 0) & (a[:, 0] <= 2) & (a[:, 1] >= 0) & (a[:, 1] <= 1))


def test_chamfer_identical_is_tiny_and_plane_shift_is_analytic():
    sheet = _grid_sheet()
    same = M.chamfer_distance(sheet, sheet, n=20000)
    d = 0.05
    shifted = _grid_sheet(z=d)
    cd = M.chamfer_distance(sheet, shifted, n=20000)
    # each direction: mean squared distance to the parallel plane = d^2 (plus sampling noise)
    assert same == 0.0
    retriangulated = M.chamfer_distance(sheet, _grid_sheet(n=7), n=20000)
    assert 0 < retriangulated < 0.02 * cd  # the sampling noise floor
    assert cd == pytest.approx(2 * d**2, rel=0.03)
    assert M.chamfer_distance(sheet, shifted, n=20000, squared=False) == pytest.approx(2 * d, rel=0.03)
    assert M.chamfer_distance(sheet, shifted, n=2000, seed=1) == M.chamfer_distance(sheet, shifted, n=2000, seed=1)
    far = M.chamfer_distance(sheet, _grid_sheet(z=2 * d), n=20000)
    assert far == pytest.approx(4 * cd, rel=0.05)


def test_point_to_surface_plane_and_sphere():
    assert M.point_to_surface(_grid_sheet(z=0.03), _grid_sheet(), n=5000) == pytest.approx(0.03, rel=1e-6)
    gt = trimesh.creation.icosphere(subdivisions=5, radius=1.0)
    pred = trimesh.creation.icosphere(subdivisions=3, radius=1.2)
    # facets of the subdivided icosphere lie at most ~1e-3 inside the unit sphere
    assert M.point_to_surface(pred, gt, n=5000) == pytest.approx(0.2, abs=4e-3)
    assert M.point_to_surface(gt, gt, n=2000) < 1e-9


def test_closed_volume_of_open_cylinder_and_hemisphere():
    r, length, n = 0.5, 1.2, 128
    cyl = _open_cylinder(r, length, n)
    polygon_area = 0.5 * n * r**2 * np.sin(2 * np.pi / n)
    assert len(boundary_loops(cyl)) == 2
    assert M.closed_volume(cyl) == pytest.approx(polygon_area * length, rel=1e-9)
    assert M.closed_volume(cyl) == pytest.approx(np.pi * r**2 * length, rel=2e-3)
    # winding does not matter, nor do a few faces with inconsistent winding
    flipped = trimesh.Trimesh(cyl.vertices, cyl.faces[:, ::-1], process=False)
    assert M.closed_volume(flipped) == pytest.approx(M.closed_volume(cyl), rel=1e-9)
    mixed_faces = cyl.faces.copy()
    mixed_faces[::7] = mixed_faces[::7, ::-1]
    assert M.closed_volume(trimesh.Trimesh(cyl.vertices, mixed_faces, process=False)) == pytest.approx(
        M.closed_volume(cyl), rel=1e-9)
    hemi = _hemisphere(0.7)
    assert len(boundary_loops(hemi)) == 1
    assert M.closed_volume(hemi) == pytest.approx(2 / 3 * np.pi * 0.7**3, rel=0.01)
    assert M.closed_volume(trimesh.Trimesh()) == 0.0
    # a closed mesh is its own volume
    box = trimesh.creation.box((1.0, 2.0, 3.0))
    assert M.closed_volume(box) == pytest.approx(6.0)


def test_delta_area_and_volume_of_linear_blends():
    a, b = _grid_sheet(1.0, 1.0), _grid_sheet(1.0, 3.0)
    for alpha in (0.25, 0.5, 0.8):
        blend = trimesh.Trimesh((1 - alpha) * a.vertices + alpha * b.vertices, a.faces, process=False)
        assert M.delta_area(blend, a, b, alpha) < 1e-12  # area linear in the height
    # scaling both sides: A(alpha) = (1 + alpha)^2 against the blend 1 + 3 alpha
    big = _grid_sheet(2.0, 2.0)
    half = trimesh.Trimesh(0.5 * (a.vertices + big.vertices), a.faces, process=False)
    assert M.delta_area(half, a, big, 0.5) == pytest.approx(abs(2.25 - 2.5) / 2.5)
    ca, cb = _open_cylinder(0.5, 1.0), _open_cylinder(0.5, 2.0)
    blend = trimesh.Trimesh(0.5 * (ca.vertices + cb.vertices), ca.faces, process=False)
    assert M.delta_volume(blend, ca, cb, 0.5) < 1e-9  # volume linear in the length
    with pytest.raises(ValueError, match="alpha"):
        M.delta_area(blend, ca, cb, 1.5)


def test_covariance_diagnostics_on_known_matrices():
    rng = np.random.default_rng(0)
    z = rng.normal(size=(500, 4)) * np.array([1.0, 2.0, 0.5, 3.0])
    cov = edit.latent_covariance(z)
    assert np.allclose(cov, np.cov(z, rowvar=False))
    assert np.allclose(edit.per_dimension_variance(z), np.diag(cov))
    assert edit.off_diagonal_energy(np.eye(5)) == 0.0
    assert edit.off_diagonal_energy(np.diag([1.0, 2.0, 3.0])) == 0.0
    assert edit.off_diagonal_energy(np.ones((2, 2))) == pytest.approx(0.5)
    assert edit.off_diagonal_energy(np.array([[2.0, 1.0], [1.0, 2.0]])) == pytest.approx(2 / 10)
    assert edit.off_diagonal_energy(np.zeros((3, 3))) == 0.0
    # perfectly correlated dimensions: covariance [[1, 1], [1, 1]] -> half off the diagonal
    x = rng.normal(size=1000)
    assert edit.off_diagonal_energy(edit.latent_covariance(np.stack([x, x], 1))) == pytest.approx(0.5)
    torch = pytest.importorskip("torch")
    assert np.allclose(edit.latent_covariance(torch.as_tensor(z)), cov)


def test_bad_inputs_raise_clear_errors():
    with pytest.raises(ValueError, match="empty"):
        M.chamfer_distance(trimesh.Trimesh(), _grid_sheet())
    with pytest.raises(ValueError, match="trimesh"):
        M.point_to_surface(np.zeros((3, 3)), _grid_sheet())
    with pytest.raises(ValueError, match=r"\(N, D\)"):
        edit.latent_covariance(np.zeros(5))
    with pytest.raises(ValueError, match="square"):
        edit.off_diagonal_energy(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="samples"):
        M.chamfer_distance(_grid_sheet(), _grid_sheet(), n=0)


def test_metrics_on_an_extracted_mesh():
    """End to end: mesh an analytic open cylinder and measure it against the exact mesh."""
    from wordrobe_lite.meshing import extract_mesh

    r, length = 0.5, 1.0

    def udf(p):
        rho = np.hypot(p[:, 0], p[:, 1])
        dz = np.maximum(np.abs(p[:, 2]) - length / 2, 0)
        return np.hypot(rho - r, dz) * (dz > 0) + np.abs(rho - r) * (dz == 0)

    mesh = extract_mesh(udf, resolution=48)
    gt = _open_cylinder(r, length, 256, 16)
    h = 2.0 / 48
    assert M.point_to_surface(mesh, gt, n=5000) < 0.1 * h
    assert M.chamfer_distance(mesh, gt, n=5000) < (0.5 * h) ** 2
    assert M.closed_volume(mesh) == pytest.approx(np.pi * r**2 * length, rel=0.05)
