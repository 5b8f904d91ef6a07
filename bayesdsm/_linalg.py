"""Batched small-matrix linear algebra used on the hot paths."""

from __future__ import annotations

import numpy as np

__all__ = ["inv", "lstsq_basis", "ldexp"]


def inv(A: np.ndarray) -> np.ndarray:
    """Inverse of a stack of square matrices ``(..., n, n)``.

    A thin wrapper of :func:`numpy.linalg.inv` (one LAPACK call per matrix, vectorised
    over the leading axes) that turns an exactly singular matrix into ``ValueError``.
    """
    try:
        return np.linalg.inv(A)
    except np.linalg.LinAlgError as exc:
        raise ValueError(f"a matrix of shape {A.shape[-2:]} in the stack is singular") from exc


def lstsq_basis(X: np.ndarray, Y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Least squares ``Y ≈ X B`` for a small basis, column-scaled for conditioning.

    Parameters
    ----------
    X : ndarray, shape (n_freq, P)
        Basis functions evaluated on the lines (e.g. ``ω``, ``1``, ``ω²``).
    Y : ndarray, shape (..., n_freq, m)
        Data; leading axes (Monte Carlo realisations) are broadcast.

    Returns
    -------
    B : ndarray, shape (..., P, m)
        Coefficients.
    XtX_inv : ndarray, shape (P, P)
        ``(XᵀX)⁻¹``, for the coefficient covariance ``σ² (XᵀX)⁻¹``.
    resid : ndarray, shape (..., n_freq, m)
        ``Y − X B``.
    """
    scale = np.sqrt(np.sum(X**2, axis=0))
    scale = np.where(scale > 0, scale, 1.0)
    Xs = X / scale
    pinv = np.linalg.pinv(Xs)  # (P, n_freq)
    B = np.matmul(pinv, Y) / scale[:, None]
    XtX_inv = np.linalg.pinv(Xs.T @ Xs) / np.outer(scale, scale)
    resid = Y - np.matmul(X, B)
    return B, XtX_inv, resid


def ldexp(x: np.ndarray, e: object) -> np.ndarray:
    """``x · 2^e`` exactly (barring overflow and subnormals), also for complex ``x``.

    ``e`` is an int or an int array broadcastable to ``x``.
    """
    x = np.asarray(x)
    if not np.iscomplexobj(x):
        return np.ldexp(x, e)
    out = np.empty(np.broadcast_shapes(x.shape, np.shape(e)), dtype=x.dtype)
    out.real = np.ldexp(x.real, e)
    out.imag = np.ldexp(x.imag, e)
    return out
