"""Posterior draws of a criticism model as a :class:`bayesdsm.Identification`.

The draws come from the Laplace approximation of each model (independent draws, split
into four chains so that R-hat and ESS are computed as for emcee output). The
DataTree's root attributes say so: ``method = "laplace"``, ``effect`` the effect the
model adds to the viscous base.
"""

from __future__ import annotations

import numpy as np

from ..posterior import Identification

N_CHAIN = 4

#: Damping model (``identify``'s vocabulary) of each criticism model's structure.
_DAMPING = {"structural_damping": "viscous+structural", "frequency_dependent_damping": "poly"}


def build(
    effect: str, posterior: dict[str, np.ndarray], ll: np.ndarray, freqs: np.ndarray, n: int, noise: str
) -> Identification:
    """Assemble the Identification from flat draws ``(D, ...)`` and log-likelihood ``(D, F)``."""
    import arviz as az

    nd = ll.shape[0] // N_CHAIN

    def shape(a: np.ndarray) -> np.ndarray:
        return np.asarray(a)[: N_CHAIN * nd].reshape((N_CHAIN, nd) + np.shape(a)[1:])

    post = {k: shape(a) for k, a in posterior.items()}
    dims = {k: ["row", "col"] for k, a in posterior.items() if np.ndim(a) == 3}
    dims.update({k: ["row"] for k, a in posterior.items() if np.ndim(a) == 2})
    dims.update({k: ["order", "row", "col"] for k, a in posterior.items() if np.ndim(a) == 4})
    dims["H"] = ["freq"]
    tree = az.from_dict(
        {"posterior": post, "log_likelihood": {"H": shape(ll)}},
        coords={"freq": freqs, "row": np.arange(n), "col": np.arange(n), "order": np.arange(3)},
        dims=dims,
    )
    mats = ["M", "K", "C"]
    rhat = az.rhat(tree["posterior"].to_dataset()[mats])
    ess = az.ess(tree["posterior"].to_dataset()[mats])
    rhat_max = float(max(np.nanmax(np.asarray(rhat[k])) for k in mats))
    ess_min = float(min(np.nanmin(np.asarray(ess[k])) for k in mats))
    tree.attrs.update(
        {
            "model": _DAMPING.get(effect, "viscous"),
            "likelihood": "frf",
            "kind": "receptance",
            "noise": noise,
            "effect": effect,
            "method": "laplace",
            # Independent draws have no Markov chain to converge: R-hat and ESS are reported
            # as computed (they fluctuate about 1 and the number of draws).
            "converged": 1,
            "rhat_max": rhat_max,
            "ess_min": ess_min,
            "convention": "exp(+jwt); H = (K - w^2 M + j L(w))^-1; L = Imag H^-1 PSD; w in rad/s",
            "chains": "independent Laplace (Gauss-Newton) draws split into 4 chains",
        }
    )
    return Identification(tree)
