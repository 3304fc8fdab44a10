"""Triangle meshes: load, validate, clean, network units, normals, surface sampling (introduced in notebook 00).

The one home of the mesh code every other module uses:

* `load_mesh`: OBJ/PLY/GLB/GLTF/OFF/STL -> one ``trimesh.Trimesh``; ``merge_seams=True`` (garment import, UDFs)
  merges vertices split along UV seams and drops degenerate faces, ``merge_seams=False`` (texturing, reading
  files written by `wordrobe_lite.fileio.write_obj`) keeps the file's vertices and UVs as stored;
* `check_mesh` / `check_points`: input checks with errors that name the fix;
* `clean` (trimesh meshes: merge vertices, drop degenerate/duplicate faces and unused vertices) and `weld`
  (vertex/face arrays: merge coincident vertices on a 0.1 um grid, drop tiny faces);
* `to_network_mesh` / `from_network_mesh`: a mesh in canonical metres <-> network units
  (`wordrobe_lite.geometry.frame.to_network`);
* `face_normals`, `face_areas`, `sample_surface` (area-uniform points and their face normals, seeded).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from .frame import from_network, to_network

#: Mesh file formats `load_mesh` reads.
MESH_SUFFIXES = (".obj", ".ply", ".glb", ".gltf", ".off", ".stl")


# ----------------------------------------------------------------------------------------------- checks
def check_mesh(mesh, name: str = "mesh", *, purpose: str = "this", area: bool = False,
               max_faces: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (V, 3) float64 and faces (F, 3) int64 of a triangle mesh, or ValueError naming the problem.

    Refuses objects without vertices/faces, empty meshes, point clouds, non-finite vertices, face indices out of
    range, more than ``max_faces`` faces and (``area=True``) zero surface area.  ``purpose`` ends the messages
    ("texturing needs a triangle mesh").
    """
    if mesh is None or not hasattr(mesh, "vertices") or not hasattr(mesh, "faces"):
        raise ValueError(f"{name} must be a triangle mesh (trimesh.Trimesh), got {type(mesh).__name__}")
    v = np.asarray(mesh.vertices, dtype=np.float64)
    f = np.asarray(mesh.faces, dtype=np.int64)
    if v.ndim != 2 or v.shape[1] != 3 or len(v) == 0:
        raise ValueError(f"{name} is empty (no vertices); pass a triangle mesh (trimesh.Trimesh) with vertices and faces")
    if f.ndim != 2 or f.shape[1] != 3 or len(f) == 0:
        raise ValueError(f"{name} has no faces (no triangle faces: a point cloud?); {purpose} needs a triangle mesh")
    if max_faces is not None and len(f) > max_faces:
        raise ValueError(f"{name} has {len(f)} faces, more than max_faces={max_faces}; decimate it first "
                         "(e.g. fast_simplification.simplify) or raise max_faces")
    if not np.isfinite(v).all():
        raise ValueError(f"{name} has non-finite (NaN/inf) vertices; repair or re-export it")
    if f.min() < 0 or f.max() >= len(v):
        raise ValueError(f"{name} faces index vertices outside [0, {len(v)})")
    if area and not face_areas(v, f).sum() > 1e-12:
        raise ValueError(f"{name} has zero surface area (empty, or every face is degenerate); nothing to {purpose}")
    return np.ascontiguousarray(v), np.ascontiguousarray(f)


def check_points(points, name: str = "points") -> np.ndarray:
    """``points`` as a contiguous (N, 3) float64 array, or ValueError."""
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"{name} must have shape (N, 3), got {p.shape}")
    if not np.isfinite(p).all():
        raise ValueError(f"{name} contain NaN or inf; only finite query points have a distance")
    return np.ascontiguousarray(p)


# ----------------------------------------------------------------------------------------------- load
def load_mesh(path, merge_seams: bool = True):
    """One triangle mesh (trimesh.Trimesh) from an OBJ/PLY/GLB/GLTF/OFF/STL file.

    ``merge_seams=True``: scenes with several meshes are concatenated (with their node transforms), vertices
    split along UV seams are merged (the geometry of a UDF must not be split) and degenerate and duplicate
    faces and unreferenced vertices are removed; no UVs.  ``merge_seams=False``: the file's vertices as stored
    (one per position and UV), with its UVs and materials.  Raises FileNotFoundError for a missing file and
    ValueError for an unsupported format, an unreadable or empty file, a point cloud or non-finite vertices.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path} does not exist (or is not a file); pass the path of a mesh file "
                                f"({', '.join(MESH_SUFFIXES)})")
    suffix = path.suffix.lower()
    if suffix not in MESH_SUFFIXES:
        raise ValueError(f"{path}: unsupported mesh format {suffix!r}; use one of {', '.join(MESH_SUFFIXES)}")
    if path.stat().st_size == 0:
        raise ValueError(f"{path} is empty (0 bytes); re-export the mesh")
    try:
        if merge_seams:
            loaded = trimesh.load(path, file_type=suffix[1:], process=False)
        else:
            loaded = trimesh.load(path, force="mesh", process=False)
    except Exception as exc:  # trimesh raises many kinds on corrupt files
        raise ValueError(f"{path} could not be read as {suffix[1:].upper()} ({type(exc).__name__}: {exc}); "
                         "check that the file is a valid mesh, e.g. by opening it in Blender") from exc
    if isinstance(loaded, trimesh.Scene):
        if not merge_seams:
            loaded = loaded.dump(concatenate=True)
        else:
            geoms = [g for g in loaded.dump() if isinstance(g, trimesh.Trimesh) and len(g.faces)]
            if not geoms:
                has_points = any(len(getattr(g, "vertices", ())) for g in loaded.geometry.values())
                raise ValueError(f"{path} contains no triangle faces"
                                 + (" (only points: a point cloud?)" if has_points else " (no geometry at all)")
                                 + "; export the garment as a triangle mesh")
            loaded = trimesh.util.concatenate(geoms) if len(geoms) > 1 else geoms[0]
    if not isinstance(loaded, trimesh.Trimesh) or len(getattr(loaded, "faces", ())) == 0:
        kind = type(loaded).__name__
        raise ValueError(f"{path} has no triangle faces ({kind}; a point cloud?); "
                         "export the garment as a triangle mesh")
    if not merge_seams:
        return loaded
    v = np.asarray(loaded.vertices, dtype=np.float64)
    if not np.isfinite(v).all():
        bad = int((~np.isfinite(v).all(axis=1)).sum())
        raise ValueError(f"{path} has {bad} vertices with NaN/inf coordinates; repair or re-export the mesh")
    mesh = clean(trimesh.Trimesh(v, np.asarray(loaded.faces, dtype=np.int64), process=False))
    if len(mesh.faces) == 0:
        raise ValueError(f"{path}: every face is degenerate (zero area); nothing to import")
    return mesh


# ----------------------------------------------------------------------------------------------- clean
def clean(mesh, height: float = 1e-8, digits: int | None = None):
    """A copy of ``mesh`` (geometry only, no UVs) with duplicate vertices merged (to ``digits`` decimals; default
    trimesh's tolerance), faces of height below ``height`` and duplicate faces dropped, unused vertices removed."""
    m = trimesh.Trimesh(np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces), process=False)
    if digits is None:
        m.merge_vertices(merge_tex=True, merge_norm=True)
    else:
        m.merge_vertices(digits_vertex=int(digits))
    m.update_faces(m.nondegenerate_faces(height=height))
    m.update_faces(m.unique_faces())
    m.remove_unreferenced_vertices()
    return m


def compact(vertices: np.ndarray, faces: np.ndarray):
    """``(vertices, faces)`` without unreferenced vertices (faces renumbered, vertex order kept)."""
    used = np.unique(faces)
    remap = np.full(len(vertices), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return vertices[used], remap[faces]


def weld(vertices: np.ndarray, faces: np.ndarray, min_area: float = 1e-10):
    """Merge coincident vertices (0.1 um grid), drop faces with repeated vertices or area below ``min_area`` (m^2);
    arrays in, arrays out (the procedural generator's clean-up)."""
    q = np.round(vertices / 1e-7).astype(np.int64)
    _, first, inv = np.unique(q, axis=0, return_index=True, return_inverse=True)
    faces = inv.reshape(-1)[faces]
    vertices = vertices[first]
    ok = (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])
    faces = faces[ok]
    faces = faces[face_areas(vertices, faces) >= min_area]
    return compact(vertices, faces)


# ----------------------------------------------------------------------------------------------- units
def to_network_mesh(mesh):
    """A copy of a mesh in canonical metres, in network units (`wordrobe_lite.geometry.frame.to_network`)."""
    return trimesh.Trimesh(to_network(np.asarray(mesh.vertices)), np.asarray(mesh.faces), process=False)


def from_network_mesh(mesh):
    """A copy of a mesh in network units, in canonical metres (`wordrobe_lite.geometry.frame.from_network`)."""
    return trimesh.Trimesh(from_network(np.asarray(mesh.vertices)), np.asarray(mesh.faces), process=False)


# ----------------------------------------------------------------------------------------------- measures
def face_areas(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area of each triangle (F,)."""
    tri = vertices[faces]
    return 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)


def face_normals(vertices: np.ndarray, faces: np.ndarray, degenerate=None) -> np.ndarray:
    """Unit face normals (F, 3); degenerate (zero-area) faces get ``degenerate`` (default: the zero vector)."""
    v = np.asarray(vertices)
    n = np.cross(v[faces[:, 1]] - v[faces[:, 0]], v[faces[:, 2]] - v[faces[:, 0]])
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    out = n / np.maximum(norm, 1e-20)
    if degenerate is not None:
        out[norm[:, 0] == 0] = degenerate
    return out


def sample_surface(mesh, n: int, rng=0) -> tuple[np.ndarray, np.ndarray]:
    """``n`` points uniformly distributed by area on ``mesh`` and their face normals, ``(n, 3)`` each.

    ``rng`` is a ``numpy.random.Generator`` or a seed: the same generator state gives the same points.
    """
    v, f = check_mesh(mesh)
    if int(n) < 0:
        raise ValueError(f"number of samples must be >= 0, got {n}")
    rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    tri = v[f]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = np.linalg.norm(cross, axis=1)
    if not area.sum() > 0:
        raise ValueError("mesh has zero surface area; cannot sample points on it")
    face = rng.choice(len(f), size=int(n), p=area / area.sum())
    r1 = np.sqrt(rng.random(int(n)))
    r2 = rng.random(int(n))
    bc = np.stack([1.0 - r1, r1 * (1.0 - r2), r1 * r2], axis=1)
    pts = np.einsum("nk,nkd->nd", bc, tri[face])
    # a degenerate triangle has no normal: any unit vector is a valid subgradient of the UDF there
    normals = face_normals(v, f[face], degenerate=(0.0, 1.0, 0.0))
    return pts, normals
