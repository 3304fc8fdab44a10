"""Mesh topology: boundary edges and loops, connected components, manifold checks, clipping by a scalar field,
self-intersections (introduced in notebook 00; MeshUDF's cleanup in notebook 01 and UV charts in 04 use it too).

A garment is an *open* surface: its openings (neck, sleeves, hem, waist, legs, front opening) are boundary
loops, i.e. closed chains of edges used by exactly one triangle.  `boundary_loops` lists them, which is how
the tests (and notebook 00) check that every category has the openings a real garment has.

`face_components` labels connected components of faces, either through shared edges (``through="edge"``) or
through shared vertices (``through="vertex"``); labels are numbered in the order of each component's first face.

`clip_by_field` cuts a triangle mesh along the zero set of a per-vertex scalar function and keeps the
positive side: triangles with mixed signs are split at the linearly interpolated crossing points, which are
shared between neighbouring triangles (one new vertex per cut edge), so the result stays edge-manifold.
Values too close to zero are pushed away from it first so that no vertex lies on the cut and no sliver
triangles appear.
"""
from __future__ import annotations

import numpy as np
import trimesh
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from .mesh import compact as _compact, face_areas


def _faces_vertices(mesh_or_faces, vertices=None):
    if vertices is None:
        return np.asarray(mesh_or_faces.faces, dtype=np.int64), np.asarray(mesh_or_faces.vertices)
    return np.asarray(mesh_or_faces, dtype=np.int64), np.asarray(vertices)


def unique_edges(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Undirected edges (E, 2) of a triangle list and how many faces use each."""
    e = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    edges, counts = np.unique(e, axis=0, return_counts=True)
    return edges, counts


def edge_manifold(mesh) -> bool:
    """True when every edge is used by one (boundary) or two (interior) triangles, and consistently oriented.

    Consistent orientation means two triangles sharing an edge traverse it in opposite directions.
    """
    faces, _ = _faces_vertices(mesh)
    if len(faces) == 0:
        return False
    _, counts = unique_edges(faces)
    if counts.max() > 2:
        return False
    directed = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    _, dcounts = np.unique(directed, axis=0, return_counts=True)
    return bool(dcounts.max() == 1)


def boundary_edges(mesh) -> np.ndarray:
    """Directed boundary edges (E, 2) (edges used by exactly one face), in the winding of the face owning each."""
    faces, _ = _faces_vertices(mesh)
    if len(faces) == 0:
        return np.zeros((0, 2), np.int64)
    directed = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)  # trimesh's ``mesh.edges``
    once = trimesh.grouping.group_rows(np.sort(directed, axis=1), require_count=1)
    return np.asarray(directed[once], dtype=np.int64)


def boundary_loops(mesh) -> list[np.ndarray]:
    """Ordered vertex indices of each boundary loop, following the faces' winding, longest loop first.

    A vertex where several loops touch (a "bow tie") is walked through once per loop.  Ties in length keep the
    order in which the loops were found.
    """
    edges = boundary_edges(mesh)
    if len(edges) == 0:
        return []
    out: dict[int, list[int]] = {}
    for k, a in enumerate(edges[:, 0].tolist()):
        out.setdefault(a, []).append(k)
    used = np.zeros(len(edges), bool)
    loops = []
    for start in range(len(edges)):
        if used[start]:
            continue
        loop, k = [], start
        while not used[k]:
            used[k] = True
            loop.append(int(edges[k, 0]))
            nxt = [e for e in out.get(int(edges[k, 1]), []) if not used[e]]
            if not nxt:
                break
            k = nxt[0]
        loops.append(np.array(loop, dtype=np.int64))
    loops.sort(key=len, reverse=True)
    return loops


def face_components(mesh_or_faces, through: str = "edge", n_vertices: int | None = None) -> np.ndarray:
    """Connected-component label (F,) of every face: faces sharing an edge (``through="edge"``) or a vertex
    (``"vertex"``) are connected.  Labels count up in the order of each component's first face."""
    if hasattr(mesh_or_faces, "faces"):
        faces = np.asarray(mesh_or_faces.faces, dtype=np.int64)
        n_vertices = len(mesh_or_faces.vertices) if n_vertices is None else n_vertices
    else:
        faces = np.asarray(mesh_or_faces, dtype=np.int64)
    nf = len(faces)
    if nf == 0:
        return np.zeros(0, dtype=np.int64)
    if through == "edge":
        adj = np.asarray(trimesh.graph.face_adjacency(faces=faces), dtype=np.int64).reshape(-1, 2)
        graph = coo_matrix((np.ones(len(adj)), (adj[:, 0], adj[:, 1])), shape=(nf, nf))
        return connected_components(graph, directed=False)[1].astype(np.int64)
    if through != "vertex":
        raise ValueError(f"through must be 'edge' or 'vertex', got {through!r}")
    n = int(faces.max()) + 1 if n_vertices is None else int(n_vertices)
    e = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    _, vlabel = connected_components(coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n)), directed=False)
    flabel = vlabel[faces[:, 0]]
    _, first, inv = np.unique(flabel, return_index=True, return_inverse=True)
    rank = np.empty(len(first), dtype=np.int64)
    rank[np.argsort(first, kind="stable")] = np.arange(len(first))
    return rank[inv.reshape(-1)]


def clip_by_field(vertices: np.ndarray, faces: np.ndarray, values: np.ndarray, min_abs: float = 0.0):
    """Keep the part of a triangle mesh where the per-vertex ``values`` are positive.

    Triangles crossing zero are split at linearly interpolated edge points (one shared vertex per cut edge).
    ``values`` with ``|value| < min_abs`` are moved to ``+-min_abs`` first (no vertex on the cut, no slivers).
    Returns ``(vertices, faces)``; unreferenced vertices are removed.
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    s = np.asarray(values, dtype=np.float64).copy()
    small = np.abs(s) < max(min_abs, 1e-12)
    s[small] = np.where(s[small] >= 0, 1.0, -1.0) * max(min_abs, 1e-12)
    pos = s[f] > 0
    npos = pos.sum(axis=1)
    keep = f[npos == 3]
    mixed = f[(npos == 1) | (npos == 2)]
    mpos = pos[(npos == 1) | (npos == 2)]
    if len(mixed) == 0:
        return _compact(v, keep)
    # rotate each mixed triangle so that its "lonely" vertex (the one whose sign differs) comes first;
    # a cyclic rotation keeps the orientation.
    lonely_is_pos = mpos.sum(axis=1) == 1
    lonely_flag = np.where(lonely_is_pos[:, None], mpos, ~mpos)
    k = np.argmax(lonely_flag, axis=1)
    idx = (k[:, None] + np.arange(3)[None, :]) % 3
    tri = np.take_along_axis(mixed, idx, axis=1)
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    # cut points on edges (a, b) and (a, c), deduplicated by undirected edge
    cut_edges = np.concatenate([np.stack([a, b], 1), np.stack([a, c], 1)])
    key = np.sort(cut_edges, axis=1)
    uniq, inv = np.unique(key, axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    s0, s1 = s[uniq[:, 0]], s[uniq[:, 1]]
    t = s0 / (s0 - s1)
    new_v = v[uniq[:, 0]] + t[:, None] * (v[uniq[:, 1]] - v[uniq[:, 0]])
    base = len(v)
    m = len(tri)
    ab = base + inv[:m]
    ac = base + inv[m:]
    out = [keep]
    one = lonely_is_pos
    # lonely vertex positive: keep triangle (a, ab, ac)
    out.append(np.stack([a[one], ab[one], ac[one]], 1))
    # lonely vertex negative: keep quad (ab, b, c, ac) as two triangles
    two = ~one
    out.append(np.stack([ab[two], b[two], c[two]], 1))
    out.append(np.stack([ab[two], c[two], ac[two]], 1))
    return _compact(np.concatenate([v, new_v]), np.concatenate(out))


def largest_component(vertices: np.ndarray, faces: np.ndarray):
    """Keep the connected component (through shared vertices) with the most faces."""
    if len(faces) == 0:
        return vertices, faces
    face_label = face_components(faces, "vertex", len(vertices))
    best = np.bincount(face_label).argmax()
    return _compact(vertices, faces[face_label == best])


def drop_small_parts(mesh, share: float):
    """``mesh`` without the connected components (through shared vertices) whose area is below ``share`` times the
    largest component's: the stray scraps a learnt UDF leaves near the garment (a bit of hood above a t-shirt).
    ``share = 0`` keeps everything.  Returns a new trimesh (the input is unchanged)."""
    v, f = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    if len(f) == 0 or share <= 0:
        return mesh
    label = face_components(f, "vertex", len(v))
    part = np.bincount(label, weights=face_areas(v, f))
    keep = part[label] >= float(share) * part.max()
    if keep.all():
        return mesh
    v2, f2 = _compact(v, f[keep])
    return trimesh.Trimesh(v2, f2, process=False)


def fill_small_holes(vertices: np.ndarray, faces: np.ndarray, max_length: float):
    """Close the boundary loops shorter than ``max_length`` (the mesh's units) with a fan around their centroid.

    A learnt UDF leaves pinholes where it does not quite reach zero; a garment's real openings (neck, sleeves,
    hem, waist, legs) are far longer.  Each filling triangle follows the winding of the face it borders.
    Returns ``(vertices (V + k, 3), faces (F + n, 3), k)`` with ``k`` the number of holes closed.
    """
    v = np.asarray(vertices, np.float64)
    f = np.asarray(faces, np.int64)
    new_v, new_f, k = [v], [f], 0
    n = len(v)
    for loop in boundary_loops(trimesh.Trimesh(v, f, process=False)):
        if len(loop) < 3:
            continue
        p = v[loop]
        if float(np.linalg.norm(p - np.roll(p, -1, axis=0), axis=1).sum()) >= max_length:
            continue
        c = n + k
        new_v.append(p.mean(axis=0, keepdims=True))
        # boundary edges run a -> b in their face's winding; the fan face takes them b -> a
        new_f.append(np.stack([np.roll(loop, -1), loop, np.full(len(loop), c)], axis=1))
        k += 1
    return np.concatenate(new_v), np.concatenate(new_f), k


def n_components(mesh) -> int:
    """Number of connected components (through shared vertices) of a mesh's faces."""
    faces, vertices = _faces_vertices(mesh)
    return int(len(np.unique(face_components(faces, "vertex", len(vertices)))))


def major_parts(mesh, share: float = 0.01) -> int:
    """Number of connected components (through shared edges) holding more than ``share`` of a mesh's area: 1 for
    a garment in one piece, more when a reconstruction has ghost parts (a detached sleeve or leg; the
    evaluation's criterion with ``share = 0.01``); 0 for an empty mesh."""
    faces, vertices = _faces_vertices(mesh)
    if len(faces) == 0:
        return 0
    part = np.bincount(face_components(faces, "edge"), weights=face_areas(np.asarray(vertices, np.float64), faces))
    return int((part > float(share) * part.sum()).sum())


def self_intersections(mesh, max_report: int = 10) -> np.ndarray:
    """Pairs (K, 2) of (edge-owning face, crossed face) where an edge pierces a non-adjacent triangle.

    Two triangles that intersect always have an edge of one crossing the other, so an empty result means the
    mesh has no self-intersection (touching within 1e-9 m is ignored).  Candidate pairs come from a k-d tree
    over face centroids; cost is about a second for 20k faces.
    """
    faces, verts = _faces_vertices(mesh)
    tri = verts[faces]
    cen = tri.mean(axis=1)
    rad = np.linalg.norm(tri - cen[:, None], axis=2).max(axis=1)
    tree = cKDTree(cen)
    pairs = tree.query_pairs(2.0 * rad.max(), output_type="ndarray")
    if len(pairs) == 0:
        return np.zeros((0, 2), dtype=np.int64)
    i, j = pairs[:, 0], pairs[:, 1]
    close = np.linalg.norm(cen[i] - cen[j], axis=1) <= rad[i] + rad[j]
    i, j = i[close], j[close]
    shared = (faces[i][:, :, None] == faces[j][:, None, :]).any(axis=(1, 2))
    i, j = i[~shared], j[~shared]
    # test the 3 edges of i against triangle j, and of j against i
    fi = np.concatenate([i, j])
    fj = np.concatenate([j, i])
    hits = np.zeros(len(fi), dtype=bool)
    t0, t1, t2 = tri[fj, 0], tri[fj, 1], tri[fj, 2]
    e1, e2 = t1 - t0, t2 - t0
    for k in range(3):
        p = tri[fi, k]
        q = tri[fi, (k + 1) % 3]
        d = q - p
        h = np.cross(d, e2)
        det = np.einsum("ij,ij->i", e1, h)
        ok = np.abs(det) > 1e-15
        inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
        sv = p - t0
        u = inv * np.einsum("ij,ij->i", sv, h)
        qv = np.cross(sv, e1)
        w = inv * np.einsum("ij,ij->i", d, qv)
        t = inv * np.einsum("ij,ij->i", e2, qv)
        eps = 1e-9
        hits |= ok & (u > eps) & (w > eps) & (u + w < 1 - eps) & (t > eps) & (t < 1 - eps)
    out = np.stack([fi[hits], fj[hits]], 1)
    return out[:max_report]
