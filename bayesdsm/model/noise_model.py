"""Error models: what whitens the residual ``Ĥ(θ) − H`` of the measured FRF.

Today's model is independent circular complex Gaussian noise per line and element,
``E|e|² = σ²`` (real and imaginary parts ``σ²/2`` each), with ``σ`` given (absolute) or
``σ = s·|H|`` (relative, ``s`` estimated). A *whitening* maps the complex residual
``e_k`` of line ``k`` (its vectorised elements, length ``m``) to ``r_k = W_k e_k`` with
``½‖r_k‖² = e_kᴴ Σ_k⁻¹ e_k`` (the negative log-likelihood up to a constant), i.e.
``W_kᴴ W_k = 2 Σ_k⁻¹``:

- :class:`Diagonal`: ``W_k = diag(√2/σ_k)`` (today's model);
- :class:`PerLine`: any ``W_k`` of shape ``(m, m)`` (errors correlated along a row, as
  H1 estimates are). Errors correlated between neighbouring lines need a banded
  factor over lines; the normal equations then couple lines and are not per line.

The symmetric-pair reduction (:meth:`DiagonalNoise.symmetric_pairs`) is exact only for a
diagonal model and a symmetric model H.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["R2_FLOOR", "Diagonal", "PerLine", "DiagonalNoise", "level2", "loglik"]

_LOG_PI = np.log(np.pi)

#: Floor of the squared relative noise level when it is estimated (``noise=None``):
#: r = 1e-9, 180 dB below |H|, far under any measurement but above the round-off of a
#: synthesised or 15-digit exported H (1e-15 x cond). Without it, exact data give r ~ 1e-15
#: and every round-off difference between two models scores thousands of ELPD units.
R2_FLOOR = 1e-18


@dataclass(frozen=True, eq=False)
class Diagonal:
    """Whitening ``r = root · e`` per line and element; ``root``: shape (n_freq, m)."""

    root: np.ndarray

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """Whiten ``x`` of shape ``(..., n_freq, m, k)`` along its element axis."""
        return x * self.root[:, :, None]

    def factor(self) -> np.ndarray:
        """The same whitening as a general per-line factor, shape (n_freq, m, m)."""
        F, m = self.root.shape
        out = np.zeros((F, m, m), dtype=self.root.dtype)
        out[:, np.arange(m), np.arange(m)] = self.root
        return out


@dataclass(frozen=True, eq=False)
class PerLine:
    """Whitening ``r_k = W_k e_k`` by a factor per line; ``factor``: (n_freq, m, m) complex."""

    factor_: np.ndarray

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """Whiten ``x`` of shape ``(..., n_freq, m, k)`` along its element axis."""
        return np.matmul(self.factor_, x)

    def factor(self) -> np.ndarray:
        """The per-line factor, shape (n_freq, m, m)."""
        return self.factor_


class DiagonalNoise:
    """Independent complex Gaussian noise of standard deviation ``sigma`` per element.

    Parameters
    ----------
    sigma : ndarray, shape (n_freq, n, n)
        ``E|e|² = σ²`` of each element (absolute; multiplied by ``s`` where ``log s``
        is sampled or estimated).
    """

    def __init__(self, sigma: np.ndarray) -> None:
        self.sigma = sigma
        n = sigma.shape[-1]
        self.n_el = n * n
        self.log_norm = -np.sum(_LOG_PI + np.log(sigma**2), axis=(-2, -1))  # (F,)

    def whitening(self) -> Diagonal:
        """Whitening of every element, row-major (n_freq, n·n)."""
        return Diagonal(np.sqrt(2.0) / self.sigma.reshape(self.sigma.shape[0], -1))

    def symmetric_pairs(self, H: np.ndarray):
        """Reduce the data to the upper triangle for a symmetric model ``H(θ)``.

        The pair ``(H_ij, H_ji)`` of observations is one observation of the upper
        element with precision ``p_ij + p_ji`` at the precision-weighted mean, plus a
        θ-independent misfit ``p_ij p_ji/(p_ij + p_ji)·|H_ij − H_ji|²``.

        Returns
        -------
        c : ndarray, shape (n_freq, T), complex
            Reduced data.
        prec : ndarray, shape (n_freq, T)
            Their precisions ``1/σ²``.
        misfit0 : ndarray, shape (n_freq,)
            The θ-independent part of ``Σ|e|²/σ²`` (each pair counted once).
        """
        n = H.shape[-1]
        iu = np.triu_indices(n)
        prec = 1.0 / self.sigma**2  # (F, n, n)
        pt = prec + np.swapaxes(prec, -1, -2)
        pt[:, np.arange(n), np.arange(n)] *= 0.5
        c = (prec * H + np.swapaxes(prec * H, -1, -2)) / (prec + np.swapaxes(prec, -1, -2))
        pair = prec * np.swapaxes(prec, -1, -2) / (prec + np.swapaxes(prec, -1, -2))
        gap = np.abs(H - np.swapaxes(H, -1, -2)) ** 2
        misfit0 = 0.5 * np.sum(pair * gap, axis=(-2, -1))
        return c[:, iu[0], iu[1]], pt[:, iu[0], iu[1]], misfit0


def level2(q: float, n_complex: int, dof: float = 0.0) -> float:
    """Estimate of the squared relative noise level ``s²``, floored at :data:`R2_FLOOR`.

    ``q = Σ|e|²/σ²`` over ``n_complex`` complex observations, ``dof`` the parameters'
    share (``P/2`` for ``P`` real parameters; 0 for the maximum-likelihood value).
    """
    return max(q / max(n_complex - dof, 1.0), R2_FLOOR)


def loglik(log_norm: np.ndarray, q: np.ndarray, n_el: int, log_s: np.ndarray | None = None):
    """Log-likelihood per line, ``(W, n_freq)``, of ``q = Σ|e|²/σ²`` per line ``(W, n_freq)``.

    ``log_norm − q`` for a known level; with ``σ → s·σ`` (``log_s`` of shape ``(W, 1)``)
    ``log_norm − q e^{−2 log s} − 2 n_el log s``, computed in log space so that a set far
    out in ``log s`` gets ``−inf``, never NaN.
    """
    if log_s is None:
        return log_norm[None] - q
    with np.errstate(over="ignore", invalid="ignore"):
        ll = log_norm[None] - q * np.exp(-2.0 * log_s) - 2.0 * n_el * log_s
    return np.where(np.isnan(ll), -np.inf, ll)
