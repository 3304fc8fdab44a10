"""Evaluation of a trained garment latent space: reconstruction and interpolation (notebook 01, ablation study).

Follows the protocol of WordRobe (Srivastava et al., ECCV 2024), Tables 1 and 4, on a dataset of this package:

* **Reconstruction** of held-out garments: each test garment's fine mesh is encoded and decoded (MeshUDF
  extraction at ``resolution``); we report the chamfer distance (CD, sum of the two mean *squared*
  nearest-neighbour distances) and the point-to-surface distance (P2S, mean distance from points on the
  decoded mesh to the ground-truth surface), both in **network units** (`wordrobe_lite.geometry.frame.to_network`,
  CD in squared network units; the paper prints CD x 10^4), per category and overall (mean over garments).
* **Interpolation smoothness** (Delta-area, Delta-volume): ``n_pairs`` random pairs of the evaluated garments and
  random ``alpha ~ U(0, 1)`` (seeded); the decoded garment at ``(1 - alpha) z_a + alpha z_b`` is compared with
  the linear blend of the *decoded* endpoints' area / hole-filled volume (`wordrobe_lite.geometry.metrics.delta_area`),
  as fractions.  Decoded endpoints, not ground-truth meshes, so the number measures the latent space and not
  the reconstruction error.

Two ways to get the decoded surface (``method``):

* ``"mesh"`` (the paper's protocol): MeshUDF extraction at ``resolution``; the metrics compare meshes.
* ``"points"`` (cheap): NDF-style projection (Chibane et al., NeurIPS 2020) of seeded query points onto the
  decoded zero level set, ``p <- p - udf(p) grad udf(p)``; CD and P2S are then computed from those points
  (CD against points sampled on the ground-truth mesh, P2S to its exact surface).  No mesh, so no
  Delta-area / Delta-volume (reported as None).  Meshing a blurry, briefly trained UDF costs minutes per
  garment on a CPU; the projection costs seconds.

Splits: ``"unseen"`` (garments of the unseen categories, the paper's generalisation test), ``"seen"`` (the
held-out test garments of the seen categories) and ``"all"`` (both).  Same inputs and seed, same numbers.
"""
from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from ..data.dataset import open_dataset
from ..fileio import write_json
from ..geometry.mesh import sample_surface, to_network_mesh
from ..geometry.metrics import chamfer_distance, chamfer_points, delta_area, delta_volume, point_to_surface
from ..geometry.topology import major_parts
from ..geometry.udf import unsigned_distance
from .fit import fit_and_decode, projected_points
from .space import LatentSpace

SPLITS = ("unseen", "seen", "all")
RESULT_FORMAT = "wordrobe_lite.latent_evaluation"


def split_entries(dataset, split: str, per_category: int | None = None) -> list[dict]:
    """The test entries of ``split`` (see the module docstring), at most ``per_category`` per category.

    Entries keep the dataset order within a category (sorted by id); categories follow the dataset order.
    """
    if split not in SPLITS:
        raise ValueError(f"split must be one of {', '.join(SPLITS)}, got {split!r}")
    if per_category is not None and int(per_category) < 1:
        raise ValueError(f"per_category must be >= 1 (or None for all), got {per_category}")
    groups = ("unseen",) if split == "unseen" else ("seen",) if split == "seen" else ("seen", "unseen")
    chosen = [e for e in dataset.entries if e["group"] in groups and e["split"] == "test"]
    if per_category is None:
        return sorted(chosen, key=lambda e: e["id"])
    by_cat: dict[str, list[dict]] = {}
    for e in sorted(chosen, key=lambda e: e["id"]):
        by_cat.setdefault(e["category"], []).append(e)
    return [e for cat in by_cat for e in by_cat[cat][: int(per_category)]]


def _as_space(model_or_run):
    if isinstance(model_or_run, LatentSpace):
        return model_or_run
    if model_or_run is None or str(model_or_run) == "pretrained":
        return LatentSpace.pretrained()
    path = Path(model_or_run)
    if not path.exists():
        raise FileNotFoundError(f"model {path} not found: pass a run folder of `wordrobe train latent`, its "
                                "checkpoint.pt, a model file, or 'pretrained'")
    return LatentSpace.load(path)


def _network(mesh):
    return to_network_mesh(mesh)


def reconstruction_errors(space, mesh, resolution: int = 128, seed: int = 0, n_samples: int = 20_000,
                          level: str | None = None, method: str = "mesh",
                          refine: int = 0) -> tuple[dict, object, np.ndarray]:
    """Encode and decode one garment mesh (canonical metres): ``({"cd", "p2s", "faces", ...}, decoded, z)``; the
    mesh method adds ``parts`` and ``gt_parts``, the pieces of more than 1 % of the area (`topology.major_parts`)
    of the reconstruction and of the ground truth.

    ``refine`` > 0 fits the encoder's code to the mesh by that many steps first (`LatentSpace.fit`; the mesh
    method fits on while the decoded mesh has more pieces than the garment, `fit.fit_and_decode`).

    CD and P2S in network units (module docstring); both None when the decoded surface is empty.  ``decoded``
    is a mesh in canonical metres (``method="mesh"``) or projected points in network units (``"points"``,
    ``n_samples / 2`` of them at most; ``faces`` is then the point count).
    """
    if method not in ("mesh", "points"):
        raise ValueError(f"method must be 'mesh' or 'points', got {method!r}")
    if method == "points":
        z = space.fit(mesh, seed, int(refine), level) if refine else space.encode(mesh, seed=seed)
        pts = projected_points(space, z, n=n_samples, seed=seed, level=level)
        row = {"faces": int(len(pts)), "cd": None, "p2s": None}
        if len(pts):
            gt_n = _network(mesh)
            g = sample_surface(gt_n, n_samples, seed)[0]
            row["cd"] = chamfer_points(pts, g)
            row["p2s"] = float(np.mean(unsigned_distance(gt_n, pts)[0]))
        return row, pts, z
    if refine:
        fitted = fit_and_decode(space, mesh, steps=int(refine), resolution=resolution, seed=seed, level=level)
        z, rec = fitted.code, fitted.mesh
    else:
        z = space.encode(mesh, seed=seed)
        rec = space.decode(z, resolution=resolution, level=level)
    # pieces of more than 1 % of the area, of the reconstruction and of the ground truth (ghost parts: more)
    row = {"faces": int(len(rec.faces)), "cd": None, "p2s": None, "parts": major_parts(rec),
           "gt_parts": major_parts(mesh)}
    if len(rec.faces):
        rec_n, gt_n = _network(rec), _network(mesh)
        row["cd"] = chamfer_distance(rec_n, gt_n, n=n_samples, seed=seed)
        row["p2s"] = point_to_surface(rec_n, gt_n, n=n_samples, seed=seed)
    return row, rec, z


def _mean_garment_errors(space, gt_meshes, garments, resolution, seed, n_samples, level) -> None:
    """Add ``mean_cd`` / ``mean_p2s`` to each garment row: its errors against the decoded mean training code.

    A latent space that has learnt something reconstructs a garment better than this one fixed shape; the same
    surface samples (seed ``seed + i``) as the garment's own reconstruction.
    """
    mean_mesh = space.decode(space.latent_mean, resolution=resolution, level=level)
    if not len(mean_mesh.faces):
        return
    mean_n = _network(mean_mesh)
    for i, (gt, g) in enumerate(zip(gt_meshes, garments)):
        gt_n = _network(gt)
        g["mean_cd"] = chamfer_distance(mean_n, gt_n, n=n_samples, seed=seed + i)
        g["mean_p2s"] = point_to_surface(mean_n, gt_n, n=n_samples, seed=seed + i)


def _mean(xs) -> float | None:
    xs = [x for x in xs if x is not None]
    return float(np.mean(xs)) if xs else None


def evaluate_latent(model_or_run, data_dir, split: str = "unseen", resolution: int = 128, n_pairs: int = 8,
                    seed: int = 0, per_category: int | None = None, n_samples: int = 20_000,
                    level: str | None = None, progress: bool = True, method: str = "mesh",
                    bf16: bool = False, refine: int = 0) -> dict:
    """Reconstruction (CD, P2S) and interpolation (Delta-area, Delta-volume) numbers of a latent space.

    ``model_or_run``: a `wordrobe_lite.latent.LatentSpace`, a run folder / checkpoint / model file, or
    ``"pretrained"``.  ``split``: "unseen", "seen" or "all".  ``per_category``: evaluate at most this many
    garments per category (None: all).  ``n_samples``: surface points per mesh for CD/P2S.  Returns a JSON-able
    dict (keys ``overall``, ``per_category``, ``garments``, ``interpolation`` and the settings); a decoded
    mesh that comes out empty counts in ``overall["n_empty"]`` and is left out of the means.  ``method``:
    "mesh" (MeshUDF, the paper's protocol) or "points" (NDF projection, no interpolation numbers; module
    docstring).  ``bf16``: decode under bfloat16 autocast (faster on CPUs with bf16 matmul; recorded in the
    result).  ``refine``: steps of `LatentSpace.fit` per garment (0: the encoder's code, the paper's protocol).
    """
    if int(resolution) < 8:
        raise ValueError(f"resolution must be at least 8, got {resolution}")
    if int(n_pairs) < 0:
        raise ValueError(f"n_pairs must be >= 0, got {n_pairs}")
    if method not in ("mesh", "points"):
        raise ValueError(f"method must be 'mesh' or 'points', got {method!r}")
    if level not in (None, "coarse", "fine"):
        raise ValueError(f"level must be 'coarse', 'fine' or None, got {level!r}")
    if int(refine) < 0:
        raise ValueError(f"refine must be >= 0 steps, got {refine}")
    if split not in SPLITS:
        raise ValueError(f"split must be one of {', '.join(SPLITS)}, got {split!r}")
    dataset = open_dataset(data_dir)
    entries = split_entries(dataset, split, per_category)
    if not entries:
        raise ValueError(f"{data_dir} has no test garments in split {split!r} (unseen = unseen-category garments, "
                         "seen = held-out seen-category garments); build a dataset with those categories")
    space = _as_space(model_or_run)
    level = level or space.level
    saved_bf16, space.bf16 = space.bf16, bool(bf16)
    seed = int(seed)

    rng = np.random.default_rng(seed)
    pairs = []
    if len(entries) >= 2 and method == "mesh":
        for _ in range(int(n_pairs)):
            a, b = rng.choice(len(entries), 2, replace=False)
            pairs.append((int(a), int(b), float(rng.uniform(0.0, 1.0))))

    bar = tqdm(total=len(entries) + len(pairs) + (method == "mesh"), desc=f"evaluate {split}", unit="mesh",
               disable=not progress)
    garments, latents, decoded, gt_meshes = [], [], [], []
    try:
        for i, e in enumerate(entries):
            gt_meshes.append(dataset.mesh(e))
            err, rec, z = reconstruction_errors(space, gt_meshes[-1], resolution, seed + i, n_samples, level,
                                                method, refine)
            latents.append(z)
            decoded.append(rec)
            garments.append({"id": e["id"], "category": e["category"], "group": e["group"], **err})
            bar.update()

        if method == "mesh":  # the baseline every reconstruction should beat: the decoded mean training code
            _mean_garment_errors(space, gt_meshes, garments, resolution, seed, n_samples, level)
            bar.update()

        interp = []
        for a, b, alpha in pairs:
            ma, mb = decoded[a], decoded[b]
            rec = {"a": entries[a]["id"], "b": entries[b]["id"], "alpha": alpha, "delta_area": None,
                   "delta_vol": None}
            if len(ma.faces) and len(mb.faces):
                m = space.decode((1 - alpha) * latents[a] + alpha * latents[b], resolution=resolution, level=level)
                if len(m.faces):
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore")  # hole filling of open garments warns; expected
                        na, nb, nm = _network(ma), _network(mb), _network(m)
                        for key, delta in (("delta_area", delta_area), ("delta_vol", delta_volume)):
                            try:
                                rec[key] = delta(nm, na, nb, alpha)
                            except ValueError:  # the endpoints' blend is 0: no relative change
                                rec[key] = None
            interp.append(rec)
            bar.update()
    finally:
        bar.close()
        space.bf16 = saved_bf16

    per_cat = {}
    for cat in dict.fromkeys(g["category"] for g in garments):
        rows = [g for g in garments if g["category"] == cat]
        per_cat[cat] = {"cd": _mean(g["cd"] for g in rows), "p2s": _mean(g["p2s"] for g in rows),
                        "n": len(rows), "n_empty": sum(g["faces"] == 0 for g in rows)}
    return {
        "format": RESULT_FORMAT, "version": 1,
        "model": str(space.source) if space.source is not None else None,
        "data": str(Path(data_dir)), "split": split, "level": level, "method": method,
        "resolution": int(resolution) if method == "mesh" else None, "bf16": bool(bf16), "refine": int(refine),
        "seed": seed, "n_samples": int(n_samples), "per_category_limit": per_category,
        "units": {"cd": "squared network units (x 1e4 in the paper's tables)", "p2s": "network units",
                  "delta_area": "fraction", "delta_vol": "fraction"},
        "overall": {"cd": _mean(g["cd"] for g in garments), "p2s": _mean(g["p2s"] for g in garments),
                    "n": len(garments), "n_empty": sum(g["faces"] == 0 for g in garments),
                    # reconstructions in more pieces (of > 1 % of the area) than their ground truth (mesh method)
                    "n_ghost": (sum(g["parts"] > g["gt_parts"] for g in garments) if method == "mesh" else None)},
        # the same garments against the decoded mean training code (mesh method only; None otherwise)
        "mean_garment": {"cd": _mean(g.get("mean_cd") for g in garments),
                         "p2s": _mean(g.get("mean_p2s") for g in garments)},
        "per_category": per_cat,
        "garments": garments,
        "interpolation": {"delta_area": _mean(r["delta_area"] for r in interp),
                          "delta_vol": _mean(r["delta_vol"] for r in interp),
                          "n_pairs": len(interp), "pairs": interp},
    }


def write_result(result: dict, path) -> Path:
    """Write an `evaluate_latent` result as sorted, indented JSON (atomically)."""
    return write_json(path, result)
