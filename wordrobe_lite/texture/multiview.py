"""The multiview progressive baseline after Text2Tex (Chen et al., ICCV 2023) (notebook 04).

Text2Tex paints a mesh view after view:

1. **candidates**: a fixed set of camera views around the object (Text2Tex: 36; here azimuths x elevations,
   default 12 x 3 = 36, orthographic like the composite);
2. **next-best view**: each step picks the candidate that sees the most *unpainted* surface (area of faces
   it sees at a good angle whose centre is not painted yet), starting from the front view;
3. **generation + inpainting**: the chosen view's depth is rendered and the depth-conditioned generator
   paints it; only the *unpainted* region is taken from the new image (what is already painted is kept:
   Text2Tex inpaints the "new" mask; with a backend that cannot inpaint, generating the whole view and
   pasting it where unpainted is the same thing);
4. **back-projection** into the shared UV map (same projection code as the composite);
5. optional **refinement**: R more views, each the candidate with the most surface it sees at a clearly
   better angle than the view that painted it, repainted there (Text2Tex's "update" mask).

K steps (default 8, to stay tractable on a CPU; Text2Tex runs until coverage or its budget) plus R
refinement views cost K + R generator calls instead of WordRobe's one, and the views disagree wherever the
generator is not a function of the surface point (any image model): `metrics` measures that.  Choosing
views costs renders of every candidate (at a quarter of the view size), reported as the ``select`` time.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .composite import make_view
from .project import project, visibility

GOOD_COS = 0.5         # a view paints an unpainted point only when it faces it within 60 degrees
REFINE_MARGIN = 0.25   # refinement repaints a point when the view's |cos| beats the painter's by this much


def candidate_views(n_azimuths: int = 12, elevations=(-20.0, 10.0, 40.0)) -> list[tuple[float, float]]:
    """(azimuth_deg, elevation_deg) of the candidate views, front (0, 0) first when it is a candidate."""
    if n_azimuths < 1 or len(elevations) < 1:
        raise ValueError(f"need at least one azimuth and one elevation, got {n_azimuths} and {list(elevations)}")
    azs = [float(a) for a in np.linspace(0.0, 360.0, int(n_azimuths), endpoint=False)]
    views = [(az, float(el)) for el in elevations for az in azs]
    views.sort(key=lambda v: (abs(v[0]) + abs(v[1]) > 0, abs(v[1]), v))  # the front-most view first
    return views


@dataclass
class MultiviewPlan:
    """What the baseline did: candidates, the views it chose in order, refinement views, costs."""

    candidates: list
    selected: list = field(default_factory=list)
    refined: list = field(default_factory=list)
    new_area: list = field(default_factory=list)   # share of the surface area each step painted

    def to_dict(self) -> dict:
        return {"n_candidates": len(self.candidates), "selected": [list(v) for v in self.selected],
                "refined": [list(v) for v in self.refined], "new_area": self.new_area,
                "n_generator_calls": len(self.selected) + len(self.refined)}


def paint_multiview(mesh, points, normals, generator, prompt, seed, view_size=512, n_views=8,
                    timings=None, progress=None, face_slice=None, n_azimuths: int = 12,
                    elevations=(-20.0, 10.0, 40.0), refine_views: int = 0, face_area=None):
    """Paint surface points view by view with next-best-view selection (see module docstring).

    ``points``/``normals`` (N, 3) are the probe points; ``face_slice`` selects the rows that are face
    centroids (one per face, with ``face_area``): they drive the next-best-view score.  Without them every
    point counts with weight 1.  Candidates: `candidate_views` (``n_azimuths`` x ``elevations``).
    Returns ``(colors (N, 3), seen (N,), label (N,) painting step or -1, per_view_colors (N, K, 3),
    per_view_weights (N, K), views [(composite, GenerationResult)], plan MultiviewPlan)``.
    """
    timings = {} if timings is None else timings
    if n_views < 1:
        raise ValueError(f"the multiview baseline needs at least one view, got {n_views}")
    n = len(points)
    sel_rows = np.arange(n) if face_slice is None else np.arange(n)[face_slice]
    area = (np.ones(len(sel_rows)) if face_area is None else np.asarray(face_area, dtype=np.float64))
    area = area / max(area.sum(), 1e-30)
    verts = np.asarray(mesh.vertices)
    cands = candidate_views(n_azimuths, elevations)
    plan = MultiviewPlan(cands)

    # candidate visibility of the scoring points, from small renders of every candidate
    t0 = time.perf_counter()
    small = max(32, view_size // 4)
    cand_cos = np.stack([visibility(make_view(mesh, az, el, size=(small, small), scale_from=verts),
                                    points[sel_rows], normals[sel_rows])[:, 0] for az, el in cands])
    cand_good = cand_cos >= GOOD_COS                       # (C, S)
    timings["select"] = timings.get("select", 0.0) + time.perf_counter() - t0

    n_total = n_views + max(0, int(refine_views))
    painted = np.zeros(n, bool)
    painter_cos = np.zeros(n, np.float32)
    col = np.zeros((n, 3), np.float32)
    label = np.full(n, -1, np.int8)
    all_c = np.zeros((n, n_total, 3), np.float32)
    all_w = np.zeros((n, n_total), np.float32)
    views = []
    used = np.zeros(len(cands), bool)

    def paint(step, az, el, refine=False):
        t0 = time.perf_counter()
        comp = make_view(mesh, az, el, size=(view_size, view_size), scale_from=verts)
        t1 = time.perf_counter()
        res = generator.generate(comp.depth, comp.mask, prompt, seed, surface=comp.positions,
                                 normals=comp.camera_normals())
        t2 = time.perf_counter()
        c, w = project(comp, res.image, points, normals)
        all_c[:, step], all_w[:, step] = c[:, 0], w[:, 0]
        cos = np.sqrt(w[:, 0])
        if refine:   # Text2Tex's "update" region: seen clearly better than by the view that painted it
            new = painted & (cos >= GOOD_COS) & (cos >= painter_cos + REFINE_MARGIN)
        else:        # the "new" region: unpainted and seen well; everything painted is kept
            new = (cos >= GOOD_COS) & ~painted
        col[new], label[new], painter_cos[new] = c[new, 0], step, cos[new]
        painted[new] = True
        t3 = time.perf_counter()
        for key, dt in (("render", t1 - t0), ("generate", t2 - t1), ("project", t3 - t2)):
            timings[key] = timings.get(key, 0.0) + dt
        views.append((comp, res))
        if progress is not None:
            progress.update(1)
        return float(area[new[sel_rows]].sum())

    for step in range(n_views):
        t0 = time.perf_counter()
        if step == 0:
            k = 0   # Text2Tex starts from the front view
        else:
            gain = (cand_good & ~painted[sel_rows]) @ area
            gain[used] = -1.0
            k = int(np.argmax(gain))
        used[k] = True
        timings["select"] = timings.get("select", 0.0) + time.perf_counter() - t0
        plan.selected.append(cands[k])
        plan.new_area.append(paint(step, *cands[k]))
    refined = np.zeros(len(cands), bool)
    for r in range(max(0, int(refine_views))):
        # refinement: the candidate that would update the most area (seen clearly better than its painter)
        t0 = time.perf_counter()
        better = (cand_good & painted[sel_rows] & (cand_cos >= painter_cos[sel_rows] + REFINE_MARGIN)) @ area
        better[refined] = -1.0
        k = int(np.argmax(better))
        refined[k] = True
        timings["select"] = timings.get("select", 0.0) + time.perf_counter() - t0
        plan.refined.append(cands[k])
        paint(n_views + r, *cands[k], refine=True)
    rest = ~painted & (all_w.max(axis=1) > 0)
    best = all_w.argmax(axis=1)
    col[rest] = all_c[rest, best[rest]]
    label[rest] = best[rest]
    painted |= rest
    return col, painted, label, all_c, all_w, views, plan
