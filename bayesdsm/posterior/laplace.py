"""The mode and its Laplace covariance: the sampler's start, or the posterior itself.

FRF domain: the engine's least-squares fit (:func:`bayesdsm.model.fit.least_squares`:
Levenberg–Marquardt with the analytic Jacobian ``∂H = −H ∂S H``, re-whitened) from a
given start; the Gauss–Newton covariance ``(JᵀJ)⁻¹`` at the optimum whitens the
sampler. DSM domain: the exact Gaussian posterior gives both.

:func:`laplace_draws` draws from that Gaussian truncated to the prior's support, for
``identify(..., method="laplace")`` (no sampler).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..errors import SamplerError
from ..model.fit import MAX_ITER, least_squares, sqrt_cov_scaled
from ..model.noise_model import level2
from .exact import exact_posterior
from .likelihood import DSMLikelihood, FRFLikelihood

__all__ = ["frf_mode", "dsm_mode", "laplace_draws", "LaplaceDraws", "LAPLACE_OPTIONS", "ROUNDS"]

#: ``**sampler`` options that keep a meaning with ``method="laplace"``: ``n_ensembles``
#: (chains the independent draws are split into) and ``max_draws`` (draws per chain).
LAPLACE_OPTIONS = ("n_ensembles", "max_draws")
#: Largest number of rounds of Gaussian draws to find the draws inside the prior's
#: support (an inside fraction below 1/ROUNDS leaves fewer than requested).
ROUNDS = 8
_CHUNK = 256  # parameter sets per log-density call


def frf_mode(
    lik: FRFLikelihood, theta0: np.ndarray, max_iter: int = MAX_ITER
) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares optimum and its Laplace covariance square root.

    Parameters
    ----------
    lik : FRFLikelihood
        The likelihood (defines the layout and the whitened residuals).
    theta0 : ndarray, shape (n_par,)
        Start (the DSM estimate; ``log s`` entry ignored).
    max_iter : int
        Iteration limit of each Levenberg–Marquardt run.

    Returns
    -------
    theta_hat : ndarray, shape (n_par,)
        With ``log s`` (where sampled) at its maximum-likelihood value.
    root : ndarray, shape (n_par, n_par)
        ``L`` with ``L Lᵀ`` the Laplace covariance of ``θ``.
    """
    layout = lik.layout
    extra = int(layout.log_scale)
    scale = layout.block_scale(theta0)[: layout.n_par - extra]
    fit = least_squares(lik, theta0, scale, max_iter)
    theta_hat = fit.theta.copy()
    cov = fit.cov()
    if extra:
        n_complex = lik.n_obs
        s2 = level2(0.5 * float(np.sum(fit.r**2)) + float(np.sum(lik.misfit0)), n_complex)
        theta_hat[-1] = 0.5 * np.log(s2)
        cov = np.block(
            [
                [cov * s2, np.zeros((cov.shape[0], 1))],
                [np.zeros((1, cov.shape[0])), np.full((1, 1), 1.0 / (4.0 * n_complex))],
            ]
        )
    return theta_hat, sqrt_cov_scaled(cov, np.sqrt(np.diag(cov)))


def dsm_mode(lik: DSMLikelihood) -> tuple[np.ndarray, np.ndarray]:
    """Posterior mean and covariance root of the DSM likelihood (exact)."""
    ex = exact_posterior(lik.X, lik.y, lik.var, known=not lik.layout.log_scale)
    P, T = ex.mean.shape
    cov = np.zeros((P * T, P * T))
    idx = np.arange(T)
    for p in range(P):
        for q in range(P):
            cov[p * T + idx, q * T + idx] = ex.cov[:, p, q]
    theta = ex.mean.ravel()
    if lik.layout.log_scale:
        theta = np.append(theta, np.log(ex.scale_hat))
        cov = np.block(
            [
                [cov, np.zeros((P * T, 1))],
                [np.zeros((1, P * T)), np.full((1, 1), 1.0 / (2.0 * lik.n_obs))],
            ]
        )
    return theta, sqrt_cov_scaled(cov, np.sqrt(np.diag(cov)))


@dataclass(frozen=True, eq=False)
class LaplaceDraws:
    """Independent draws of the Laplace approximation inside the prior's support.

    Attributes
    ----------
    theta : ndarray, shape (n_chain, n_draw, n_par)
        Draws, split into chains in the order drawn (chain-major).
    ll : ndarray, shape (n_chain, n_draw, n_freq)
        The log-likelihood of each draw per line.
    lp : ndarray, shape (n_chain, n_draw)
        The log-posterior (likelihood × prior, up to a constant) of each draw.
    inside : float
        Fraction of the Gaussian draws that fell inside the prior's support (those kept).
    complete : bool
        Whether all ``n_chain · n_draw`` requested draws were found in :data:`ROUNDS`
        rounds (else the chains are shorter: ``inside < 1/ROUNDS``).
    """

    theta: np.ndarray
    ll: np.ndarray
    lp: np.ndarray
    inside: float
    complete: bool


def laplace_draws(
    pointwise: Callable[[np.ndarray], np.ndarray],
    theta_hat: np.ndarray,
    root: np.ndarray,
    rng: np.random.Generator,
    n_chain: int,
    n_draw: int,
    log_prior: Callable[[np.ndarray], np.ndarray] | None = None,
) -> LaplaceDraws:
    """Draws ``θ = θ̂ + L z``, ``z ~ N(0, I)``, where the posterior is non-zero (rejection).

    The Laplace approximation ``N(θ̂, L Lᵀ)`` of the posterior, truncated to the prior's
    support (``M`` positive definite, ``L(ω)`` PSD on the band, an error model's box),
    as :func:`bayesdsm.posterior.noise_choice.block_loglik` draws it. Gaussian draws
    are made in rounds of ``n_chain · n_draw`` (at most :data:`ROUNDS`); the first that
    fall inside are kept in the order drawn. Where every draw is inside, they are
    the first round's, bit for bit.

    Parameters
    ----------
    pointwise : callable
        ``(W, d) -> (W, n_freq)`` log-likelihood per line; ``-inf`` outside the support
        (the likelihood's ``pointwise``).
    theta_hat : ndarray, shape (d,)
        The mode.
    root : ndarray, shape (d, d)
        ``L`` with ``L Lᵀ`` the Laplace covariance.
    rng : numpy.random.Generator
        Source of the draws.
    n_chain, n_draw : int
        Chains and draws per chain requested.
    log_prior : callable, optional
        ``(W, d) -> (W,)`` log prior density added to ``lp`` (default flat).

    Raises
    ------
    SamplerError
        If the mode or the root is not finite (as the sampler's start).
    ValueError
        If fewer than 2 draws per chain fall inside the support (the Gaussian is then
        no approximation of this posterior).
    """
    if not (np.all(np.isfinite(theta_hat)) and np.all(np.isfinite(root))):
        raise SamplerError(
            "the Laplace approximation is not finite (the least-squares mode or its "
            "covariance holds inf or NaN): the fit did not converge to a usable optimum"
        )
    n = n_chain * n_draw
    xs, lls, lps, have, drawn = [], [], [], 0, 0
    for _ in range(ROUNDS):
        X = theta_hat[None] + rng.standard_normal((n, theta_hat.size)) @ root.T
        ll = np.concatenate([pointwise(X[i : i + _CHUNK]) for i in range(0, n, _CHUNK)])
        with np.errstate(invalid="ignore"):
            lp = ll.sum(axis=-1) + (0.0 if log_prior is None else log_prior(X))
        ok = np.isfinite(lp)
        xs.append(X[ok])
        lls.append(ll[ok])
        lps.append(lp[ok])
        have += int(ok.sum())
        drawn += n
        if have >= n:
            break
    per = min(have, n) // n_chain
    if per < 2:
        raise ValueError(
            f"the Laplace approximation at the mode puts all but {have} of its {drawn} draws "
            "outside the prior's support (M positive definite, L(w) PSD on the band): it does "
            "not approximate this posterior; use method='mcmc'"
        )
    k = per * n_chain
    X, ll, lp = (np.concatenate(a)[:k] for a in (xs, lls, lps))
    return LaplaceDraws(
        theta=X.reshape(n_chain, per, -1),
        ll=ll.reshape(n_chain, per, -1),
        lp=lp.reshape(n_chain, per),
        inside=have / drawn,
        complete=per == n_draw,
    )
