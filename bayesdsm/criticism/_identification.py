"""Posterior draws of a criticism model as an ArviZ DataTree, behind the contract's interface.

Stand-in for :class:`bayesdsm.Identification` (posterior branch) with the same fields
and methods; the draws come from the Laplace approximation of each model, split into
four pseudo-chains of independent draws.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import _validate as v

N_CHAIN = 4


@dataclass(frozen=True, eq=False)
class LaplaceIdentification:
    """Posterior of one model: ``idata`` with groups ``posterior`` and ``log_likelihood``.

    Attributes
    ----------
    idata : xarray.DataTree
        ``posterior`` holds ``"M"``, ``"K"``, ``"C"`` (dims chain, draw, row, col) and the
        effect's variables; ``log_likelihood`` holds ``"H"`` (chain, draw, freq).
    model : str
        The effect the model adds to the viscous base (``"none"`` for the base).
    method : str
        ``"laplace"``: draws from the Gauss–Newton approximation at the optimum.
    """

    idata: object
    model: str
    method: str = "laplace"

    def draws(self, name: str) -> np.ndarray:
        """Draws of ``name`` flattened over chains, shape ``(n_samples, ...)``."""
        names = list(self.idata["posterior"].data_vars)
        v.choice("name", name, names)
        a = np.asarray(self.idata["posterior"][name])
        return a.reshape((-1,) + a.shape[2:])

    def mean(self, name: str) -> np.ndarray:
        """Posterior mean of ``name``."""
        return self.draws(name).mean(axis=0)

    def interval(self, name: str, prob: float = 0.9) -> tuple[np.ndarray, np.ndarray]:
        """Equal-tailed interval of probability ``prob``: ``(lo, hi)``, each like one draw."""
        p = v.probability(prob)
        d = self.draws(name)
        lo, hi = np.quantile(d, [(1 - p) / 2, (1 + p) / 2], axis=0)
        return lo, hi

    @property
    def converged(self) -> bool:
        """Independent draws: converged when R-hat < 1.01 (as it should be)."""
        return bool(self.rhat_max < 1.01)

    @property
    def rhat_max(self) -> float:
        """Largest rank-normalised R-hat over the matrix variables."""
        import arviz as az

        r = az.rhat(self.idata, var_names=["M", "K", "C"])
        return float(max(np.nanmax(np.asarray(r["posterior"][k])) for k in ("M", "K", "C")))

    @property
    def ess_min(self) -> float:
        """Smallest bulk effective sample size over the matrix variables."""
        import arviz as az

        e = az.ess(self.idata, var_names=["M", "K", "C"])
        return float(min(np.nanmin(np.asarray(e["posterior"][k])) for k in ("M", "K", "C")))

    def summary(self):
        """ArviZ summary table (pandas DataFrame) of the posterior."""
        import arviz as az

        return az.summary(self.idata)

    def to_netcdf(self, path) -> None:
        """Write the DataTree to netCDF (h5netcdf engine)."""
        self.idata.to_netcdf(path, engine="h5netcdf")


def build(model: str, posterior: dict[str, np.ndarray], ll: np.ndarray, freqs: np.ndarray,
          n: int) -> LaplaceIdentification:
    """Assemble the DataTree from flat draws ``(D, ...)`` and per-line log-likelihood ``(D, F)``."""
    import arviz as az

    D = ll.shape[0]
    nd = D // N_CHAIN

    def shape(a: np.ndarray) -> np.ndarray:
        return np.asarray(a)[: N_CHAIN * nd].reshape((N_CHAIN, nd) + np.shape(a)[1:])

    post = {k: shape(a) for k, a in posterior.items()}
    dims = {k: ["row", "col"] for k, a in posterior.items() if np.ndim(a) == 3}
    dims["H"] = ["freq"]
    tree = az.from_dict({"posterior": post, "log_likelihood": {"H": shape(ll)}},
                        coords={"freq": freqs, "row": np.arange(n), "col": np.arange(n)},
                        dims=dims)
    return LaplaceIdentification(idata=tree, model=model)
