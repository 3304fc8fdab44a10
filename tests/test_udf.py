"""Exact UDF, DrapeNet query sampling and the coarse ground truth (wordrobe_lite.data.udf)."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh

from wordrobe_lite.data import udf
from wordrobe_lite.geometry.udf import unsigned_distance
from wordrobe_lite.config import DataConfig


def _closest_on_triangles(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Brute-force closest point of each p (N,3) on each triangle (F,3): (N,F,3), by Voronoi regions
    (Ericson, Real-Time Collision Detection, 5.1.5), written independently of the library under test."""
    p = p[:, None, :]
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = (ab * ap).sum(-1), (ac * ap).sum(-1)
    bp = p - b
    d3, d4 = (ab * bp).sum(-1), (ac * bp).sum(-1)
    cp = p - c
    d5, d6 = (ab * cp).sum(-1), (ac * cp).sum(-1)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = 1.0 / (va + vb + vc)
        v_in, w_in = vb * denom, vc * denom
        t_ab = d1 / (d1 - d3)
        t_ac = d2 / (d2 - d6)
        t_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
    out = a + v_in[..., None] * ab + w_in[..., None] * ac  # interior
    regions = [
        ((vc <= 0) & (d1 >= 0) & (d3 <= 0), a + t_ab[..., None] * ab),           # edge ab
        ((vb <= 0) & (d2 >= 0) & (d6 <= 0), a + t_ac[..., None] * ac),           # edge ac
        ((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0), b + t_bc[..., None] * (c - b)),  # edge bc
        ((d6 >= 0) & (d5 <= d6), np.broadcast_to(c, out.shape)),
        ((d3 >= 0) & (d4 <= d3), np.broadcast_to(b, out.shape)),
        ((d1 <= 0) & (d2 <= 0), np.broadcast_to(a, out.shape)),
    ]
    for mask, value in regions:  # later (vertex) regions take precedence, as in the sequential algorithm
        out = np.where(mask[..., None], value, out)
    return out


def _brute_udf(mesh: trimesh.Trimesh, p: np.ndarray):
    tri = mesh.vertices[mesh.faces]
    cl = _closest_on_triangles(p, tri[:, 0], tri[:, 1], tri[:, 2])
    d = np.linalg.norm(p[:, None] - cl, axis=-1)
    j = d.argmin(1)
    closest = cl[np.arange(len(p)), j]
    return d[np.arange(len(p)), j], closest


def _open_hemisphere() -> trimesh.Trimesh:
    s = trimesh.creation.icosphere(subdivisions=2, radius=0.5)
    keep = s.triangles_center[:, 1] > 0.0
    m = trimesh.Trimesh(s.vertices, s.faces[keep], process=False)
    m.remove_unreferenced_vertices()
    return m


def test_unsigned_distance_matches_brute_force():
    mesh = _open_hemisphere()
    rng = np.random.default_rng(0)
    p = np.concatenate([rng.uniform(-0.8, 0.8, (300, 3)), rng.normal(scale=0.05, size=(100, 3))])
    d, g = unsigned_distance(mesh, p, chunk=97)  # chunking must not change anything
    d_ref, closest = _brute_udf(mesh, p)
    assert d.dtype == np.float64 and g.dtype == np.float64
    assert d.shape == (400,) and g.shape == (400, 3)
    np.testing.assert_allclose(d, d_ref, atol=1e-9)
    g_ref = (p - closest) / d_ref[:, None]
    np.testing.assert_allclose(g, g_ref, atol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(g, axis=1), 1.0, atol=1e-9)
    # the gradient points away from the closest point: walking half-way back along it halves the distance
    d2, _ = unsigned_distance(mesh, p - 0.5 * d[:, None] * g)
    np.testing.assert_allclose(d2, 0.5 * d, atol=1e-9)
    # query - dist * grad is a point on the surface
    d3, _ = unsigned_distance(mesh, p - d[:, None] * g)
    assert d3.max() < 1e-9


def test_unsigned_distance_on_surface_uses_face_normal():
    mesh = trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]], process=False)
    d, g = unsigned_distance(mesh, [[0.2, 0.2, 0.0], [0.2, 0.2, 0.5]])
    np.testing.assert_allclose(d, [0.0, 0.5], atol=1e-12)
    np.testing.assert_allclose(np.abs(g[0]), [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(g[1], [0, 0, 1], atol=1e-12)


def test_unsigned_distance_validates_inputs():
    mesh = _open_hemisphere()
    with pytest.raises(ValueError, match=r"shape \(N, 3\)"):
        unsigned_distance(mesh, np.zeros((4, 2)))
    with pytest.raises(ValueError, match="NaN or inf"):
        unsigned_distance(mesh, [[0.0, np.nan, 0.0]])
    with pytest.raises(ValueError, match="no triangle faces"):
        unsigned_distance(trimesh.Trimesh(np.eye(3), np.zeros((0, 3), int), process=False), np.zeros((1, 3)))
    bad = trimesh.Trimesh(mesh.vertices.copy(), mesh.faces, process=False)
    bad.vertices[0, 0] = np.inf
    with pytest.raises(ValueError, match="non-finite"):
        unsigned_distance(bad, np.zeros((1, 3)))
    d, g = unsigned_distance(mesh, np.zeros((0, 3)))
    assert d.shape == (0,) and g.shape == (0, 3)


def test_sample_udf_counts_ranges_clip_and_determinism():
    mesh = _open_hemisphere()
    counts = {"n_surface": 500, "n_near": (400, 300, 200), "n_uniform": 600}
    s = udf.sample_udf(mesh, counts, np.random.default_rng(3))
    q, u, g = s["queries"], s["udf"], s["grad"]
    assert q.shape == (2000, 3) and u.shape == (2000,) and g.shape == (2000, 3)
    assert u.min() >= 0 and u.max() == pytest.approx(udf.UDF_CLIP)  # uniform points far away are clipped
    np.testing.assert_allclose(np.linalg.norm(g, axis=1), 1.0, atol=1e-6)
    assert np.all(u[:500] == 0)                                  # surface queries
    d_true, _ = unsigned_distance(mesh, q)
    assert d_true[:500].max() < 1e-9                              # really on the surface
    np.testing.assert_allclose(u, np.minimum(d_true, 0.1), atol=1e-9)
    near1, near2 = u[500:900], u[900:1200]
    assert np.median(near1) < 0.005 < np.median(near2) < 0.02     # sigma 0.003 vs 0.01
    uni = q[-600:]
    assert uni.min() >= -1 and uni.max() <= 1 and uni.min() < -0.9 and uni.max() > 0.9
    s2 = udf.sample_udf(mesh, counts, np.random.default_rng(3))
    assert all(np.array_equal(s[k], s2[k]) for k in s)
    s3 = udf.sample_udf(mesh, counts, np.random.default_rng(4))
    assert not np.array_equal(s["queries"], s3["queries"])
    with pytest.raises(ValueError, match="one count per sigma"):
        udf.sample_udf(mesh, {"n_surface": 1, "n_near": (1, 1), "n_uniform": 1}, np.random.default_rng(0))


def test_coarse_mesh_fewer_faces_and_smoother():
    s = trimesh.creation.icosphere(subdivisions=4, radius=0.5)
    rng = np.random.default_rng(0)
    noisy = trimesh.Trimesh(s.vertices + rng.normal(scale=0.004, size=s.vertices.shape), s.faces, process=False)
    c = udf.coarse_mesh(noisy, target_faces=1000, iterations=10)
    assert len(c.faces) <= 1000 < len(noisy.faces)
    # smoother: the spread of dihedral angles between neighbouring faces drops below the fine mesh's and
    # well below the same decimation without smoothing
    spread = lambda m: float(m.face_adjacency_angles.std())  # noqa: E731
    unsmoothed = udf.coarse_mesh(noisy, target_faces=1000, iterations=0)
    assert spread(c) < 0.7 * spread(unsmoothed) and spread(c) < spread(noisy)
    # it stays on the original shape: Taubin smoothing does not shrink (plain Laplacian does, by ~7% here)
    d, _ = unsigned_distance(noisy, c.vertices)
    assert d.mean() < 0.005 and d.max() < 0.02
    lap = udf.coarse_mesh(noisy, target_faces=1000, iterations=10, method="laplacian")
    assert np.linalg.norm(lap.vertices, axis=1).mean() < 0.48 < np.linalg.norm(c.vertices, axis=1).mean()
    assert spread(lap) < 0.7 * spread(unsmoothed)
    c2 = udf.coarse_mesh(noisy, target_faces=1000, iterations=10)
    assert np.array_equal(c.vertices, c2.vertices) and np.array_equal(c.faces, c2.faces)
    with pytest.raises(ValueError, match="no triangle faces"):
        udf.coarse_mesh(trimesh.Trimesh(np.eye(3), np.zeros((0, 3), int), process=False), 100)


def test_ground_truth_arrays_in_network_units():
    from wordrobe_lite.geometry.frame import to_network

    cyl = trimesh.creation.cylinder(radius=0.2, height=0.5, sections=32)
    keep = np.abs(cyl.face_normals[:, 2]) < 0.5            # open tube (drop the caps)
    tube = trimesh.Trimesh(cyl.vertices, cyl.faces[keep], process=False).subdivide()
    tube.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    tube.apply_translation([0, 1.0, 0])                     # canonical metres, around the waist
    cfg = DataConfig.tiny()
    arrays, coarse = udf.ground_truth(tube, cfg, np.random.default_rng(0))
    q = cfg.n_surface + sum(cfg.n_near) + cfg.n_uniform
    for k in ("fine", "coarse"):
        assert arrays[f"{k}_queries"].shape == (q, 3) and arrays[f"{k}_udf"].shape == (q,)
        assert arrays[f"{k}_grad"].shape == (q, 3)
        assert arrays[f"{k}_udf"].dtype == np.float32 and arrays[f"{k}_udf"].max() <= 0.1 + 1e-7
    assert arrays["points"].shape == (cfg.n_points, 3) and int(arrays["version"]) == 1
    # points are in network units: their radius around the Y axis is 0.2 m * NET_SCALE
    r = np.linalg.norm(arrays["points"][:, [0, 2]], axis=1)
    np.testing.assert_allclose(r, 0.2 / 0.95, atol=2e-3)
    net = trimesh.Trimesh(to_network(tube.vertices), tube.faces, process=False)
    d, _ = unsigned_distance(net, arrays["fine_queries"][-cfg.n_uniform:].astype(np.float64))
    np.testing.assert_allclose(arrays["fine_udf"][-cfg.n_uniform:], np.minimum(d, 0.1), atol=1e-6)
    # normals are unit and perpendicular to the tube axis
    np.testing.assert_allclose(np.linalg.norm(arrays["normals"], axis=1), 1.0, atol=1e-5)
    assert np.abs(arrays["normals"][:, 1]).max() < 1e-4
    assert len(coarse.faces) < len(tube.faces) or len(tube.faces) <= cfg.coarse_faces


def test_unsigned_distance_single_query_matches_batch():
    # point-cloud-utils returns a wrong face for a lone query; unsigned_distance must not
    box = trimesh.creation.box()
    pts = np.array([[2.0, 0.0, 0.0], [0.0, 3.0, 0.1]])
    d_batch, g_batch = unsigned_distance(box, pts)
    for i in range(2):
        d, g = unsigned_distance(box, pts[i:i + 1])
        assert d[0] == pytest.approx(d_batch[i])
        np.testing.assert_allclose(g[0], g_batch[i])
    assert d_batch[0] == pytest.approx(1.5)
