"""Starting point and whitening of the sampler: the mode and its Laplace covariance.

FRF domain: the engine's least-squares fit (:func:`bayesdsm.model.fit.least_squares`:
Levenberg–Marquardt with the analytic Jacobian ``∂H = −H ∂S H``, re-whitened) from a
given start; the Gauss–Newton covariance ``(JᵀJ)⁻¹`` at the optimum whitens the
sampler. DSM domain: the exact Gaussian posterior gives both.
"""

from __future__ import annotations

import numpy as np

from ..model.fit import MAX_ITER, least_squares, sqrt_cov_scaled
from ..model.noise_model import level2
from .exact import exact_posterior
from .likelihood import DSMLikelihood, FRFLikelihood

__all__ = ["frf_mode", "dsm_mode"]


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
