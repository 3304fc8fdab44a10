"""Quality figures of a draped garment (``wordrobe drape``; notebook 05 shows them): penetration into the body
proxy, how close the cloth rests where it touches, edge stretch against the rest mesh, whether it settled and
how many vertices were lost.  Pure numpy: they need no simulator, so they are tested without one.

All distances are metres; ``sdf`` values are signed distances to the body (negative inside), e.g. from
`wordrobe_lite.garments.body.body_sdf`.
"""
from __future__ import annotations

import numpy as np

#: Vertices closer than this to the body (m) count as touching it: the cloth the body holds up.
TOUCH_BAND = 0.02
#: A vertex this far (m) below its starting height, or non-finite, is lost (it fell off or through the body).
LOST_DROP = 0.25
#: Mean speed (m/s) under which the cloth counts as settled.
SETTLED_SPEED = 0.05


def edges_of(faces: np.ndarray) -> np.ndarray:
    """Unique undirected edges (E, 2), sorted, of a triangle list."""
    f = np.asarray(faces, dtype=np.int64)
    e = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    return np.unique(e, axis=0)


def non_manifold_edges(faces: np.ndarray) -> int:
    """Number of edges shared by more than two triangles."""
    f = np.asarray(faces, dtype=np.int64)
    e = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    _, counts = np.unique(e, axis=0, return_counts=True)
    return int((counts > 2).sum())


def penetration(sdf: np.ndarray) -> dict:
    """How deep the cloth is inside the body: p99 and max depth (m, 0 when outside) and the share inside."""
    d = np.asarray(sdf, dtype=np.float64)
    d = d[np.isfinite(d)]
    if d.size == 0:
        return {"p99_depth": float("nan"), "max_depth": float("nan"), "inside_share": float("nan")}
    depth = np.maximum(-d, 0.0)
    return {"p99_depth": float(np.percentile(depth, 99)), "max_depth": float(depth.max()),
            "inside_share": float((d < 0).mean())}


def rest_distance(sdf: np.ndarray, band: float = TOUCH_BAND) -> dict:
    """Where the cloth touches the body (vertices with ``sdf < band``): their share and the median and p90 of their
    distance to the body (m; 0 for vertices inside)."""
    d = np.asarray(sdf, dtype=np.float64)
    d = d[np.isfinite(d)]
    touch = d[d < band]
    if touch.size == 0:
        return {"touch_share": 0.0, "median": float("nan"), "p90": float("nan")}
    gap = np.maximum(touch, 0.0)
    return {"touch_share": float(touch.size / max(d.size, 1)), "median": float(np.median(gap)),
            "p90": float(np.percentile(gap, 90))}


def edge_stretch(vertices: np.ndarray, rest_vertices: np.ndarray, edges: np.ndarray) -> dict:
    """Relative edge lengthening ``l / l_rest - 1`` over finite edges: p99, max and mean (compression counts 0)."""
    v, r = np.asarray(vertices, np.float64), np.asarray(rest_vertices, np.float64)
    e = np.asarray(edges, dtype=np.int64)
    rest = np.linalg.norm(r[e[:, 0]] - r[e[:, 1]], axis=1)
    now = np.linalg.norm(v[e[:, 0]] - v[e[:, 1]], axis=1)
    ok = np.isfinite(now) & (rest > 0)
    if not ok.any():
        return {"p99": float("nan"), "max": float("nan"), "mean": float("nan")}
    s = np.maximum(now[ok] / rest[ok] - 1.0, 0.0)
    return {"p99": float(np.percentile(s, 99)), "max": float(s.max()), "mean": float(s.mean())}


def mean_speed(velocities: np.ndarray) -> float:
    """Mean particle speed (m/s) over finite velocities."""
    s = np.linalg.norm(np.asarray(velocities, np.float64), axis=1)
    s = s[np.isfinite(s)]
    return float(s.mean()) if s.size else float("nan")


def lost_vertices(vertices: np.ndarray, start_vertices: np.ndarray, drop: float = LOST_DROP) -> int:
    """Vertices that are non-finite or ended more than ``drop`` metres below where they started."""
    v, s = np.asarray(vertices, np.float64), np.asarray(start_vertices, np.float64)
    bad = ~np.isfinite(v).all(axis=1)
    fell = np.zeros(len(v), dtype=bool)
    fell[~bad] = v[~bad, 1] < s[~bad, 1] - drop
    return int((bad | fell).sum())


def settled_time(times: np.ndarray, speeds: np.ndarray, threshold: float = SETTLED_SPEED) -> float | None:
    """The first time (s) from which the mean speed stays below ``threshold`` to the end, or None."""
    t, s = np.asarray(times, np.float64), np.asarray(speeds, np.float64)
    above = np.nonzero(~(s < threshold))[0]
    if len(s) == 0 or (len(above) and above[-1] == len(s) - 1):
        return None
    return float(t[above[-1] + 1]) if len(above) else float(t[0])


def drape_metrics(vertices, rest_vertices, faces, sdf, start_vertices=None, final_speed=float("nan")) -> dict:
    """All the figures of one draped garment (welded mesh): see the functions above."""
    start = rest_vertices if start_vertices is None else start_vertices
    return {"penetration": penetration(sdf), "rest_distance": rest_distance(sdf),
            "stretch": edge_stretch(vertices, rest_vertices, edges_of(faces)),
            "final_mean_speed": float(final_speed), "settled": bool(final_speed < SETTLED_SPEED),
            "lost_vertices": lost_vertices(vertices, start)}


#: What a good drape reaches (metres, ratios, seconds): see `goals`.
GOALS = {"p99_depth": 0.005, "rest_median": 0.01, "stretch_p99": 0.10, "settled_by_s": 2.0, "wall_s": 60.0}


def goals(m: dict, wall_s: float | None = None) -> dict:
    """Which `GOALS` a drape's metrics (`drape_metrics` plus ``settled_at_s``) meet: {name: bool}; ``wall_s`` is the
    run time without the kernel compile, left out when None."""
    settled = m.get("settled_at_s")
    out = {"nothing_lost": m["lost_vertices"] == 0,
           "p99_depth": m["penetration"]["p99_depth"] < GOALS["p99_depth"],
           "rest_median": bool(m["rest_distance"]["median"] < GOALS["rest_median"]),
           "stretch_p99": m["stretch"]["p99"] < GOALS["stretch_p99"],
           "settled_by_s": settled is not None and settled <= GOALS["settled_by_s"]}
    if wall_s is not None:
        out["wall_s"] = wall_s < GOALS["wall_s"]
    return out
