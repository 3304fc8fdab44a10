"""MeshUDF step 1: the UDF on a grid, coarse to fine (notebook 01).

Follows MeshUDF (Guillard et al., ECCV 2022): the UDF is evaluated on a coarse grid, then at twice its
resolution only in the cells whose smallest corner value is below ``REFINE_VOXELS`` coarse voxels (elsewhere the
values are copied down by trilinear interpolation), up to the requested resolution.

Conventions
-----------
* ``resolution`` is the number of grid *cells* along the longest side of ``bounds``; the voxel size is
  ``h = max(hi - lo) / resolution`` and the grid has ``resolution + 1`` vertices along that axis (the other axes
  get as many cells as needed, rounded up so that coarse-to-fine evaluation can halve them; ``hi`` grows by less
  than a coarse voxel).
* Gradients are the gradient of the UDF itself, ``grad udf``: unit vectors pointing *away* from the surface (what
  :func:`wordrobe_lite.geometry.udf.unsigned_distance` returns).  The direction towards the surface is ``-grad udf``.
* The UDF may be a numpy callable or a torch callable / ``torch.nn.Module`` (numpy or torch in, numpy or torch
  out), wrapped by :class:`UDFFunction`: torch callables are evaluated in chunks under ``torch.no_grad()`` and
  their gradients come from autograd; otherwise gradients are central finite differences with step
  ``FD_STEP_VOXELS * h``.
"""
from __future__ import annotations

import warnings
from typing import NamedTuple

import numpy as np
import torch

#: Refine a coarse cell when its smallest corner UDF is below this many coarse voxels
#: (MeshUDF: 1.5 * 1.7; a surface crossing a cell of size h is within sqrt(3) h of every corner).
REFINE_VOXELS = 1.5 * 1.7
#: Default coarsest grid (cells along the longest side) for coarse-to-fine evaluation.
START_RESOLUTION = 32
#: Central finite-difference step for gradients, in voxels (used without grad_fn / autograd).
FD_STEP_VOXELS = 0.1
#: Offsets (8, 3) of a cell's corners from its lowest one, in the order of :func:`corner_views`.
CUBE_CORNERS = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)])


# --------------------------------------------------------------------------------------
# evaluating the user's function


class UDFFunction:
    """Wraps a numpy or torch UDF callable: chunked evaluation, gradients, counters.

    Args:
        udf_fn: callable mapping points (N, 3) to unsigned distances (N,), numpy or torch in/out (a
            ``torch.nn.Module`` is evaluated on its parameters' device/dtype).
        grad_fn: optional callable (N, 3) -> (N, 3), the gradient of the UDF; None: autograd or finite differences.
        batch_size: points per call of ``udf_fn`` / ``grad_fn``.
        autograd: force (True) or forbid (False) autograd gradients; None: for torch callables.
        device: torch device of the input tensors of a torch callable (default: the module's parameters' device,
            else CPU).

    ``n_values`` counts the points given to ``udf_fn``, ``n_grads`` those whose gradient was asked for.
    """

    def __init__(self, udf_fn, grad_fn, batch_size: int, autograd: bool | None, device=None):
        if not callable(udf_fn):
            raise ValueError(f"udf_fn must be a callable (N,3) -> (N,), got {type(udf_fn).__name__}")
        if grad_fn is not None and not callable(grad_fn):
            raise ValueError(f"grad_fn must be a callable (N,3) -> (N,3) or None, got {type(grad_fn).__name__}")
        if int(batch_size) < 1:
            raise ValueError(f"batch_size must be >= 1, got {batch_size}")
        self.fn, self.grad_fn, self.batch = udf_fn, grad_fn, int(batch_size)
        self.torch_in = False
        self.device, self.dtype = None, None
        self.user_device = device
        if isinstance(udf_fn, torch.nn.Module):
            self._use_torch()
        self.autograd = autograd
        self.n_values = 0
        self.n_grads = 0

    def _use_torch(self) -> None:
        self.torch_in = True
        self.device, self.dtype = torch.device("cpu"), torch.float32
        if isinstance(self.fn, torch.nn.Module):
            p = next(iter(self.fn.parameters()), None)
            if p is not None:
                self.device, self.dtype = p.device, p.dtype
        if self.user_device is not None:
            self.device = torch.device(self.user_device)

    def _to_input(self, pts: np.ndarray):
        if self.torch_in:
            return torch.as_tensor(pts, dtype=self.dtype, device=self.device)
        return pts

    @staticmethod
    def _to_numpy(out, n: int, what: str, width: int | None = None) -> np.ndarray:
        if hasattr(out, "detach"):
            out = out.detach().cpu().numpy()
        arr = np.asarray(out, dtype=np.float64)
        if width is None:
            if arr.size != n or (arr.ndim == 2 and arr.shape[1] != 1) or arr.ndim > 2:
                raise ValueError(f"{what} must return shape (N,) for N={n} points, got {arr.shape}")
            return arr.reshape(n)
        if arr.shape != (n, width):
            raise ValueError(f"{what} must return shape (N, {width}) for N={n} points, got {arr.shape}")
        return arr

    def _call_chunk(self, pts: np.ndarray) -> np.ndarray:
        if self.torch_in:
            with torch.no_grad():
                out = self.fn(self._to_input(pts))
        else:
            try:
                out = self.fn(pts)
            except Exception as err:  # a torch-only callable given a numpy array
                self._use_torch()
                try:
                    with torch.no_grad():
                        out = self.fn(self._to_input(pts))
                except Exception:
                    raise err from None
        return self._to_numpy(out, len(pts), "udf_fn")

    def values(self, pts: np.ndarray) -> np.ndarray:
        """UDF at ``pts`` (N, 3) as float64 (N,)."""
        pts = np.ascontiguousarray(pts, dtype=np.float32)
        out = np.empty(len(pts), dtype=np.float64)
        for s in range(0, len(pts), self.batch):
            out[s : s + self.batch] = self._call_chunk(pts[s : s + self.batch])
        self.n_values += len(pts)
        if not np.all(np.isfinite(out)):
            raise ValueError("udf_fn returned NaN or inf values; check the function (or the network weights)")
        return out

    def grads(self, pts: np.ndarray, h: float, stacklevel: int = 2) -> np.ndarray:
        """Unit gradient (N, 3) of the UDF at ``pts`` (N, 3): grad_fn, autograd, or central differences of step
        ``FD_STEP_VOXELS * h``; ``stacklevel`` (as in ``warnings.warn``) places the warning of a UDF autograd cannot
        differentiate."""
        pts = np.ascontiguousarray(pts, dtype=np.float32)
        self.n_grads += len(pts)
        if self.grad_fn is not None:
            g = np.empty((len(pts), 3))
            for s in range(0, len(pts), self.batch):
                chunk = pts[s : s + self.batch]
                out = self.grad_fn(self._to_input(chunk) if self.torch_in else chunk)
                g[s : s + self.batch] = self._to_numpy(out, len(chunk), "grad_fn", 3)
            return normalize(g)
        use_autograd = self.autograd if self.autograd is not None else self.torch_in
        if use_autograd:
            g = self._autograd(pts)
            if g is not None:
                return normalize(g)
            warnings.warn("udf_fn is not differentiable with autograd; using finite differences", stacklevel=stacklevel)
        step = FD_STEP_VOXELS * h
        g = np.empty((len(pts), 3))
        for a in range(3):
            off = np.zeros(3, dtype=np.float32)
            off[a] = step
            g[:, a] = (self.values(pts + off) - self.values(pts - off)) / (2 * step)
        return normalize(g)

    def _autograd(self, pts: np.ndarray) -> np.ndarray | None:
        if not self.torch_in:
            self._use_torch()
        g = np.empty((len(pts), 3))
        for s in range(0, len(pts), self.batch):
            x = torch.as_tensor(pts[s : s + self.batch], dtype=self.dtype, device=self.device)
            x.requires_grad_(True)
            try:
                with torch.enable_grad():
                    y = self.fn(x)
                    if not isinstance(y, torch.Tensor) or not y.requires_grad:
                        return None
                    (gx,) = torch.autograd.grad(y.sum(), x)
            except (TypeError, RuntimeError, AttributeError):  # not a tensor-in/tensor-out function
                return None
            g[s : s + self.batch] = gx.detach().cpu().numpy()
        return g


def normalize(g: np.ndarray) -> np.ndarray:
    """Rows of ``g`` (N, 3) scaled to unit length (zero rows stay zero)."""
    n = np.linalg.norm(g, axis=1, keepdims=True)
    return g / np.maximum(n, 1e-12)


# --------------------------------------------------------------------------------------
# grid layout


class GridLayout(NamedTuple):
    """The vertex grid of a meshing run.

    ``origin`` (3,) is the lowest vertex, ``voxel_size`` the cell side h, ``cells`` the cells per axis of the
    finest level (vertices: ``cells + 1``), ``levels`` the resolutions of the coarse-to-fine levels, finest last.
    """

    origin: np.ndarray
    voxel_size: float
    cells: tuple[int, int, int]
    levels: list[int]

    @property
    def shape(self) -> tuple[int, int, int]:
        """Vertices per axis of the finest level."""
        return tuple(c + 1 for c in self.cells)


def grid_layout(bounds, resolution: int, start_resolution: int = START_RESOLUTION) -> GridLayout:
    """The grid of ``resolution`` cells along the longest side of ``bounds`` and its coarse-to-fine levels.

    Args:
        bounds: ((xmin, ymin, zmin), (xmax, ymax, zmax)).
        resolution: cells along the longest side (an integer >= 8).
        start_resolution: coarsest level allowed; the resolution is halved while it stays even and >= this.

    Returns:
        :class:`GridLayout`; clear ``ValueError``s for malformed bounds or resolutions.
    """
    try:
        lo, hi = (np.asarray(b, dtype=np.float64).reshape(3) for b in bounds)
    except Exception:
        raise ValueError(f"bounds must be ((xmin, ymin, zmin), (xmax, ymax, zmax)), got {bounds!r}") from None
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        raise ValueError(f"bounds must be finite, got {bounds!r}")
    if np.any(hi <= lo):
        raise ValueError(f"bounds must satisfy min < max on every axis, got min={lo.tolist()} max={hi.tolist()}; swap them")
    if int(resolution) != resolution or resolution < 8:
        raise ValueError(f"resolution must be an integer >= 8 (cells along the longest side), got {resolution}")
    resolution = int(resolution)
    n_levels = 0
    while resolution % (2 ** (n_levels + 1)) == 0 and resolution // 2 ** (n_levels + 1) >= start_resolution:
        n_levels += 1
    h = float((hi - lo).max() / resolution)
    unit = 2**n_levels
    cells = np.ceil((hi - lo) / h - 1e-6).astype(int)
    cells = (np.ceil(cells / unit) * unit).astype(int)
    levels = [resolution // 2 ** (n_levels - i) for i in range(n_levels + 1)]
    return GridLayout(lo, h, tuple(int(c) for c in cells), levels)


def clip_start_resolution(bounds, resolution: int, udf_clip: float, minimum: int = START_RESOLUTION) -> int:
    """The coarsest start level (``resolution / 2^k``, at least ``minimum``) whose refine threshold
    ``REFINE_VOXELS * h`` is below ``udf_clip``: there the first level already skips empty space."""
    lo, hi = (np.asarray(b, dtype=np.float64).reshape(3) for b in bounds)
    side = float((hi - lo).max())
    start = int(resolution)
    while start % 2 == 0 and start // 2 >= minimum and REFINE_VOXELS * side / (start // 2) < float(udf_clip):
        start //= 2
    return start


def refine_threshold(voxel_size: float) -> float:
    """UDF below which a block of a coarse level of voxel ``voxel_size`` is refined (``REFINE_VOXELS`` voxels)."""
    return REFINE_VOXELS * float(voxel_size)


def grid_points(origin, voxel_size: float, shape) -> np.ndarray:
    """Coordinates (X*Y*Z, 3) of a grid of ``shape`` vertices, C order (for notebooks/tests)."""
    axes = [origin[a] + voxel_size * np.arange(shape[a]) for a in range(3)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)


def corner_views(a: np.ndarray) -> list[np.ndarray]:
    """The 8 corner values of every cell of a vertex grid ``a`` (X, Y, Z), as cell-shaped views (X-1, Y-1, Z-1),
    in the order of ``CUBE_CORNERS``."""
    return [a[i : a.shape[0] - 1 + i, j : a.shape[1] - 1 + j, k : a.shape[2] - 1 + k] for i, j, k in CUBE_CORNERS]


def cells_to_vertices(cells: np.ndarray) -> np.ndarray:
    """Vertex mask (X+1, Y+1, Z+1) of the corners of the cells set in ``cells`` (X, Y, Z)."""
    v = np.zeros(tuple(s + 1 for s in cells.shape), dtype=bool)
    for view in corner_views(v):
        view |= cells
    return v


def _upsample(a: np.ndarray) -> np.ndarray:
    """Trilinear 'copy down' of a vertex grid to twice the resolution (2n+1 per axis)."""
    for ax in range(3):
        shape = list(a.shape)
        shape[ax] = 2 * shape[ax] - 1
        out = np.empty(shape, dtype=a.dtype)
        src = [slice(None)] * 3
        dst = [slice(None)] * 3
        dst[ax] = slice(0, None, 2)
        out[tuple(dst)] = a
        dst[ax] = slice(1, None, 2)
        lo_s, hi_s = list(src), list(src)
        lo_s[ax], hi_s[ax] = slice(0, -1), slice(1, None)
        out[tuple(dst)] = 0.5 * (a[tuple(lo_s)] + a[tuple(hi_s)])
        a = out
    return a


# --------------------------------------------------------------------------------------
# step 1


def evaluate_grid(f: UDFFunction, layout: GridLayout, coarse_to_fine: bool = True, progress=None):
    """The UDF on the finest vertex grid of ``layout``: coarse to fine (MeshUDF) or dense.

    Args:
        f: the wrapped UDF.
        layout: the grid (:func:`grid_layout`).
        coarse_to_fine: refine level by level only the cells whose smallest corner UDF is below ``REFINE_VOXELS``
            voxels of that level (elsewhere the values are interpolated); False, or a single level: dense.
        progress: optional tqdm bar, advanced once per refined level.

    Returns:
        vals: (X, Y, Z) float32 UDF grid, ``layout.shape``.
        per_level: list of the number of UDF evaluations per level (one entry when dense).
    """
    lo, h, cells, levels = layout
    n_fine = levels[-1]
    per_level = []
    if not coarse_to_fine or len(levels) == 1:
        shape = tuple(c + 1 for c in cells)
        vals = np.empty(shape, np.float32)
        slab = max(1, 4_000_000 // (shape[1] * shape[2]))  # bounded memory for 256^3 and up
        for i in range(0, shape[0], slab):
            n = min(slab, shape[0] - i)
            pts = grid_points(lo + np.array([i * h, 0.0, 0.0]), h, (n, shape[1], shape[2]))
            vals[i : i + n] = f.values(pts).reshape(n, shape[1], shape[2])
        per_level.append(int(np.prod(shape)))
        return vals, per_level
    factor = n_fine // levels[0]
    shape0 = tuple(c // factor + 1 for c in cells)
    h0 = h * factor
    vals = f.values(grid_points(lo, h0, shape0)).astype(np.float32).reshape(shape0)
    evaluated = np.ones(shape0, bool)
    per_level.append(int(np.prod(shape0)))
    for level in range(1, len(levels)):
        hk = h * n_fine / levels[level - 1]  # voxel size of the current (coarse) level
        corners = corner_views(vals)
        cmin = corners[0].copy()
        for c in corners[1:]:
            np.minimum(cmin, c, out=cmin)
        refine = cmin < REFINE_VOXELS * hk
        del cmin, corners
        vals = _upsample(vals)
        ev = np.zeros(vals.shape, bool)
        ev[::2, ::2, ::2] = evaluated
        evaluated = ev
        fine_cells = refine.repeat(2, 0).repeat(2, 1).repeat(2, 2)
        need = cells_to_vertices(fine_cells) & ~evaluated
        idx = np.nonzero(need)
        pts = lo + (hk / 2) * np.stack(idx, 1)
        if len(pts):
            vals[idx] = f.values(pts).astype(np.float32)
        evaluated |= need
        per_level.append(int(len(pts)))
        if progress is not None:
            progress.update(1)
    return vals, per_level
