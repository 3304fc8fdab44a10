"""Two garments worn together: two latents -> two UDFs -> one mesh (WordRobe's composition figure).

WordRobe composes garments generated from separate prompts (a top and a skirt, a tee and trousers) by merging their
unsigned distance fields, ``min(UDF_a, UDF_b)``, before MeshUDF extraction.  A plain minimum is the union of two
surfaces that know nothing of each other: a loose tee tucked into a skirt crosses the skirt's waistband, and the
tee's lower part pokes out of the skirt.  The paper resolves the layer order after ULNeFs (Santesteban, Otaduy,
Thuerey, Casas; CVPR 2022, "ULNeFs: Untangled Layered Neural Fields for Mix-and-Match Virtual Try-On").

**What is kept of ULNeFs**: the layer order (which garment is *inner*, which is *outer*) decides which surface must
stay outside where both overlap, and the conflict is resolved by *adjusting the fields before extraction* (no mesh
surgery afterwards): the merged field is the minimum of two adjusted UDFs.  **What is not**: ULNeFs' covariant
fields, defined in the space of a posed body, and their learnt untangling of layers in any pose; here both garments
live in the one canonical T-pose frame and the adjustment is a closed-form radial warp of each field.

**The rule** (`compose_udf`).  "Outward" is the radial distance ``r`` from the body's vertical axis (x = z = 0), at
height ``y`` and angle ``theta`` around it, in the torso band ``BAND`` (below the armpits, above mid-thigh: where
tops, skirts, trousers and jackets overlap).  On a grid of horizontal rays over (y, theta), sphere tracing from
outside finds each garment's *outermost* crossing ``R_in(y, theta)``, ``R_out(y, theta)`` and the body's
``R_body``.  Then

1. the radius the inner garment may reach is ``A = R_out - gap`` where the outer garment exists, relaxed with a
   slope of ``TUCK_SLOPE`` beyond the outer garment's edges (``A(y) = min_y' A(y') + slope |y - y'|``, also around
   theta): above a skirt's waistband the tee folds inwards in a 45 degree tuck instead of a step;
2. the inner garment is squeezed radially to ``min(R_in, max(A, R_body + BODY_MARGIN))`` - never into the body;
3. where the outer garment hugs the body too closely for that (a tight waistband), the outer garment is pushed out
   to ``R_in' + gap``, the push relaxed beyond its source with the same slope;
4. each UDF is evaluated through its ray's radial scale ``k(y, theta)``: ``u = udf(x / k, y, z / k)``, so the
   surface at radius ``R`` moves to ``k R``, returned as ``u (k + (1 - k) u / clip)`` (`warped_udf`: ``k u`` near the
   surface, distances of the moved garment; the network's clip where it saturates).  ``k`` is bilinear over the
   grid, held constant along ``y`` past a garment's hem (no jump where the garment ends) and fades to 1 at the ends
   of ``BAND``.

The result: in the overlap every inner surface point lies ``gap`` inside the outer surface, up to the accuracy of
the ray grid (1 cm x 5 degrees) and of the traced radii: on a tee tucked into a skirt and into trousers at 128^3
(gap 14.8 mm), the radial gap between the two meshes on rays through the overlap has a median of 15 mm, a 5th
percentile of 9-10 mm and a minimum of 0-2 mm.  The default gap is one extraction voxel: each extracted surface lies
within about half a voxel of its field's zero set, so the two meshes do not interpenetrate.  Nothing of either
garment is cut away: the squeezed inner part stays, hidden, under the outer one.

**Meshing** (`compose_mesh`).  The merged garment is the zero set of ``min(inner', outer')``.  By default
(``merge="separate"``) that zero set is meshed as the union of the two zero sets, MeshUDF running once per adjusted
field (the same cost as once on the minimum, which evaluates both networks at every point).  ``merge="min"`` runs
MeshUDF once on the minimum, as the paper describes; at 128^3 it tears holes where the two open sheets nest: a tee
whose hem hangs inside a skirt whose waistband lies around the tee leaves MeshUDF's pseudo-signs no consistent
solution (outside -> across the skirt -> between the sheets -> round the tee's hem -> inside the tee -> across the
tee -> between the sheets again, with the opposite sign), and the breadth-first signing may put the conflict on the
skirt itself (a tee tucked into a skirt at 128^3: 5 to 12% of the skirt's surface between hip and waist missing,
depending on the gap, most of it in a band of the back).

**Layer order.**  The caller says which garment is inner.  The command ``wordrobe compose A B`` takes the *first
prompt as inner* unless ``--inner second``: name the tucked-in or underneath garment first ("a tee" "a skirt":
the tee is tucked into the skirt; "a skirt" "a tee": the tee hangs over the skirt).

**Limits.**  Only the torso band is layered: sleeves inside sleeves (a shirt under a jacket, along the T-pose arms)
and legs inside legs (leggings under trousers below the thighs) are merged by the plain minimum.  Rays from the
vertical axis see a garment's outermost sheet only; the warp scales every sheet of a ray alike.  The squeeze moves
the inner garment's hidden part inwards, so its geometry there is not the decoded one.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import torch
import trimesh

from ..garments.body import body_sdf
from ..geometry.frame import NET_CENTER, NET_SCALE
from ..geometry.mesh import from_network_mesh
from ..geometry.topology import drop_small_parts
from ..meshing import extract_mesh
from .space import MIN_PART_SHARE

#: Height band (metres) where layers are resolved: mid-thigh to just below the armpits of the T-pose body.
BAND = (0.70, 1.32)
#: Width (metres) over which the warp fades to the identity at each end of `BAND`.
BAND_FADE = 0.04
#: Ray grid: vertical step (metres) and number of angles around the body axis.
RAY_DY = 0.01
RAY_ANGLES = 72
#: Rays start this far from the axis (metres) and give up this close to it.
RAY_R_MAX, RAY_R_MIN = 0.50, 0.02
#: Sphere tracing: a ray has hit a garment when its UDF is below this (metres).  The shipped network's UDF bottoms
#: out at 3-6 mm on a garment and at 10-12 mm along its last 3-4 cm before a hem, which MeshUDF at 128 still meshes
#: (it keeps faces up to about half a voxel above the floor).
HIT_M = 0.012
#: ... stepping by this share of the UDF, between these bounds (metres), for at most this many steps.
STEP_SHARE, STEP_MIN, STEP_MAX, TRACE_STEPS = 0.8, 0.002, 0.025, 40
#: ... then this many samples this far apart (metres) inside the hit find the distance's minimum.
REFINE_SAMPLES, REFINE_STEP = 14, 0.002
#: Slope of the tuck beyond the outer garment's edges (radius per height; 1 = 45 degrees).
TUCK_SLOPE = 1.0
#: Distance (metres) kept between a squeezed inner garment and the body surface.
BODY_MARGIN = 0.004
#: Default gap between the layers, in extraction voxels (and at least `MIN_GAP_M` metres).
GAP_VOXELS, MIN_GAP_M = 1.0, 0.006
#: Radial scales are kept within these bounds (a squeeze beyond half the radius would be a wrong ray).
K_MIN, K_MAX = 0.5, 1.5
#: Extraction cube in network units (as `LatentSpace.decode`).
CUBE = ((-1.0, -1.0, -1.0), (1.0, 1.0, 1.0))

INNER, OUTER = 0, 1


def voxel_m(resolution: int) -> float:
    """Voxel size (metres) of a MeshUDF grid of ``resolution`` cells over the network cube (1.9 m)."""
    return (CUBE[1][0] - CUBE[0][0]) / NET_SCALE / int(resolution)


def default_gap(resolution: int) -> float:
    """The default gap between the layers at ``resolution``: one voxel, at least `MIN_GAP_M` (metres)."""
    return max(MIN_GAP_M, GAP_VOXELS * voxel_m(resolution))


# -------------------------------------------------------------------------------------------------- ray grid
def ray_grid():
    """Heights ``ys`` (n_y,) and angles ``thetas`` (n_t,) of the ray grid (metres, radians)."""
    n_y = int(round((BAND[1] - BAND[0]) / RAY_DY)) + 1
    return np.linspace(BAND[0], BAND[1], n_y), np.linspace(0.0, 2 * np.pi, RAY_ANGLES, endpoint=False)


def _rays(ys, thetas):
    """Height, cosine and sine (each (n_y*n_t,)) of every ray of the grid, y-major."""
    yy, tt = np.meshgrid(ys, thetas, indexing="ij")
    return yy.ravel(), np.cos(tt.ravel()), np.sin(tt.ravel())


def trace_outermost(dist_m, ys, thetas, refine: bool = True):
    """Radius (n_y, n_t) of the outermost surface crossed by each horizontal ray of the grid (nan where the ray
    misses) and the hit mask.

    Sphere tracing inwards from `RAY_R_MAX` (steps of `STEP_SHARE` of the distance, clamped) until the distance
    drops below `HIT_M`; then (``refine``) `REFINE_SAMPLES` samples `REFINE_STEP` apart inside the hit locate the
    distance's first minimum along the ray (a network UDF does not reach 0; its minimum is the surface), refined by
    a parabola (without ``refine``: the hit radius less the distance there, for signed distances such as the
    body's).  ``dist_m`` maps canonical points (N, 3) to distances in metres."""
    y, cs, sn = _rays(ys, thetas)
    n = len(y)

    def at(i, r):
        return np.stack([r * cs[i], y[i], r * sn[i]], -1)

    r = np.full(n, RAY_R_MAX)
    hit = np.zeros(n, bool)
    alive = np.ones(n, bool)
    d_hit = np.zeros(n)
    for _ in range(TRACE_STEPS):
        idx = np.flatnonzero(alive)
        if len(idx) == 0:
            break
        d = dist_m(at(idx, r[idx]))
        now = d < HIT_M
        hit[idx[now]] = True
        d_hit[idx[now]] = d[now]
        alive[idx[now]] = False
        go = idx[~now]
        r[go] -= np.clip(STEP_SHARE * d[~now], STEP_MIN, STEP_MAX)
        alive[go[r[go] < RAY_R_MIN]] = False
    radius = np.where(hit, r - d_hit, np.nan)          # without refinement: exact for a sheet facing the ray
    idx = np.flatnonzero(hit)
    if refine and len(idx):
        m, rows = REFINE_SAMPLES, np.arange(len(idx))
        rr = r[idx, None] - REFINE_STEP * np.arange(m)[None]
        dd = dist_m(at(idx[:, None].repeat(m, 1).ravel(), rr.ravel())).reshape(len(idx), m)
        # the first minimum: ignore samples after the distance has risen a step above its running minimum
        past = dd > np.minimum.accumulate(dd, axis=1) + REFINE_STEP
        end = np.where(past.any(1), past.argmax(1), m)
        j = np.where(np.arange(m)[None] < end[:, None], dd, np.inf).argmin(1).clip(1, m - 2)
        a, b, c = (dd[rows, j + s] for s in (-1, 0, 1))
        den = a - 2 * b + c
        shift = np.where(den > 1e-12, 0.5 * (a - c) / np.maximum(den, 1e-12), 0.0).clip(-1, 1)
        radius[idx] = rr[rows, j] - shift * REFINE_STEP
    return radius.reshape(len(ys), len(thetas)), hit.reshape(len(ys), len(thetas))


def _net_udf_m(udf):
    """A torch UDF of network units -> a numpy distance of canonical metres."""
    def dist(points_m):
        q = torch.as_tensor((points_m - NET_CENTER) * NET_SCALE, dtype=torch.float32)
        with torch.no_grad():
            return udf(q).double().numpy() / NET_SCALE

    return dist


_BODY_CACHE: dict = {}


def body_radius():
    """The body proxy's outermost radius on the ray grid (`trace_outermost` of `garments.body.body_sdf`, no arms);
    cached."""
    if "r" not in _BODY_CACHE:
        ys, thetas = ray_grid()
        _BODY_CACHE["r"] = trace_outermost(lambda p: body_sdf(p, arms=False), ys, thetas, refine=False)
    return _BODY_CACHE["r"]


# ------------------------------------------------------------------------------------- grid operations
def _min_plus(a, slope, dy, dt_m):
    """Lower envelope ``min_(y', t') a(y', t') + slope (|y - y'| + |t - t'|)`` with L1 steps ``dy`` along y and
    ``dt_m`` around the (periodic) angle: a two-pass chamfer per axis (exact for the L1 metric)."""
    a = a.copy()
    for j in range(1, a.shape[0]):
        a[j] = np.minimum(a[j], a[j - 1] + slope * dy)
    for j in range(a.shape[0] - 2, -1, -1):
        a[j] = np.minimum(a[j], a[j + 1] + slope * dy)
    n = a.shape[1]
    for _ in range(2):                    # twice around: the periodic angle has no first column
        for m in range(n):
            a[:, m] = np.minimum(a[:, m], a[:, m - 1] + slope * dt_m)
        for m in range(n - 1, -1, -1):
            a[:, m] = np.minimum(a[:, m], a[:, (m + 1) % n] + slope * dt_m)
    return a


def _hold_along_y(k, valid, default=1.0):
    """``k`` where ``valid``; elsewhere the value of the nearest valid cell of the same angle column (so a warp does
    not jump where a garment ends), ``default`` in columns without any."""
    out = np.full(k.shape, float(default))
    rows = np.arange(k.shape[0])
    for m in range(k.shape[1]):
        v = np.flatnonzero(valid[:, m])
        if len(v) == 0:
            continue
        nearest = v[np.abs(rows[:, None] - v[None]).argmin(1)]
        out[:, m] = k[nearest, m]
    return out


def _fade(ys):
    """Weight (n_y,) 1 inside `BAND`, 0 at its ends, linear over `BAND_FADE`."""
    return np.clip(np.minimum(ys - BAND[0], BAND[1] - ys) / BAND_FADE, 0.0, 1.0)


# ------------------------------------------------------------------------------------------ composition
@dataclass
class Layering:
    """The radial scales of the two garments on the ray grid and what they did (metres)."""

    ys: np.ndarray
    thetas: np.ndarray
    k_inner: np.ndarray           # (n_y, n_t) radial scale of the inner garment (<= 1)
    k_outer: np.ndarray           # (n_y, n_t) radial scale of the outer garment (>= 1)
    r_inner: np.ndarray           # outermost radius of the decoded inner garment (nan: ray missed it)
    r_outer: np.ndarray
    gap: float
    timings: dict = field(default_factory=dict)

    @property
    def overlap(self) -> np.ndarray:
        """Rays that cross both garments."""
        return np.isfinite(self.r_inner) & np.isfinite(self.r_outer)

    def scales(self, points_m) -> tuple[np.ndarray, np.ndarray]:
        """The radial scales ``(k_inner, k_outer)``, (N,) each, at canonical points (N, 3) (metres)."""
        q = torch.as_tensor((np.asarray(points_m, np.float64).reshape(-1, 3) - NET_CENTER) * NET_SCALE,
                            dtype=torch.float32)
        return tuple(_radial_lookup(g, self.ys, self.thetas)(q).numpy().astype(np.float64)
                     for g in (self.k_inner, self.k_outer))

    def summary(self) -> dict:
        """JSON-ready numbers: gap, overlap band, largest squeeze of the inner and push of the outer (metres)."""
        ov = self.overlap
        sq = np.where(np.isfinite(self.r_inner), self.r_inner * (1 - self.k_inner), 0.0)
        pu = np.where(np.isfinite(self.r_outer), self.r_outer * (self.k_outer - 1), 0.0)
        rows = np.flatnonzero(ov.any(1))
        return {"gap_m": round(float(self.gap), 4), "band_m": [float(BAND[0]), float(BAND[1])],
                "overlap_m": ([round(float(self.ys[rows[0]]), 3), round(float(self.ys[rows[-1]]), 3)]
                              if len(rows) else None),
                "max_squeeze_inner_m": round(float(sq.max()), 4), "max_push_outer_m": round(float(pu.max()), 4)}


def layering(udf_inner, udf_outer, gap: float) -> Layering:
    """The radial warps that put the inner garment at least ``gap`` metres inside the outer one (module docstring)."""
    t = time.perf_counter()
    ys, thetas = ray_grid()
    r_in, hit_in = trace_outermost(_net_udf_m(udf_inner), ys, thetas)
    r_out, hit_out = trace_outermost(_net_udf_m(udf_outer), ys, thetas)
    r_body, hit_body = body_radius()
    t_trace = time.perf_counter() - t
    dy, dt_m = ys[1] - ys[0], (thetas[1] - thetas[0]) * 0.15      # angle steps measured at a 15 cm radius
    allowed = _min_plus(np.where(hit_out, r_out - gap, np.inf), TUCK_SLOPE, dy, dt_m)
    floor = np.where(hit_body, r_body + BODY_MARGIN, 0.0)
    target = np.minimum(r_in, np.maximum(allowed, floor))
    k_in = _hold_along_y(np.where(hit_in, target / np.where(hit_in, r_in, 1.0), 1.0), hit_in)
    # where the squeezed inner garment still comes within `gap` of the outer one (the body is in the way), push out
    push = np.where(hit_in & hit_out, np.maximum(0.0, target + gap - r_out), 0.0)
    push = -_min_plus(-push, TUCK_SLOPE, dy, dt_m)
    k_out = _hold_along_y(np.where(hit_out, 1.0 + push / np.where(hit_out, r_out, 1.0), 1.0), hit_out)
    w = _fade(ys)[:, None]
    k_in = np.clip(1.0 - w * (1.0 - k_in), K_MIN, 1.0)
    k_out = np.clip(1.0 + w * (k_out - 1.0), 1.0, K_MAX)
    return Layering(ys, thetas, k_in, k_out, r_in, r_out, float(gap),
                    {"trace_s": t_trace, "layering_s": time.perf_counter() - t})


def _radial_lookup(grid, ys, thetas):
    """A torch function: network points (N, 3) -> bilinear value of ``grid`` (n_y, n_t) at their (y, theta);
    outside the band the nearest row (which the fade has set to the identity)."""
    g = torch.as_tensor(grid, dtype=torch.float32)
    y0, dy, n_y = float(ys[0]), float(ys[1] - ys[0]), len(ys)
    n_t = len(thetas)

    def lookup(q):
        q = q.detach()
        y = q[:, 1] / NET_SCALE + float(NET_CENTER[1])
        th = torch.atan2(q[:, 2], q[:, 0]) % (2 * np.pi)
        fy = ((y - y0) / dy).clamp(0, n_y - 1)
        ft = th / (2 * np.pi / n_t)
        j0 = fy.floor().long().clamp(max=n_y - 2)
        m0 = ft.floor().long() % n_t
        m1 = (m0 + 1) % n_t
        a, b = fy - j0, ft - ft.floor()
        return ((1 - a) * ((1 - b) * g[j0, m0] + b * g[j0, m1])
                + a * ((1 - b) * g[j0 + 1, m0] + b * g[j0 + 1, m1]))

    return lookup


def warped_udf(udf, k_grid, ys, thetas, udf_clip: float):
    """``udf`` (torch, network units) seen through the radial scale ``k_grid``: ``u = udf(x/k, y, z/k)``, returned
    as ``u (k + (1 - k) u / udf_clip)``: ``k u`` near the surface (distances in metres of the warped garment), the
    clip where ``udf`` saturates (so MeshUDF's coarse-to-fine pruning still skips empty space), monotone between.
    The scale itself is not differentiated: MeshUDF only needs gradient directions."""
    k_of = _radial_lookup(k_grid, ys, thetas)

    def fn(q):
        q = torch.as_tensor(q, dtype=torch.float32).reshape(-1, 3)
        k = k_of(q)
        pre = torch.stack([q[:, 0] / k, q[:, 1], q[:, 2] / k], 1)
        u = udf(pre)
        return u * (k + (1 - k) * u / udf_clip)

    return fn


class ComposedUDF:
    """The merged garment: ``min(inner', outer')`` of the two (warped) UDFs, a torch callable in network units.

    ``inner`` and ``outer`` are the two adjusted fields, ``layers`` the `Layering` (None for the plain minimum)."""

    def __init__(self, inner, outer, layers: Layering | None, udf_clip: float):
        self.inner, self.outer, self.layers, self.udf_clip = inner, outer, layers, float(udf_clip)

    def __call__(self, q):
        return torch.minimum(self.inner(q), self.outer(q))

    def part(self, q) -> np.ndarray:
        """Which garment (`INNER` 0 / `OUTER` 1) is nearer each network point (N, 3)."""
        with torch.no_grad():
            return (self.outer(q) < self.inner(q)).numpy().astype(np.int8)


def compose_udf(space, z_inner, z_outer, gap: float | None = None, layered: bool = True, level: str | None = None):
    """The merged UDF (`ComposedUDF`) of latents ``z_inner`` and ``z_outer`` of ``space`` (a `LatentSpace`):
    the inner garment squeezed at least ``gap`` metres inside the outer one in the torso band (module docstring);
    ``layered=False`` gives the plain ``min(UDF_inner, UDF_outer)``.  ``gap`` defaults to one voxel at 128."""
    gap = default_gap(128) if gap is None else float(gap)
    if not gap >= 0:
        raise ValueError(f"gap must be >= 0 metres, got {gap}")
    u_in, u_out = space.udf_function(z_inner, level), space.udf_function(z_outer, level)
    clip = space.model.udf_clip
    if not layered:
        return ComposedUDF(u_in, u_out, None, clip)
    lay = layering(u_in, u_out, float(gap))
    return ComposedUDF(warped_udf(u_in, lay.k_inner, lay.ys, lay.thetas, clip),
                       warped_udf(u_out, lay.k_outer, lay.ys, lay.thetas, clip), lay, clip)


MERGES = ("separate", "min")


def compose_mesh(space, z_inner, z_outer, resolution: int = 128, gap: float | None = None, layered: bool = True,
                 merge: str = "separate", level: str | None = None, progress: bool = False):
    """The open mesh (canonical metres) of the two garments worn together, inner under outer: `compose_udf` (``gap``
    defaults to `default_gap`), then MeshUDF at ``resolution``.

    ``merge="separate"`` (default) meshes the zero set of ``min(inner', outer')`` as the union of the two zero sets,
    one field at a time; ``merge="min"`` runs MeshUDF once on the minimum (the paper's recipe), which tears holes
    where the two open sheets nest (module docstring, "Meshing").

    Faces come inner garment first: ``mesh.metadata["part"]`` is the per-face label (`INNER` 0, `OUTER` 1),
    ``mesh.metadata["part_faces"]`` the two face ranges, ``mesh.metadata["layers"]`` the `Layering` (None when not
    ``layered``) and ``mesh.metadata["layering"]`` its `Layering.summary` with timings.  ValueError when the surface
    comes back empty."""
    if int(resolution) < 8:
        raise ValueError(f"resolution must be at least 8, got {resolution}")
    if merge not in MERGES:
        raise ValueError(f"merge must be one of {', '.join(MERGES)}, got {merge!r}")
    gap = default_gap(resolution) if gap is None else float(gap)
    t = time.perf_counter()
    fn = compose_udf(space, z_inner, z_outer, gap=gap, layered=layered, level=level)
    t_fields = time.perf_counter() - t

    def mesh_of(udf):  # stray scraps dropped as `LatentSpace.decode` drops them
        return drop_small_parts(extract_mesh(udf, bounds=CUBE, resolution=int(resolution), progress=progress,
                                             udf_clip=fn.udf_clip), MIN_PART_SHARE)

    if merge == "separate":
        parts = [mesh_of(fn.inner), mesh_of(fn.outer)]
        v = np.concatenate([np.asarray(m.vertices, np.float64).reshape(-1, 3) for m in parts])
        f = np.concatenate([np.asarray(parts[0].faces, np.int64).reshape(-1, 3),
                            np.asarray(parts[1].faces, np.int64).reshape(-1, 3) + len(parts[0].vertices)])
        part = np.repeat(np.array([INNER, OUTER], np.int8), [len(parts[0].faces), len(parts[1].faces)])
    else:
        net = mesh_of(fn)
        v, f = np.asarray(net.vertices, np.float64).reshape(-1, 3), np.asarray(net.faces, np.int64).reshape(-1, 3)
        part = fn.part(v[f].mean(1)) if len(f) else np.zeros(0, np.int8)
        order = np.argsort(part, kind="stable")
        f, part = f[order], part[order]
    if len(f) == 0:
        raise ValueError("the composed surface is empty (the UDFs never get close to 0): try another resolution or "
                         "other prompts")
    mesh = from_network_mesh(trimesh.Trimesh(v, f, process=False))
    n_in = int((part == INNER).sum())
    mesh.metadata["part"] = part
    mesh.metadata["part_faces"] = {"inner": [0, n_in], "outer": [n_in, int(len(part))]}
    mesh.metadata["layers"] = fn.layers
    summary = fn.layers.summary() if fn.layers is not None else {"gap_m": None}
    mesh.metadata["layering"] = {**summary, "layered": bool(layered), "merge": merge, "resolution": int(resolution),
                                 "fields_s": round(t_fields, 2), "total_s": round(time.perf_counter() - t, 2)}
    return mesh


def compose_from_text(t2g, prompts, inner: str = "first", resolution: int = 128, gap: float | None = None):
    """Two prompts -> their latents (`Text2Garment.latent_from_text`) -> one composed mesh; returns
    ``(mesh, latents, roles)`` with ``roles[i]`` "inner" or "outer" for ``prompts[i]``.  ``inner`` "first" (default)
    or "second" names the prompt of the inner garment."""
    if inner not in ("first", "second"):
        raise ValueError(f"inner must be 'first' or 'second', got {inner!r}")
    if len(prompts) != 2:
        raise ValueError(f"compose takes two prompts, got {len(prompts)}")
    zs = [t2g.latent_from_text(p) for p in prompts]
    i = 0 if inner == "first" else 1
    mesh = compose_mesh(t2g.space, zs[i], zs[1 - i], resolution=resolution, gap=gap)
    roles = ["inner", "outer"] if i == 0 else ["outer", "inner"]
    return mesh, zs, roles
