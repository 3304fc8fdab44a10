"""Latent-space editing: interpolation, per-dimension traversal, top-k editing, latent statistics (notebook 02).

WordRobe (Srivastava et al., ECCV 2024, §3.1) trains the garment latent space with
``L_latent = ||cov(Z) - I||_F^2`` so that its dimensions are decorrelated and of comparable scale.  That is what
makes the operations here meaningful:

* straight-line (or spherical) **interpolation** between two garment codes, the paper's interpolation study
  (Δarea / Δvolume along the path, `wordrobe_lite.geometry.metrics.delta_area` / `delta_volume`);
* **traversal** of one dimension around a code, in units of that dimension's training standard deviation;
* **top-k editing**: change only the ``k`` dimensions that differ most between a code and a target code, the
  operation behind WordRobe's CLIP-arithmetic editing (notebook 03, text to garment): with decorrelated dimensions, the few
  dimensions a text edit moves most carry the edit while the rest of the garment stays put.

Every function is pure numpy (float64 out) and validates its input with an error that names the fix.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["interpolate", "interpolation_path", "traverse", "top_k_dimensions", "edit_top_k",
           "LatentStatistics", "latent_statistics", "latent_std", "effective_rank", "covariance_eigen", "latent_covariance", "off_diagonal_energy", "per_dimension_variance"]

INTERPOLATION_MODES = ("linear", "slerp")


def _vector(z, name: str) -> np.ndarray:
    a = np.asarray(z.detach().cpu().numpy() if hasattr(z, "detach") else z, dtype=np.float64)
    if a.ndim != 1 or a.size == 0:
        raise ValueError(f"{name} must be one latent code, a 1-D array of shape (L,), got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} contains NaN or infinite values")
    return a


def _pair(z_a, z_b) -> tuple[np.ndarray, np.ndarray]:
    a, b = _vector(z_a, "z_a"), _vector(z_b, "z_b")
    if a.shape != b.shape:
        raise ValueError(f"z_a and z_b differ in shape: {a.shape} vs {b.shape}; both must come from one latent space")
    return a, b


def _check_alpha(alpha, extrapolate: bool) -> float:
    t = float(alpha)
    if not np.isfinite(t):
        raise ValueError(f"alpha must be a finite number, got {alpha}")
    if not extrapolate and not 0.0 <= t <= 1.0:
        raise ValueError(f"alpha must be in [0, 1] (0 gives z_a, 1 gives z_b), got {alpha}; "
                         "pass extrapolate=True to go beyond the two garments")
    return t


def _slerp(a: np.ndarray, b: np.ndarray, t: float) -> np.ndarray:
    """Spherical interpolation of directions with linearly interpolated norm (Shoemake 1985)."""
    na, nb = np.linalg.norm(a), np.linalg.norm(b)
    if na == 0 or nb == 0:
        return (1.0 - t) * a + t * b  # no direction to rotate: the straight line
    ua, ub = a / na, b / nb
    omega = np.arccos(np.clip(np.dot(ua, ub), -1.0, 1.0))
    if omega < 1e-6:  # (nearly) parallel: rotation is the identity
        direction = ua
    elif np.pi - omega < 1e-6:
        raise ValueError("slerp is undefined between opposite codes (z_b = -c z_a); use mode='linear'")
    else:
        s = np.sin(omega)
        direction = (np.sin((1.0 - t) * omega) * ua + np.sin(t * omega) * ub) / s
    return ((1.0 - t) * na + t * nb) * direction


def interpolate(z_a, z_b, alpha: float, mode: str = "linear", extrapolate: bool = False) -> np.ndarray:
    """The code at ``alpha`` between ``z_a`` (alpha 0) and ``z_b`` (alpha 1), shape ``(L,)`` (notebook 02).

    ``mode="linear"`` is the straight line ``(1 - alpha) z_a + alpha z_b`` of WordRobe's interpolation study;
    ``mode="slerp"`` rotates the direction on the great circle and blends the norm linearly (for Gaussian
    latents it keeps codes at a typical distance from the origin).  ``alpha`` outside ``[0, 1]`` raises unless
    ``extrapolate=True``.
    """
    a, b = _pair(z_a, z_b)
    t = _check_alpha(alpha, extrapolate)
    if mode == "linear":
        return (1.0 - t) * a + t * b
    if mode == "slerp":
        return _slerp(a, b, t)
    raise ValueError(f"unknown interpolation mode {mode!r}; choose one of {', '.join(INTERPOLATION_MODES)}")


def interpolation_path(z_a, z_b, steps: int, mode: str = "linear") -> np.ndarray:
    """``steps`` codes ``(steps, L)`` evenly spaced in alpha from ``z_a`` to ``z_b``, both included (notebook 02)."""
    if int(steps) != steps or int(steps) < 2:
        raise ValueError(f"steps must be an integer >= 2 (both ends are included), got {steps}")
    a, b = _pair(z_a, z_b)
    return np.stack([interpolate(a, b, t, mode) for t in np.linspace(0.0, 1.0, int(steps))])


def _check_dim(dim, size: int, name: str = "dim") -> int:
    if isinstance(dim, (bool, np.bool_)) or int(dim) != dim:
        raise ValueError(f"{name} must be an integer index, got {dim!r}")
    d = int(dim)
    if not 0 <= d < size:
        raise ValueError(f"{name} = {d} is out of range for a {size}-dimensional latent; use 0..{size - 1}")
    return d


def traverse(z, dim: int, values, std=None) -> np.ndarray:
    """Codes ``(len(values), L)``: ``z`` with dimension ``dim`` moved by each of ``values`` (notebook 02).

    ``values`` are in units of that dimension's training standard deviation ``std`` (an ``(L,)`` array, e.g.
    `latent_statistics` (codes).std, or a scalar); code ``i`` is ``z`` with ``z[dim] + values[i] * std[dim]``.
    Without ``std`` the values are raw latent units.  Every other dimension is left exactly as in ``z``.
    """
    base = _vector(z, "z")
    d = _check_dim(dim, base.size)
    vals = np.asarray(values, dtype=np.float64).reshape(-1)
    if vals.size == 0 or not np.all(np.isfinite(vals)):
        raise ValueError("values must be a non-empty list of finite numbers (multiples of the dimension's std)")
    if std is None:
        scale = 1.0
    else:
        s = np.asarray(std, dtype=np.float64)
        if s.ndim == 0:
            scale = float(s)
        elif s.shape == base.shape:
            scale = float(s[d])
        else:
            raise ValueError(f"std must be a scalar or have the code's shape {base.shape}, got {s.shape}")
        if not np.isfinite(scale) or scale < 0:
            raise ValueError(f"std of dimension {d} must be finite and >= 0, got {scale}")
    out = np.repeat(base[None], vals.size, axis=0)
    out[:, d] += vals * scale
    return out


def _check_k(k, size: int) -> int:
    if isinstance(k, (bool, np.bool_)) or int(k) != k:
        raise ValueError(f"k must be an integer, got {k!r}")
    if not 0 <= int(k) <= size:
        raise ValueError(f"k must be in 0..{size} (the latent size), got {k}")
    return int(k)


def top_k_dimensions(delta, k: int) -> np.ndarray:
    """Indices of the ``k`` largest ``|delta|`` entries, largest first (ties: lower index first) (notebook 02).

    Used by WordRobe's CLIP-arithmetic editing (notebook 03) to pick the dimensions a text edit moves most.
    """
    d = _vector(delta, "delta")
    k = _check_k(k, d.size)
    order = np.argsort(-np.abs(d), kind="stable")  # stable: equal magnitudes keep index order
    return order[:k].astype(np.int64)


def edit_top_k(z, z_target, k: int) -> np.ndarray:
    """``z`` with only its ``k`` most-changed dimensions (largest ``|z_target - z|``) set to ``z_target``'s.

    ``k = 0`` returns ``z``; ``k = L`` returns ``z_target``.  Introduced in notebook 02, used in notebook 03.
    """
    a, b = _vector(z, "z"), _vector(z_target, "z_target")
    if a.shape != b.shape:
        raise ValueError(f"z and z_target differ in shape: {a.shape} vs {b.shape}")
    idx = top_k_dimensions(b - a, k)
    out = a.copy()
    out[idx] = b[idx]
    return out


@dataclass(frozen=True)
class LatentStatistics:
    """Summary of a set of latent codes (see `latent_statistics`)."""

    mean: np.ndarray          # (L,)
    std: np.ndarray           # (L,) unbiased per-dimension standard deviation
    covariance: np.ndarray    # (L, L) unbiased covariance
    off_diagonal_energy: float  # share of ||cov||_F^2 off the diagonal: 0 = fully decorrelated
    n: int                    # number of codes

    @property
    def variance(self) -> np.ndarray:
        """Per-dimension variance ``(L,)`` (the covariance's diagonal)."""
        return np.diag(self.covariance).copy()

    @property
    def eigenvalues(self) -> np.ndarray:
        """Eigenvalues of the covariance, largest first (clipped at 0)."""
        return np.clip(np.linalg.eigvalsh(self.covariance)[::-1], 0.0, None)

    @property
    def effective_rank(self) -> float:
        """``(sum w)^2 / sum w^2`` of the covariance's eigenvalues ``w``: how many dimensions carry the variance."""
        return effective_rank(self.covariance)

    def dimensions_by_variance(self) -> np.ndarray:
        """Dimension indices sorted by decreasing variance (ties: lower index first)."""
        return np.argsort(-self.variance, kind="stable").astype(np.int64)


def latent_statistics(codes) -> LatentStatistics:
    """Mean, std, covariance and off-diagonal energy of ``codes`` ``(N, L)``, N >= 2 (notebook 02).

    The covariance and its off-diagonal energy are the diagnostics of the paper's L_latent, which pushes the
    covariance towards the identity (`latent_covariance`, `off_diagonal_energy`).
    """
    z = np.asarray(codes.detach().cpu().numpy() if hasattr(codes, "detach") else codes, dtype=np.float64)
    if z.ndim != 2 or z.shape[0] < 2 or z.shape[1] < 1:
        raise ValueError(f"codes must be an (N, L) array of N >= 2 latent codes, got shape {z.shape}")
    if not np.all(np.isfinite(z)):
        raise ValueError("codes contain NaN or infinite values")
    cov = latent_covariance(z)
    std = np.sqrt(per_dimension_variance(z))
    return LatentStatistics(mean=z.mean(0), std=std, covariance=cov,
                            off_diagonal_energy=off_diagonal_energy(cov), n=int(z.shape[0]))


# ----------------------------------------------------------------------------------------------- diagnostics
def _as_2d(z) -> np.ndarray:
    if hasattr(z, "detach"):
        z = z.detach().cpu().numpy()
    z = np.asarray(z, dtype=np.float64)
    if z.ndim != 2 or z.shape[0] < 2:
        raise ValueError(f"latent codes must be an (N, D) array with N >= 2, got shape {z.shape}")
    return z


def latent_covariance(z) -> np.ndarray:
    """Unbiased covariance (D,D) of latent codes ``z`` (N,D) (numpy or torch)."""
    z = _as_2d(z)
    zc = z - z.mean(0)
    return zc.T @ zc / (len(z) - 1)


def off_diagonal_energy(cov) -> float:
    """Share of the squared Frobenius norm of ``cov`` that lies off the diagonal (0 = decorrelated)."""
    c = np.asarray(cov.detach().cpu().numpy() if hasattr(cov, "detach") else cov, dtype=np.float64)
    if c.ndim != 2 or c.shape[0] != c.shape[1]:
        raise ValueError(f"cov must be a square matrix, got shape {c.shape}")
    total = float(np.sum(c**2))
    if total == 0:
        return 0.0
    return float((total - np.sum(np.diag(c) ** 2)) / total)


def per_dimension_variance(z) -> np.ndarray:
    """Unbiased variance of each latent dimension (D,)."""
    return np.var(_as_2d(z), axis=0, ddof=1)


def latent_std(cov) -> np.ndarray:
    """Per-dimension standard deviation ``(L,)`` from a covariance ``(L, L)`` (e.g. ``LatentSpace.latent_cov``)."""
    c = np.asarray(cov, dtype=np.float64)
    if c.ndim != 2 or c.shape[0] != c.shape[1]:
        raise ValueError(f"cov must be a square matrix, got shape {c.shape}")
    return np.sqrt(np.clip(np.diag(c), 0.0, None))


def covariance_eigen(cov) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues ``(L,)`` (ascending) and eigenvectors ``(L, L)`` (columns) of a latent covariance, symmetrised
    first (float64): the principal axes of the training codes that sampling, the fit prior and the studio use."""
    c = np.asarray(cov, dtype=np.float64)
    return np.linalg.eigh(0.5 * (c + c.T))


def effective_rank(cov) -> float:
    """``(sum w)^2 / sum w^2`` of the eigenvalues ``w`` of ``cov`` (clipped at 0): 1 for one dominant direction,
    L for an isotropic covariance."""
    w = np.clip(np.linalg.eigvalsh(np.asarray(cov, dtype=np.float64)), 0.0, None)
    return float(w.sum() ** 2 / (w ** 2).sum()) if w.sum() > 0 else 0.0
