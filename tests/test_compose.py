"""Two garments worn together (`wordrobe_lite.latent.compose`, ``wordrobe compose``): the merged mesh keeps both
garments, the inner one stays inside the outer one where they overlap (and would not without the layering), and the
command writes its three files or refuses bad input with nothing left behind.

The piercing measure (`piercing`): for points sampled on the inner garment's faces of a composed mesh, at heights
where both separately decoded garments exist, a horizontal ray from the body's vertical axis through the point is
cast against the outer garment's faces; piercing = the point's distance from the axis minus the farthest crossing
of the outer garment on that ray (> 0: the inner garment shows outside the outer one).
"""
from __future__ import annotations

import json

import numpy as np
import pytest
import torch
import trimesh
from scipy.spatial import cKDTree

from wordrobe_lite.cli import main
from wordrobe_lite.geometry.frame import NET_CENTER, NET_SCALE
from wordrobe_lite.geometry.mesh import sample_surface
from wordrobe_lite.latent import compose as C

torch.set_num_threads(1)

RES = 64                       # voxel 3 cm: the real-model tests stay within seconds
TOP, BOTTOM = "a short-sleeved longline t-shirt", "a knee-length skirt"


# ------------------------------------------------------------------------------------------------- helpers
def piercing(mesh, band, n=20000, seed=0):
    """Piercing (metres) of inner points in the height ``band`` whose axis ray crosses the outer garment (module
    docstring)."""
    part = mesh.metadata["part"]
    inner = trimesh.Trimesh(mesh.vertices, mesh.faces[part == C.INNER], process=False)
    outer = trimesh.Trimesh(mesh.vertices, mesh.faces[part == C.OUTER], process=False)
    p, _ = sample_surface(inner, n, seed)
    p = p[(p[:, 1] > band[0]) & (p[:, 1] < band[1])]
    r = np.hypot(p[:, 0], p[:, 2])
    dirs = np.stack([p[:, 0] / r, np.zeros_like(r), p[:, 2] / r], 1)
    origins = np.stack([np.zeros_like(r), p[:, 1], np.zeros_like(r)], 1)
    loc, ray, _ = outer.ray.intersects_location(origins, dirs, multiple_hits=True)
    far = np.full(len(p), np.nan)
    np.fmax.at(far, ray, np.hypot(loc[:, 0], loc[:, 2]))
    hit = np.isfinite(far)
    return r[hit] - far[hit]


def covered(points, mesh, tol):
    """Share of ``points`` within ``tol`` metres of ``mesh`` (dense surface samples)."""
    q, _ = sample_surface(mesh, 150_000, 1)
    return cKDTree(q).query(points)[0] < tol


class CylinderSpace:
    """A stand-in `LatentSpace` of exact UDFs: latent 0 is an open cylinder of radius ``r_in`` over y in
    [0.90, 1.30] m (a top), latent 1 one of radius ``r_out`` over [0.60, 1.05] m (a skirt)."""

    def __init__(self, r_in=0.20, r_out=0.17):
        self.shapes = {0: (r_in, 0.90, 1.30), 1: (r_out, 0.60, 1.05)}
        self.model = type("M", (), {"udf_clip": 0.1})()

    def udf_function(self, z, level=None):
        radius, lo, hi = self.shapes[int(np.asarray(z).reshape(-1)[0])]

        def udf(q):
            p = torch.as_tensor(q, dtype=torch.float32).reshape(-1, 3) / NET_SCALE + torch.tensor(NET_CENTER).float()
            dr = torch.hypot(p[:, 0], p[:, 2]) - radius
            dy = torch.clamp(torch.maximum(lo - p[:, 1], p[:, 1] - hi), min=0)
            return (torch.hypot(dr, dy) * NET_SCALE).clamp(max=0.1)

        return udf


def radius_at(udf, y, thetas=np.linspace(0, 2 * np.pi, 24, endpoint=False)):
    """Outermost radius (m) of a network-unit UDF on rays at height ``y``."""
    r, hit = C.trace_outermost(C._net_udf_m(udf), np.array([y, y + 0.001]), thetas)
    assert hit[0].all()
    return r[0]


# -------------------------------------------------------------------------------------- exact fields
def body_radius_at(y, thetas):
    """Outermost radius (m) of the body proxy on rays at height ``y`` (a fine scan of `body_sdf`)."""
    from wordrobe_lite.garments.body import body_sdf

    r = np.arange(0.0, 0.4, 0.0005)
    out = []
    for t in thetas:
        inside = body_sdf(np.stack([r * np.cos(t), np.full_like(r, y), r * np.sin(t)], 1), arms=False) < 0
        out.append(r[inside].max())
    return np.array(out)


def test_the_inner_layer_is_squeezed_a_gap_inside_the_outer_one_and_tucks_in_above_it():
    space, gap = CylinderSpace(r_in=0.25, r_out=0.22), 0.015
    fn = C.compose_udf(space, 0, 1, gap=gap)
    plain = C.compose_udf(space, 0, 1, layered=False)
    # without the layering the top is 3 cm outside the skirt; with it, one gap inside, all around
    assert np.allclose(radius_at(plain.inner, 1.0), 0.25, atol=0.002)
    assert np.allclose(radius_at(fn.inner, 1.0), 0.22 - gap, atol=0.003)
    assert np.allclose(radius_at(fn.outer, 1.0), 0.22, atol=0.002)         # the skirt does not move
    # above the waistband (1.05 m) the top returns to its own radius along a 45 degree tuck (no step), and stays there
    tuck = [radius_at(fn.inner, y).mean() for y in (1.04, 1.07, 1.09, 1.11)]
    assert tuck[0] == pytest.approx(0.22 - gap, abs=0.003) and 0.22 - gap + 0.01 < tuck[2] < 0.25 - 0.005
    assert np.all(np.diff(tuck) <= 0.02 + 0.003) and np.all(np.diff(tuck) >= 0)
    assert np.allclose(radius_at(fn.inner, 1.2), 0.25, atol=0.002)
    s = fn.layers.summary()
    assert s["overlap_m"][0] == pytest.approx(0.90, abs=0.011) and s["overlap_m"][1] == pytest.approx(1.05, abs=0.011)
    assert s["max_squeeze_inner_m"] == pytest.approx(0.25 - 0.22 + gap, abs=0.004) and s["max_push_outer_m"] < 1e-3


def test_where_the_body_is_in_the_way_the_outer_layer_is_pushed_out():
    space, gap = CylinderSpace(r_in=0.20, r_out=0.145), 0.015      # a waistband as tight as the body's sides
    fn = C.compose_udf(space, 0, 1, gap=gap)
    thetas = np.array([0.0, np.pi / 2, np.pi, 3 * np.pi / 2])       # +x (side), +z (front), -x, -z
    body = body_radius_at(1.0, thetas)
    assert body[0] > 0.145 - gap and body[1] < 0.145 - gap          # the case: no room at the sides, room in front
    r_in, r_out = radius_at(fn.inner, 1.0, thetas), radius_at(fn.outer, 1.0, thetas)
    assert (r_in >= body - 0.002).all()                             # never squeezed into the body
    assert (r_out - r_in >= gap - 0.003).all()                      # and the gap kept all around
    assert r_out[0] > 0.145 + 0.01 and r_out[2] > 0.145 + 0.01      # by moving the skirt out at the sides
    assert r_out[1] == pytest.approx(0.145, abs=0.002) and r_in[1] == pytest.approx(0.145 - gap, abs=0.003)


# ---------------------------------------------------------------------------------------- real models
@pytest.fixture(scope="module")
def t2g():
    from wordrobe_lite.text.garment import Text2Garment

    return Text2Garment.load()


@pytest.fixture(scope="module")
def top_and_skirt(t2g):
    """Latents of the two prompts, each garment decoded alone, and the composition with and without layering."""
    zi, zo = t2g.latent_from_text(TOP), t2g.latent_from_text(BOTTOM)
    alone = t2g.decode(zi, RES), t2g.decode(zo, RES)
    return (zi, zo, alone, C.compose_mesh(t2g.space, zi, zo, resolution=RES),
            C.compose_mesh(t2g.space, zi, zo, resolution=RES, layered=False))


def test_the_merged_mesh_covers_both_garments(top_and_skirt):
    _, _, (top, skirt), mesh, _ = top_and_skirt
    vox = C.voxel_m(RES)
    pf = mesh.metadata["part_faces"]
    assert pf["inner"][0] == 0 and pf["inner"][1] == pf["outer"][0] and pf["outer"][1] == len(mesh.faces)
    part = mesh.metadata["part"]
    assert (part[: pf["inner"][1]] == C.INNER).all() and (part[pf["outer"][0]:] == C.OUTER).all()
    # the outer garment is pushed out by at most about a voxel (the gap): all of it is still there
    p_out, _ = sample_surface(skirt, 5000, 0)
    assert covered(p_out, mesh, 2 * vox).mean() > 0.97
    # the inner garment is all there where it is not squeezed (hidden under the skirt)
    p_in, _ = sample_surface(top, 5000, 0)
    k_in, _ = mesh.metadata["layers"].scales(p_in)
    free = k_in > 0.98
    assert free.mean() > 0.6 and covered(p_in[free], mesh, 2 * vox).mean() > 0.97
    # and the two separately decoded garments account for nearly every face of the merged one
    q, _ = sample_surface(mesh, 5000, 2)
    near = covered(q, top, 3 * vox) | covered(q, skirt, 3 * vox)
    assert near.mean() > 0.97


def test_the_inner_garment_stays_inside_the_outer_one_where_they_overlap(top_and_skirt):
    _, _, (top, skirt), mesh, plain = top_and_skirt
    vox = C.voxel_m(RES)
    band = (max(top.vertices[:, 1].min(), skirt.vertices[:, 1].min()),
            min(top.vertices[:, 1].max(), skirt.vertices[:, 1].max()))
    assert band[1] - band[0] > 0.08                          # a real overlap: the tee's lower part and the waist
    layered, naive = piercing(mesh, band), piercing(plain, band)
    assert len(layered) > 200 and len(naive) > 200
    assert layered.max() <= vox and np.percentile(layered, 95) <= 0.0
    # the measure can fail: the plain min(UDF_a, UDF_b) leaves the tee hanging out of the skirt
    assert naive.max() > vox and np.percentile(naive, 50) > 0.01


# -------------------------------------------------------------------------------------------------- CLI
def _leftovers(folder):
    return sorted(p.name for p in folder.iterdir() if p.name.startswith((".tmp-", ".old-")))


def test_compose_writes_obj_preview_and_json(t2g, tmp_path, capsys, monkeypatch):
    from wordrobe_lite.fileio import read_obj
    from wordrobe_lite.text.garment import Text2Garment

    monkeypatch.setattr(Text2Garment, "load", classmethod(lambda cls, *a, **k: t2g))   # loaded once per module
    out = tmp_path / "outfit"
    assert main(["compose", BOTTOM, TOP, "--inner", "second", "--out", str(out), "--resolution", "32"]) == 0
    assert "wrote" in capsys.readouterr().out
    assert sorted(p.name for p in out.iterdir()) == ["garment.json", "garment.obj", "preview.png"]
    rec = json.loads((out / "garment.json").read_text())
    assert rec["kind"] == "compose" and rec["prompts"] == [BOTTOM, TOP] and rec["inner"] == "second"
    assert [g["layer"] for g in rec["garments"]] == ["outer", "inner"] and "latent" not in rec
    assert np.allclose(rec["garments"][1]["latent"], t2g.latent_from_text(TOP), atol=1e-6)
    assert rec["embedder"]["name"] and rec["mapping"] and rec["latent_model"]
    assert rec["layering"]["gap_m"] == pytest.approx(C.default_gap(32), abs=1e-4)
    assert len(read_obj(out / "garment.obj").faces) == rec["n_faces"] == rec["part_faces"]["outer"][1] > 0
    assert (out / "preview.png").stat().st_size > 2000
    assert _leftovers(tmp_path) == []


@pytest.mark.parametrize("prompts, message", [(["", TOP], "first prompt: the prompt is empty"),
                                              ([TOP, "  \n "], "second prompt: the prompt is empty"),
                                              ([TOP, "!!!"], "no letters")])
def test_compose_refuses_bad_prompts_before_loading_and_writes_nothing(tmp_path, capsys, monkeypatch, prompts,
                                                                       message):
    from wordrobe_lite.text.garment import Text2Garment

    def no_load(cls, *a, **k):
        raise AssertionError("models loaded before the prompts were checked")

    monkeypatch.setattr(Text2Garment, "load", classmethod(no_load))
    out = tmp_path / "out"
    assert main(["compose", *prompts, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert message in err and err.startswith("wordrobe compose: error:") and err.count("\n") == 1
    assert not out.exists() and _leftovers(tmp_path) == []
    assert main(["compose", TOP, BOTTOM, "--out", str(out), "--gap", "-0.01"]) == 2
    assert "--gap" in capsys.readouterr().err and not out.exists()
