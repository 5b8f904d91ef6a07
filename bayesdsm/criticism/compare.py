"""Model comparison by PSIS-LOO on the per-line log-likelihood, and the naming rule.

Threshold: an effect is named only when its model beats the base model by
``ΔELPD > max(4·SE, 4)``. Four standard errors make a false call per comparison rare
(one-sided normal tail ≈ 3·10⁻⁵, so ≈ 3·10⁻⁴ over the ~10 candidate models of one call),
and the absolute floor of 4 follows Sivula, Magnusson & Vehtari (2022, "Uncertainty in
Bayesian leave-one-out cross-validation based model comparison"): below |ΔELPD| ≈ 4 the
normal approximation of the difference is unreliable and its SE is underestimated.
Two models are tied when their own pointwise difference fails the same test; a tie
between a model and a simpler one it nests goes to the simpler one.
"""

from __future__ import annotations

import warnings

import numpy as np

#: Number of standard errors, and absolute ELPD floor, for a clear difference.
N_SE = 4.0
ELPD_FLOOR = 4.0


def loo_pointwise(ll: np.ndarray) -> tuple[np.ndarray, float]:
    """PSIS-LOO ELPD of each line and the largest Pareto k.

    Parameters
    ----------
    ll : ndarray, shape (n_chain, n_draw, n_freq)
        Per-line log-likelihood draws.

    Returns
    -------
    elpd_i : ndarray, shape (n_freq,)
    k_max : float
        Largest Pareto shape; above 0.7 the line's estimate is unreliable (ArviZ's
        warning about it is recorded here instead of raised).
    """
    import arviz as az

    tree = az.from_dict(
        {"posterior": {"_": np.zeros(ll.shape[:2])}, "log_likelihood": {"H": ll}}, dims={"H": ["freq"]}
    )
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.filterwarnings("ignore", message="Estimated shape parameter of Pareto")
        res = az.loo(tree, pointwise=True, var_name="H")
    return np.asarray(res.elpd_i).ravel(), float(np.max(np.asarray(res.pareto_k)))


def delta(elpd_a: np.ndarray, elpd_b: np.ndarray) -> tuple[float, float]:
    """``ΔELPD = Σ (a − b)`` and its standard error ``√(N var(a − b))``."""
    d = elpd_a - elpd_b
    return float(d.sum()), float(np.sqrt(d.size * np.var(d, ddof=1)))


def clear(d: float, se: float) -> bool:
    """Whether a difference ``d ± se`` is clear by the rule of this module."""
    return d > max(N_SE * se, ELPD_FLOOR)
