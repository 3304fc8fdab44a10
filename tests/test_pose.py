"""``garments.pose``: measuring the arm pose of a garment and raising A-pose sleeves to the canonical T-pose."""
from __future__ import annotations

import numpy as np
import pytest


@pytest.fixture(scope="module")
def tees():
    """One generated tee (long sleeves with seed 7) in the T-pose and in A-poses of 30 and 45 degrees."""
    from wordrobe_lite.garments import build_garment

    return {a: build_garment("tee", 7, arm_angle_deg=a).mesh for a in (0, 30, 45)}


def _cd(a, b):
    from wordrobe_lite.geometry.mesh import to_network_mesh
    from wordrobe_lite.geometry.metrics import chamfer_distance

    return chamfer_distance(to_network_mesh(a), to_network_mesh(b), n=5000, seed=0)


def test_the_arm_angle_of_generated_garments_is_measured(tees):
    from wordrobe_lite.garments import build_garment
    from wordrobe_lite.garments.pose import MIN_ANGLE_DEG, estimate_arm_angle

    assert abs(estimate_arm_angle(tees[0])) < MIN_ANGLE_DEG  # a T-pose garment is left alone
    for a in (30, 45):
        assert abs(estimate_arm_angle(tees[a]) - a) <= 2.0
    # short flared sleeves in the T-pose (their area scores alike over many axes: the cuffs decide) stay put
    for cat, seed in (("tee", 5), ("tee_hood", 2), ("jumpsuit", 4)):
        assert abs(estimate_arm_angle(build_garment(cat, seed).mesh)) < MIN_ANGLE_DEG, (cat, seed)
        assert abs(estimate_arm_angle(build_garment(cat, seed, arm_angle_deg=45).mesh) - 45) <= 4.0, (cat, seed)
    # no sleeve past the shoulder: nothing to measure (and nothing to move)
    assert estimate_arm_angle(build_garment("tee_sleeveless", 7, arm_angle_deg=45).mesh) is None
    assert estimate_arm_angle(build_garment("pants_straight_sides", 7).mesh) is None


def test_raising_the_arms_gives_back_the_t_pose_garment(tees):
    """The A-pose tee with its arms raised is (nearly) the T-pose tee of the same seed: the generator built both
    around one body, whose arms turn about the shoulder joints, which is what `raise_arms` undoes."""
    from wordrobe_lite.garments.pose import estimate_arm_angle, lower_arms, raise_arms

    for a in (30, 45):
        posed = tees[a]
        raised = posed.copy()
        raised.vertices = raise_arms(posed.vertices, estimate_arm_angle(posed))
        before, after = _cd(posed, tees[0]), _cd(raised, tees[0])
        # measured: 54 -> 1.8e-4 at 30 degrees, 119 -> 2.7e-4 at 45 (the torso alone differs by ~1e-4)
        assert after < 0.1 * before and after < 6e-4, (a, before, after)
        # lowering them again puts every vertex back within a few centimetres (the blend at the shoulder)
        back = lower_arms(raised.vertices, estimate_arm_angle(posed))
        assert np.abs(back - posed.vertices).max() < 0.04
        hem = posed.vertices[:, 1] < 1.0
        assert np.abs(back[hem] - posed.vertices[hem]).max() < 1e-4  # the hem stays (sub-millimetre)


def test_align_to_canonical_raises_the_arms_of_an_a_pose_top_and_from_canonical_lowers_them(tees, tmp_path):
    from wordrobe_lite.fileio import write_obj
    from wordrobe_lite.garments import io

    posed = tees[45]
    out, rep = io.align_to_canonical(posed, frame="canonical", units="m", category="tee")
    assert abs(rep["arm_angle_deg"] - 45) <= 2 and "raised" in rep["pose"]
    assert _cd(out, tees[0]) < 6e-4
    assert np.abs(io.from_canonical(out.vertices, rep) - posed.vertices).max() < 0.04  # overlays the input again
    kept, rep_keep = io.align_to_canonical(posed, frame="canonical", units="m", category="tee", pose="keep")
    assert np.array_equal(kept.vertices, posed.vertices) and rep_keep["arm_angle_deg"] is None
    same, rep_t = io.align_to_canonical(tees[0], frame="canonical", units="m", category="tee")
    assert np.array_equal(same.vertices, tees[0].vertices) and rep_t["arm_angle_deg"] is None
    with pytest.raises(ValueError, match="unknown pose 'apose'; choose one of auto, keep"):
        io.align_to_canonical(posed, pose="apose")
    write_obj(tmp_path / "tee.obj", posed)
    mesh, _, rep_file = io.prepare_mesh(tmp_path / "tee.obj", frame="canonical", units="m", category="tee")
    # the same mesh read back from an OBJ file (6 significant digits) gives the same pose and the same vertices
    assert rep_file["arm_angle_deg"] == pytest.approx(rep["arm_angle_deg"], abs=1e-3)
    assert np.allclose(mesh.vertices, out.vertices, atol=1e-4)


def test_real_a_pose_tops_come_in_with_horizontal_sleeves(real_garments_dir):
    """The real jacket and t-shirt are A-pose; imported, their sleeves reach out sideways at shoulder height."""
    from wordrobe_lite.garments.frame import frame
    from wordrobe_lite.garments.io import prepare_mesh

    fr = frame()
    for name in ("mh_female_jacket.obj", "mh_male_tshirt.obj"):
        raw, _, raw_rep = prepare_mesh(real_garments_dir / name, pose="keep")
        mesh, _, rep = prepare_mesh(real_garments_dir / name)
        assert 40 <= rep["arm_angle_deg"] <= 65, rep["arm_angle_deg"]
        v, r = np.asarray(mesh.vertices), np.asarray(raw.vertices)
        if name == "mh_female_jacket.obj":  # long sleeves: the cuffs end at shoulder height, not 40 cm below
            tip, raw_tip = v[np.argmax(np.abs(v[:, 0]))], r[np.argmax(np.abs(r[:, 0]))]
            assert abs(tip[1] - fr.shoulder_y) < 0.12 < fr.shoulder_y - raw_tip[1], (name, tip, raw_tip)
        assert np.abs(v[:, 0]).max() > np.abs(r[:, 0]).max() + 0.05  # the sleeves reach out further
    skirt, _, rep = prepare_mesh(real_garments_dir / "mh_female_pencil_skirt.obj")
    assert rep["arm_angle_deg"] is None and "bottom" in rep["pose"]


def test_reconstruct_cli_raises_the_arms_and_writes_the_output_in_the_input_pose(tees, tiny_latent_run, tmp_path,
                                                                                  capsys, monkeypatch):
    """`wordrobe reconstruct` on an A-pose tee: the latent space gets the T-pose garment, the written mesh has its
    sleeves lowered again (here the "reconstruction" is the T-pose tee itself, so the output must be the A-pose one)."""
    from wordrobe_lite.cli import main
    from wordrobe_lite.fileio import read_obj, write_obj
    from wordrobe_lite.latent.space import LatentSpace

    _, run = tiny_latent_run
    write_obj(tmp_path / "tee.obj", tees[45])
    seen = {}

    def fake_decode(self, z, resolution=128, level=None):
        return tees[0].copy()

    def fake_encode(self, mesh, seed=0, **kw):
        seen["input"] = mesh
        return np.zeros(self.config.latent_dim)

    monkeypatch.setattr(LatentSpace, "decode", fake_decode)
    monkeypatch.setattr(LatentSpace, "encode", fake_encode)
    args = ["reconstruct", str(tmp_path / "tee.obj"), "--model", str(run), "--frame", "canonical", "--units", "m",
            "--refine", "0", "--no-preview", "--out", str(tmp_path / "r.obj")]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "raised to the T-pose" in out and "arms lowered again" in out
    assert _cd(seen["input"], tees[0]) < 6e-4  # the encoder saw the T-pose garment
    assert _cd(read_obj(tmp_path / "r.obj"), tees[45]) < 6e-4  # the output overlays the A-pose input
    assert main(args[:-2] + ["--pose", "keep", "--out", str(tmp_path / "k.obj")]) == 0
    assert "raised" not in capsys.readouterr().out
    assert _cd(seen["input"], tees[45]) < 1e-6


def test_the_leg_stance_is_read_and_turned_about_the_hip_joints():
    """Trousers read 3-6 degrees out from vertical as the generator makes them; turned 4 degrees further out they
    read 4 degrees more; turning back returns the garment; skirts, dresses and tops have no legs to read."""
    from wordrobe_lite.garments import build_garment, pose

    m = build_garment("pants_straight_sides", 0).mesh
    a = pose.estimate_leg_angle(m)
    assert 2.0 < a < 7.0
    wide = pose.set_leg_angle(m.vertices, a, a + 4.0)
    import trimesh

    b = pose.estimate_leg_angle(trimesh.Trimesh(wide, m.faces, process=False))
    assert abs(b - a - 4.0) < 0.8
    # the hems move outward by about 4 degrees over the leg's length, the waist stays
    top = m.vertices[:, 1] > 0.9
    assert np.abs(wide[top] - m.vertices[top]).max() < 1e-9
    low = m.vertices[:, 1] < m.vertices[:, 1].min() + 0.05
    assert np.mean(np.abs(wide[low, 0]) - np.abs(m.vertices[low, 0])) > 0.03
    back = pose.set_leg_angle(wide, a + 4.0, a)
    assert np.abs(back - m.vertices).max() < 5e-3  # the weights move with the vertices: back up to the blend
    # the crotch seam stretches, it does not tear: no edge grows by more than a centimetre
    e = m.edges_unique
    grow = np.linalg.norm(wide[e[:, 0]] - wide[e[:, 1]], axis=1) - m.edges_unique_length
    assert grow.max() < 0.01
    for c in ("skirt_2_panels", "dress", "tee", "jacket_hood"):
        assert pose.estimate_leg_angle(build_garment(c, 0).mesh) is None, c
    assert pose.leg_pose(m)[0] is not None or abs(a - pose.body_leg_angle()) < pose.MIN_LEG_DELTA_DEG
