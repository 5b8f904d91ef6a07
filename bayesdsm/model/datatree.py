"""One DataTree builder for posterior draws: emcee chains or Laplace draws.

Groups: ``posterior`` (each variable ``(chain, draw, ...)``, dims by its rank:
``(row, col)`` for a matrix, ``(row,)`` for a vector, ``(order, row, col)`` for
``L_coef``), ``log_likelihood`` (``"H"``, ``(chain, draw, freq)``), and where given
``sample_stats`` (``"lp"``) and ``observed_data`` (``"H"``, ``(freq, row, col)``). Root
attributes: ``method`` (``"emcee"`` or ``"laplace"``), ``converged`` (0 or 1) and
``converged_means`` (what ``converged`` certifies for that method), plus the caller's.
"""

from __future__ import annotations

import numpy as np

__all__ = ["build", "CONVERGED_MEANS", "N_CHAIN"]

#: What ``converged`` certifies, by method.
CONVERGED_MEANS = {
    "emcee": "R-hat <= 1.01 and bulk ESS >= min_ess for every element",
    "laplace": (
        "the least-squares fit stopped on its tolerance (not its iteration limit) and the "
        "posterior precision (Gauss-Newton Hessian plus prior) is positive definite"
    ),
}
#: Chains Laplace draws are split into (so that R-hat and ESS compute as for emcee).
N_CHAIN = 4

_DIMS = {1: ["row"], 2: ["row", "col"], 3: ["order", "row", "col"]}


def build(
    posterior: dict[str, np.ndarray],
    log_lik: np.ndarray,
    freqs: np.ndarray,
    *,
    method: str,
    converged: bool,
    lp: np.ndarray | None = None,
    observed: np.ndarray | None = None,
    attrs: dict | None = None,
):
    """The DataTree of draws ``posterior[name]`` of shape ``(n_chain, n_draw, ...)``.

    Parameters
    ----------
    posterior : dict of str to ndarray
        Draws per variable, chains first; a flat ``(n_draw, ...)`` array with
        ``method="laplace"`` is split into :data:`N_CHAIN` chains.
    log_lik : ndarray, shape (n_chain, n_draw, n_freq) (or flat, as ``posterior``)
        Log-likelihood of each draw per line.
    freqs : ndarray, shape (n_freq,)
        Lines (Hz).
    method : {"emcee", "laplace"}
        How the draws were made.
    converged : bool
        See :data:`CONVERGED_MEANS`.
    lp : ndarray, shape (n_chain, n_draw), optional
        Log-posterior of each draw.
    observed : ndarray, shape (n_freq, n, n), optional
        The receptance the draws explain.
    attrs : dict, optional
        Further root attributes.
    """
    import arviz as az

    if method == "laplace" and log_lik.ndim == 2:
        nd = log_lik.shape[0] // N_CHAIN

        def split(a: np.ndarray) -> np.ndarray:
            return np.asarray(a)[: N_CHAIN * nd].reshape((N_CHAIN, nd) + np.shape(a)[1:])

        posterior = {k: split(a) for k, a in posterior.items()}
        log_lik = split(log_lik)
    dims = {k: _DIMS[a.ndim - 2] for k, a in posterior.items() if a.ndim > 2}
    dims["H"] = ["freq"]
    n = next(a.shape[-1] for a in posterior.values() if a.ndim > 2)
    coords = {"row": np.arange(n), "col": np.arange(n), "freq": freqs}
    orders = [a.shape[2] for a in posterior.values() if a.ndim == 5]
    if orders:
        coords["order"] = np.arange(orders[0])
    groups = {"posterior": posterior, "log_likelihood": {"H": log_lik}}
    if lp is not None:
        groups["sample_stats"] = {"lp": lp}
    tree = az.from_dict(groups, coords=coords, dims=dims)
    if observed is not None:
        obs = az.from_dict(
            {"observed_data": {"H": observed}}, coords=coords, dims={"H": ["freq", "row", "col"]}
        )
        tree["observed_data"] = obs["observed_data"]
    if method == "laplace":
        tree.attrs.update(_rhat_ess(tree, [k for k, a in posterior.items() if a.ndim == 4]))
    tree.attrs.update(
        {"method": method, "converged": int(converged), "converged_means": CONVERGED_MEANS[method]}
    )
    tree.attrs.update(attrs or {})
    return tree


def _rhat_ess(tree, mats: list[str]) -> dict:
    """Largest R-hat and smallest bulk ESS over the matrices ``mats``.

    For independent draws they fluctuate about 1 and the number of draws.
    """
    import arviz as az

    ds = tree["posterior"].to_dataset()[mats]
    rhat, ess = az.rhat(ds), az.ess(ds)
    return {
        "rhat_max": float(max(np.nanmax(np.asarray(rhat[k])) for k in mats)),
        "ess_min": float(min(np.nanmin(np.asarray(ess[k])) for k in mats)),
    }
