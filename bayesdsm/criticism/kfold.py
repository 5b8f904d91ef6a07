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
#: Folds whose refit did not converge that a comparison may drop (:func:`usable`).
MAX_DROPPED_FOLDS = 1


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
    ok_b : ndarray of bool, shape (n_block,)
        Whether the block's fold was refitted (no error, a finite posterior
        covariance) and scored its blocks finitely (see :func:`usable`).
    conv_b : ndarray of bool, shape (n_block,)
        Whether that refit also stopped on its tolerance (not on its iteration limit,
        and a positive definite posterior precision).
    """
    d = effect.data
    n_b = starts.size
    counts = np.diff(np.append(starts, d.freqs.size))
    block = np.repeat(np.arange(n_b), counts)
    out = np.full(n_b, np.nan)
    ok_b = np.zeros(n_b, dtype=bool)
    conv_b = np.zeros(n_b, dtype=bool)
    for k in range(min(n_folds, n_b)):
        held = block % n_folds == k
        try:
            f = m.refit(type(effect)(d.subset(~held), effect.location), x)
        except (ValueError, np.linalg.LinAlgError):
            continue
        X, r2 = m.draw(f, gen, n_draws, d.noise_known)
        ll = m.pointwise_loglik(type(effect)(d.subset(held), effect.location), X, r2)
        b = block[held]
        first = np.flatnonzero(np.r_[True, b[1:] != b[:-1]])
        llb = np.add.reduceat(ll, first, axis=1)  # (D, blocks of this fold)
        out[b[first]] = logsumexp(llb, axis=0) - np.log(X.shape[0])
        ok_b[b[first]] = bool(np.all(np.isfinite(f.cov)) and np.all(np.isfinite(out[b[first]])))
        conv_b[b[first]] = f.success
    return out, ok_b, conv_b


def usable(ok_a: np.ndarray, ok_b: np.ndarray, n_folds: int = N_FOLDS) -> tuple[np.ndarray, bool]:
    """The blocks a K-fold comparison of two models keeps, and whether it is trusted.

    Rule: a fold whose refit (of either model) raised, gave a non-finite posterior
    covariance, or scored a block non-finitely is dropped: its blocks are left out of
    the comparison of both models. The comparison over the remaining blocks is trusted
    when at most :data:`MAX_DROPPED_FOLDS` of the ``n_folds`` folds were dropped: every
    kept block is still scored by a model that never saw it, and the dropped fold's
    blocks are spread over the band (round-robin), so the remaining ones are a
    random-like 90 % of the blocks, not a sub-band.

    A refit that stopped on its iteration limit is *kept*: its held-out score is still
    an out-of-sample score (of the fit with its iteration budget, the same budget as
    the full-data fit), finite and checked for absurdity by the caller. An effect's
    unconverged refit only scores the effect lower; the base model's stops on its limit
    mostly where the data are far from it (a reversed channel: every base refit
    stopped on the limit at a misfit 10⁴ times the noise, while the gain model won by
    ~10⁴ per block). Voiding the whole comparison for such a refit discarded a
    polarity found at 21.7 SE.

    Parameters
    ----------
    ok_a, ok_b : ndarray of bool, shape (n_block,)
        :func:`kfold_blocks`' flags of the two models.
    n_folds : int
        Number of folds (block ``b`` is in fold ``b mod n_folds``).

    Returns
    -------
    keep : ndarray of bool, shape (n_block,)
    trusted : bool
    """
    keep = ok_a & ok_b
    fold = np.arange(keep.size) % n_folds
    dropped = np.unique(fold[~keep]).size
    return keep, bool(dropped <= MAX_DROPPED_FOLDS and np.any(keep))
