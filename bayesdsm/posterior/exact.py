"""The exact posterior of the DSM-domain likelihood for its linear damping models.

The model ``y_kt = Σ_p X_kp β_pt + ε_kt`` with ``ε_kt ~ N(0, s² V_kt)`` (independent,
``V`` known) is linear in ``β``; with a flat prior each element ``t`` has

* known noise (``s = 1``): ``β_t | y ~ N(β̂_t, A_t⁻¹)``, ``A_t = Σ_k x_k x_kᵀ / V_kt``,
  ``β̂_t = A_t⁻¹ Σ_k x_k y_kt / V_kt``;
* unknown ``s`` (flat prior on ``log s``): ``β | y`` is multivariate Student-t with
  ``ν = N − P·T`` degrees of freedom, location ``β̂`` and scale ``(Q_min/ν) A⁻¹``
  (``N`` observations, ``Q_min`` the minimum weighted residual sum of squares), whose
  covariance is ``Q_min/(ν − 2) · A⁻¹``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["ExactPosterior", "exact_posterior"]


@dataclass(frozen=True, eq=False)
class ExactPosterior:
    """Exact posterior of the regression coefficients, element by element.

    Attributes
    ----------
    mean : ndarray, shape (P, T)
        Posterior mean of coefficient ``p`` of upper-triangle element ``t``.
    cov : ndarray, shape (T, P, P)
        Posterior covariance of each element's coefficients.
    dof : float
        Student-t degrees of freedom (``inf`` for known noise: Gaussian).
    scale_hat : float
        ``√(Q_min/ν)``, the estimated relative noise level (1.0 for known noise).
    """

    mean: np.ndarray
    cov: np.ndarray
    dof: float
    scale_hat: float

    @property
    def sd(self) -> np.ndarray:
        """Posterior standard deviations, shape (P, T)."""
        return np.sqrt(np.diagonal(self.cov, axis1=-2, axis2=-1)).T

    def interval(self, prob: float = 0.9) -> tuple[np.ndarray, np.ndarray]:
        """Equal-tailed marginal interval ``(lo, hi)``, each (P, T)."""
        from scipy import stats

        q = 0.5 + 0.5 * prob
        if np.isinf(self.dof):
            half = stats.norm.ppf(q) * self.sd
        else:
            half = stats.t.ppf(q, self.dof) * self.sd * np.sqrt((self.dof - 2) / self.dof)
        return self.mean - half, self.mean + half


def exact_posterior(X: np.ndarray, y: np.ndarray, var: np.ndarray, known: bool) -> ExactPosterior:
    """Exact posterior of ``y = X β + ε``, ``ε ~ N(0, s²·var)``, flat priors.

    Parameters
    ----------
    X : ndarray, shape (n_freq, P)
        Regression basis.
    y, var : ndarray, shape (n_freq, T)
        Data and (relative, when ``known`` is False) variances.
    known : bool
        Noise level known (``s = 1``) or a parameter with a flat prior on ``log s``.
    """
    wts = 1.0 / var  # (F, T)
    A = np.einsum("kp,kq,kt->tpq", X, X, wts)  # (T, P, P)
    b = np.einsum("kp,kt->tp", X, y * wts)  # (T, P)
    cov = np.linalg.inv(A)
    mean = np.einsum("tpq,tq->tp", cov, b).T  # (P, T)
    if known:
        return ExactPosterior(mean, cov, np.inf, 1.0)
    q_min = float(np.sum((y - X @ mean) ** 2 * wts))
    nu = y.size - mean.size
    return ExactPosterior(mean, cov * q_min / (nu - 2), float(nu), float(np.sqrt(q_min / nu)))
