"""Tests of the procedural garment generator (wordrobe_lite.garments): topology, frame, clearance, params,
captions, determinism and errors.  One garment per category is generated once per session (about 10 s)."""
from __future__ import annotations

import json
import re

import numpy as np
import pytest

from wordrobe_lite import garments
from wordrobe_lite.garments import body, captions, params
from wordrobe_lite.geometry import topology
from wordrobe_lite.geometry.mesh import face_areas
from wordrobe_lite.garments.frame import frame
from wordrobe_lite.geometry.frame import to_network

EXPECTED_LOOPS = {
    "tee": 4, "tee_sleeveless": 4, "dress": 4, "dress_sleeveless": 4, "wb_dress_sleeveless": 4, "tee_hood": 4,
    "jacket": 3, "jacket_sleeveless": 3, "jacket_hood": 3, "jacket_hood_sleeveless": 3,
    "skirt_2_panels": 2, "skirt_4_panels": 2, "skirt_8_panels": 2, "skirt_waistband": 2,
    "pants_straight_sides": 3, "wb_pants_straight": 3,
    "jumpsuit": 5, "jumpsuit_sleeveless": 5, "wb_jumpsuit_sleeveless": 5,
}
BANNED = re.compile(r"\b(red|blue|green|yellow|black|white|grey|gray|pink|purple|orange|brown|beige|navy|"
                    r"colou?r\w*|cotton|denim|leather|silk|wool|linen|polyester|satin|velvet|lace|nylon|"
                    r"knit\w*|fabric|material|striped|floral|plaid)\b", re.I)
SEED = 1


@pytest.fixture(scope="module")
def batch():
    """One garment per category (seed 1), generated once."""
    return {c: garments.build_garment(c, SEED) for c in garments.CATEGORIES}


def test_category_split_matches_the_dataset():
    assert len(garments.CATEGORIES) == 19 and len(garments.SEEN) == 12 and len(garments.UNSEEN) == 7
    assert set(garments.SEEN) | set(garments.UNSEEN) == set(garments.CATEGORIES) == set(EXPECTED_LOOPS)
    assert not set(garments.SEEN) & set(garments.UNSEEN)
    assert {"jacket_hood_sleeveless", "skirt_waistband", "tee_hood", "jacket_sleeveless", "dress", "jumpsuit",
            "wb_jumpsuit_sleeveless"} == set(garments.UNSEEN)


@pytest.mark.parametrize("category", sorted(EXPECTED_LOOPS))
def test_topology_of_every_category(batch, category):
    g = batch[category]
    m = g.mesh
    assert isinstance(g, garments.Garment) and g.category == category and g.seed == SEED
    loops = topology.boundary_loops(m)
    assert len(loops) == EXPECTED_LOOPS[category], [len(lp) for lp in loops]
    assert all(len(lp) >= 8 for lp in loops)
    assert topology.edge_manifold(m)
    assert topology.n_components(m) == 1
    assert 5_000 <= len(m.faces) <= 20_000
    f = np.asarray(m.faces)
    assert np.all((f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2]))
    assert face_areas(np.asarray(m.vertices), f).min() > 1e-10


def test_garments_stay_outside_the_body(batch):
    # the field construction guarantees builder.EASE (7 mm) minus sampling error; require 3 mm
    for c, g in batch.items():
        d = body.body_sdf(g.mesh.vertices)
        assert d.min() > 0.003, (c, d.min())


@pytest.mark.parametrize("category", ["tee", "jacket_hood", "skirt_8_panels", "jumpsuit_sleeveless"])
def test_no_self_intersection(batch, category):
    assert len(topology.self_intersections(batch[category].mesh)) == 0


def test_self_intersection_detector_finds_a_crossing():
    import trimesh

    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0.2, 0.2, -0.5], [0.3, 0.2, 0.5], [0.2, 0.4, 0.5]], float)
    crossing = trimesh.Trimesh(v, [[0, 1, 2], [3, 4, 5]], process=False)
    assert len(topology.self_intersections(crossing)) > 0
    apart = trimesh.Trimesh(v + np.array([[0, 0, 0]] * 3 + [[0, 0, 2]] * 3), [[0, 1, 2], [3, 4, 5]], process=False)
    assert len(topology.self_intersections(apart)) == 0


def _loop_centroids(g):
    return [g.mesh.vertices[lp].mean(axis=0) for lp in topology.boundary_loops(g.mesh)]


def test_canonical_frame(batch):
    fr = frame()
    for c, g in batch.items():
        v = np.asarray(g.mesh.vertices)
        assert v[:, 1].min() > 0.0, c                          # above the floor
        assert np.abs(to_network(v)).max() < 1.0, c            # inside the network cube
        width = v[:, 0].max() - v[:, 0].min()                  # left-right symmetric up to the random folds
        assert abs(v[:, 0].max() + v[:, 0].min()) < 0.1 * width, c
    # sleeve openings of a tee: one on +X, one on -X, at the same height, beyond the shoulders
    cents = sorted(_loop_centroids(batch["tee"]), key=lambda c: c[0])
    left, right = cents[-1], cents[0]
    assert left[0] > fr.shoulder_half_width and right[0] < -fr.shoulder_half_width
    assert abs(left[0] + right[0]) < 0.02 and abs(left[1] - right[1]) < 0.02
    # jacket: the opening that joins neck and hem runs down the front (+Z) at mid-height
    jk = batch["jacket"]
    front = jk.mesh.vertices[topology.boundary_loops(jk.mesh)[0]]
    mid = front[(front[:, 1] > fr.waist_y - 0.05) & (front[:, 1] < fr.chest_y)]
    assert len(mid) > 4 and np.all(mid[:, 2] > 0.05) and np.all(np.abs(mid[:, 0]) < 0.06)
    # hood: the face opening (highest loop) faces +Z
    hood = max(_loop_centroids(batch["tee_hood"]), key=lambda c: c[1])
    assert hood[1] > fr.chin_y and hood[2] > 0.05
    # pants: the two leg openings are near the floor, one on each side
    legs = sorted(_loop_centroids(batch["pants_straight_sides"]), key=lambda c: c[1])[:2]
    assert legs[0][0] * legs[1][0] < 0 and max(legs[0][1], legs[1][1]) < fr.knee_y + 0.2


def test_hems_and_waists_follow_the_parameters(batch):
    g = batch["skirt_4_panels"]
    ys = sorted(c[1] for c in _loop_centroids(g))
    assert abs(ys[0] - g.params["hem_y"]) < 0.01
    assert abs(ys[1] - (frame().waist_y + g.params["rise"])) < 0.01
    short = garments.build_garment("tee", 3, overrides={"sleeve_length": 0.25})
    long = garments.build_garment("tee", 3, overrides={"sleeve_length": 1.0})
    assert max(c[0] for c in _loop_centroids(long)) > max(c[0] for c in _loop_centroids(short)) + 0.3


def test_a_pose_lowers_the_sleeves():
    t = garments.build_garment("tee", 4, overrides={"sleeve_length": 0.9})
    a = garments.build_garment("tee", 4, arm_angle_deg=45.0, overrides={"sleeve_length": 0.9})
    assert a.arm_angle_deg == 45.0
    assert len(topology.boundary_loops(a.mesh)) == 4 and topology.edge_manifold(a.mesh)
    sleeve_t = max(_loop_centroids(t), key=lambda c: c[0])
    sleeve_a = max(_loop_centroids(a), key=lambda c: c[0])
    assert sleeve_a[1] < sleeve_t[1] - 0.25          # about 0.9 * 0.57 * sin(45 deg) = 0.36 m lower
    assert body.body_sdf(a.mesh.vertices, frame(45.0)).min() > 0.003


def test_same_seed_same_mesh_and_different_seed_differs():
    a = garments.build_garment("skirt_4_panels", 7)
    b = garments.build_garment("skirt_4_panels", 7)
    assert a.mesh.vertices.tobytes() == b.mesh.vertices.tobytes()
    assert a.mesh.faces.tobytes() == b.mesh.faces.tobytes()
    assert a.params == b.params and a.captions == b.captions
    c = garments.build_garment("skirt_4_panels", 8)
    assert c.params != a.params


def test_fine_detail_is_real():
    """Pleats and folds move the surface by centimetres (so coarse and fine ground truths differ)."""
    from scipy.spatial import cKDTree

    base = {"pleats": 0, "fold_amplitude": 0.002, "flare": 0.1, "hem_y": 0.45}
    flat = garments.build_garment("skirt_8_panels", 5, overrides=base)
    pleated = garments.build_garment("skirt_8_panels", 5, overrides={**base, "pleats": 16, "pleat_depth": 0.014,
                                                                 "fold_amplitude": 0.011})
    d, _ = cKDTree(flat.mesh.vertices).query(pleated.mesh.vertices)
    assert np.percentile(d, 95) > 0.008


def test_params_are_json_and_within_their_space():
    for c in garments.CATEGORIES:
        space = garments.param_space(c)
        json.dumps(space)
        for seed in range(6):
            p = garments.sample_params(c, seed)
            assert set(p) == set(space)
            json.dumps(p)
            for k, v in p.items():
                s = space[k]
                if s["type"] == "float":
                    assert s["low"] <= v <= s["high"], (c, k, v)
                else:
                    assert v in s["choices"], (c, k, v)
    assert garments.sample_params("tee", 0) != garments.sample_params("tee", 1)
    # categories draw from their own streams (stable offsets, not Python's salted hash)
    assert params.category_offset("tee") == params.category_offset("tee") != params.category_offset("dress")


def test_captions_are_geometric_varied_and_follow_params(batch):
    for c, g in batch.items():
        assert len(g.captions) >= 3 and len(set(g.captions)) == len(g.captions)
        for text in g.captions:
            assert not BANNED.search(text), text
    short = captions.captions("tee", {**garments.sample_params("tee", 2), "sleeve_length": 0.25}, 2)
    long = captions.captions("tee", {**garments.sample_params("tee", 2), "sleeve_length": 1.0}, 2)
    assert any("short-sleeved" in t for t in short) and any("long-sleeved" in t for t in long)
    p = garments.sample_params("skirt_8_panels", 3)
    mini = captions.captions("skirt_8_panels", {**p, "hem_y": 0.7, "flare": 0.27}, 3)
    maxi = captions.captions("skirt_8_panels", {**p, "hem_y": 0.16, "flare": 0.0}, 3)
    assert any("mini" in t for t in mini) and any("very flared" in t for t in mini)
    assert any("ankle-length" in t for t in maxi) and any("straight" in t for t in maxi)
    assert any("eight" in t for t in mini)
    assert captions.captions("tee", p_tee := garments.sample_params("tee", 9), 9) == captions.captions("tee", p_tee, 9)


def test_bad_inputs_raise_clear_errors():
    with pytest.raises(ValueError, match="skirt_2_panels"):
        garments.build_garment("skirt_3_panels", 0)
    with pytest.raises(ValueError, match="sleeve_length"):
        garments.build_garment("tee", 0, overrides={"sleev_length": 0.5})
    with pytest.raises(ValueError, match=r"\[0\.22, 1\.0\]"):
        garments.build_garment("tee", 0, overrides={"sleeve_length": 3.0})
    with pytest.raises(ValueError, match="crew"):
        garments.build_garment("tee", 0, overrides={"neckline": "turtle"})
    with pytest.raises(ValueError, match="seed"):
        garments.sample_params("tee", -1)
    with pytest.raises(ValueError, match="arm angle"):
        garments.build_garment("tee", 0, arm_angle_deg=95.0)


def test_body_proxy():
    m = body.body_mesh(voxel=0.02)
    assert m.is_watertight and 0.04 < m.volume < 0.11
    assert np.abs(body.body_sdf(m.vertices)).max() < 0.01
    fr = frame()
    pts = np.array([[0, fr.chest_y, 0], [0, fr.chest_y, 0.5], fr.wrist(1), [0, fr.head_top_y + 0.1, 0]])
    d = body.body_sdf(pts)
    assert d[0] < 0 and d[1] > 0.3 and d[2] < 0 and d[3] > 0.05


def test_clip_by_field_and_loops_on_a_grid():
    import trimesh

    # a 20x20 quad grid in the unit square, clipped by a circle: one hole
    n = 21
    xs, ys = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n), indexing="ij")
    v = np.stack([xs.ravel(), ys.ravel(), np.zeros(n * n)], 1)
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    f = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    val = np.hypot(v[:, 0] - 0.5, v[:, 1] - 0.5) - 0.25
    cv, cf = topology.clip_by_field(v, f, val, min_abs=0.005)
    m = trimesh.Trimesh(cv, cf, process=False)
    assert topology.edge_manifold(m) and len(topology.boundary_loops(m)) == 2
    assert abs(m.area - (1 - np.pi * 0.25 ** 2)) < 0.01
    # a non-manifold edge (three faces) is reported
    bad = trimesh.Trimesh(np.eye(3).tolist() + [[0, 0, 0], [1, 1, 1]], [[0, 1, 2], [0, 1, 3], [1, 0, 4]],
                          process=False)
    assert not topology.edge_manifold(bad)


def test_a_part_twin_is_the_same_garment_with_the_part_added_or_removed():
    import trimesh

    from wordrobe_lite.garments.generator import generate_twin

    fr = frame()
    hooded = garments.build_garment("jacket_hood", 3)
    twin = generate_twin("jacket_hood", 3, "jacket")
    assert twin.category == "jacket" and twin.seed == 3
    shared = set(hooded.params) & set(twin.params)
    assert shared and all(twin.params[k] == hooded.params[k] for k in shared)  # in range for both: copied
    top = lambda m: float(m.vertices[:, 1].max())  # noqa: E731
    assert top(hooded.mesh) > fr.chin_y + 0.2 and top(twin.mesh) < fr.chin_y + 0.05  # the hood is gone ...
    v = np.asarray(twin.mesh.vertices)
    body = v[v[:, 1] < fr.shoulder_y - 0.1]
    d = trimesh.proximity.closest_point(hooded.mesh, body[::4])[1]
    other = trimesh.proximity.closest_point(garments.build_garment("jacket", 3).mesh, body[::4])[1]
    # ... and the body (folds included) is the hooded jacket's, far closer than the jacket of the same seed's
    assert np.percentile(d, 95) < 0.005 and np.median(other) > 3 * np.median(d)
    # and back: a twin of a jacket grows a hood; a tee's twin loses its sleeves; twins are reproducible
    assert top(generate_twin("jacket", 3, "jacket_hood").mesh) > fr.chin_y + 0.2
    half_width = lambda m: float(np.abs(m.vertices[:, 0]).max())  # noqa: E731
    assert half_width(garments.build_garment("tee", 4).mesh) > 0.4 > half_width(generate_twin("tee", 4, "tee_sleeveless").mesh)
    again = generate_twin("jacket_hood", 3, "jacket")
    assert np.array_equal(again.mesh.vertices, twin.mesh.vertices) and np.array_equal(again.mesh.faces, twin.mesh.faces)
    with pytest.raises(ValueError, match="unknown garment category"):
        generate_twin("jacket_hood", 3, "cape")
