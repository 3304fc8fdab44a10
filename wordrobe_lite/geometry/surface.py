"""How clean a garment surface is: openings, their length, slits, normal agreement, pieces, the crotch.

The measures the meshing papers report next to chamfer distance (DCUDF, Hou et al., SIGGRAPH Asia 2023;
DualMeshUDF, Zhang et al., ICCV 2023): the number of boundary loops (a garment has its openings and no other
holes), their total length (a ragged or wavy hem is longer than a straight one), the number of pieces, and the
agreement of normals with the ground truth.  Two more see defects typical of a learnt UDF on garments: *slits*,
long thin boundary loops lying in one axis-aligned plane (a cut along a voxel plane such as the centre line
x = 0), and the *crotch height* of trousers (a membrane between the legs lowers it).  All in canonical metres.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from .mesh import clean, sample_surface
from .topology import boundary_loops, major_parts

#: A boundary loop is a slit when it is at least this long (m), spans at most ``SLIT_WIDTH_M`` along one axis
#: (it lies in one axis-aligned plane) and, in that plane, is at least ``SLIT_ASPECT`` times longer than wide: a
#: cut whose two sides meet.  A hem or a waist also lies in a plane (y = const) but is about as deep as wide.
SLIT_MIN_LENGTH_M = 0.05
SLIT_WIDTH_M = 0.02
SLIT_ASPECT = 4.0
#: Points within this distance (m) of the body's mid-plane x = 0 count as surface between the legs.
CROTCH_BAND_M = 0.01


def welded(mesh):
    """A copy of ``mesh`` with coincident vertices merged (UV seams and MeshUDF duplicates joined)."""
    return clean(mesh, height=1e-10)


def _loops(welded_mesh) -> list[np.ndarray]:
    """The boundary loops of an already welded mesh as closed polylines ``(k, 3)``, longest first."""
    v = np.asarray(welded_mesh.vertices, np.float64)
    return [v[lp] for lp in boundary_loops(welded_mesh)]


def _length(p: np.ndarray) -> float:
    return float(np.linalg.norm(p - np.roll(p, -1, axis=0), axis=1).sum())


def loop_lengths(mesh) -> list[float]:
    """Lengths (m) of the boundary loops of the welded mesh, longest first."""
    return [_length(p) for p in _loops(welded(mesh))]


def slits(mesh, min_length: float = SLIT_MIN_LENGTH_M, width: float = SLIT_WIDTH_M,
          aspect: float = SLIT_ASPECT) -> list[dict]:
    """Boundary loops that are slits: at least ``min_length`` long, at most ``width`` off an x, y or z plane, and in
    that plane at least ``aspect`` times longer than wide.

    Each is ``{"planes": {axis: coordinate} of the axis-aligned planes it lies in (within ``width``), "length_m"}``:
    a slit on the front centre line lies in x = 0 and in the z of the garment's front.
    """
    return _slits(_loops(welded(mesh)), min_length, width, aspect)


def _slits(loops, min_length: float = SLIT_MIN_LENGTH_M, width: float = SLIT_WIDTH_M,
           aspect: float = SLIT_ASPECT) -> list[dict]:
    out = []
    for p in loops:
        length = _length(p)
        if length < min_length:
            continue
        span = p.max(0) - p.min(0)
        axis = int(np.argmin(span))
        other = np.delete(span, axis)
        if span[axis] <= width and other.max() >= aspect * other.min():
            planes = {"xyz"[a]: round(float(p[:, a].mean()), 4) for a in range(3) if span[a] <= width}
            out.append({"planes": planes, "length_m": round(length, 4)})
    return out


def normal_consistency(mesh, reference, n: int = 20_000, seed: int = 0) -> float:
    """Mean ``|n . n_ref|`` over ``n`` samples of ``mesh``, ``n_ref`` the normal of ``reference`` at its sample
    nearest to each (``4 n`` reference samples): 1 where the surfaces are parallel, whichever way they face."""
    p, nm = sample_surface(mesh, int(n), seed)
    q, nq = sample_surface(reference, 4 * int(n), seed + 1)
    _, j = cKDTree(q).query(p)
    return float(np.abs(np.einsum("ij,ij->i", nm, nq[j])).mean())


def crotch_height(mesh, band: float = CROTCH_BAND_M, samples: int = 40_000) -> float:
    """The lowest height (m) at which ``mesh`` has surface within ``band`` of the mid-plane x = 0, above the lowest
    tenth of its height: where two legs meet.  A membrane between the legs brings it down; a skirt's or dress's is
    near its hem."""
    p = sample_surface(mesh, int(samples), 0)[0]
    lo, hi = p[:, 1].min(), p[:, 1].max()
    mid = p[(np.abs(p[:, 0]) < band) & (p[:, 1] > lo + 0.1 * (hi - lo))]
    return float(mid[:, 1].min()) if len(mid) else float("nan")


def surface_report(mesh, reference=None, seed: int = 0) -> dict:
    """Loops, their total length, pieces and slits of ``mesh``; with a ``reference`` (the ground truth) also its
    loops and total length, their ratio, and the normal consistency."""
    m = welded(mesh)
    loops = _loops(m)
    lengths = [_length(p) for p in loops]
    out = {"loops": len(lengths), "boundary_m": round(float(sum(lengths)), 4), "pieces": major_parts(m),
           "slits": _slits(loops)}
    if reference is not None:
        ref = loop_lengths(reference)
        out.update({"loops_ref": len(ref), "boundary_ref_m": round(float(sum(ref)), 4),
                    "boundary_ratio": round(float(sum(lengths)) / max(float(sum(ref)), 1e-9), 4),
                    "normal_consistency": round(normal_consistency(mesh, reference, seed=seed), 4)})
    return out
