"""``wordrobe drape`` and `wordrobe_lite.sim`: the metrics and the garment checks without a simulator (always run),
and a tiny drape that runs only where Newton is installed."""
import importlib.util

import numpy as np
import pytest
import trimesh

from wordrobe_lite.cli import main
from wordrobe_lite.garments.body import body_sdf
from wordrobe_lite.garments.frame import frame
from wordrobe_lite.sim import metrics
from wordrobe_lite.sim.drape import (
    DrapeConfig,
    DrapeError,
    check_garment,
    drape,
    import_newton,
    push_out,
    repair_non_manifold,
    weld,
)

HAS_NEWTON = importlib.util.find_spec("newton") is not None and importlib.util.find_spec("warp") is not None
needs_newton = pytest.mark.skipif(
    not HAS_NEWTON, reason='newton is an optional extra (pip install -e ".[sim]"); the first warp kernel compile '
                           "takes about 2 min")


def tube(n_around=20, n_rows=10, y0=None, y1=None, ease=0.03):
    """An open skirt-like tube around the hips, split at one seam (the first column repeated with u = 1)."""
    fr = frame()
    y0 = fr.hip_y - 0.15 if y0 is None else y0
    y1 = fr.waist_y if y1 is None else y1
    t = np.linspace(0, 2 * np.pi, n_around + 1)
    ys = np.linspace(y0, y1, n_rows)
    tt, yy = np.meshgrid(t, ys)
    v = np.stack([(fr.hip_half_width + ease) * np.cos(tt), yy, (fr.hip_half_depth + ease) * np.sin(tt)], -1)
    uv = np.stack([tt / (2 * np.pi), (yy - y0) / (y1 - y0)], -1).reshape(-1, 2)
    idx = np.arange(n_rows * (n_around + 1)).reshape(n_rows, n_around + 1)
    a, b, c, d = idx[:-1, :-1], idx[:-1, 1:], idx[1:, :-1], idx[1:, 1:]
    f = np.concatenate([np.stack([a, b, d], -1).reshape(-1, 3), np.stack([a, d, c], -1).reshape(-1, 3)])
    m = trimesh.Trimesh(v.reshape(-1, 3), f, process=False)
    m.visual = trimesh.visual.TextureVisuals(uv=uv)
    return m


def test_metrics_on_known_values():
    sdf = np.array([-0.01, -0.002, 0.0, 0.004, 0.05, 0.3])
    pen = metrics.penetration(sdf)
    assert pen["max_depth"] == pytest.approx(0.01) and pen["inside_share"] == pytest.approx(2 / 6)
    rest = metrics.rest_distance(sdf)
    assert rest["touch_share"] == pytest.approx(4 / 6) and rest["median"] == pytest.approx(0.0)
    v0 = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0.0]])
    v1 = v0 * np.array([1.1, 1.0, 1.0])
    st = metrics.edge_stretch(v1, v0, metrics.edges_of([[0, 1, 2]]))
    assert st["max"] == pytest.approx(0.1) and st["mean"] > 0
    assert metrics.edge_stretch(v0 * 0.5, v0, metrics.edges_of([[0, 1, 2]]))["max"] == 0.0  # compression is 0
    assert metrics.mean_speed(np.array([[3.0, 4, 0], [0, 0, 0]])) == pytest.approx(2.5)
    fell = v0 - np.array([0, 1.0, 0]) * np.array([[0], [1], [0]])
    fell[2] = np.nan
    assert metrics.lost_vertices(fell, v0) == 2
    assert metrics.settled_time([0.1, 0.2, 0.3, 0.4], [1.0, 0.01, 0.2, 0.01]) == pytest.approx(0.4)
    assert metrics.settled_time([0.1, 0.2], [1.0, 1.0]) is None
    assert metrics.non_manifold_edges([[0, 1, 2], [0, 1, 3], [0, 1, 4]]) == 1


def test_goals_and_drape_metrics_of_a_resting_garment():
    m = tube()
    v, f, _ = weld(m.vertices, m.faces)
    out = metrics.drape_metrics(v, v, f, body_sdf(v), final_speed=0.0)
    out["settled_at_s"] = 0.5
    g = metrics.goals(out, wall_s=1.0)
    assert out["lost_vertices"] == 0 and out["stretch"]["p99"] == 0.0
    assert g["nothing_lost"] and g["stretch_p99"] and g["settled_by_s"] and g["wall_s"]


def test_weld_merges_a_uv_seam_and_maps_back():
    m = tube(n_around=8, n_rows=3)
    v, f, inverse = weld(m.vertices, m.faces)
    assert len(v) == 8 * 3 and len(inverse) == len(m.vertices)
    np.testing.assert_allclose(v[inverse], m.vertices, atol=1e-6)
    check_garment(v, f, DrapeConfig.default())  # one manifold piece


def test_push_out_leaves_the_body():
    fr = frame()
    p = np.array([[0.0, fr.chest_y, fr.chest_half_depth - 0.01], [0.0, fr.chest_y, 0.5]])  # 1 cm in; far out
    q, moved = push_out(p, body_sdf, 0.005)
    assert moved == 1 and body_sdf(q).min() > 0.004


@pytest.mark.parametrize("case, words", [("pieces", "separate pieces"), ("nonmanifold", "non-manifold"),
                                         ("big", "decimate")])
def test_undrapeable_garments_are_refused(case, words):
    m = tube()
    v, f, _ = weld(m.vertices, m.faces)
    cfg = DrapeConfig.default()
    if case == "pieces":
        v, f = np.concatenate([v, v + [0, 0.5, 0]]), np.concatenate([f, f + len(v)])
    elif case == "nonmanifold":
        v, f = np.concatenate([v, [[0, 2.0, 0]]]), np.concatenate([f, [[f[0, 1], f[0, 2], len(v)]]])
    else:
        cfg = cfg.replace(max_particles=10)
    with pytest.raises(DrapeError, match=words):
        check_garment(v, f, cfg)


def flapped_tube():
    """The welded tube with a flap on an inner edge (that edge is shared by three triangles)."""
    v, f, _ = weld(tube().vertices, tube().faces)
    return np.concatenate([v, [[0, 2.0, 0]]]), np.concatenate([f, [[f[0, 1], f[0, 2], len(v)]]])


def test_repair_drops_a_flap_and_splits_an_edge_four_faces_share():
    v, f = flapped_tube()
    rv, rf, source = repair_non_manifold(v, f)
    assert len(rf) == len(f) - 1 and len(rv) == len(v) and metrics.non_manifold_edges(rf) == 0
    assert len(np.setdiff1d(np.arange(len(rv)), rf)) == 1  # the flap's tip, in no face now
    v, f, _ = weld(tube().vertices, tube().faces)
    e = metrics.edges_of(f)
    y = v[e][:, :, 1]
    k, j = e[np.nonzero((y[:, 0] == y[:, 1]) & (np.abs(y[:, 0] - np.median(v[:, 1])) < 0.02))[0][0]]  # a ring edge
    u, d = (v[j] - v[k]) / np.linalg.norm(v[j] - v[k]), v - v[k]
    other = v[k] + np.cross(u, d) + np.outer(d @ u, u)  # turned 90 degrees about that edge
    v2, f2, _ = weld(np.concatenate([v, other]), np.concatenate([f, f + len(v)]))
    assert len(v2) == 2 * len(v) - 2 and metrics.non_manifold_edges(f2) == 1  # the two tubes share one edge
    rv, rf, source = repair_non_manifold(v2, f2)
    assert len(rv) == len(v2) + 2 and len(rf) == len(f2) and metrics.non_manifold_edges(rf) == 0
    np.testing.assert_array_equal(rv, v2[source])


def test_missing_newton_names_the_extra(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "newton", None)
    with pytest.raises(DrapeError, match=r'pip install -e "\.\[sim\]"'):
        import_newton()


def test_cli_refuses_two_pieces_in_one_line(tmp_path, capsys):
    m = tube()
    two = trimesh.util.concatenate([m, m.copy().apply_translation([0, 0.6, 0])])
    path = tmp_path / "two.obj"
    two.export(path)
    assert main(["drape", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "separate pieces" in err[0]
    assert main(["drape", str(tmp_path / "missing.obj"), "--out", str(tmp_path / "out")]) == 2


@needs_newton
def test_tiny_drape_keeps_topology_and_writes_files(tmp_path):
    from wordrobe_lite.fileio import read_json
    from wordrobe_lite.sim.drape import write_outputs

    m = tube()
    result = drape(m, DrapeConfig.tiny())
    assert result.vertices.shape == m.vertices.shape and np.isfinite(result.vertices).all()
    assert result.metrics["lost_vertices"] == 0
    assert len(result.frames) == result.info["frames"] > 0
    assert result.vertices[:, 1].mean() < m.vertices[:, 1].mean()  # gravity pulled it down
    paths = write_outputs(m, result, tmp_path)
    assert {"draped.obj", "draped.glb", "preview.png", "report.json"} <= set(paths)
    back = trimesh.load(paths["draped.obj"], process=False, force="mesh")
    assert len(back.vertices) == len(m.vertices) and len(back.faces) == len(m.faces)
    report = read_json(paths["report.json"])
    assert report["engine"]["engine"] == "newton" and report["run"]["compile_s"] >= 0
    assert set(report["goals"]) >= {"nothing_lost", "p99_depth", "stretch_p99"}


@needs_newton
def test_a_flap_on_an_edge_is_dropped_and_its_tip_carried_along():
    v, f = flapped_tube()
    result = drape(trimesh.Trimesh(v, f, process=False), DrapeConfig.tiny())
    assert result.info["loose_vertices"] == 1 and result.metrics["lost_vertices"] == 0
    assert np.isfinite(result.vertices).all() and result.vertices[-1, 1] < v[-1, 1]  # the tip fell with the cloth


def test_waist_rim_pins_bottoms_only():
    from wordrobe_lite.sim.drape import waist_rim

    fr = frame()
    m = tube()  # a skirt: top at the waist, below the chest
    v, f, _ = weld(m.vertices, m.faces)
    rim = waist_rim(v, f, fr, DrapeConfig.default())
    assert len(rim) == 20 and np.allclose(v[rim, 1], v[:, 1].max())
    top = tube(y0=fr.waist_y, y1=fr.chest_y + 0.1)  # reaches above the chest: hangs from the shoulders
    tv, tf, _ = weld(top.vertices, top.faces)
    assert len(waist_rim(tv, tf, fr, DrapeConfig.default())) == 0
    assert len(waist_rim(v, f, fr, DrapeConfig.default().replace(pin_waist=False))) == 0


def test_a_loose_waistband_is_drawn_in_onto_the_body():
    from wordrobe_lite.sim.drape import cinch, waist_rim

    fr = frame()
    v, f, _ = weld(*(lambda m: (m.vertices, m.faces))(tube(ease=0.03)))  # a waist cut 3 cm looser than the body
    rim = waist_rim(v, f, fr, DrapeConfig.default())
    sdf = lambda p: body_sdf(p, fr)  # noqa: E731
    assert sdf(v[rim]).min() > 0.02
    out = cinch(v, rim, sdf, 0.006)
    assert np.allclose(sdf(out[rim]), 0.006, atol=0.002)           # the rim sits on the body, just off it
    others = np.setdiff1d(np.arange(len(v)), rim)
    assert np.array_equal(out[others], v[others])                   # nothing else moves
    assert np.allclose(out[rim, 1], v[rim, 1], atol=0.01)            # drawn in, not down
    inside = v.copy()
    inside[rim] = cinch(v, rim, sdf, 0.006)[rim]
    assert np.array_equal(cinch(inside, rim, sdf, 0.05), inside)     # never pushed out
