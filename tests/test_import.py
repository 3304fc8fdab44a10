"""Real meshes in: loading, frame/unit alignment, import into the dataset format, and bad input."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import trimesh

from wordrobe_lite.data import dataset
from wordrobe_lite.config import DataConfig
from wordrobe_lite.garments import io

CFG = DataConfig.tiny()
EXPECTED = {  # file -> category (from the shape, refined by the name: the dress has armholes)
    "mh_F_Dress_01.obj": "dress_sleeveless", "mh_Tank_Top_01.obj": "tee_sleeveless", "mh_female_jacket.obj": "jacket",
    "mh_female_pencil_skirt.obj": "skirt_2_panels", "mh_male_pants.obj": "pants_straight_sides",
    "mh_male_tshirt.obj": "tee",
}


def _tube(y0=0.9, y1=1.3, r=0.15, x=0.0) -> trimesh.Trimesh:
    cyl = trimesh.creation.cylinder(radius=r, height=y1 - y0, sections=24)
    keep = np.abs(cyl.face_normals[:, 2]) < 0.5
    m = trimesh.Trimesh(cyl.vertices, cyl.faces[keep], process=False)
    m.remove_unreferenced_vertices()
    m.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    m.apply_translation([x, (y0 + y1) / 2, 0])
    return m


def test_import_real_makehuman_garments(real_garments_dir, tmp_path):
    ds = io.import_garments([real_garments_dir], tmp_path / "real", frame="makehuman", config=CFG, progress=False)
    assert len(ds) == 6
    by_file = {Path(e["import_file"]).name: e for e in ds.entries}
    assert set(by_file) == set(EXPECTED)
    for name, e in by_file.items():
        assert e["category"] == EXPECTED[name] and e["source"] == "import"
        assert e["group"] == "unseen" and e["split"] == "test"
        m = ds.mesh(e)
        lo, hi = m.bounds
        assert lo[1] > -0.01, f"{name} goes below the floor"
        assert abs((lo[0] + hi[0]) / 2) < 0.02 and abs((lo[2] + hi[2]) / 2) < 0.06, f"{name} not centred"
        # (a T-pose sleeve reaches the wrist: a long-sleeved top is up to ~1.4 m across, the arm span less the hands)
        assert 0.3 < hi[1] - lo[1] < 1.2 and hi[0] - lo[0] < 1.5, f"{name} not in metres"
        if io.is_bottom(e["category"]):
            assert 0.85 < hi[1] < 1.15, f"{name}: waistband not at the waist"
        else:
            assert 1.3 < hi[1] < 1.6, f"{name}: neckline not at the neck"
        rep = ds.meta(e)["import_report"]
        assert rep["units"] == "m" and rep["components"] >= 1 and rep["translation_m"] == [0.0, 0.82, 0.0]
        a = ds.arrays(e)
        assert a["fine_udf"].max() <= 0.1 + 1e-7 and a["points"].shape == (CFG.n_points, 3)
    pants = ds.mesh(by_file["mh_male_pants.obj"])
    assert 0.0 < pants.bounds[0, 1] < 0.15, "trouser hems end near the ankles, just above the floor"
    # the training loader reads imported entries like generated ones
    assert len(ds.select(group="unseen", split="test")) == 6


def test_auto_frame_and_units(real_garments_dir, tmp_path):
    src = io.load_mesh_file(real_garments_dir / "mh_male_tshirt.obj")  # the frame rules alone (pose: test_pose.py)
    ref, rep_m = io.align_to_canonical(src, frame="auto", category="tee", pose="keep")
    assert rep_m["units"] == "m" and ref.bounds[1, 1] == pytest.approx(1.47)
    for unit, k in (("cm", 100.0), ("dm", 10.0)):
        scaled = src.copy()
        scaled.vertices = src.vertices * k
        out, rep = io.align_to_canonical(scaled, frame="auto", category="tee", pose="keep")
        assert rep["units"] == unit and "inferred" in rep["units_how"]
        np.testing.assert_allclose(out.vertices, ref.vertices, atol=1e-9)
    lo, hi = ref.bounds
    assert abs(lo[0] + hi[0]) < 1e-9 and abs(lo[2] + hi[2]) < 1e-9
    skirt = io.load_mesh_file(real_garments_dir / "mh_female_pencil_skirt.obj")
    out, _ = io.align_to_canonical(skirt, frame="auto", category="skirt_2_panels")
    assert out.bounds[1, 1] == pytest.approx(1.07)  # waistband at the canonical waist
    too_big = src.copy()
    too_big.vertices = src.vertices * 1000
    with pytest.raises(ValueError, match="cannot infer units"):
        io.align_to_canonical(too_big)
    same, rep = io.align_to_canonical(src, frame="canonical", units="m", pose="keep")
    np.testing.assert_array_equal(same.vertices, src.vertices)
    smpl, rep = io.align_to_canonical(src, frame="smpl", units="m", pose="keep")
    np.testing.assert_allclose(smpl.vertices - src.vertices, [[0, 0.93, 0]] * len(src.vertices), atol=1e-12)
    with pytest.raises(ValueError, match="unknown frame"):
        io.align_to_canonical(src, frame="blender")


def test_korosteleva_folder(tmp_path):
    sample = tmp_path / "tee_sleeveless_X1Y2"
    sample.mkdir()
    tube = _tube(0.95, 1.45)
    tube.vertices = tube.vertices * 100.0 + [3.0, -40.0, 2.0]  # centimetres, somewhere else
    tube.export(sample / "tee_sleeveless_X1Y2_sim.obj")
    (sample / "specification.json").write_text(json.dumps({"properties": {"units_in_meter": 100}}))
    ds = io.import_garments([sample], tmp_path / "k", config=CFG, progress=False)
    (e,) = ds.entries
    rep = ds.meta(e)["import_report"]
    assert e["category"] == "tee_sleeveless" and rep["frame"] == "korosteleva" and rep["units"] == "cm"
    assert "specification.json" in rep["units_how"]
    lo, hi = ds.mesh(e).bounds
    np.testing.assert_allclose([hi[1], (lo[0] + hi[0]) / 2, (lo[2] + hi[2]) / 2], [1.47, 0, 0], atol=1e-5)
    assert hi[1] - lo[1] == pytest.approx(0.5, abs=1e-5)
    (sample / "specification.json").write_text(json.dumps({"properties": {"units_in_meter": 39.37}}))
    with pytest.raises(ValueError, match="not m, dm or cm"):
        io.import_garments([sample], tmp_path / "k2", config=CFG, progress=False)


def test_bad_inputs_write_nothing(tmp_path):
    good = tmp_path / "good_tee.obj"
    _tube().export(good)
    cases = {
        "empty.obj": (b"", "is empty"),
        "garbage.glb": (b"\x00\x01not a glb", "could not be read"),
        "points.ply": (b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                       b"property float z\nend_header\n0 0 0\n1 0 0\n0 1 0\n", "point cloud"),
        "nan.obj": (b"v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n", "NaN/inf"),
        "notes.txt": (b"hello", "unsupported mesh format"),
        "text.obj": (b"this is not an obj file\n", "no triangle faces"),
        "flat.off": (b"OFF\n3 1 0\n0 0 0\n1 0 0\n2 0 0\n3 0 1 2\n", "degenerate"),
    }
    for name, (data, message) in cases.items():
        bad = tmp_path / name
        bad.write_bytes(data)
        out = tmp_path / f"out_{name}"
        with pytest.raises(ValueError, match=message):
            io.import_garments([good, bad], out, config=CFG, progress=False)
        assert not out.exists(), f"{name}: nothing may be written when an input is bad"
    with pytest.raises(FileNotFoundError, match="does not exist"):
        io.import_garments([tmp_path / "missing.obj"], tmp_path / "o", config=CFG, progress=False)
    empty_dir = tmp_path / "nothing_here"
    empty_dir.mkdir()
    with pytest.raises(ValueError, match="holds no mesh files"):
        io.import_garments([empty_dir], tmp_path / "o", config=CFG, progress=False)
    assert not (tmp_path / "o").exists()


def test_huge_and_multi_part_meshes(tmp_path):
    huge = _tube(r=0.2).subdivide().subdivide().subdivide().subdivide().subdivide()   # 48 * 4^5 = 49152 faces
    huge.export(tmp_path / "tube.ply")
    mesh, cat, rep = io.prepare_mesh(tmp_path / "tube.ply", frame="canonical", max_faces=2000)
    assert cat == "skirt_2_panels" and len(mesh.faces) <= 2000 and rep["n_faces_in"] == 49152
    assert "decimated" in rep and any("decimated" in w for w in rep["warnings"])
    two = trimesh.util.concatenate([_tube(x=-0.1, r=0.05), _tube(x=0.1, r=0.05)])
    two.export(tmp_path / "two_legs.off")
    ds = io.import_garments([tmp_path / "two_legs.off"], tmp_path / "d", frame="canonical", category="pants_straight_sides",
                            group="seen", split="train", config=CFG, progress=False)
    (e,) = ds.entries
    rep = ds.meta(e)["import_report"]
    assert rep["components"] == 2 and any("2 disconnected parts" in w for w in rep["warnings"])
    assert e["n_faces"] == len(two.faces) and (e["group"], e["split"]) == ("seen", "train")
    assert rep["category_how"] == "given"


def test_import_determinism_and_adding_to_a_dataset(tmp_path):
    _tube().export(tmp_path / "my shirt.obj")
    a = io.import_garments([tmp_path / "my shirt.obj"], tmp_path / "a", config=CFG, progress=False)
    b = io.import_garments([tmp_path / "my shirt.obj"], tmp_path / "b", config=CFG, progress=False)
    for rel in ("tee/my_shirt/udf.npz", "tee/my_shirt/mesh.obj", "tee/my_shirt/coarse.obj"):
        assert (a.root / rel).read_bytes() == (b.root / rel).read_bytes()
    # re-importing the same file replaces it; another file with the same name gets a new id
    io.import_garments([tmp_path / "my shirt.obj"], tmp_path / "a", config=CFG, progress=False)
    other = tmp_path / "sub"
    other.mkdir()
    _tube(r=0.2).export(other / "my shirt.obj")
    ds = io.import_garments([other / "my shirt.obj"], tmp_path / "a", config=CFG, progress=False)
    assert sorted(e["id"] for e in ds.entries) == ["my_shirt", "my_shirt_2"]
    with pytest.raises(ValueError, match="another config"):
        io.import_garments([other / "my shirt.obj"], tmp_path / "a", config=DataConfig.default(), progress=False)
    assert dataset.info(tmp_path / "a")["sources"] == {"import": 2}


def test_guess_category():
    assert io.guess_category("mh_female_pencil_skirt") == "skirt_2_panels"
    assert io.guess_category("jacket_hood_sleeveless_00AB") == "jacket_hood_sleeveless"
    assert io.guess_category("My-T-Shirt") == "tee"
    assert io.guess_category("wb_pants_straight_123") == "wb_pants_straight"
    assert io.guess_category("scan_0001") == "unknown"
