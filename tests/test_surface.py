"""Surface measures (`geometry.surface`) and the finish a decoded garment gets (`meshing.cleanup.finish_garment`)."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh


def _tube(radius=0.15, height=0.6, sections=48, rings=24):
    """An open cylinder (two boundary loops of 2 pi r each), axis y, from y = 0.5 m."""
    t = np.linspace(0, 2 * np.pi, sections, endpoint=False)
    y = np.linspace(0.5, 0.5 + height, rings)
    v = np.array([[radius * np.cos(a), yy, radius * np.sin(a)] for yy in y for a in t])
    f = []
    for i in range(rings - 1):
        for j in range(sections):
            a, b = i * sections + j, i * sections + (j + 1) % sections
            c, d = a + sections, b + sections
            f += [[a, c, b], [b, c, d]]
    return trimesh.Trimesh(v, np.array(f), process=False)


def test_loops_slits_and_normal_consistency_of_known_shapes():
    from wordrobe_lite.geometry.surface import loop_lengths, normal_consistency, slits, surface_report

    tube = _tube()
    lengths = loop_lengths(tube)
    assert len(lengths) == 2 and np.allclose(lengths, 2 * np.pi * 0.15, rtol=0.01)
    assert slits(tube) == []  # openings span the tube's width along two axes
    assert normal_consistency(tube, tube) > 0.99
    # cut a vertical slit of ~20 cm in the plane x = 0 of a finer tube (6 mm edges): a thin strip of faces removed
    tube = _tube(sections=160, rings=60)
    c = tube.triangles_center
    strip = (np.abs(c[:, 0]) < 0.004) & (c[:, 2] > 0) & (c[:, 1] > 0.7) & (c[:, 1] < 0.9)
    cut = trimesh.Trimesh(tube.vertices, tube.faces[~strip], process=False)
    found = slits(cut)
    assert len(found) == 1 and abs(found[0]["planes"]["x"]) < 0.01 and found[0]["length_m"] > 0.35
    report = surface_report(cut, tube)
    assert report["loops"] == 3 and report["loops_ref"] == 2 and report["boundary_ratio"] > 1.2
    # a plane at right angles to the tube disagrees in normal
    plane = trimesh.Trimesh([[-0.2, 0.8, -0.2], [0.2, 0.8, -0.2], [0.2, 0.8, 0.2], [-0.2, 0.8, 0.2]],
                            [[0, 1, 2], [0, 2, 3]], process=False)
    assert normal_consistency(plane, tube) < 0.3


def test_crotch_height_sees_a_membrane_between_the_legs():
    from wordrobe_lite.garments import build_garment
    from wordrobe_lite.geometry.surface import crotch_height

    pants = build_garment("pants_straight_sides", 5).mesh
    h = crotch_height(pants)
    assert 0.6 < h < 0.85
    # a membrane between the legs from 0.3 m up to the crotch
    web = trimesh.Trimesh([[0.0, 0.3, -0.05], [0.0, 0.3, 0.05], [0.0, h, 0.05], [0.0, h, -0.05]],
                          [[0, 1, 2], [0, 2, 3]], process=False)
    assert crotch_height(trimesh.util.concatenate([pants, web])) < 0.35


def test_fairing_removes_bumps_without_shrinking_or_moving_the_openings():
    from wordrobe_lite.geometry.surface import loop_lengths, normal_consistency
    from wordrobe_lite.meshing.cleanup import fair_surface

    tube = _tube()
    rng = np.random.default_rng(0)
    bumpy = tube.copy()
    r = np.linalg.norm(bumpy.vertices[:, [0, 2]], axis=1, keepdims=True)
    bumpy.vertices[:, [0, 2]] *= 1 + rng.normal(0, 0.03, (len(r), 1))  # ~5 mm radial noise
    faired = fair_surface(bumpy)
    assert normal_consistency(faired, tube) > normal_consistency(bumpy, tube) + 0.02
    radius = np.linalg.norm(faired.vertices[:, [0, 2]], axis=1)
    assert abs(np.median(radius) - 0.15) < 0.003  # Taubin's mu step: no shrinking
    assert np.allclose(loop_lengths(faired), loop_lengths(tube), rtol=0.03)  # openings stay where they were
    assert abs(faired.vertices[:, 1].min() - 0.5) < 1e-9 and abs(faired.vertices[:, 1].max() - 1.1) < 1e-9
    assert np.array_equal(faired.faces, bumpy.faces)
    assert fair_surface(bumpy, iterations=0) is bumpy


def test_finish_garment_closes_pinholes_keeps_openings_and_small_real_openings():
    from wordrobe_lite.geometry.surface import loop_lengths
    from wordrobe_lite.meshing.cleanup import RECONSTRUCTION_HOLE_MAX_M, finish_garment, reconstruction_max_hole

    tube = _tube(sections=160, rings=60)
    c = tube.triangles_center
    hole = np.linalg.norm(c - (0.0, 0.8, 0.15), axis=1) < 0.02  # a pinhole of ~21 cm
    speck = trimesh.creation.icosphere(subdivisions=1, radius=0.004)
    speck.apply_translation((0, 2.0, 0))
    punched = trimesh.util.concatenate([trimesh.Trimesh(tube.vertices, tube.faces[~hole], process=False), speck])
    out, info = finish_garment(punched)
    assert info["holes_filled"] == 1 and info["components_dropped"] == 1 and len(loop_lengths(out)) == 2
    # a garment whose own shortest opening is 21 cm: its reconstruction's 21 cm loops are openings, not pinholes
    small = reconstruction_max_hole(trimesh.Trimesh(tube.vertices, tube.faces[~hole], process=False))
    assert small < 0.21 and reconstruction_max_hole(tube) == RECONSTRUCTION_HOLE_MAX_M
    kept, info = finish_garment(punched, max_hole=small)
    assert info["holes_filled"] == 0 and len(loop_lengths(kept)) == 3


@pytest.mark.parametrize("bad", [0, -3])
def test_no_fairing_is_a_no_op(bad):
    from wordrobe_lite.meshing.cleanup import fair_surface

    tube = _tube()
    assert fair_surface(tube, iterations=bad) is tube
