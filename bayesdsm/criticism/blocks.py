"""K-fold cross-validation over blocks of neighbouring lines, for vectors of FRF elements.

Neighbouring lines of a measured FRF are correlated (a mode's misfit spans its
bandwidth; leakage and window errors are smooth in frequency), so a line is not an
independent unit: the lines are cut into contiguous blocks, each model is
refitted without one block at a time and scores the held-out block (exact K-fold, no
importance sampling). Likelihood of line ``ℓ`` of element ``p``: the weighted residual
``r = w_ℓ (Y − P)`` is complex Gaussian of variance ``s_p²``, the ML value on the
training lines of that element (one scale per element, model and fold)::

    elpd[ℓ, p] = −log(π s_p²) − |r_ℓp|² / s_p²

``ΔELPD`` and its SE are taken over the cells (one block of one element;
:func:`bayesdsm.criticism.compare.delta` on per-cell sums). The 90 % interval of a
parameter is the block jackknife's (``θ̂ ± t₀.₉₅,K−1 · SE_jack`` from the K fold
estimates), which carries the correlation of the residuals within a block.
``pareto_k_max`` is the largest Pareto k of PSIS-LOO over the same cells from draws
``N(θ̂, Σ_jack)``: recorded so that it can be compared with the PSIS of the
square-matrix path; the ΔELPD itself is exact K-fold.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.stats import t as student_t

from .compare import delta, loo_pointwise

#: Default lines per block: about a lightly damped mode's half-power bandwidth at 1 Hz
#: resolution, the span over which the misfit of neighbouring lines is correlated.
BLOCK_LINES = 5
#: Draws of the PSIS diagnostic.
N_PSIS = 40
PROB = 0.9


def line_blocks(n_line: int, n_blocks: int) -> np.ndarray:
    """Block id of every line: ``n_blocks`` contiguous, nearly equal blocks, shape (n_line,)."""
    if n_line < 2 * n_blocks:
        raise ValueError(
            f"n_blocks={n_blocks} needs at least {2 * n_blocks} lines; the data have {n_line}"
        )
    return np.minimum(np.arange(n_line) * n_blocks // n_line, n_blocks - 1)


def scales(R: np.ndarray, lines: np.ndarray) -> np.ndarray:
    """ML variance ``s_p²`` of each element from the weighted residuals ``R`` on ``lines``."""
    s2 = np.mean(np.abs(R[lines]) ** 2, axis=0)
    return np.maximum(s2, np.finfo(float).tiny)


def loglik(R: np.ndarray, s2: np.ndarray) -> np.ndarray:
    """Per line and element log-likelihood of weighted residuals ``R`` (n_line, n_el)."""
    return -np.log(np.pi * s2) - np.abs(R) ** 2 / s2


def kfold(resid: Callable[[int], np.ndarray], blocks: np.ndarray) -> np.ndarray:
    """Held-out ELPD of every line and element.

    Parameters
    ----------
    resid : callable
        ``resid(k)``: weighted residuals (n_line, n_el) of the model fitted without block
        ``k``.
    blocks : ndarray of int, shape (n_line,)
        Block id of every line (:func:`line_blocks`).

    Returns
    -------
    ndarray, shape (n_line, n_el)
    """
    out = None
    for k in range(int(blocks.max()) + 1):
        R = resid(k)
        test = blocks == k
        s2 = scales(R, ~test)
        if out is None:
            out = np.empty(R.shape)
        out[test] = loglik(R[test], s2)
    return out


def block_sums(elpd: np.ndarray, blocks: np.ndarray) -> np.ndarray:
    """Sum of ``elpd`` (n_line, ...) over the lines of each block, shape (n_blocks, ...)."""
    n = int(blocks.max()) + 1
    out = np.zeros((n, *elpd.shape[1:]))
    np.add.at(out, blocks, elpd)
    return out


def compare(elpd_a: np.ndarray, elpd_b: np.ndarray, blocks: np.ndarray) -> tuple[float, float]:
    """``ΔELPD`` (a − b) and its SE over the cells (block × element) of (n_line, n_el) arrays.

    A cell is one block of lines of one element: correlation along frequency within a
    block is accounted for, correlation between elements (one model error seen at
    every point) is not, and the SE is to that extent optimistic.
    """
    d = block_sums(elpd_a - elpd_b, blocks)
    return delta(d.ravel(), np.zeros(d.size))


def jackknife(full: np.ndarray, folds: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Block-jackknife SE, covariance and 90 % interval ``(2, n_par)`` of ``full``.

    ``folds`` (n_blocks, n_par): the estimate of each fold.
    """
    K = folds.shape[0]
    dev = folds - folds.mean(axis=0)
    cov = (K - 1) / K * dev.T @ dev
    se = np.sqrt(np.diag(cov))
    t = student_t.ppf((1 + PROB) / 2, K - 1)
    return se, cov, np.stack([full - t * se, full + t * se])


def psis_k(
    ll_of: Callable[[np.ndarray], np.ndarray],
    full: np.ndarray,
    cov: np.ndarray,
    gen: np.random.Generator,
) -> float:
    """Largest Pareto k of PSIS-LOO over blocks, draws ``N(full, cov)``.

    ``ll_of(theta)``: per-block log-likelihood (n_blocks,) at the parameters ``theta``.
    """
    jitter = 1e-12 * np.eye(full.size) * max(float(np.max(np.abs(np.diag(cov)))), 1e-300)
    X = gen.multivariate_normal(full, cov + jitter, size=N_PSIS, method="eigh")
    ll = np.stack([ll_of(x) for x in X])  # (N_PSIS, n_blocks)
    if not np.all(np.isfinite(ll)):
        return float("inf")
    return loo_pointwise(ll.reshape(4, -1, ll.shape[1]))[1]
