"""``garments.kind``: a lone garment mesh is read by its openings, placed on the canonical body by its shape (not
its file name), its drooping short sleeves told from lowered arms, and a mesh that is no garment refused."""
from __future__ import annotations

import shutil

import numpy as np
import pytest
import trimesh

from wordrobe_lite.garments import CATEGORIES, build_garment, io
from wordrobe_lite.garments.frame import frame
from wordrobe_lite.garments.kind import NoKind, NotAGarment, classify
from wordrobe_lite.garments.params import FEATURES

FR = frame()
#: file -> (kind, sleeves) of the real MakeHuman garments (A-pose; the jacket's and the t-shirt's sleeves are
#: 59 and 49.5 degrees below horizontal)
REAL = {
    "mh_F_Dress_01.obj": ("dress", "none"), "mh_Tank_Top_01.obj": ("top", "none"),
    "mh_female_jacket.obj": ("top", "long"), "mh_female_pencil_skirt.obj": ("skirt", "none"),
    "mh_male_pants.obj": ("pants", "none"), "mh_male_tshirt.obj": ("top", "short"),
}


def droop(vertices, angle_deg: float, x_seam: float = 0.22, width: float = 0.06) -> np.ndarray:
    """A T-pose garment's sleeves turned down by ``angle_deg`` about the top of the shoulder seam (|x| = ``x_seam``),
    smoothly: the turn grows from 0 at the seam to the full angle ``width`` further out, so the seam stays where it
    is and the sleeve cloth hangs from it, the way a short sleeve droops in a cloth simulation of a T-pose body."""
    v = np.array(vertices, dtype=np.float64)
    out = v.copy()
    for side in (-1, 1):
        m = side * v[:, 0] > x_seam
        top = v[np.abs(side * v[:, 0] - x_seam) < 0.02, 1].max()
        t = np.clip((side * v[m, 0] - x_seam) / width, 0.0, 1.0)
        th = np.radians(angle_deg) * t * t * (3 - 2 * t)
        rx, ry = side * v[m, 0] - x_seam, v[m, 1] - top
        out[m, 0] = side * (x_seam + np.cos(th) * rx + np.sin(th) * ry)
        out[m, 1] = top - np.sin(th) * rx + np.cos(th) * ry
    return out


def _kind(category: str) -> tuple[str, str]:
    ft = FEATURES[category]
    return ft.kind, ft.sleeves


def test_real_garments_are_read_by_their_shape_not_their_name(real_garments_dir, tmp_path):
    for k, (name, (kind, sleeves)) in enumerate(sorted(REAL.items())):
        neutral = tmp_path / f"{'abcdef'[k]}.obj"
        shutil.copy(real_garments_dir / name, neutral)
        mesh, cat, rep = io.prepare_mesh(neutral)
        assert rep["category_how"] == "from the shape", (name, rep["category_how"])
        shape = classify(io.load_mesh_file(neutral))
        assert (shape.kind, shape.sleeves) == (kind, sleeves), (name, shape.describe())
        assert FEATURES[cat].kind == kind and FEATURES[cat].sleeves == (sleeves != "none"), (name, cat)
        hi = mesh.bounds[1]
        if kind in ("skirt", "pants"):  # the waistband at the waist, not at the neck
            assert hi[1] == pytest.approx(FR.waist_y, abs=1e-6), name
            assert rep["arm_angle_deg"] is None
        else:
            assert hi[1] == pytest.approx(FR.neck_y, abs=0.01), name  # (raised sleeves move the top a little)
        if sleeves != "none":  # the A-pose tops are still raised
            assert 45 <= rep["arm_angle_deg"] <= 62, (name, rep["arm_angle_deg"])
        else:
            assert rep["arm_angle_deg"] is None, name
    # the name refines the category where it fits the shape, and never overrides it
    skirt = io.load_mesh_file(real_garments_dir / "mh_female_pencil_skirt.obj")
    out, rep = io.align_to_canonical(skirt, name_category="tee")
    assert rep["category"] == "skirt_2_panels" and "does not fit" in rep["category_how"]
    assert out.bounds[1, 1] == pytest.approx(FR.waist_y)
    _, rep = io.align_to_canonical(skirt, name_category="skirt_8_panels")
    assert rep["category"] == "skirt_8_panels" and rep["category_how"] == "from the shape, refined by the name"


@pytest.mark.parametrize("category", CATEGORIES)
def test_procedural_garments_are_read_and_placed_by_their_shape(category):
    """Every category, on a new seed, moved by a random shift: kind, sleeves, hood and front opening are found,
    the garment goes back within a few cm of where the builder made it, and its T-pose sleeves stay."""
    g = build_garment(category, 2027)
    ft = FEATURES[category]
    shape = classify(g.mesh)
    assert (shape.kind, shape.sleeves != "none", shape.hood, shape.front_open) == \
        (ft.kind, ft.sleeves, ft.hood, ft.front_open), shape.describe()
    length = g.params.get("sleeve_length", 0.0) * FR.arm_length
    if ft.sleeves and abs(length - 0.3) > 0.03:  # (the cuffs' distance from the shoulder is read within ~2 cm)
        assert shape.sleeves == ("long" if length > 0.3 else "short"), (length, shape.describe())
    rng = np.random.default_rng(sum(map(ord, category)))
    moved = g.mesh.copy()
    moved.vertices = g.mesh.vertices + rng.uniform([-0.3, -0.5, -0.3], [0.3, 0.5, 0.3])
    out, rep = io.align_to_canonical(moved)
    assert _kind(rep["category"]) == _kind(category) and rep["arm_angle_deg"] is None, rep
    err = np.median(np.asarray(out.vertices) - np.asarray(g.mesh.vertices), axis=0)
    assert np.abs(err[[0, 2]]).max() < 0.02, err
    if ft.kind in ("skirt", "pants"):
        # the builder's waist edge sits `rise` (-8 to +1 cm) from the natural waist, which the openings do not show
        assert abs(err[1] + g.params["rise"]) < 0.01 and abs(err[1]) < 0.09, err
    elif ft.sleeves:
        assert abs(err[1]) < 0.02, err  # T-pose cuffs on the arm axis
    else:
        assert abs(err[1]) < 0.05, err  # the collar/straps at the base of the neck


@pytest.mark.parametrize("seed", [3, 8, 13, 21, 34, 55])
def test_drooping_short_sleeves_are_not_lowered_arms(seed):
    """A T-pose tee with 12-17 cm sleeves drooped by 40-70 degrees about the shoulder seam is left as it is, in
    the builder's frame and placed by --frame auto."""
    rng = np.random.default_rng(seed)
    sleeve, angle = float(rng.uniform(0.22, 0.3)), float(rng.uniform(40, 70))
    tee = build_garment("tee", seed, overrides={"sleeve_length": sleeve}).mesh
    drooped = tee.copy()
    drooped.vertices = droop(tee.vertices, angle)
    out, rep = io.align_to_canonical(drooped, frame="canonical", units="m")
    assert rep["arm_angle_deg"] is None and "T-pose kept" in rep["pose"], rep["pose"]
    assert np.array_equal(out.vertices, drooped.vertices) and rep["category"] == "tee"
    # placed by --frame auto instead (the collar at the neck: 7-9 cm below where the builder has it), also left
    moved = drooped.copy()
    moved.vertices = drooped.vertices + [0.05, 0.4, -0.02]
    out, rep = io.align_to_canonical(moved)
    assert rep["arm_angle_deg"] is None and rep["category"] == "tee", rep["pose"]
    # the same tee built in an A-pose: long sleeves are raised; short ones, square-cut and turned down like the
    # drooped ones, are raised where their cuffs keep the reach of a lowered arm (`pose.CLEAR_REACH`) and left as
    # ambiguous otherwise, never raised by a wrong angle (`pose.arm_pose`)
    for length in (sleeve, 0.8):
        posed = build_garment("tee", seed, overrides={"sleeve_length": length}, arm_angle_deg=45).mesh
        _, rep = io.align_to_canonical(posed, frame="canonical", units="m")
        if length < 0.5 and rep["arm_angle_deg"] is None:
            assert "square-cut" in rep["pose"], rep["pose"]
        else:
            assert rep["arm_angle_deg"] is not None and abs(rep["arm_angle_deg"] - 45) <= 3, rep["pose"]


def _open_cone():
    cone = trimesh.creation.cone(radius=0.12, height=0.25, sections=32)
    keep = cone.face_normals[:, 2] > -0.9  # drop the base: a hat, one opening
    m = trimesh.Trimesh(cone.vertices, cone.faces[keep], process=False)
    m.remove_unreferenced_vertices()
    return m


def _tube(x=0.0, y0=0.9, y1=1.3, r=0.15):
    cyl = trimesh.creation.cylinder(radius=r, height=y1 - y0, sections=24)
    m = trimesh.Trimesh(cyl.vertices, cyl.faces[np.abs(cyl.face_normals[:, 2]) < 0.5], process=False)
    m.remove_unreferenced_vertices()
    m.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    m.apply_translation([x, (y0 + y1) / 2, 0])
    return m


def test_meshes_that_are_no_garment_are_refused(tmp_path, capsys):
    from wordrobe_lite.cli import main

    sheet = trimesh.creation.box([0.6, 0.001, 0.6]).subdivide()
    sheet = trimesh.Trimesh(sheet.vertices, sheet.faces[sheet.face_normals[:, 1] > 0.9], process=False)
    sheet.remove_unreferenced_vertices()
    cases = {
        "ball.obj": (trimesh.creation.icosphere(subdivisions=3, radius=0.3), "closed: it has no openings"),
        "hat.obj": (_open_cone(), "one opening only .* a hat, a shoe or a bag"),
        "sheet.obj": (sheet, "one opening only .* a flat sheet"),
        "pipes.obj": (trimesh.util.concatenate([_tube(), _tube(x=0.4, r=0.05)]), "fit no garment kind"),
    }
    for name, (mesh, message) in cases.items():
        mesh.export(tmp_path / name)
        with pytest.raises(NotAGarment, match=message):
            io.prepare_mesh(tmp_path / name)
        with pytest.raises(ValueError, match=message):
            io.import_garments([tmp_path / name], tmp_path / f"out_{name}", progress=False)
        assert not (tmp_path / f"out_{name}").exists()
    with pytest.raises(NoKind, match="pass --category"):
        io.prepare_mesh(tmp_path / "pipes.obj")
    _, cat, _ = io.prepare_mesh(tmp_path / "pipes.obj", category="tee")  # the caller's word places it anyway
    assert cat == "tee"
    # the CLI says it in one line and exits 2, before any model is loaded
    for argv in (["data", "import", str(tmp_path / "ball.obj"), "--out", str(tmp_path / "d"), "--quiet"],
                 ["reconstruct", str(tmp_path / "hat.obj"), "--model", str(tmp_path / "no_model"),
                  "--out", str(tmp_path / "r.obj"), "--no-preview"]):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and "not a garment" in err, err
