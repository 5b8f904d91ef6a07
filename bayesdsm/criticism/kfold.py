"""Exact K-fold cross-validation over blocks of adjacent lines.

Used where PSIS-LOO is unreliable (a Pareto k above 0.7 or a non-finite ELPD). The
blocks of :func:`bayesdsm.criticism.compare.block_starts` are dealt to ``N_FOLDS`` folds
in turn (block ``b`` to fold ``b mod N_FOLDS``), so each fold leaves out short runs of
adjacent lines spread over the whole band rather than one sub-band (which would ask the
model to extrapolate a resonance it has not seen). Each fold refits the model on the
other lines from the full-data optimum (warm start, no new search), draws its Laplace
posterior and scores the held-out blocks by their joint predictive density
``log mean_d Π_{ℓ∈b} p(H_ℓ | θ_d)``.

Cost: ``N_FOLDS`` refits of each model recomputed (and of the base model once), each
a few Gauss–Newton iterations from a start already near the optimum; the time is
recorded in the critique (``checks["comparison_seconds"]``).
"""

from __future__ import annotations

import numpy as np
from scipy.special import logsumexp

from . import _model as m

#: Number of folds.
N_FOLDS = 10


def kfold_blocks(
    effect: m.Effect,
    x: np.ndarray,
    starts: np.ndarray,
    gen: np.random.Generator,
    n_draws: int,
    n_folds: int = N_FOLDS,
) -> tuple[np.ndarray, bool]:
    """K-fold ELPD of each block of lines, and whether every fold's refit succeeded.

    Parameters
    ----------
    effect : Effect
        The model on the full data.
    x : ndarray, shape (P,)
        Its full-data optimum (the start of each fold's refit).
    starts : ndarray of int, shape (n_block,)
        First line of each block.
    gen : numpy.random.Generator
        Seeds the folds' posterior draws.
    n_draws : int
        Draws of each fold's posterior.
    n_folds : int
        Number of folds (at most the number of blocks).

    Returns
    -------
    elpd_b : ndarray, shape (n_block,)
        Held-out ELPD of each block (NaN where a fold could not be fitted).
    ok : bool
        Every fold's refit converged with a positive definite posterior precision.
    """
    d = effect.data
    n_b = starts.size
    counts = np.diff(np.append(starts, d.freqs.size))
    block = np.repeat(np.arange(n_b), counts)
    out = np.full(n_b, np.nan)
    ok = True
    for k in range(min(n_folds, n_b)):
        held = block % n_folds == k
        try:
            f = m.refit(type(effect)(d.subset(~held), effect.location), x)
        except (ValueError, np.linalg.LinAlgError):
            ok = False
            continue
        ok &= f.success
        X, r2 = m.draw(f, gen, n_draws, d.noise_known)
        ll = m.pointwise_loglik(type(effect)(d.subset(held), effect.location), X, r2)
        b = block[held]
        first = np.flatnonzero(np.r_[True, b[1:] != b[:-1]])
        llb = np.add.reduceat(ll, first, axis=1)  # (D, blocks of this fold)
        out[b[first]] = logsumexp(llb, axis=0) - np.log(X.shape[0])
    return out, bool(ok)
