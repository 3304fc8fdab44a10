"""Latent editing functions (wordrobe_lite.latent.edit): interpolation, traversal, top-k editing, statistics."""
from __future__ import annotations

import numpy as np
import pytest

from wordrobe_lite.latent import edit


@pytest.fixture
def codes():
    rng = np.random.default_rng(0)
    return rng.standard_normal((2, 8))


def test_linear_interpolation_endpoints_and_midpoint(codes):
    a, b = codes
    np.testing.assert_allclose(edit.interpolate(a, b, 0.0), a)
    np.testing.assert_allclose(edit.interpolate(a, b, 1.0), b)
    np.testing.assert_allclose(edit.interpolate(a, b, 0.25), 0.75 * a + 0.25 * b)
    assert edit.interpolate(a.astype(np.float32), b, 0.5).dtype == np.float64


def test_alpha_outside_unit_interval_needs_extrapolate(codes):
    a, b = codes
    with pytest.raises(ValueError, match=r"alpha must be in \[0, 1\].*extrapolate=True"):
        edit.interpolate(a, b, 1.5)
    with pytest.raises(ValueError, match="alpha"):
        edit.interpolate(a, b, -0.1)
    np.testing.assert_allclose(edit.interpolate(a, b, 2.0, extrapolate=True), 2 * b - a)
    with pytest.raises(ValueError, match="finite"):
        edit.interpolate(a, b, float("nan"), extrapolate=True)


def test_shape_mismatch_and_bad_mode(codes):
    a, b = codes
    with pytest.raises(ValueError, match="differ in shape"):
        edit.interpolate(a, b[:4], 0.5)
    with pytest.raises(ValueError, match="1-D"):
        edit.interpolate(codes, codes, 0.5)
    with pytest.raises(ValueError, match="unknown interpolation mode 'cubic'"):
        edit.interpolate(a, b, 0.5, mode="cubic")


def test_slerp_keeps_angle_steps_equal_and_blends_norm():
    a = np.array([2.0, 0.0, 0.0])
    b = np.array([0.0, 4.0, 0.0])
    mid = edit.interpolate(a, b, 0.5, mode="slerp")
    np.testing.assert_allclose(np.linalg.norm(mid), 3.0)                      # norm blended linearly
    np.testing.assert_allclose(mid / np.linalg.norm(mid), [np.sqrt(0.5), np.sqrt(0.5), 0.0], atol=1e-12)
    np.testing.assert_allclose(edit.interpolate(a, b, 0.0, mode="slerp"), a, atol=1e-12)
    np.testing.assert_allclose(edit.interpolate(a, b, 1.0, mode="slerp"), b, atol=1e-12)
    path = edit.interpolation_path(a, b, 5, mode="slerp")
    angles = np.degrees(np.arctan2(path[:, 1], path[:, 0]))
    np.testing.assert_allclose(angles, [0, 22.5, 45, 67.5, 90], atol=1e-9)    # constant angular speed
    # parallel codes: slerp reduces to the straight line
    np.testing.assert_allclose(edit.interpolate(a, 3 * a, 0.5, mode="slerp"), 2 * a)
    with pytest.raises(ValueError, match="opposite"):
        edit.interpolate(a, -a, 0.5, mode="slerp")


def test_interpolation_path(codes):
    a, b = codes
    p = edit.interpolation_path(a, b, 5)
    assert p.shape == (5, 8)
    np.testing.assert_allclose(p[0], a)
    np.testing.assert_allclose(p[-1], b)
    np.testing.assert_allclose(np.diff(p, axis=0), np.repeat(((b - a) / 4)[None], 4, 0))  # evenly spaced
    for bad in (1, 0, 2.5):
        with pytest.raises(ValueError, match="steps must be an integer >= 2"):
            edit.interpolation_path(a, b, bad)


def test_traverse_moves_one_dimension_in_std_units(codes):
    z = codes[0]
    std = np.arange(1, 9, dtype=float)
    out = edit.traverse(z, 3, [-2, -1, 0, 1, 2], std=std)
    assert out.shape == (5, 8)
    np.testing.assert_allclose(out[:, 3], z[3] + np.array([-2, -1, 0, 1, 2]) * 4.0)
    others = np.delete(out, 3, axis=1)
    np.testing.assert_array_equal(others, np.repeat(np.delete(z, 3)[None], 5, 0))  # the rest untouched
    np.testing.assert_allclose(edit.traverse(z, 0, [1.5])[0, 0], z[0] + 1.5)     # raw units without std
    np.testing.assert_allclose(edit.traverse(z, 0, [1.0], std=0.5)[0, 0], z[0] + 0.5)
    with pytest.raises(ValueError, match="out of range.*0..7"):
        edit.traverse(z, 8, [1])
    with pytest.raises(ValueError, match="out of range"):
        edit.traverse(z, -1, [1])
    with pytest.raises(ValueError, match="integer"):
        edit.traverse(z, 1.5, [1])
    with pytest.raises(ValueError, match="std must be a scalar or have the code's shape"):
        edit.traverse(z, 0, [1], std=np.ones(3))
    with pytest.raises(ValueError, match="values"):
        edit.traverse(z, 0, [])


def test_top_k_dimensions_orders_by_magnitude():
    delta = np.array([0.1, -3.0, 2.0, 0.0, -2.0])
    np.testing.assert_array_equal(edit.top_k_dimensions(delta, 3), [1, 2, 4])  # tie 2 vs -2: lower index first
    assert edit.top_k_dimensions(delta, 0).size == 0
    assert sorted(edit.top_k_dimensions(delta, 5)) == [0, 1, 2, 3, 4]
    for bad in (-1, 6):
        with pytest.raises(ValueError, match=r"k must be in 0..5"):
            edit.top_k_dimensions(delta, bad)
    with pytest.raises(ValueError, match="integer"):
        edit.top_k_dimensions(delta, 2.5)


def test_edit_top_k_replaces_only_the_most_changed_dimensions(codes):
    z = np.zeros(6)
    target = np.array([0.5, -4.0, 0.1, 3.0, 0.0, -0.2])
    out = edit.edit_top_k(z, target, 2)
    np.testing.assert_array_equal(out, [0, -4.0, 0, 3.0, 0, 0])
    assert np.count_nonzero(out != z) == 2
    np.testing.assert_array_equal(edit.edit_top_k(z, target, 0), z)
    np.testing.assert_array_equal(edit.edit_top_k(z, target, 6), target)
    assert z.sum() == 0  # inputs are not modified
    # distance to the target falls as k grows (each step copies one more dimension)
    dists = [np.linalg.norm(edit.edit_top_k(z, target, k) - target) for k in range(7)]
    assert all(d1 >= d2 for d1, d2 in zip(dists, dists[1:]))
    with pytest.raises(ValueError, match="differ in shape"):
        edit.edit_top_k(z, target[:3], 1)
    with pytest.raises(ValueError, match="k must be in 0..6"):
        edit.edit_top_k(z, target, 7)


def test_latent_statistics_matches_metrics_and_detects_correlation():
    rng = np.random.default_rng(1)
    white = rng.standard_normal((4000, 4))
    s = edit.latent_statistics(white)
    assert s.n == 4000
    np.testing.assert_allclose(s.covariance, edit.latent_covariance(white))
    np.testing.assert_allclose(s.std ** 2, s.variance)
    np.testing.assert_allclose(s.mean, white.mean(0))
    assert s.off_diagonal_energy < 0.01
    mixed = white @ np.array([[1, 0.9, 0, 0], [0, 1, 0.9, 0], [0, 0, 1, 0], [0, 0, 0, 3]], dtype=float)
    sm = edit.latent_statistics(mixed)
    assert sm.off_diagonal_energy > 0.02 > 2 * s.off_diagonal_energy
    assert sm.dimensions_by_variance()[0] == 3  # the dimension scaled by 3 has the largest variance
    with pytest.raises(ValueError, match=r"\(N, L\).*N >= 2"):
        edit.latent_statistics(white[:1])
    with pytest.raises(ValueError, match="NaN"):
        edit.latent_statistics(np.array([[0.0, np.nan], [1.0, 2.0]]))
