"""Least-squares fit of a whitened residual and its Laplace (Gauss–Newton) step.

Levenberg–Marquardt on the normal equations (``JᵀJ`` is small: n_par²), from a given
start, restarted in the coordinates whitened by its own normal matrix until it stops
gaining. A *problem* offers ``residuals(θ)`` (``(W, N)`` for a batch ``(W, P)``) and
``normal_equations(θ)`` (``JᵀJ``, ``Jᵀr`` at one set); ``½‖r‖²`` is its negative
log-likelihood at noise level 1. The Gauss–Newton covariance ``(JᵀJ)⁻¹`` at the
optimum is the Laplace approximation (with an optional Gaussian prior on every
parameter).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .noise_model import R2_FLOOR

__all__ = [
    "Fit",
    "least_squares",
    "levenberg_marquardt",
    "laplace_cov",
    "positive_definite",
    "sqrt_cov",
    "sqrt_cov_scaled",
    "laplace_draws",
]

#: Iteration limit of each Levenberg–Marquardt run.
MAX_ITER = 100
#: Default relative cost gain at which a run stops.
FTOL = 1e-12


@dataclass(frozen=True, eq=False)
class Fit:
    """Optimum of a least-squares problem.

    Attributes
    ----------
    theta : ndarray, shape (n_par,)
        Optimum (entries beyond the free ones are zero).
    r : ndarray, shape (N,)
        Whitened residual there.
    JtJ : ndarray, shape (n_free, n_free)
        Normal matrix there, in the fit's coordinates ``θ/scale``.
    scale : ndarray, shape (n_free,)
    converged : bool
        Whether the last Levenberg–Marquardt run stopped on its tolerance (see
        :func:`levenberg_marquardt`) rather than its iteration limit.
    """

    theta: np.ndarray
    r: np.ndarray
    JtJ: np.ndarray
    scale: np.ndarray
    converged: bool

    @property
    def cost(self) -> float:
        """``‖r‖²``."""
        return float(self.r @ self.r)

    def cov(self, s2: float = 1.0, prior_prec: float = 0.0) -> np.ndarray:
        """Laplace covariance of the free parameters (see :func:`laplace_cov`)."""
        return laplace_cov(self.JtJ, s2, prior_prec) * np.outer(self.scale, self.scale)


def least_squares(
    problem,
    theta0: np.ndarray,
    scale: np.ndarray,
    max_iter: int = MAX_ITER,
    ftol: float = FTOL,
    xtol: float = 0.0,
    rounds: int = 10,
) -> Fit:
    """Levenberg–Marquardt from ``theta0``, then re-whitened rounds (see :func:`rewhitened`).

    Parameters
    ----------
    problem
        ``residuals`` and ``normal_equations`` as in the module docstring.
    theta0 : ndarray, shape (n_par,)
        Start; entries beyond ``scale.size`` are held at zero (``log s``).
    scale : ndarray, shape (n_free,)
        Typical magnitude of each free parameter (the fit runs on ``θ/scale``).
    max_iter : int
        Iteration limit of each run.
    ftol, xtol : float
        Tolerances of each run (see :func:`levenberg_marquardt`).
    rounds : int
        Largest number of re-whitened runs.
    """
    n_par, k = theta0.size, scale.size

    def full(u: np.ndarray) -> np.ndarray:
        u = np.atleast_2d(u)
        return np.concatenate([u * scale, np.zeros((u.shape[0], n_par - k))], axis=1)

    def fun(u: np.ndarray) -> np.ndarray:
        return problem.residuals(full(u))[0]

    def normal(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        A, g = problem.normal_equations(full(u)[0])
        return A * np.outer(scale, scale), g * scale

    tol = {"ftol": ftol, "xtol": xtol}
    u, r, JtJ, ok = levenberg_marquardt(fun, normal, theta0[:k] / scale, max_iter, **tol)
    u, r, JtJ, ok = rewhitened(fun, normal, u, r, JtJ, ok, rounds, max_iter, **tol)
    return Fit(full(u)[0], r, JtJ, scale, ok)


def levenberg_marquardt(
    fun, normal, u0, max_iter: int = MAX_ITER, ftol: float = FTOL, xtol: float = 0.0, to_theta=None
):
    """Levenberg–Marquardt on the normal equations.

    ``normal(u)`` returns ``(JᵀJ, Jᵀr)``. A run stops on its tolerance when no step
    lowers the cost, when a step gains at most ``ftol`` of the cost, or when a step is
    at most ``xtol`` of ``‖u‖`` (in the problem's coordinates: ``to_theta(v, point)``
    maps a point or a step of the run's). Returns the optimum, its residual vector,
    ``JᵀJ`` there and whether it stopped on its tolerance (not on ``max_iter``).
    """
    u, r = u0.copy(), fun(u0)
    cost, lam = float(r @ r), 1e-3
    converged = False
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
            converged = True
            break
        u, r, gain = u + step, r_new, cost - c_new
        cost, lam = c_new, max(lam / 10.0, 1e-12)
        if gain <= ftol * cost or (xtol > 0 and _small(step, u, xtol, to_theta)):
            converged = True
            break
    return u, r, normal(u)[0], converged


def _small(step: np.ndarray, u: np.ndarray, xtol: float, to_theta) -> bool:
    """Whether a step is at most ``xtol`` of the parameters (after ``to_theta``)."""
    d, x = (step, u) if to_theta is None else (to_theta(step, False), to_theta(u, True))
    return bool(np.linalg.norm(d) <= xtol * (np.linalg.norm(x) + xtol))


def rewhitened(fun, normal, u, r, JtJ, converged, rounds: int = 10, max_iter: int = MAX_ITER, **tol):
    """Levenberg–Marquardt again in the coordinates whitened by the current ``JᵀJ``.

    On an ill-conditioned dof set (nearly parallel mode shapes: normal matrix of
    condition 1e10 after column scaling) a fit crawls along a curved valley and stops
    well above the optimum. Restarting it with ``u = u₀ + B z``, ``Bᵀ JᵀJ B = I``, makes
    the valley locally isotropic. A round that gains less than 1e-9 of the cost ends
    the loop, so a well-posed fit pays one round. ``tol``: as for
    :func:`levenberg_marquardt`.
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

        def to_u(z, point, base=base, B=B):
            return base + B @ z if point else B @ z

        z, r_new, _, ok = levenberg_marquardt(fz, nz, np.zeros_like(u), max_iter, to_theta=to_u, **tol)
        c_new = float(r_new @ r_new)
        if not c_new < cost:
            converged = converged and ok
            break
        u, r, converged = base + B @ z, r_new, ok
        JtJ = normal(u)[0]
        gained, cost = cost - c_new, c_new
        if gained <= 1e-9 * cost:
            break
    return u, r, JtJ, converged


def laplace_cov(JtJ: np.ndarray, s2: float = 1.0, prior_prec: float = 0.0) -> np.ndarray:
    """Laplace covariance ``s² (JᵀJ)⁻¹``, or ``(JᵀJ/s² + prior_prec·I)⁻¹`` with a prior.

    Without a prior the normal matrix is column-normalised (unit diagonal, well
    conditioned) before its pseudo-inverse.
    """
    if prior_prec == 0.0:
        col = np.sqrt(np.diag(JtJ))
        col = np.where(col > 0, col, 1.0)
        cov = np.linalg.pinv(JtJ / np.outer(col, col), hermitian=True) / np.outer(col, col)
        return cov if s2 == 1.0 else cov * s2
    prec = JtJ / s2 + np.eye(JtJ.shape[0]) * prior_prec
    lam, V = np.linalg.eigh(0.5 * (prec + prec.T))
    cov = (V / lam) @ V.T
    return 0.5 * (cov + cov.T)


def positive_definite(A: np.ndarray) -> bool:
    """Whether the symmetric matrix ``A`` is (numerically) positive definite and finite."""
    if not np.all(np.isfinite(A)):
        return False
    try:
        np.linalg.cholesky(0.5 * (A + A.T))
    except np.linalg.LinAlgError:
        return False
    return True


def sqrt_cov(cov: np.ndarray) -> np.ndarray:
    """A square root ``L`` with ``L Lᵀ = cov`` (symmetric eigen-decomposition, clipped)."""
    cov = 0.5 * (cov + cov.T)
    lam, U = np.linalg.eigh(cov)
    lam = np.clip(lam, lam.max() * 1e-14, None)
    return U * np.sqrt(lam)


def sqrt_cov_scaled(cov: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """Square root of a covariance whose parameters differ in scale by many decades."""
    return scale[:, None] * sqrt_cov(cov / np.outer(scale, scale))


def laplace_draws(theta, cov, rng, n_draws: int, q: float | None = None, n_obs: int = 0):
    """Laplace draws: parameters ``(D, P)`` and squared noise levels ``(D,)``.

    ``θ ~ N(θ̂, cov)``. For an estimated level (``q = Σ|e|²/σ²`` at the optimum, over
    ``n_obs`` real observations) ``s² = 2q/χ²_ν`` with ``ν = n_obs − P`` (the posterior of
    a Gaussian variance under a flat prior on ``log s``), floored at ``R2_FLOOR``; for a
    known level (``q=None``) ``s² = 1``.
    """
    lam, V = np.linalg.eigh(cov)
    A = V * np.sqrt(np.clip(lam, 0.0, None))
    X = theta + rng.standard_normal((n_draws, theta.size)) @ A.T
    if q is None:
        return X, np.ones(n_draws)
    nu = max(n_obs - theta.size, 1)
    return X, np.maximum(2.0 * q / rng.chisquare(nu, n_draws), R2_FLOOR)
