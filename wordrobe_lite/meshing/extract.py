"""Unsigned distance field -> open triangle mesh: the MeshUDF steps in one call (notebook 01).

Follows MeshUDF (Guillard, Stella, Fua; ECCV 2022, "MeshUDF: Fast and Differentiable Meshing of Unsigned Distance
Field Networks"):

1. evaluate the UDF on a grid, coarse to fine (`grid`);
2. keep the cubes close to the surface, the candidate cubes (`marching`);
3. give their corners pseudo-signs from gradient directions (`signs`);
4. run marching cubes on the pseudo-signed field in the candidate cubes (`marching`);
5. drop the faces off the zero level set (`faces`), clean up (`cleanup`);
6. move the vertices to the UDF's minimum along their normal (`projection`, not in MeshUDF), smooth the
   boundaries (`cleanup`).

Grid conventions (resolution, voxel size, gradient direction, numpy / torch callables): `wordrobe_lite.meshing.grid`.
"""
from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np
import trimesh
from tqdm.auto import tqdm

from .cleanup import clean_mesh, smooth_boundary
from .faces import FILTER_VOXELS, keep_faces
from .grid import START_RESOLUTION, UDFFunction, clip_start_resolution, evaluate_grid, grid_layout
from .marching import CANDIDATE_MEAN_VOXELS, candidate_cubes, march_per_cube, march_shared_signs
from .projection import project_vertices
from .signs import candidate_graph, pseudo_signs_bfs, pseudo_signs_per_cube

#: Pseudo-sign variants of step 3.
VARIANTS = ("bfs", "per_cube")


@dataclass(frozen=True)
class MeshingConfig:
    """How :func:`extract_mesh` meshes (the defaults are this package's MeshUDF).

    Args:
        variant: "bfs" (pseudo-signs shared by cubes, breadth-first voting) or "per_cube" (each cube signs its
            corners from its first corner: the MeshUDF baseline, cracks between cubes).
        coarse_to_fine: evaluate from ``start_resolution`` upwards, refining only cells whose UDF is below
            ``REFINE_VOXELS`` coarse voxels; False evaluates the dense grid.
        start_resolution: the coarsest level (cells along the longest side).
        filter_voxels: drop faces whose UDF at a vertex, edge midpoint or centroid exceeds this many voxels above
            the UDF's floor (median UDF at the marching-cubes vertices: about 0 for exact UDFs, positive for
            networks).
        project: after the filter, move each vertex along its normal to the UDF's minimum within one voxel: a
            network UDF's floor otherwise turns smooth sheets into voxel-sized steps.  Topology is unchanged;
            False is MeshUDF as published (:meth:`published`).
        smooth_boundary: Laplacian-smooth boundary vertices (lambda 0.3, 5 iterations).
        autograd: force (True) or forbid (False) autograd gradients; None: for torch callables.
        batch_size: points per call of ``udf_fn``.
        keep_grids: store the udf / pseudo-sign / candidate grids in the :class:`MeshingInfo`.
    """

    variant: str = "bfs"
    coarse_to_fine: bool = True
    start_resolution: int = START_RESOLUTION
    filter_voxels: float = FILTER_VOXELS
    project: bool = True
    smooth_boundary: bool = True
    autograd: bool | None = None
    batch_size: int = 65536
    keep_grids: bool = True

    def __post_init__(self):
        if self.variant not in VARIANTS:
            raise ValueError(f"variant must be 'bfs' or 'per_cube', got {self.variant!r}")
        if self.filter_voxels <= 0:
            raise ValueError(f"filter_voxels must be > 0 (voxels), got {self.filter_voxels}")

    @classmethod
    def published(cls, **changes) -> "MeshingConfig":
        """MeshUDF as published: no vertex projection (step 6); ``changes`` override other fields."""
        return replace(cls(project=False), **changes)


@dataclass
class MeshingInfo:
    """What :func:`extract_mesh` did (``return_info=True``); used by notebook 01 and bench.

    ``evaluations`` counts UDF evaluations on the grid, ``dense_evaluations`` what a dense
    grid would need; ``grad_points`` points where gradients were taken, ``filter_evaluations``
    UDF evaluations of the face filter, ``total_values`` every UDF value computed (grid,
    finite differences, filter).  ``pseudo_signs`` is an int8 grid (+1/-1 at candidate
    vertices, 0 elsewhere), ``udf`` the float32 grid values (copied down where not refined),
    ``candidate_cubes`` a bool array over cells, ``origin``/``voxel_size`` map indices to space.
    """

    resolution: int
    voxel_size: float
    origin: np.ndarray
    shape: tuple[int, int, int]
    levels: list[int]
    variant: str
    evaluations: int = 0
    dense_evaluations: int = 0
    evaluations_per_level: list[int] = field(default_factory=list)
    grad_points: int = 0
    total_values: int = 0
    filter_evaluations: int = 0
    n_candidate_cubes: int = 0
    n_faces_marching_cubes: int = 0
    n_faces_removed_by_filter: int = 0
    filter_threshold: float = 0.0
    n_faces_removed_cleanup: int = 0
    n_holes_filled: int = 0
    n_postponed: int = 0  # vertices signed only after being postponed
    n_projected: int = 0  # vertices moved to the UDF's minimum along their normal
    mean_projection_voxels: float = 0.0  # their mean displacement, in voxels
    timings: dict = field(default_factory=dict)
    udf: np.ndarray | None = None
    pseudo_signs: np.ndarray | None = None
    candidate_cubes: np.ndarray | None = None

    @property
    def evaluated_fraction(self) -> float:
        """Share of the dense grid on which the UDF was evaluated."""
        return self.evaluations / max(self.dense_evaluations, 1)


class _Clock:
    """Wall time of each step into ``timings``, and the optional progress bar over the steps."""

    def __init__(self, timings: dict, bar):
        self.timings, self.bar, self.t = timings, bar, time.perf_counter()

    def lap(self, name: str, tick: bool = True) -> None:
        self.timings[name] = time.perf_counter() - self.t
        if tick and self.bar is not None:
            self.bar.update(1)
        self.t = time.perf_counter()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def extract_mesh(udf_fn: Callable, bounds=((-1.0, -1.0, -1.0), (1.0, 1.0, 1.0)), resolution: int = 128,
                 grad_fn: Callable | None = None, *, config: MeshingConfig | None = None, udf_clip: float | None = None,
                 device=None, progress: bool | None = None, return_info: bool = False):
    """Mesh the zero level set of an unsigned distance function (MeshUDF, Guillard et al. 2022).

    Args:
        udf_fn: callable mapping points (N, 3) to unsigned distances (N,); numpy or torch in/out (a
            ``torch.nn.Module`` is evaluated on its parameters' device/dtype).
        bounds: ((xmin, ymin, zmin), (xmax, ymax, zmax)) box to mesh.
        resolution: grid cells along the longest side (voxel size h = longest side / resolution).
        grad_fn: optional callable (N, 3) -> (N, 3) gradient of the UDF (pointing away from the surface).  Without
            it: autograd for torch callables, else central differences with step ``FD_STEP_VOXELS * h``.
        config: :class:`MeshingConfig` (default: ``MeshingConfig()``).
        udf_clip: the distance at which ``udf_fn`` saturates (a network's clip, 0.1).  Given, coarse-to-fine
            evaluation starts at the coarsest level whose refine threshold (``REFINE_VOXELS`` voxels) lies below the
            clip, so that the very first level already prunes empty space (a saturated UDF never drops below the
            clip, so a coarser start would refine every cell and only cost evaluations).
        device: torch device for the input tensors of a torch callable (default: the module's parameters' device,
            else CPU).
        progress: show a tqdm progress bar over the steps (None: only from 192^3 up).
        return_info: also return a :class:`MeshingInfo`.

    Returns:
        ``trimesh.Trimesh`` (V vertices, F faces) in the coordinates of ``bounds`` (empty, with a warning, when the
        UDF never comes near zero), and the :class:`MeshingInfo` when ``return_info``.
    """
    cfg = MeshingConfig() if config is None else config
    start = cfg.start_resolution
    if udf_clip is not None:
        start = clip_start_resolution(bounds, resolution, udf_clip, start)
    layout = grid_layout(bounds, resolution, int(start))
    origin, h = layout.origin, layout.voxel_size
    f = UDFFunction(udf_fn, grad_fn, cfg.batch_size, cfg.autograd, device)
    info = MeshingInfo(resolution=int(resolution), voxel_size=h, origin=origin, shape=layout.shape,
                       levels=layout.levels if cfg.coarse_to_fine else [layout.levels[-1]], variant=cfg.variant,
                       dense_evaluations=int(np.prod(layout.shape)))
    show = progress or (progress is None and resolution >= 192)
    clock = _Clock(info.timings, tqdm(total=len(info.levels) + 3, desc="extract_mesh", leave=False) if show else None)

    def finish(mesh):
        clock.close()
        return (mesh, info) if return_info else mesh

    # 1. the UDF on the grid
    vals, per_level = evaluate_grid(f, layout, cfg.coarse_to_fine, clock.bar)
    info.evaluations, info.evaluations_per_level = int(sum(per_level)), per_level
    clock.lap("grid", tick=False)

    # 2. candidate cubes, and the gradients at their corners
    cand = candidate_cubes(vals, h)
    info.n_candidate_cubes = int(cand.sum())
    if cfg.keep_grids:
        info.udf, info.candidate_cubes = vals, cand
    if info.n_candidate_cubes == 0:
        warnings.warn(f"extract_mesh: the UDF never drops below {CANDIDATE_MEAN_VOXELS} voxels "
                      f"(min {float(vals.min()):.4g}, voxel {h:.4g}) inside the bounds: returning an empty mesh. "
                      "Check the bounds, the units, or raise the resolution.", stacklevel=2)
        return finish(trimesh.Trimesh())
    graph = candidate_graph(f, vals, cand, origin, h, stacklevel=2)
    info.grad_points = len(graph.vertices)
    clock.lap("gradients")

    # 3. pseudo-signs and 4. marching cubes
    if cfg.variant == "bfs":
        signs, info.n_postponed = pseudo_signs_bfs(graph, h)
        verts, faces = march_shared_signs(vals, signs, cand, origin, h)
    else:
        cubes, corners, corner_signs, signs = pseudo_signs_per_cube(graph, cand)
        verts, faces = march_per_cube(vals, cubes, corners, corner_signs, origin, h)
    if cfg.keep_grids:
        info.pseudo_signs = signs
    info.n_faces_marching_cubes = len(faces)
    clock.lap("signs_and_marching_cubes")

    # 5. face filter and clean-up
    keep, info.filter_evaluations, info.filter_threshold = keep_faces(f, verts, faces, h, cfg.filter_voxels)
    info.n_faces_removed_by_filter = int((~keep).sum())
    mesh = trimesh.Trimesh(verts, faces[keep], process=False)
    mesh.remove_unreferenced_vertices()
    mesh, info.n_faces_removed_cleanup, info.n_holes_filled = clean_mesh(mesh, h)
    clock.lap("filter_cleanup", tick=False)

    # 6. projection, then boundary smoothing
    if cfg.project and len(mesh.faces):
        mesh, info.n_projected, info.mean_projection_voxels = project_vertices(f, mesh, h)
    clock.lap("project", tick=False)
    if cfg.smooth_boundary and len(mesh.faces):
        mesh = smooth_boundary(mesh)
    clock.lap("boundary_smoothing")
    info.timings["total"] = sum(info.timings.values())
    info.total_values = f.n_values
    if len(mesh.faces) == 0:
        warnings.warn("extract_mesh: every candidate face was filtered out (UDF not close to 0 on the "
                      "extracted surface); returning an empty mesh. Try a larger MeshingConfig.filter_voxels.",
                      stacklevel=2)
        return finish(trimesh.Trimesh())
    return finish(mesh)
