"""Riemannian Motion Policy (RMP) core: soft normalisation, robust pseudo-inverse, sum and resolve.

A policy is a pair ``(f, A)``: a desired acceleration ``f`` (3,) in m/s² (world frame) and a
symmetric positive semi-definite metric ``A`` (3, 3) that weighs it. Batched policies are ``f``
(K, 3) and ``A`` (K, 3, 3). Policies combine in *natural form* ``(A f, A)``: the sum of K policies
is ``(Σ A_k f_k, Σ A_k)`` and resolves to the acceleration ``(Σ A_k)⁺ Σ A_k f_k`` (Ratliff et al.
2018; ethz-asl/reactive_avoidance and rmp_dl resolve with a complete-orthogonal-decomposition
pseudo-inverse). Directions where the summed metric is (numerically) zero get zero acceleration,
so an all-zero metric yields a zero acceleration, never NaN.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit


@dataclass(frozen=True)
class RmpConfig:
    """Pseudo-inverse cut-off: eigenvalues with ``|λ| <= max(rtol·max|λ|, atol)`` are dropped.

    ``rtol`` sits far above float64 eigen-solver noise (~1e-16·max|λ|) and far below the smallest
    meaningful ratio of the ray metric (a ray at 0.999 r against one at contact, ~1e-6).
    ``atol`` (same units as the metric) only guards against denormal metrics.
    """

    rtol: float = 1e-10
    atol: float = 1e-15


DEFAULT_RMP = RmpConfig()


@njit(cache=True)
def soft_norm_h(z, c):
    """Soft-norm denominator ``h(z) = z + c·log(1 + exp(−2cz))`` (Ratliff et al. 2018, eq. 9).

    ``z`` (...) is a norm (≥ 0, same units as ``c``). For z ≥ 0, exp(−2cz) ∈ (0, 1], so
    ``log1p(exp(·))`` is exact and cannot overflow; it equals ``np.logaddexp(0, −2cz)`` and is
    ~5× faster over 1024 rays. Compiled, so the policies' kernels call it too (also from
    Python: z float or array, c float). ``h(0) = c·log 2`` (> 0, so s(0) = 0) and ``h(z) → z`` as z → ∞.
    """
    return z + c * np.log1p(np.exp(-2.0 * c * z))


def soft_normalize(v: np.ndarray, c: float) -> np.ndarray:
    """Soft normalisation ``s(v) = v / h(|v|)`` over the last axis: v (..., 3) -> (..., 3), |s| < 1."""
    v = np.asarray(v, dtype=float)
    z = np.sqrt(np.sum(v * v, axis=-1, keepdims=True))
    return v / soft_norm_h(z, c)


def pinv_sym(A: np.ndarray, cfg: RmpConfig = DEFAULT_RMP) -> np.ndarray:
    """Pseudo-inverse of symmetric metrics A (..., 3, 3) by eigen-decomposition with a cut-off."""
    lam, vec = np.linalg.eigh(A)
    mag = np.abs(lam)
    cutoff = np.maximum(cfg.rtol * mag.max(axis=-1, keepdims=True), cfg.atol)
    inv = np.divide(1.0, lam, out=np.zeros_like(lam), where=mag > cutoff)
    return (vec * inv[..., None, :]) @ np.swapaxes(vec, -1, -2)


@njit(cache=True)
def _eig_solve(b, lam, vec, shift, rtol, atol):  # pragma: no cover - compiled
    """``(A + shift·I)⁺ b`` (3,) from ``A = vec·diag(lam)·vecᵀ``: eigenvalues λ + shift with
    ``|λ + shift| <= max(rtol·max|λ + shift|, atol)`` are dropped (``pinv_sym``'s cut-off)."""
    mu = lam + shift
    cutoff = max(rtol * np.abs(mu).max(), atol)
    out = np.zeros(3)
    for j in range(3):
        if abs(mu[j]) > cutoff:
            coef = (vec[0, j] * b[0] + vec[1, j] * b[1] + vec[2, j] * b[2]) / mu[j]  # (vecᵀ b)_j / μ_j
            for a in range(3):
                out[a] += vec[a, j] * coef
    return out


@njit(cache=True)
def resolve_with_identity(Af, A, f_goal, rtol, atol):  # pragma: no cover - compiled
    """(``A⁺ Af``, ``(A + I)⁺ (Af + f_goal)``), both (3,), from one eigen-decomposition of the
    symmetric A (3, 3): A + I has A's eigenvectors and eigenvalues λ + 1. This is the planners'
    per-tick resolve of an obstacle RMP ``(Af, A)`` with a goal RMP ``(f_goal, I)``."""
    lam, vec = np.linalg.eigh(A)
    return _eig_solve(Af, lam, vec, 0.0, rtol, atol), _eig_solve(Af + f_goal, lam, vec, 1.0, rtol, atol)


def resolve(Af: np.ndarray, A: np.ndarray, cfg: RmpConfig = DEFAULT_RMP) -> np.ndarray:
    """Acceleration ``A⁺ (A f)`` (..., 3) of a natural-form RMP ``(Af (..., 3), A (..., 3, 3))``."""
    if A.ndim != 2:
        return np.einsum("...ij,...j->...i", pinv_sym(A, cfg), Af)
    lam, vec = np.linalg.eigh(A)
    return _eig_solve(np.asarray(Af, np.float64), lam, vec, 0.0, cfg.rtol, cfg.atol)


def sum_natural(f: np.ndarray, A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sum of K policies f (K, 3), A (K, 3, 3) in natural form: ``(Σ A_k f_k (3,), Σ A_k (3, 3))``."""
    f = np.asarray(f, dtype=float).reshape(-1, 3)
    A = np.asarray(A, dtype=float).reshape(-1, 3, 3)
    return np.einsum("kij,kj->i", A, f), A.sum(axis=0)


def combine(f: np.ndarray, A: np.ndarray, cfg: RmpConfig = DEFAULT_RMP) -> tuple[np.ndarray, np.ndarray]:
    """Sum and resolve K policies: ``((Σ A)⁺ Σ A f (3,), Σ A (3, 3))``; K = 0 gives zeros."""
    Af, A_sum = sum_natural(f, A)
    return resolve(Af, A_sum, cfg), A_sum
