"""Dataset format v1: build, determinism, resume, refusal to mix builds, splits, open/round trip, info."""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from wordrobe_lite.data import dataset
from wordrobe_lite.geometry.udf import unsigned_distance
from wordrobe_lite.config import DataConfig

CFG = DataConfig.tiny()


def _categories():
    """One seen and one unseen category, cheap ones (skirts) when the generator has them."""
    from wordrobe_lite import garments

    seen = "skirt_2_panels" if "skirt_2_panels" in garments.SEEN else garments.SEEN[0]
    unseen = "skirt_waistband" if "skirt_waistband" in garments.UNSEEN else garments.UNSEEN[0]
    return [seen, unseen]


def _files(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """One tiny dataset (2 garments of one seen and one unseen category), built once for the module."""
    root = tmp_path_factory.mktemp("ds") / "a"
    ds = dataset.make_dataset(root, 2, seed=0, categories=_categories(), workers=1, config=CFG, progress=False)
    return ds


def test_layout_index_and_splits(built):
    seen, unseen = _categories()
    index = json.loads((built.root / "index.json").read_text())
    assert index["format"] == "wordrobe_lite.dataset" and index["version"] == 1 and index["seed"] == 0
    assert index["config"]["per_category"] == 2 and index["config"]["n_surface"] == CFG.n_surface
    assert index["frame"]["floor_y"] == 0.0
    ids = [e["id"] for e in index["garments"]]
    assert ids == [f"{seen}_0000", f"{seen}_0001", f"{unseen}_0000", f"{unseen}_0001"]
    by_id = {e["id"]: e for e in index["garments"]}
    # seen categories hold one garment out (test_fraction 0.2 of 2, at least one); unseen ones are all test
    assert [by_id[f"{seen}_000{i}"]["split"] for i in range(2)] == ["train", "test"]
    assert all(by_id[f"{unseen}_000{i}"]["split"] == "test" for i in range(2))
    assert {e["group"] for e in index["garments"] if e["category"] == seen} == {"seen"}
    assert {e["group"] for e in index["garments"] if e["category"] == unseen} == {"unseen"}
    for e in index["garments"]:
        folder = built.root / e["path"]
        assert sorted(p.name for p in folder.iterdir()) == ["coarse.obj", "mesh.obj", "meta.json", "udf.npz"]
        assert json.loads((folder / "meta.json").read_text()) == e
        assert e["seed"] == dataset.garment_seed(0, e["category"], e["index"])
        assert e["source"] == "procedural" and e["captions"] and isinstance(e["params"], dict)
        assert e["n_faces"] > 0 and e["n_coarse_faces"] <= max(CFG.coarse_faces, e["n_faces"])
    assert len({e["seed"] for e in index["garments"]}) == 4
    assert not list(built.root.rglob(".tmp-*"))


def test_open_dataset_round_trip(built):
    from wordrobe_lite.geometry.frame import to_network

    ds = dataset.open_dataset(built.root)
    seen, unseen = _categories()
    assert len(ds) == 4 and ds.categories == [seen, unseen]
    assert [e["id"] for e in ds.select(split="train")] == [f"{seen}_0000"]
    assert len(ds.select(group="unseen")) == 2 and len(ds.select(categories=seen, split="test")) == 1
    with pytest.raises(ValueError, match="split must be one of"):
        ds.select(split="val")
    e = ds.entry(f"{seen}_0000")
    a = ds.arrays(e)
    q = CFG.n_surface + sum(CFG.n_near) + CFG.n_uniform
    assert sorted(a) == sorted(dataset.ARRAY_NAMES)
    assert a["points"].shape == (CFG.n_points, 3) and a["fine_queries"].shape == (q, 3)
    assert a["coarse_grad"].shape == (q, 3) and a["fine_udf"].dtype == np.float32 and int(a["version"]) == 1
    fine, coarse = ds.mesh(e), ds.mesh(e, coarse=True)
    assert len(fine.faces) == e["n_faces"] and len(coarse.faces) == e["n_coarse_faces"]
    # the stored ground truth is the UDF of the stored meshes (network units), to float32 precision
    for name, mesh in (("fine", fine), ("coarse", coarse)):
        qs = a[f"{name}_queries"][::7].astype(np.float64)
        d, _ = unsigned_distance(type(mesh)(to_network(mesh.vertices), mesh.faces, process=False), qs)
        np.testing.assert_allclose(a[f"{name}_udf"][::7], np.minimum(d, 0.1), atol=2e-6)
    # the encoder's point cloud lies on the fine mesh
    d, _ = unsigned_distance(type(fine)(to_network(fine.vertices), fine.faces, process=False),
                                 a["points"].astype(np.float64))
    assert d.max() < 1e-5
    # the mesh file is the generator's garment for that seed (rounded to the OBJ's micrometres)
    from wordrobe_lite import garments

    g = garments.build_garment(e["category"], e["seed"])
    np.testing.assert_allclose(fine.triangles, g.mesh.triangles, atol=1e-6)
    assert ds.config == CFG.__class__(**{**CFG.__dict__, "per_category": 2})


def test_same_seed_byte_identical_in_parallel_other_seed_differs(built, tmp_path):
    """Two worker processes give the same bytes as the serial build (seeds do not depend on scheduling,
    nothing embeds a time stamp); another seed gives other garments."""
    par = dataset.make_dataset(tmp_path / "p", 2, seed=0, categories=_categories(), workers=2, config=CFG,
                               progress=False)
    fa, fb = _files(built.root), _files(par.root)
    assert fa.keys() == fb.keys()
    assert [k for k in fa if fa[k] != fb[k]] == [], "same seed must give byte-identical files"
    c = dataset.make_dataset(tmp_path / "c", 1, seed=1, categories=_categories()[:1], workers=1, config=CFG,
                             progress=False)
    name = f"{_categories()[0]}/{_categories()[0]}_0000/udf.npz"
    assert _files(c.root)[name] != fa[name]


def test_resume_after_interrupted_build(built, tmp_path, monkeypatch):
    root = tmp_path / "r"
    shutil.copytree(built.root, root)
    before = _files(root)
    seen = _categories()[0]
    # simulate a crash: index.json not written yet, one garment missing, a leftover temp folder
    (root / "index.json").unlink()
    shutil.rmtree(root / seen / f"{seen}_0001")
    (root / seen / ".tmp-garbage-1234").mkdir()
    (root / seen / ".tmp-garbage-1234" / "mesh.obj").write_text("half written")
    with pytest.raises(FileNotFoundError, match="interrupted"):
        dataset.open_dataset(root)
    calls = []
    real = dataset._build_job
    monkeypatch.setattr(dataset, "_build_job", lambda job: calls.append(job["id"]) or real(job))
    ds = dataset.make_dataset(root, 2, seed=0, categories=_categories(), workers=1, config=CFG, progress=False)
    assert calls == [f"{seen}_0001"], "only the missing garment is rebuilt"
    assert _files(root) == before and len(ds) == 4
    # a complete dataset re-run builds nothing
    calls.clear()
    dataset.make_dataset(root, 2, seed=0, categories=_categories(), workers=1, config=CFG, progress=False)
    assert calls == []


def test_refuses_to_mix_builds(built, tmp_path):
    root = tmp_path / "m"
    shutil.copytree(built.root, root)
    with pytest.raises(ValueError, match=r"seed: stored 0, asked 1.*--overwrite"):
        dataset.make_dataset(root, 2, seed=1, categories=_categories(), workers=1, config=CFG, progress=False)
    with pytest.raises(ValueError, match=r"config.n_surface"):
        dataset.make_dataset(root, 2, seed=0, categories=_categories(), workers=1,
                             config=DataConfig.tiny().__class__(**{**CFG.__dict__, "n_surface": 10}), progress=False)
    # without index.json (interrupted), the garment folders themselves give the other build away
    (root / "index.json").unlink()
    with pytest.raises(ValueError, match="refusing to mix"):
        dataset.make_dataset(root, 2, seed=1, categories=_categories(), workers=1, config=CFG, progress=False)
    ds = dataset.make_dataset(root, 1, seed=1, categories=_categories()[:1], workers=1, config=CFG,
                              progress=False, overwrite=True)
    assert len(ds) == 1 and ds.index["seed"] == 1 and not (root / _categories()[1]).exists()


def test_bad_arguments_and_folders(tmp_path):
    with pytest.raises(ValueError, match="unknown categories"):
        dataset.make_dataset(tmp_path / "x", 1, seed=0, categories=["toga"], workers=1, config=CFG, progress=False)
    with pytest.raises(ValueError, match="per_category"):
        dataset.make_dataset(tmp_path / "x", 0, seed=0, workers=1, config=CFG, progress=False)
    other = tmp_path / "photos"
    other.mkdir()
    (other / "holiday.jpg").write_bytes(b"jpeg")
    with pytest.raises(ValueError, match="does not look like a wordrobe dataset"):
        dataset.make_dataset(other, 1, seed=0, categories=_categories()[:1], workers=1, config=CFG,
                             progress=False, overwrite=True)
    assert (other / "holiday.jpg").exists(), "--overwrite must never delete a folder that is not a dataset"


def test_version_check(built, tmp_path):
    root = tmp_path / "v"
    shutil.copytree(built.root, root)
    index = json.loads((root / "index.json").read_text())
    index["version"] = 99
    (root / "index.json").write_text(json.dumps(index))
    with pytest.raises(ValueError, match="format version 99.*reads version 1"):
        dataset.open_dataset(root)
    (root / "index.json").write_text(json.dumps({"format": "something else"}))
    with pytest.raises(ValueError, match="not a wordrobe_lite dataset"):
        dataset.open_dataset(root)


def test_info(built):
    s = dataset.info(built.root)
    seen, unseen = _categories()
    assert s["n_garments"] == 4 and s["groups"] == {"seen": 2, "unseen": 2}
    assert s["splits"] == {"train": 1, "test": 3} and s["sources"] == {"procedural": 4}
    assert s["categories"][seen]["train"] == 1 and s["categories"][unseen]["test"] == 2
    assert s["samples"]["queries_per_mesh"] == CFG.n_surface + sum(CFG.n_near) + CFG.n_uniform
    assert s["disk_bytes"] == sum(len(b) for b in _files(built.root).values())
    assert s["faces"]["min"] > 0


def test_imports_survive_a_resumed_build(built, tmp_path, monkeypatch):
    import trimesh

    from wordrobe_lite.garments.io import import_garments

    root = tmp_path / "mixed"
    shutil.copytree(built.root, root)
    ring = trimesh.creation.cylinder(radius=0.2, height=0.3, sections=24)  # an open tube: a skirt's waist and hem
    ring = trimesh.Trimesh(ring.vertices, ring.faces[np.abs(ring.face_normals[:, 2]) < 0.5], process=False)
    ring.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    ring.export(tmp_path / "scan_skirt.obj")
    ds = import_garments([tmp_path / "scan_skirt.obj"], root, config=CFG, progress=False)
    assert len(ds) == 5 and ds.select(split="test")[-1]["source"] == "import"
    monkeypatch.setattr(dataset, "_build_job", lambda job: pytest.fail("nothing should be rebuilt"))
    ds = dataset.make_dataset(root, 2, seed=0, categories=_categories(), workers=1, config=CFG, progress=False)
    assert [e["id"] for e in ds.entries][-1] == "scan_skirt" and len(ds) == 5
    assert dataset.info(root)["sources"] == {"import": 1, "procedural": 4}


def test_group_names_stand_for_their_categories():
    from wordrobe_lite import garments

    assert dataset.resolve_categories(["seen"]) == list(garments.SEEN)
    assert dataset.resolve_categories(["unseen", "tee"]) == [c for c in garments.CATEGORIES
                                                           if c in garments.UNSEEN or c == "tee"]
    assert dataset.resolve_categories(None) == list(garments.CATEGORIES)
    with pytest.raises(ValueError, match="groups 'seen' and 'unseen'"):
        dataset.resolve_categories(["tees"])


def test_part_twins_of_the_training_garments_are_built_resumed_and_refused_without_partners(tmp_path):
    src = dataset.make_dataset(tmp_path / "src", 2, seed=0, categories=["tee", "skirt_2_panels"], workers=1,
                               config=CFG, progress=False)
    tees = [e for e in src.select(split="train") if e["category"] == "tee"]
    tw = dataset.make_twins(tmp_path / "src", tmp_path / "tw", workers=1, progress=False)
    assert tees and [e["twin_of"] for e in tw.entries] == [e["id"] for e in tees]  # skirts have no partner
    assert all(e["category"] == "tee_sleeveless" and e["source"] == "twin" and e["split"] == "train"
               and e["group"] == "seen" for e in tw.entries)
    a, b = src.arrays(tees[0]), tw.arrays(tw.entries[0])
    assert a["points"].shape == b["points"].shape and a["fine_udf"].shape == b["fine_udf"].shape
    assert np.abs(b["points"][:, 0]).max() < np.abs(a["points"][:, 0]).max() - 0.1  # the sleeves are gone
    before = _files(tmp_path / "tw")
    dataset.make_twins(tmp_path / "src", tmp_path / "tw", workers=1, progress=False)  # complete: nothing rebuilt
    assert _files(tmp_path / "tw") == before
    with pytest.raises(ValueError, match="no procedural training garment of a category with a part twin"):
        dataset.make_twins(tmp_path / "src", tmp_path / "none", ids=[e["id"] for e in src.select(categories="skirt_2_panels")],
                           workers=1, progress=False)
