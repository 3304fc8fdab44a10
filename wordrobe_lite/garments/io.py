"""Real garment meshes in: load, align to the canonical frame, import into a dataset (notebook 00).

`load_mesh_file` reads OBJ, PLY, GLB/GLTF, OFF and STL (trimesh) into one triangle mesh.  `align_to_canonical`
brings it into the canonical frame of ``garments.frame`` (metres, Y up, floor at y = 0, body axis x = z = 0);
`import_garments` writes aligned meshes with their UDF ground truth into the dataset format of
``wordrobe_lite.data.dataset`` (``source: "import"``), so training and evaluation code reads them like generated ones.

Units (``units=``): "m", "dm", "cm" scale by 1, 0.1, 0.01.  "auto" infers them from the largest bounding-box
extent E of the mesh (a garment is 0.15 to 2.2 m across): E <= 2.5 -> metres, 2.5 < E <= 25 -> decimetres (the
native unit of MakeHuman assets), 25 < E <= 250 -> centimetres (Korosteleva & Lee, Marvelous Designer,
CLO exports); anything else is refused with a request to pass ``units``.  A Korosteleva
``specification.json`` gives the units exactly (``properties.units_in_meter``) and wins over "auto".

Frame presets (``frame=``), applied after the unit scaling; none of them rotates (every preset is Y up):

* ``canonical``: the mesh is already in the canonical frame; nothing moves.
* ``makehuman``: MakeHuman's frame has its origin near the hips with the feet at about y = -0.82 m and the
  body axis at x = z = 0; the mesh is shifted up by 0.82 m so the floor is y = 0.
* ``smpl``: SMPL-style data with the pelvis joint at the origin, Y up; the mesh is shifted up by the canonical
  pelvis height (``Frame.hip_y`` = 0.93 m), which puts SMPL's floor at y = 0.
* ``korosteleva``: Korosteleva & Lee 2021 samples (``<name>_sim.obj`` + ``specification.json``), centimetres,
  Y up, simulated on a body whose placement is not fixed across dataset versions, so they are aligned by
  the bounding-box landmarks below (centre x/z, then the floor/waist/neck rule).
* ``auto``: units inferred as above, then landmarks of the garment's *shape*: `garments.kind.classify` reads
  the kind (top, dress, skirt, pants, jumpsuit) from the mesh's openings, whatever the file is called (a
  category guessed from the name refines it only where it fits the shape).  x and z are centred on the
  bounding box; in y, skirts and pants put the top of their box (the waistband) at the canonical waist
  (``Frame.waist_y`` = 1.07 m); tops, dresses and jumpsuits with square, level sleeve cuffs (T-pose sleeves, cut
  across the arm axis) put the cuffs' centres at the shoulder joints' height (``Frame.shoulder_y`` = 1.43 m),
  hooded ones the hood's crown ``HOOD_ABOVE`` above the head, and the others the top of their box (collar,
  straps) at the base of the neck (``Frame.neck_y`` = 1.47 m).  This is a coarse landmark fit (a few cm; the
  procedural garments' collars and straps rise 4-9 cm above the neck base, and their waistbands sit 0-8 cm
  below the waist), meant for meshes of unknown origin; prefer an explicit preset when you know where the data
  comes from.

A mesh that is no garment is refused with a ValueError (`garments.kind.NotAGarment`) naming what was found: a
closed surface (a body, a solid), a single opening (a hat, a shoe, a bag, a flat sheet), or openings that fit
no kind (which an explicit ``category`` overrides).

Pose (``pose=``): the canonical frame is the T-pose.  With "auto" (the default) a garment that is not a bottom has
its sleeves' angle measured and, when they are lowered arms, its arms raised to the T-pose
(`garments.pose.arm_pose`: the real test garments are A-pose, 50-60 degrees; drooping short sleeves of a T-pose
garment are left as they are); the report records ``arm_angle_deg`` and `from_canonical` lowers them again.
"keep" leaves the pose as given.
Bad input raises ValueError/FileNotFoundError naming the file and the fix, before anything is written:
missing, empty or unreadable files, point clouds (no faces), non-finite vertices, unknown formats.  Meshes with
more than ``max_faces`` faces are decimated (fast-simplification) and several disconnected parts are kept; the
report records both.
"""
from __future__ import annotations

import json
import re
from pathlib import Path

import fast_simplification
import numpy as np
import trimesh
from tqdm.auto import tqdm

from .. import garments
from ..config import FRAME_PRESETS, POSE_MODES, DataConfig
from ..data import dataset as D
from ..geometry.mesh import MESH_SUFFIXES, load_mesh
from .frame import frame as canonical_frame
from .kind import NoKind, NotAGarment, classify, resolve
from .params import FEATURES
from .pose import arm_pose, lower_arms, raise_arms

SUFFIXES = MESH_SUFFIXES
FRAMES = FRAME_PRESETS
POSES = POSE_MODES
UNITS = {"m": 1.0, "dm": 0.1, "cm": 0.01}
MAKEHUMAN_FLOOR_Y = -0.82  # metres, y of the feet in MakeHuman's frame
DEFAULT_MAX_FACES = 20_000
HOOD_ABOVE = 0.08  # metres, the crown of a hood above the top of the head

# file-name keywords -> category (first match wins, so the specific ones come first)
_KEYWORDS = (
    (("jumpsuit", "sleeveless"), "jumpsuit_sleeveless"), (("jumpsuit",), "jumpsuit"), (("overall",), "jumpsuit"),
    (("jacket", "hood", "sleeveless"), "jacket_hood_sleeveless"), (("jacket", "hood"), "jacket_hood"),
    (("jacket", "sleeveless"), "jacket_sleeveless"), (("jacket",), "jacket"), (("coat",), "jacket"),
    (("blazer",), "jacket"), (("hoodie",), "tee_hood"), (("tee", "hood"), "tee_hood"),
    (("dress", "sleeveless"), "dress_sleeveless"), (("dress",), "dress"),
    (("skirt", "waistband"), "skirt_waistband"), (("skirt", "8"), "skirt_8_panels"), (("skirt", "4"), "skirt_4_panels"),
    (("skirt",), "skirt_2_panels"),
    (("pants",), "pants_straight_sides"), (("trousers",), "pants_straight_sides"), (("jeans",), "pants_straight_sides"),
    (("shorts",), "pants_straight_sides"),
    (("tank",), "tee_sleeveless"), (("tee", "sleeveless"), "tee_sleeveless"), (("sleeveless",), "tee_sleeveless"),
    (("tshirt",), "tee"), (("tee",), "tee"), (("shirt",), "tee"), (("top",), "tee"),
)


def _name_tokens(name: str) -> set[str]:
    s = name.lower().replace("t-shirt", "tshirt").replace("t_shirt", "tshirt")
    return set(re.split(r"[^a-z0-9]+", s)) - {""}


def guess_category(name: str) -> str:
    """A category of ``garments.CATEGORIES`` guessed from a file or folder name, or "unknown".

    An exact category name inside ``name`` wins (e.g. Korosteleva's ``tee_sleeveless_ABC123``); otherwise
    keywords decide ("tank top" -> tee_sleeveless, "pencil skirt" -> skirt_2_panels, "trousers" -> pants...).
    """
    low = name.lower()
    exact = sorted(_known_categories(), key=len, reverse=True)
    for cat in exact:
        if re.search(rf"(^|[^a-z]){re.escape(cat)}([^a-z]|$)", low):
            return cat
    toks = _name_tokens(name)
    for keys, cat in _KEYWORDS:
        if all(k in toks for k in keys):
            return cat
    return "unknown"


def _known_categories() -> list[str]:
    cats = getattr(garments, "CATEGORIES", None)
    if cats is None:  # generator not importable: the 19 names of DESIGN.md section 2
        cats = sorted({c for _, c in _KEYWORDS} | {"wb_pants_straight", "wb_dress_sleeveless",
                                                  "wb_jumpsuit_sleeveless", "skirt_waistband"})
    return list(cats)


def is_bottom(category: str) -> bool:
    """True for skirts and pants (garments that hang from the waist)."""
    return "skirt" in category or "pants" in category


# ----------------------------------------------------------------------------------------------- load
def load_mesh_file(path):
    """One triangle mesh (trimesh.Trimesh, vertices merged ignoring UV seams) from an OBJ/PLY/GLB/GLTF/OFF/STL file.

    `wordrobe_lite.geometry.mesh.load_mesh` with ``merge_seams=True``: scenes with several meshes are concatenated
    (with their node transforms); FileNotFoundError for a missing file and ValueError for an unsupported format, an
    unreadable or empty file, a point cloud (no faces) or non-finite vertices.  Degenerate and duplicate faces and
    unreferenced vertices are removed.
    """
    return load_mesh(path, merge_seams=True)


# ----------------------------------------------------------------------------------------------- align
def infer_units(mesh) -> tuple[str, float]:
    """(unit name, largest bounding-box extent) by the rule in the module docstring; ValueError if implausible."""
    extent = float(np.ptp(np.asarray(mesh.vertices), axis=0).max())
    if 0.05 <= extent <= 2.5:
        return "m", extent
    if 2.5 < extent <= 25:
        return "dm", extent
    if 25 < extent <= 250:
        return "cm", extent
    raise ValueError(f"cannot infer units: the mesh is {extent:.4g} units across, which is no plausible garment size "
                     "in m, dm or cm; pass units='m'|'dm'|'cm' (--units) explicitly")


def from_canonical(vertices, report: dict) -> np.ndarray:
    """Map canonical-metre vertices back into the frame and units of an input aligned by `align_to_canonical`.

    The inverse of ``v_canonical = v_in * report["scale"] + report["translation_m"]`` (after lowering the arms
    again where they were raised, ``report["arm_angle_deg"]``); a reconstruction mapped back this way overlays its
    input.
    """
    v = np.asarray(vertices, dtype=np.float64)
    if report.get("arm_angle_deg"):  # the arms were raised to the T-pose: lower them again
        v = lower_arms(v, float(report["arm_angle_deg"]))
    return (v - np.asarray(report["translation_m"], dtype=np.float64)) / float(report["scale"])


def _shape_and_category(mesh, category: str | None, name_category: str | None):
    """(`kind.Shape` or None, category, how it was found) of a mesh (`garments.kind`)."""
    try:
        shape = classify(mesh)
    except NoKind as exc:
        if category:
            return None, category, "given"  # the openings fit no kind, but the caller says what it is
        if name_category and name_category != "unknown":
            return None, name_category, f"from the name: the openings fit no kind ({exc})"
        raise
    if category:
        return shape, category, "given"
    return (shape, *resolve(shape, name_category))


def _y_landmark(shape, kind: str, cat: str, top_y: float, fr) -> tuple[float, str]:
    """(y shift, description): bottoms put their waistband (the top of the mesh) at ``Frame.waist_y``; tops,
    dresses and jumpsuits with square level cuffs (T-pose sleeves, on the arm axis) put the cuffs at
    ``Frame.shoulder_y``, hooded ones the hood's crown ``HOOD_ABOVE`` above the head, others the top of the mesh
    (collar, straps) at the base of the neck ``Frame.neck_y``."""
    if kind in ("skirt", "pants"):
        return fr.waist_y - top_y, f"top of the mesh (waistband) -> waist y={fr.waist_y}"
    if shape is not None and shape.cuff_y is not None:
        return fr.shoulder_y - shape.cuff_y, f"level sleeve cuffs -> shoulder y={fr.shoulder_y}"
    hooded = FEATURES[cat].hood if cat in FEATURES else bool(shape is not None and shape.hood)
    if hooded:
        y = fr.head_top_y + HOOD_ABOVE
        return y - top_y, f"top of the hood -> y={y:.2f} ({HOOD_ABOVE} m above the head)"
    return fr.neck_y - top_y, f"top of the mesh (collar) -> neck y={fr.neck_y}"


def align_to_canonical(mesh, frame: str = "auto", units: str = "auto", category: str | None = None,
                       pose: str = "auto", name_category: str | None = None):
    """Scale and move ``mesh`` into the canonical frame; returns ``(aligned copy, report dict)``.

    ``frame`` is one of "auto", "canonical", "korosteleva", "makehuman", "smpl" and ``units`` one of "auto",
    "m", "dm", "cm" (see the module docstring for exactly what each does).  ``category`` picks the y landmark
    of the bounding-box rule (bottoms: waist; others: neck).  ``pose``: "auto" raises an A-pose top's arms to
    the T-pose, "keep" leaves them (module docstring).  Without ``category`` the category is read from the
    mesh's shape (`garments.kind.classify`), refined by ``name_category`` (guessed from a file name) where that
    fits the shape.  A mesh that is no garment (closed, one opening, or openings fitting no kind when no
    ``category`` is given) raises `garments.kind.NotAGarment` (a ValueError).
    """
    if frame not in FRAMES:
        raise ValueError(f"unknown frame {frame!r}; choose one of {', '.join(FRAMES)}")
    if pose not in POSES:
        raise ValueError(f"unknown pose {pose!r}; choose one of {', '.join(POSES)}")
    if units != "auto" and units not in UNITS:
        raise ValueError(f"unknown units {units!r}; choose one of auto, {', '.join(UNITS)}")
    v = np.asarray(mesh.vertices, dtype=np.float64)
    if frame == "korosteleva" and units == "auto":
        units = "cm"  # the dataset's unit, unless a specification.json said otherwise
    if units == "auto":
        units, extent = infer_units(mesh)
        units_how = f"inferred from the largest extent {extent:.4g}"
    else:
        units_how = "given"
    scale = UNITS[units]
    v = v * scale
    fr = canonical_frame()
    lo, hi = v.min(0), v.max(0)
    scaled = mesh.copy()
    scaled.vertices = v
    shape, cat, cat_how = _shape_and_category(scaled, category, name_category)
    kind = FEATURES[cat].kind if cat in FEATURES else shape.kind if shape is not None else "top"
    if frame == "canonical":
        shift, rule = np.zeros(3), "none (already canonical)"
    elif frame == "makehuman":
        shift, rule = np.array([0.0, -MAKEHUMAN_FLOOR_Y, 0.0]), f"y += {-MAKEHUMAN_FLOOR_Y} (MakeHuman feet -> floor)"
    elif frame == "smpl":
        shift, rule = np.array([0.0, fr.hip_y, 0.0]), f"y += {fr.hip_y} (SMPL pelvis -> canonical hip height)"
    else:  # auto, korosteleva: landmarks of the garment's shape
        centre = (lo + hi) / 2
        dy, how = _y_landmark(shape, kind, cat, float(hi[1]), fr)
        shift = np.array([-centre[0], dy, -centre[2]])
        rule = f"bbox centred in x/z; {how} ({kind}, category {cat})"
    v = v + shift
    aligned = mesh.copy()
    aligned.vertices = v
    angle, pose_how = None, "kept as given (pose='keep')"
    if pose == "auto":
        if kind in ("skirt", "pants"):
            pose_how = "a bottom: no arms"
        else:
            angle, pose_how = arm_pose(aligned, fr, short=None if shape is None else shape.sleeves == "short")
            if angle is None and pose_how == "no sleeves found" and shape is not None and shape.sleeves != "none":
                pose_how = "T-pose kept: the sleeves hang beside the shoulders (none reaches out past them)"
            if angle is not None:
                aligned.vertices = raise_arms(v, angle, fr)
    v = np.asarray(aligned.vertices, dtype=np.float64)
    report = {
        "frame": frame, "units": units, "units_how": units_how, "scale": scale,
        "translation_m": [float(x) for x in shift], "rule": rule,
        "bbox_in": [[float(x) for x in mesh.vertices.min(0)], [float(x) for x in mesh.vertices.max(0)]],
        "bbox_m": [[float(x) for x in v.min(0)], [float(x) for x in v.max(0)]],
        "height_m": float(np.ptp(v[:, 1])), "pose": pose_how, "arm_angle_deg": angle,
        "category": cat, "category_how": cat_how, "shape": shape.describe() if shape is not None else None,
        "warnings": [],
    }
    if v[:, 1].min() < -0.05:
        report["warnings"].append(f"the garment reaches y={v[:, 1].min():.3f} m, below the floor: check frame/units")
    if v[:, 1].max() > fr.head_top_y + 0.3:
        report["warnings"].append(f"the garment reaches y={v[:, 1].max():.3f} m, far above the head: check frame/units")
    return aligned, report


def decimate(mesh, max_faces: int):
    """``mesh`` itself when it has at most ``max_faces`` faces, else a quadric-decimated copy."""
    if len(mesh.faces) <= max_faces:
        return mesh
    v, f = fast_simplification.simplify(np.asarray(mesh.vertices, dtype=np.float64),
                                        np.asarray(mesh.faces, dtype=np.int32), target_count=int(max_faces))
    out = trimesh.Trimesh(v, f, process=False)
    out.remove_unreferenced_vertices()
    return out


def prepare_mesh(path, frame: str = "auto", units: str = "auto", category: str | None = None,
                 max_faces: int = DEFAULT_MAX_FACES, pose: str = "auto"):
    """Load, align and (if huge) decimate one mesh file; returns ``(mesh, category, report)``.

    ``path`` may be a mesh file or a Korosteleva sample folder (``<name>_sim.obj`` + ``specification.json``).
    """
    path = Path(path)
    spec_units = None
    source = path
    if path.is_dir():
        source, spec_units = _korosteleva_sample(path)
        if frame == "auto":
            frame = "korosteleva"
    if max_faces < 100:
        raise ValueError(f"max_faces must be at least 100, got {max_faces}")
    mesh = load_mesh_file(source)
    n_in = (int(len(mesh.vertices)), int(len(mesh.faces)))
    guess = guess_category(path.stem if path.is_file() else path.name)
    if units == "auto" and spec_units is not None:
        units = spec_units
    try:
        aligned, report = align_to_canonical(mesh, frame=frame, units=units, category=category, pose=pose,
                                             name_category=guess)
    except NotAGarment as exc:
        raise type(exc)(f"{source}: {exc}; pass --category to import it anyway" if isinstance(exc, NoKind)
                        else f"{source}: {exc}") from None
    cat = report["category"]
    if spec_units is not None:
        report["units_how"] = "from specification.json (properties.units_in_meter)"
    out = decimate(aligned, max_faces)
    parts = int(len(out.split(only_watertight=False)))
    report.update(file=str(source), format=source.suffix.lower()[1:], n_vertices_in=n_in[0], n_faces_in=n_in[1],
                  n_faces=int(len(out.faces)), components=parts)
    if out is not aligned:
        report["decimated"] = f"{len(aligned.faces)} -> {len(out.faces)} faces (max_faces={max_faces})"
        report["warnings"].append(f"decimated from {len(aligned.faces)} to {len(out.faces)} faces")
    if parts > 1:
        report["warnings"].append(f"{parts} disconnected parts (kept)")
    return out, cat, report


def _korosteleva_sample(folder: Path) -> tuple[Path, str | None]:
    """(``<name>_sim.obj``, units) of a Korosteleva & Lee sample folder."""
    sims = sorted(folder.glob("*_sim.obj"))
    spec = folder / "specification.json"
    if not sims:
        raise ValueError(f"{folder} is a folder but holds no <name>_sim.obj; pass mesh files or Korosteleva "
                         "sample folders (<name>_sim.obj + specification.json)")
    units = None
    if spec.is_file():
        try:
            upm = float(json.loads(spec.read_text())["properties"]["units_in_meter"])
        except (KeyError, TypeError, ValueError, json.JSONDecodeError) as exc:
            raise ValueError(f"{spec} has no readable properties.units_in_meter ({exc})") from exc
        closest = min(UNITS, key=lambda u: abs(1.0 / UNITS[u] - upm))
        if not np.isclose(1.0 / UNITS[closest], upm, rtol=1e-3):
            raise ValueError(f"{spec}: units_in_meter={upm} is not m, dm or cm; rescale the mesh or pass --units")
        units = closest
    return sims[0], units


def expand_inputs(paths) -> list[Path]:
    """Mesh files and Korosteleva sample folders from ``paths`` (folders of files/samples are expanded, sorted)."""
    out: list[Path] = []
    for p in map(Path, paths):
        if p.is_file():
            out.append(p)
        elif p.is_dir():
            if any(p.glob("*_sim.obj")):
                out.append(p)
                continue
            found = sorted(c for c in p.iterdir() if (c.is_file() and c.suffix.lower() in SUFFIXES)
                           or (c.is_dir() and any(c.glob("*_sim.obj"))))
            if not found:
                raise ValueError(f"{p} holds no mesh files ({', '.join(SUFFIXES)}) or Korosteleva sample folders")
            out.extend(found)
        else:
            raise FileNotFoundError(f"{p} does not exist")
    if not out:
        raise ValueError("no input meshes given")
    return out


# ----------------------------------------------------------------------------------------------- import
def _safe_id(name: str) -> str:
    s = re.sub(r"[^A-Za-z0-9_]+", "_", name).strip("_").lower()
    return s or "garment"


def import_garments(paths, out, frame: str = "auto", units: str = "auto", category: str | None = None,
                    max_faces: int = DEFAULT_MAX_FACES, config=None, seed: int = 0, group: str = "unseen",
                    split: str = "test", progress: bool = True, pose: str = "auto"):
    """Import real garment meshes into the dataset folder ``out`` (created, or added to if it exists).

    Every input is loaded and aligned first (any bad input raises before anything is written), then each
    garment folder (mesh, coarse mesh, UDF ground truth, meta with the import ``report``) is written atomically
    and ``index.json`` last.  Entries have ``source: "import"`` and ``group``/``split`` (default
    "unseen"/"test"); ids are the file names, made unique.  Importing into an existing dataset requires the
    same ``config``.  Returns the opened `wordrobe_lite.data.dataset.Dataset`.  Introduced in notebook 00.
    """
    config = config or DataConfig()
    if group not in ("seen", "unseen") or split not in ("train", "test"):
        raise ValueError(f"group must be seen|unseen and split train|test, got {group!r}/{split!r}")
    inputs = expand_inputs(paths)
    prepared = [prepare_mesh(p, frame=frame, units=units, category=category, max_faces=max_faces, pose=pose)
                for p in inputs]

    root = Path(out)
    cfg = D.config_dict(config)
    old_entries: list[dict] = []
    old: dict = {}
    seed_out = int(seed)
    if (root / "index.json").is_file():
        old = D.open_dataset(root).index
        diff = D._differences({"config": {k: v for k, v in old["config"].items() if k != "per_category"}},
                              {"config": {k: v for k, v in cfg.items() if k != "per_category"}})
        if diff:
            raise ValueError(f"{root} was built with another config ({'; '.join(diff)}); import into another --out")
        cfg, old_entries, seed_out = old["config"], list(old["garments"]), old["seed"]
    elif root.exists() and (not root.is_dir() or any(root.iterdir())):
        raise ValueError(f"{root} exists and is not a wordrobe dataset; choose a new or empty --out folder")
    root.mkdir(parents=True, exist_ok=True)
    D._remove_tmp(root)

    old_by_id = {e["id"]: e for e in old_entries}
    new_entries: list[dict] = []
    for p, (mesh, cat, report) in zip(tqdm(inputs, desc="import", unit="mesh", disable=not progress), prepared):
        base = _safe_id(p.stem if p.is_file() else p.name)
        gid, k = base, 2
        while True:  # unique ids; re-importing the same file replaces its earlier import
            prev = old_by_id.get(gid)
            if gid not in {e["id"] for e in new_entries} and (
                    prev is None or (prev.get("source") == "import" and prev.get("import_file") == str(p.resolve()))):
                break
            gid, k = f"{base}_{k}", k + 1
        gseed = D.derive_seed(seed_out, "import", gid)
        entry = {"id": gid, "category": cat, "group": group, "split": split, "seed": gseed, "params": {},
                 "captions": _captions(cat), "path": f"{cat}/{gid}", "source": "import",
                 "import_file": str(p.resolve()), "import_report": report}
        new_entries.append(D.write_garment(root, entry, mesh, D.config_from_dict(cfg), D.udf_rng(gseed),
                                           header=f"imported from {p.name} ({report['frame']} frame), canonical metres"))
    new_ids = {e["id"] for e in new_entries}
    entries = [e for e in old_entries if e["id"] not in new_ids] + new_entries
    extra = {k: old[k] for k in ("categories", "arm_angle_deg") if k in old} if old_entries else {}
    extra.setdefault("categories", sorted({e["category"] for e in entries}))
    D.write_index(root, seed_out, cfg, [_index_entry(e) for e in entries], extra=extra)
    return D.open_dataset(root)


def _index_entry(entry: dict) -> dict:
    """The index keeps entries small: the full import report stays in meta.json."""
    return {k: v for k, v in entry.items() if k != "import_report"}


def _captions(category: str) -> list[str]:
    if category == "unknown":
        return ["a garment"]
    return [f"a {category.replace('wb_', 'waistband ').replace('_', ' ')}"]
