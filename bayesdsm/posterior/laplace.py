"""Starting point and whitening: least-squares fit and its Laplace covariance.

FRF domain: a Levenberg–Marquardt fit of the whitened residuals (normal equations),
from a given start (``identify`` tries the DSM estimate and a modal start), restarted
in the coordinates whitened by its own normal matrix until it stops gaining, with the
analytic Jacobian ``∂H = −H ∂S H``; the
Gauss–Newton covariance ``(JᵀJ)⁻¹`` at the optimum whitens the sampler.
DSM domain: the exact Gaussian posterior gives both.
"""

from __future__ import annotations

import numpy as np

from .exact import exact_posterior
from .likelihood import DSMLikelihood, FRFLikelihood

__all__ = ["frf_mode", "dsm_mode", "sqrt_cov"]


def sqrt_cov(cov: np.ndarray) -> np.ndarray:
    """A square root ``L`` with ``L Lᵀ = cov`` (symmetric eigen-decomposition, clipped)."""
    cov = 0.5 * (cov + cov.T)
    lam, U = np.linalg.eigh(cov)
    lam = np.clip(lam, lam.max() * 1e-14, None)
    return U * np.sqrt(lam)


def frf_mode(lik: FRFLikelihood, theta0: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Least-squares optimum, its Laplace covariance square root and the parameter scale.

    Parameters
    ----------
    lik : FRFLikelihood
        The likelihood (defines the layout and the whitened residuals).
    theta0 : ndarray, shape (n_par,)
        Start (the DSM estimate; ``log s`` entry ignored).

    Returns
    -------
    theta_hat : ndarray, shape (n_par,)
    root : ndarray, shape (n_par, n_par)
        ``L`` with ``L Lᵀ`` the Laplace covariance of ``θ``.
    scale : ndarray, shape (n_par,)
        Typical magnitude of each parameter.
    """
    layout = lik.layout
    extra = int(layout.log_scale)
    scale = layout.block_scale(theta0)
    sm = scale[: layout.n_par - extra]

    def full(u: np.ndarray) -> np.ndarray:
        u = np.atleast_2d(u)
        return np.concatenate([u * sm, np.zeros((u.shape[0], extra))], axis=1)

    def fun(u: np.ndarray) -> np.ndarray:
        return lik.residuals(full(u))[0]

    def normal(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        A, g = lik.normal_equations(full(u)[0])
        return A * np.outer(sm, sm), g * sm

    u0 = theta0[: layout.n_par - extra] / sm
    u, r, JtJ = _levenberg_marquardt(fun, normal, u0)
    u, r, JtJ = _rewhitened(fun, normal, u, r, JtJ)
    col = np.sqrt(np.diag(JtJ))
    col = np.where(col > 0, col, 1.0)
    # Column-normalised normal matrix (unit diagonal, well conditioned) before inverting.
    cov_u = np.linalg.pinv(JtJ / np.outer(col, col), hermitian=True) / np.outer(col, col)
    theta_hat = np.zeros(layout.n_par)
    theta_hat[: layout.n_par - extra] = u * sm
    cov = cov_u * np.outer(sm, sm)
    if extra:
        n_complex = lik.n_obs
        s2 = (0.5 * float(np.sum(r**2)) + float(np.sum(lik.misfit0))) / n_complex
        theta_hat[-1] = 0.5 * np.log(s2)
        cov = np.block(
            [
                [cov * s2, np.zeros((cov.shape[0], 1))],
                [np.zeros((1, cov.shape[0])), np.full((1, 1), 1.0 / (4.0 * n_complex))],
            ]
        )
    return theta_hat, sqrt_cov_scaled(cov, np.sqrt(np.diag(cov))), scale


def _levenberg_marquardt(fun, normal, u0, max_iter: int = 100):
    """Levenberg–Marquardt on the normal equations (``JᵀJ`` is small: n_par²).

    ``normal(u)`` returns ``(JᵀJ, Jᵀr)``. Returns the optimum, its residual vector and
    ``JᵀJ`` there.
    """
    u, r = u0.copy(), fun(u0)
    cost, lam = float(r @ r), 1e-3
    for _ in range(max_iter):
        A, g = normal(u)
        dA = np.diag(A).copy()
        dA[dA == 0] = 1.0
        improved = False
        while lam < 1e12:
            step = -np.linalg.solve(A + lam * np.diag(dA), g)
            r_new = fun(u + step)
            c_new = float(r_new @ r_new)
            if np.isfinite(c_new) and c_new < cost:
                improved = True
                break
            lam *= 10.0
        if not improved:
            break
        u, r, gain = u + step, r_new, cost - c_new
        cost, lam = c_new, max(lam / 10.0, 1e-12)
        if gain <= 1e-12 * cost:
            break
    return u, r, normal(u)[0]


def _rewhitened(fun, normal, u, r, JtJ, rounds: int = 10):
    """Levenberg–Marquardt again in the coordinates whitened by the current ``JᵀJ``.

    On an ill-conditioned dof set (nearly parallel mode shapes: normal matrix of
    condition 1e10 after column scaling) the first fit crawls along a curved valley
    and stops well above the optimum (two close points at 1 % noise: cost 748 against
    589 at the truth). Restarting it with ``u = u₀ + B z``, ``Bᵀ JᵀJ B = I``, makes the
    valley locally isotropic; a few rounds reach the optimum (586). A round that gains
    less than 1e-9 of the cost ends the loop, so a well-posed fit pays one round.
    """
    cost = float(r @ r)
    for _ in range(rounds):
        col = np.sqrt(np.diag(JtJ))
        col = np.where(col > 0, col, 1.0)
        lam, V = np.linalg.eigh(JtJ / np.outer(col, col))
        lam = np.clip(lam, lam.max() * 1e-15, None)
        B = (V / np.sqrt(lam)) / col[:, None]
        base = u

        def fz(z, base=base, B=B):
            return fun(base + B @ z)

        def nz(z, base=base, B=B):
            A, g = normal(base + B @ z)
            return B.T @ A @ B, B.T @ g

        z, r_new, _ = _levenberg_marquardt(fz, nz, np.zeros_like(u))
        c_new = float(r_new @ r_new)
        if not c_new < cost:
            break
        u, r = base + B @ z, r_new
        JtJ = normal(u)[0]
        gained, cost = cost - c_new, c_new
        if gained <= 1e-9 * cost:
            break
    return u, r, JtJ


def sqrt_cov_scaled(cov: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """Square root of a covariance whose parameters differ in scale by many decades."""
    return scale[:, None] * sqrt_cov(cov / np.outer(scale, scale))


def dsm_mode(lik: DSMLikelihood) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Posterior mean and covariance root of the DSM likelihood (exact), and the scale."""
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
    scale = np.sqrt(np.diag(cov))
    return theta, sqrt_cov_scaled(cov, scale), scale
