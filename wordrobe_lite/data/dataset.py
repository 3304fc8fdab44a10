"""Garment datasets on disk: build, resume, open and summarise (introduced in notebook 00).

Format v1 (one folder, everything reproducible from ``seed`` and ``config``)::

    DIR/index.json                   {"format": "wordrobe_lite.dataset", "version": 1, "package_version", "seed",
                                      "config": {DataConfig fields}, "frame": frame().to_dict(), "garments": [...]}
    DIR/<category>/<id>/mesh.obj     fine mesh, canonical metres
    DIR/<category>/<id>/coarse.obj   decimated + Laplacian-smoothed mesh, canonical metres
    DIR/<category>/<id>/meta.json    the index entry of this garment (+ "import_report" for imported meshes)
    DIR/<category>/<id>/udf.npz      float32, NETWORK units: points, normals (encoder input, fine mesh),
                                     fine_queries/fine_udf/fine_grad, coarse_queries/coarse_udf/coarse_grad,
                                     version () int32 = 1

Each garment entry holds ``id, category, group ("seen"|"unseen"), split ("train"|"test"), seed, params,
captions, path, n_faces, source ("procedural"|"import"|"twin", the last with ``twin_of``: `make_twins`)`` and,
added here, ``index``, ``n_vertices``, ``n_coarse_faces``, ``arm_angle_deg``, ``dataset_seed`` and
``config_digest`` (used to refuse mixing builds).

The split follows WordRobe's protocol (train on seen categories, test on unseen ones): every garment of an
unseen category is "test"; the last ``round(test_fraction * n)`` garments of each seen category (at least one
when there are two or more and ``test_fraction > 0``) are "test" too, to measure seen-category generalisation.

Building writes each garment into a temporary folder and renames it into place, and writes ``index.json``
last, so an interrupted build leaves complete garments plus at most some ``.tmp-*`` folders; running the same
command again resumes.  The same seed and config give byte-identical files.
"""
from __future__ import annotations

import dataclasses
import hashlib
import multiprocessing
import os
import shutil
import uuid
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np
import trimesh
from tqdm.auto import tqdm

from .. import __version__, fileio, garments
from ..config import DataConfig
from ..garments.frame import frame
from ..garments.generator import generate_twin
from ..garments.params import part_pairs
from .udf import coarse_mesh, ground_truth

FORMAT = "wordrobe_lite.dataset"
VERSION = 1
GARMENT_FILES = ("mesh.obj", "coarse.obj", "meta.json", "udf.npz")
ARRAY_NAMES = ("points", "normals", "fine_queries", "fine_udf", "fine_grad",
               "coarse_queries", "coarse_udf", "coarse_grad", "version")
_TMP = ".tmp-"


# ----------------------------------------------------------------------------------------------- helpers
def derive_seed(*parts) -> int:
    """A 31-bit seed from ``parts`` via SHA-256 (not ``hash()``: the same in every process and Python version)."""
    digest = hashlib.sha256("/".join(["wordrobe_lite", *map(str, parts)]).encode()).digest()
    return int.from_bytes(digest[:4], "little") & 0x7FFFFFFF


def garment_seed(seed: int, category: str, index: int) -> int:
    """The seed of garment ``index`` of ``category`` in a dataset built with ``seed``."""
    return derive_seed(int(seed), category, int(index))


def udf_rng(gseed: int) -> np.random.Generator:
    """The generator of a garment's ground-truth sampling (independent of the generator's own stream)."""
    return np.random.default_rng([int(gseed), 0x0DF])


def config_dict(config: DataConfig, **overrides) -> dict:
    """``config`` as plain JSON values (tuples become lists), with ``overrides`` applied."""
    d = dataclasses.asdict(dataclasses.replace(config, **overrides))
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()}


def config_from_dict(d: dict) -> DataConfig:
    """Inverse of `config_dict` (unknown keys are ignored, so newer indexes still open)."""
    names = {f.name for f in dataclasses.fields(DataConfig)}
    kw = {k: (tuple(v) if isinstance(v, list) else v) for k, v in d.items() if k in names}
    return DataConfig(**kw)


def _digest(cfg: dict, arm_angle_deg: float) -> str:
    payload = dict(cfg)
    payload["arm_angle_deg"] = float(arm_angle_deg)
    return hashlib.sha256(fileio.json_bytes(payload)).hexdigest()[:16]


def _jsonable(x):
    """Plain-Python copy of ``x`` (numpy scalars/arrays, tuples) for JSON."""
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, float) and not np.isfinite(x):
        raise ValueError(f"non-finite value {x} cannot be stored in JSON")
    return x


def _package_version() -> str:
    return __version__


def _differences(have: dict, want: dict) -> list[str]:
    """Human-readable 'key: stored X, asked Y' lines (one level into nested dicts)."""
    out = []
    for k in want:
        h, w = have.get(k), want[k]
        if isinstance(h, dict) and isinstance(w, dict):
            out += [f"{k}.{kk}: stored {h.get(kk)!r}, asked {w.get(kk)!r}" for kk in sorted(set(h) | set(w))
                    if h.get(kk) != w.get(kk)]
        elif h != w:
            out.append(f"{k}: stored {h!r}, asked {w!r}")
    return out


def _folder_complete(folder: Path) -> bool:
    return folder.is_dir() and all((folder / name).is_file() for name in GARMENT_FILES)


def _remove_tmp(root: Path) -> None:
    """Delete leftovers of an interrupted build (``.tmp-*`` files and folders)."""
    if not root.is_dir():
        return
    for parent in [root, *[p for p in root.iterdir() if p.is_dir() and not p.name.startswith(_TMP)]]:
        for child in parent.iterdir():
            if child.name.startswith(_TMP):
                shutil.rmtree(child) if child.is_dir() else child.unlink()


def write_garment(root: Path, entry: dict, mesh, config: DataConfig, rng: np.random.Generator,
                  header: str | None = None) -> dict:
    """Compute the ground truth of ``mesh`` (canonical metres) and write its folder atomically.

    The folder ``root / entry["path"]`` is assembled under a temporary name and renamed into place, so it
    either exists complete or not at all.  Returns the entry with ``n_faces``, ``n_vertices`` and
    ``n_coarse_faces`` filled in.  Used by `make_dataset` and `garments.io.import_garments`.
    """
    fine = trimesh.Trimesh(fileio.round_for_obj(mesh.vertices), np.asarray(mesh.faces, dtype=np.int64),
                           process=False)
    fine.remove_unreferenced_vertices()  # an OBJ reader drops them anyway: keep file and arrays identical
    coarse = coarse_mesh(fine, config.coarse_faces, config.coarse_smooth_iters)
    coarse = trimesh.Trimesh(fileio.round_for_obj(coarse.vertices), coarse.faces, process=False)
    arrays, _ = ground_truth(fine, config, rng, coarse=coarse)
    entry = dict(entry, n_faces=int(len(fine.faces)), n_vertices=int(len(fine.vertices)),
                 n_coarse_faces=int(len(coarse.faces)))
    entry = _jsonable(entry)
    final = Path(root) / entry["path"]
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = final.parent / f"{_TMP}{final.name}-{uuid.uuid4().hex[:8]}"
    tmp.mkdir()
    try:
        head = header or f"wordrobe_lite {entry['id']} ({entry['category']}), canonical metres"
        fileio.write_obj(tmp / "mesh.obj", fine, header=head)
        fileio.write_obj(tmp / "coarse.obj", coarse, header=head + ", coarse")
        fileio.write_npz(tmp / "udf.npz", arrays)
        fileio.write_json(tmp / "meta.json", entry)
        if final.exists():
            shutil.rmtree(final)
        os.replace(tmp, final)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return entry


def _build_job(job: dict) -> dict:
    """Generate and write one procedural garment (runs in a worker process)."""
    g = garments.build_garment(job["category"], job["seed"], arm_angle_deg=job["arm_angle_deg"])
    entry = {k: job[k] for k in ("id", "category", "group", "split", "seed", "path", "index",
                                 "arm_angle_deg", "dataset_seed", "config_digest")}
    entry.update(params=g.params, captions=list(g.captions), source="procedural")
    return write_garment(Path(job["root"]), entry, g.mesh, config_from_dict(job["config"]), udf_rng(job["seed"]))


def _run_jobs(jobs: list[dict], fn, desc: str, workers: int, progress: bool) -> dict:
    """Run ``fn(job)`` for every job (in ``workers`` spawned processes when > 1); ``{entry id: entry}``."""
    out: dict = {}
    if not jobs:
        return out
    bar = tqdm(total=len(jobs), desc=desc, unit="garment", disable=not progress)
    try:
        if workers == 1 or len(jobs) == 1:
            for job in jobs:
                e = fn(job)
                out[e["id"]] = e
                bar.update()
        else:
            # spawn: safe even when the caller has torch/OpenMP threads running (fork would copy them)
            ctx = multiprocessing.get_context("spawn")
            with ProcessPoolExecutor(max_workers=min(workers, len(jobs)), mp_context=ctx) as pool:
                futures = [pool.submit(fn, job) for job in jobs]
                for fut in as_completed(futures):
                    e = fut.result()
                    out[e["id"]] = e
                    bar.update()
    finally:
        bar.close()
    return out


def _splits(n: int, test_fraction: float, seen: bool) -> list[str]:
    if not seen:
        return ["test"] * n
    n_test = int(round(n * test_fraction))
    if test_fraction > 0 and n >= 2:
        n_test = min(max(n_test, 1), n - 1)
    return ["train"] * (n - n_test) + ["test"] * n_test


def _is_garment_dir(d: Path) -> bool:
    return d.is_dir() and (d.name.startswith(_TMP) or (d / "meta.json").is_file() or not any(d.iterdir()))


def _is_category_dir(d: Path) -> bool:
    return d.is_dir() and all(_is_garment_dir(c) or c.name.startswith(_TMP) for c in d.iterdir())


def _looks_like_dataset(root: Path) -> bool:
    """True when every entry of ``root`` is dataset content (index.json, temp leftovers, category folders)."""
    return all(c.name == "index.json" or c.name.startswith(_TMP) or _is_category_dir(c) for c in root.iterdir())


def _prepare_out(root: Path, overwrite: bool) -> None:
    if root.exists() and not root.is_dir():
        raise ValueError(f"{root} exists and is not a folder; choose another --out")
    if root.is_dir() and any(root.iterdir()) and not _looks_like_dataset(root):
        raise ValueError(f"{root} is not empty and does not look like a wordrobe dataset (it holds other files); "
                         "choose an empty or new folder for --out")
    if overwrite and root.is_dir():
        for child in root.iterdir():  # only dataset content is here (checked above)
            shutil.rmtree(child) if child.is_dir() else child.unlink()
    root.mkdir(parents=True, exist_ok=True)


def write_index(root: Path, seed: int, config: dict, entries: list[dict], extra: dict | None = None) -> Path:
    """Write ``root/index.json`` atomically (garments in the given order)."""
    index = {"format": FORMAT, "version": VERSION, "package_version": _package_version(), "seed": int(seed),
             "config": config, "frame": frame().to_dict(), "garments": entries}
    index.update(extra or {})
    return fileio.write_json(Path(root) / "index.json", _jsonable(index))


# ----------------------------------------------------------------------------------------------- build
def resolve_categories(categories=None) -> list[str]:
    """Category names in canonical order; the group names ``"seen"`` and ``"unseen"`` stand for their categories.

    ``None`` is all 19.  Unknown names raise ValueError listing the valid ones.
    """
    all_cats = list(garments.CATEGORIES)
    if categories is None:
        return all_cats
    groups = {"seen": garments.SEEN, "unseen": garments.UNSEEN}
    cats = [c for name in categories for c in groups.get(name, (name,))]
    unknown = [c for c in dict.fromkeys(cats) if c not in all_cats]
    if unknown or not cats:
        raise ValueError(f"unknown categories {unknown or cats}; choose from {', '.join(all_cats)} "
                         "(or the groups 'seen' and 'unseen')")
    return [c for c in all_cats if c in cats]  # canonical order, independent of how they were given


def make_dataset(out, per_category: int, seed: int, categories=None, workers: int | None = None,
                 config: DataConfig = DataConfig(), arm_angle_deg: float = 0.0, progress: bool = True,
                 overwrite: bool = False) -> "Dataset":
    """Build (or resume) a procedural garment dataset with UDF ground truth in ``out``; returns it opened.

    ``per_category`` garments of each of ``categories`` (default: all 19 of `garments.CATEGORIES`; the group
    names ``"seen"`` / ``"unseen"`` stand for their categories, `resolve_categories`), garment
    ``i`` of category ``c`` generated with `garment_seed` ``(seed, c, i)``, in parallel over ``workers``
    processes (default ``min(2, cpu count)``; 1 runs in this process).  Re-running with the same arguments
    skips complete garments; a folder built with another seed/config raises ValueError unless
    ``overwrite=True`` (which deletes it first).  Introduced in notebook 00.
    """
    root = Path(out)
    per_category = int(per_category)
    if per_category < 1:
        raise ValueError(f"per_category must be >= 1, got {per_category}")
    cats = resolve_categories(categories)
    if workers is None:
        workers = min(2, os.cpu_count() or 1)
    workers = max(1, int(workers))
    frame(arm_angle_deg)  # validates the angle
    cfg = config_dict(config, per_category=per_category)
    digest = _digest(cfg, arm_angle_deg)
    _prepare_out(root, overwrite)

    index_path = root / "index.json"
    imported: list[dict] = []
    if index_path.is_file():
        old = fileio.read_json(index_path)
        imported = [e for e in old.get("garments", []) if e.get("source") == "import"]
        _check_version(old, root)
        want = {"seed": int(seed), "config": cfg, "arm_angle_deg": float(arm_angle_deg), "categories": cats}
        have = {"seed": old.get("seed"), "config": old.get("config"),
                "arm_angle_deg": float(old.get("arm_angle_deg", 0.0)), "categories": old.get("categories")}
        diff = _differences(have, want)
        if diff:
            raise ValueError(
                f"{root} already holds a dataset built differently ({'; '.join(diff)}); refusing to mix two builds. "
                "Use --overwrite (overwrite=True) to rebuild it, or choose another --out folder")
    _remove_tmp(root)

    jobs, entries = [], {}
    for cat in cats:
        group = "seen" if cat in garments.SEEN else "unseen"
        for i, split in enumerate(_splits(per_category, config.test_fraction, group == "seen")):
            gid = f"{cat}_{i:04d}"
            job = {"root": str(root), "id": gid, "category": cat, "group": group, "split": split, "index": i,
                   "seed": garment_seed(seed, cat, i), "path": f"{cat}/{gid}", "arm_angle_deg": float(arm_angle_deg),
                   "dataset_seed": int(seed), "config_digest": digest, "config": cfg}
            folder = root / job["path"]
            if folder.exists():
                meta = fileio.read_json(folder / "meta.json") if (folder / "meta.json").is_file() else None
                if meta is not None and (meta.get("dataset_seed"), meta.get("config_digest"), meta.get("seed")) != (
                        int(seed), digest, job["seed"]):
                    raise ValueError(
                        f"{folder} was built with dataset seed {meta.get('dataset_seed')} and config digest "
                        f"{meta.get('config_digest')}, not seed {seed} / {digest}; refusing to mix two builds. "
                        "Use --overwrite (overwrite=True) or another --out folder")
                if meta is not None and _folder_complete(folder):
                    entries[gid] = meta
                    continue
                shutil.rmtree(folder)  # incomplete (files deleted by hand): rebuild it
            jobs.append(job)

    entries.update(_run_jobs(jobs, _build_job, f"garments -> {root.name}", workers, progress))

    ordered = [entries[f"{c}_{i:04d}"] for c in cats for i in range(per_category)] + imported  # keep imports
    write_index(root, seed, cfg, ordered, extra={"categories": cats, "arm_angle_deg": float(arm_angle_deg)})
    return open_dataset(root)


def _twin_job(job: dict) -> dict:
    """Generate and write one part twin (runs in a worker process)."""
    g = generate_twin(job["twin_of_category"], job["seed"], job["category"])
    entry = {k: job[k] for k in ("id", "category", "group", "split", "seed", "path", "index", "arm_angle_deg",
                                 "dataset_seed", "config_digest", "twin_of")}
    entry.update(params=g.params, captions=list(g.captions), source="twin")
    return write_garment(Path(job["root"]), entry, g.mesh, config_from_dict(job["config"]), udf_rng(job["seed"]))


def make_twins(data, out, ids=None, workers: int | None = None, progress: bool = True) -> "Dataset":
    """Build (or resume) in ``out`` the part twins of the training garments of the dataset ``data``.

    For each procedural training garment (or each of ``ids``) whose category has a partner among the seen
    categories that differs by one part (`garments.params.part_pairs`: jacket / jacket_hood, tee /
    tee_sleeveless, dress_sleeveless / wb_dress_sleeveless), the same garment as the partner category
    (`garments.generator.generate_twin`: the design and fold noise shared, the part added or removed), with the
    ground truth of ``data``'s config.  Twins stay within the seen categories.  Entries: ``source "twin"``,
    ``twin_of`` (the garment's id), ``split "train"``.  Used by the cycle stage (``CycleConfig.twins``).
    """
    src = open_dataset(data)
    root = Path(out)
    partner = {}
    for a, b, _ in part_pairs(garments.SEEN):
        partner[a], partner[b] = b, a
    chosen = src.select(group="seen", split="train") if ids is None else [src.entry(i) for i in ids]
    chosen = [e for e in chosen if e.get("source", "procedural") == "procedural" and e["category"] in partner]
    if not chosen:
        raise ValueError(f"{data} has no procedural training garment of a category with a part twin "
                         f"({', '.join(sorted(partner))})")
    cfg = dict(src.index["config"])
    digest = _digest(cfg, 0.0)
    _prepare_out(root, overwrite=False)
    _remove_tmp(root)
    jobs, entries = [], {}
    for e in chosen:
        tgt = partner[e["category"]]
        gid = f"{e['id']}_as_{tgt}"
        job = {"root": str(root), "id": gid, "category": tgt, "group": "seen", "split": "train",
               "index": int(e.get("index", 0)), "seed": int(e["seed"]), "path": f"{tgt}/{gid}",
               "arm_angle_deg": 0.0, "dataset_seed": src.index.get("seed"), "config_digest": digest, "config": cfg,
               "twin_of": e["id"], "twin_of_category": e["category"]}
        folder = root / job["path"]
        if folder.exists():
            meta = fileio.read_json(folder / "meta.json") if (folder / "meta.json").is_file() else None
            if meta is not None and (meta.get("twin_of"), meta.get("config_digest"), meta.get("seed")) != (
                    e["id"], digest, job["seed"]):
                raise ValueError(f"{folder} holds a twin of another garment or config; choose another folder")
            if meta is not None and _folder_complete(folder):
                entries[gid] = meta
                continue
            shutil.rmtree(folder)
        jobs.append(job)
    if workers is None:
        workers = min(2, os.cpu_count() or 1)
    entries.update(_run_jobs(jobs, _twin_job, f"part twins -> {root.name}", max(1, int(workers)), progress))
    order = [f"{e['id']}_as_{partner[e['category']]}" for e in chosen]
    write_index(root, src.index.get("seed", 0), cfg, [entries[i] for i in order],
                extra={"twins_of": str(Path(data))})
    return open_dataset(root)


# ----------------------------------------------------------------------------------------------- read
def _check_version(index: dict, root: Path) -> None:
    if index.get("format") != FORMAT:
        raise ValueError(f"{root / 'index.json'} is not a wordrobe_lite dataset index (format {index.get('format')!r})")
    if index.get("version") != VERSION:
        raise ValueError(
            f"{root} uses dataset format version {index.get('version')}, but this wordrobe_lite "
            f"({_package_version()}) reads version {VERSION}; rebuild it with `wordrobe data make` "
            "or use the matching package version")


class Dataset:
    """An opened dataset folder: ``root``, ``index`` (the parsed index.json) and ``entries`` (garment dicts)."""

    def __init__(self, root: Path, index: dict):
        self.root = Path(root)
        self.index = index
        self.entries: list[dict] = list(index["garments"])
        self._by_id = {e["id"]: e for e in self.entries}

    def __len__(self) -> int:
        return len(self.entries)

    def __repr__(self) -> str:
        return f"Dataset({str(self.root)!r}, {len(self)} garments, seed {self.index.get('seed')})"

    @property
    def config(self) -> DataConfig:
        """The `DataConfig` the dataset was built with."""
        return config_from_dict(self.index.get("config", {}))

    @property
    def categories(self) -> list[str]:
        return list(dict.fromkeys(e["category"] for e in self.entries))

    def entry(self, key) -> dict:
        """An entry by id (or the entry itself)."""
        if isinstance(key, dict):
            return key
        if key not in self._by_id:
            raise KeyError(f"no garment {key!r} in {self.root}; ids look like {self.entries[0]['id'] if self.entries else '-'}")
        return self._by_id[key]

    def select(self, group: str | None = None, split: str | None = None, categories=None) -> list[dict]:
        """Entries filtered by group ("seen"/"unseen"), split ("train"/"test") and/or categories."""
        for name, value, allowed in (("group", group, ("seen", "unseen")), ("split", split, ("train", "test"))):
            if value is not None and value not in allowed:
                raise ValueError(f"{name} must be one of {allowed} or None, got {value!r}")
        if isinstance(categories, str):
            categories = [categories]
        cats = None if categories is None else set(categories)
        return [e for e in self.entries
                if (group is None or e["group"] == group) and (split is None or e["split"] == split)
                and (cats is None or e["category"] in cats)]

    def folder(self, entry) -> Path:
        return self.root / self.entry(entry)["path"]

    def arrays(self, entry) -> dict[str, np.ndarray]:
        """The garment's ``udf.npz`` arrays (network units), loaded into memory."""
        path = self.folder(entry) / "udf.npz"
        if not path.is_file():
            raise FileNotFoundError(f"{path} is missing; rebuild the dataset (the same command resumes)")
        with np.load(path, allow_pickle=False) as z:
            out = {k: z[k] for k in z.files}
        if int(out.get("version", -1)) != VERSION:
            raise ValueError(f"{path} has array version {out.get('version')}, expected {VERSION}; rebuild it")
        return out

    def mesh(self, entry, coarse: bool = False):
        """The fine (or coarse) mesh of a garment as a `trimesh.Trimesh` in canonical metres."""
        return fileio.read_obj(self.folder(entry) / ("coarse.obj" if coarse else "mesh.obj"))

    def meta(self, entry) -> dict:
        """The garment's meta.json (the entry plus, for imports, the import report)."""
        return fileio.read_json(self.folder(entry) / "meta.json")


def open_dataset(root) -> Dataset:
    """Open a dataset folder written by `make_dataset` or `garments.io.import_garments`."""
    root = Path(root)
    path = root / "index.json"
    if not path.is_file():
        hint = " (a build may have been interrupted: run the same `wordrobe data make` again to finish it)" \
            if root.is_dir() and any(root.iterdir()) else ""
        raise FileNotFoundError(f"{path} not found: {root} is not a wordrobe dataset{hint}")
    index = fileio.read_json(path)
    _check_version(index, root)
    return Dataset(root, index)


def _disk_size(root: Path) -> int:
    return sum(p.stat().st_size for p in root.rglob("*") if p.is_file())


def info(root) -> dict:
    """Summary of a dataset: garments per category/group/split/source, face counts, samples, disk size."""
    ds = open_dataset(root)
    per_cat: dict[str, dict] = {}
    for e in ds.entries:
        c = per_cat.setdefault(e["category"], {"group": e["group"], "train": 0, "test": 0, "faces": []})
        c[e["split"]] += 1
        c["faces"].append(int(e["n_faces"]))
    for c in per_cat.values():
        f = c.pop("faces")
        c.update(n=c["train"] + c["test"], faces_min=min(f), faces_max=max(f), faces_mean=float(np.mean(f)))
    cfg = ds.config
    count = lambda key, val: sum(1 for e in ds.entries if e.get(key) == val)  # noqa: E731
    faces = [int(e["n_faces"]) for e in ds.entries] or [0]
    return {
        "root": str(ds.root), "version": ds.index["version"], "package_version": ds.index.get("package_version"),
        "seed": ds.index.get("seed"), "n_garments": len(ds), "categories": per_cat,
        "groups": {g: count("group", g) for g in ("seen", "unseen")},
        "splits": {s: count("split", s) for s in ("train", "test")},
        "sources": {s: count("source", s) for s in sorted({e.get("source", "?") for e in ds.entries})},
        "faces": {"min": min(faces), "max": max(faces), "mean": float(np.mean(faces))},
        "samples": {"points": cfg.n_points, "queries_per_mesh": cfg.n_surface + sum(cfg.n_near) + cfg.n_uniform,
                    "n_surface": cfg.n_surface, "n_near": list(cfg.n_near), "n_uniform": cfg.n_uniform},
        "config": ds.index.get("config"), "disk_bytes": _disk_size(ds.root),
    }
