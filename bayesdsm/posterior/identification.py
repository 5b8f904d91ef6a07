"""The result of :func:`bayesdsm.identify`: a frozen wrapper of an ArviZ DataTree."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import _validate as v
from ..model import damping
from .adequacy import Adequacy

__all__ = ["Identification", "load", "store_adequacy"]

_SAMPLE_DIMS = ("chain", "draw")


@dataclass(frozen=True, eq=False)
class Identification:
    """Posterior distribution of the structural matrices identified from an FRF matrix.

    Attributes
    ----------
    idata : xarray.DataTree
        ArviZ 1.x DataTree with groups ``posterior`` (``"C"``, ``"D"``, ``"L_coef"``,
        ``"K"``, ``"M"`` where sampled, dims ``("chain", "draw", "row", "col")``;
        ``L_coef`` has ``("chain", "draw", "order", "row", "col")``; ``"noise_scale"``
        where the relative level was estimated; ``"noise_params"``, dims ``("chain",
        "draw", "noise_param")``, the log-std parameters of another estimated error
        model), ``log_likelihood`` (``"H"``, dims
        ``("chain", "draw", "freq")``: one value per frequency line), ``observed_data``
        (``"H"``, the receptance, dims ``("freq", "row", "col")``) and ``sample_stats``
        (``"lp"``) and, for a result of :func:`bayesdsm.identify`, ``adequacy`` (the
        model check: ``"misfit"`` and ``"rho"`` ``(band, row, col)``, ``"band_lo"``,
        ``"band_hi"`` (Hz); attributes ``adequate``, ``reasons`` (JSON list),
        ``reference``, ``threshold``, ``noise_level``, ``limiting_frequency``, NaN for
        none). Chains are independent emcee ensembles, each ensemble's walkers pooled
        walker after walker (:attr:`method` ``"laplace"``: independent Gaussian draws
        split into chains in the order drawn). Root attributes record the model, likelihood, noise (and
        ``noise_model``, ``noise_model_reason``), convergence and sampler settings.
    """

    idata: object

    # --- convergence -----------------------------------------------------------------
    @property
    def method(self) -> str:
        """How the draws were made: ``"mcmc"`` (emcee) or ``"laplace"``.

        ``"laplace"``: independent Gaussian draws of the Laplace approximation at the
        posterior mode (``identify(..., method="laplace")``), not a sampler's.
        """
        return "laplace" if self.idata.attrs.get("method") == "laplace" else "mcmc"

    @property
    def converged(self) -> bool:
        """R-hat ≤ 1.01 and bulk ESS ≥ the requested minimum (400) for every element.

        For :attr:`method` ``"laplace"`` what the root attribute ``converged_means``
        says (no sampler ran).
        """
        return bool(int(self.idata.attrs["converged"]))

    @property
    def rhat_max(self) -> float:
        """Largest rank-normalised R-hat across independent ensembles, over all elements.

        NaN for ``identify(..., method="laplace")`` (no sampler).
        """
        return float(self.idata.attrs["rhat_max"])

    @property
    def ess_min(self) -> float:
        """Smallest bulk effective sample size over all elements.

        NaN for ``identify(..., method="laplace")`` (no sampler).
        """
        return float(self.idata.attrs["ess_min"])

    @property
    def model(self) -> str:
        """Damping model (``"viscous"``, ``"structural"``, ``"viscous+structural"``, ``"poly"``)."""
        return str(self.idata.attrs["model"])

    @property
    def likelihood(self) -> str:
        """``"frf"`` or ``"dsm"``."""
        return str(self.idata.attrs["likelihood"])

    @property
    def noise_model(self) -> str:
        """The error model used (see :func:`bayesdsm.identify`'s ``noise``).

        ``"given"``, ``"relative"``, ``"absolute"``, ``"mixture"``, ``"smooth"`` or ``"local"``. For a
        tree written before error models were recorded: ``"relative"`` where
        ``noise_scale`` was sampled, else ``"given"``.
        """
        if "noise_model" in self.idata.attrs:
            return str(self.idata.attrs["noise_model"])
        return "relative" if "noise_scale" in self.idata["posterior"].data_vars else "given"

    @property
    def noise_model_reason(self) -> str:
        """Why :attr:`noise_model` was used.

        The block PSIS-LOO comparison (ΔELPD ± SE and Pareto k per candidate) when the
        data chose it, else how it was given.
        """
        return str(self.idata.attrs.get("noise_model_reason", "not recorded"))

    @property
    def var_names(self) -> list[str]:
        """Names of the posterior variables."""
        return list(self.idata["posterior"].data_vars)

    # --- model check -----------------------------------------------------------------
    @property
    def adequacy(self) -> Adequacy | None:
        """The posterior predictive model check of :func:`bayesdsm.identify`.

        ``None`` for a result not made by :func:`bayesdsm.identify` (not checked).
        """
        if "adequacy" not in self.idata.children:
            return None
        g = self.idata["adequacy"]
        a = g.attrs

        def opt(x: float) -> float | None:
            return None if np.isnan(float(x)) else float(x)

        return Adequacy(
            adequate=bool(int(a["adequate"])),
            reasons=tuple(json.loads(a["reasons"])),
            bands=np.stack([g["band_lo"].values, g["band_hi"].values], axis=1),
            misfit=g["misfit"].values,
            rho=g["rho"].values,
            reference=float(a["reference"]),
            threshold=float(a["threshold"]),
            noise_level=opt(a["noise_level"]),
            limiting_frequency=opt(a["limiting_frequency"]),
        )

    @property
    def adequate(self) -> bool:
        """Whether the model explains the data (:attr:`adequacy`); ``False`` when unchecked."""
        a = self.adequacy
        return bool(a is not None and a.adequate)

    @property
    def verdict(self) -> str:
        """One paragraph: adequate or not, and why (what to do)."""
        a = self.adequacy
        if a is None:
            return "Model check: not made; do not take these estimates as credible unchecked."
        if a.adequate:
            return "Model check: adequate (the model explains the data to within the noise)."
        return "Model check: INADEQUATE, estimates not credible: " + "; ".join(a.reasons) + "."

    # --- draws and summaries ---------------------------------------------------------
    def _var(self, name: str):
        if not isinstance(name, str) or name not in self.idata["posterior"].data_vars:
            raise ValueError(f"name must be one of {self.var_names}; received {name!r}")
        return self.idata["posterior"][name]

    def draws(self, name: str) -> np.ndarray:
        """All posterior draws of a variable, shape ``(n_samples, ...)`` (chains stacked)."""
        a = self._var(name).values
        return a.reshape(-1, *a.shape[2:])

    def mean(self, name: str) -> np.ndarray:
        """Posterior mean, shaped like one draw."""
        return self.draws(name).mean(axis=0)

    def interval(self, name: str, prob: float = 0.9) -> tuple[np.ndarray, np.ndarray]:
        """Equal-tailed credible interval ``(lo, hi)`` of probability ``prob``, each like one draw."""
        p = v.probability(prob)
        d = self.draws(name)
        lo, hi = np.quantile(d, [0.5 - 0.5 * p, 0.5 + 0.5 * p], axis=0)
        return lo, hi

    def L(self, freqs: np.ndarray | None = None) -> np.ndarray:
        """Posterior draws of ``L(ω) = Imag S(ω)`` of the damping model (N/m).

        Parameters
        ----------
        freqs : ndarray, shape (n_freq,), optional
            Frequencies in Hz; default the data's lines.

        Returns
        -------
        ndarray, shape (n_samples, n_freq, n, n)
            ``ωC``, ``D``, ``ωC + D`` or ``Σ_p L_coef[p] ω^p`` per draw (ω in rad/s).
        """
        f = self.idata["log_likelihood"]["freq"].values if freqs is None else v.freqs(freqs)
        w = v.omega(np.asarray(f, dtype=float))
        dm = damping.get(self.model)
        return dm.L({b: self.draws(b) for b in dm.names}, w)

    def summary(self, prob: float = 0.9):
        """ArviZ summary table (pandas DataFrame): mean, sd, equal-tailed interval, R-hat, ESS.

        The table opens with the model check's :attr:`verdict` (its index name, and
        ``attrs["verdict"]``).
        """
        import arviz as az

        table = az.summary(self.idata, ci_prob=v.probability(prob), ci_kind="eti")
        table.attrs["verdict"] = self.verdict
        table.index.name = self.verdict
        return table

    def to_netcdf(self, path: str | Path) -> Path:
        """Write the DataTree to a netCDF-4 file (h5netcdf engine); returns the path."""
        path = Path(path)
        self.idata.to_netcdf(path, engine="h5netcdf")
        return path

    def __repr__(self) -> str:
        return (
            f"Identification(adequate={self.adequate}, model={self.model!r}, "
            f"likelihood={self.likelihood!r}, "
            f"variables={self.var_names}, converged={self.converged}, "
            f"rhat_max={self.rhat_max:.4f}, ess_min={self.ess_min:.0f})"
        )


def load(path: str | Path) -> Identification:
    """Read an :class:`Identification` written by :meth:`Identification.to_netcdf`.

    Raises
    ------
    ValueError
        If the file does not exist or was not written by ``to_netcdf``.
    """
    import xarray as xr

    p = Path(v.path(path))
    if not p.is_file():
        raise ValueError(f"path must name an existing file; received {str(path)!r}")
    try:
        tree = xr.open_datatree(p, engine="h5netcdf").load()
        tree.close()  # data are in memory; release the file
    except (OSError, ValueError) as exc:
        raise ValueError(f"path {str(path)!r} is not a netCDF DataTree: {exc}") from exc
    need = {"converged", "rhat_max", "ess_min", "model", "likelihood"}
    if not need <= set(tree.attrs) or "posterior" not in tree.children:
        raise ValueError(f"path {str(path)!r} was not written by Identification.to_netcdf")
    return Identification(tree)


def store_adequacy(tree, adequacy: Adequacy) -> None:
    """Write ``adequacy`` into ``tree`` (group ``adequacy`` and root ``adequate``)."""
    import xarray as xr

    nan = float("nan")
    ds = xr.Dataset(
        {
            "misfit": (("band", "row", "col"), adequacy.misfit),
            "rho": (("band", "row", "col"), adequacy.rho),
            "band_lo": ("band", adequacy.bands[:, 0]),
            "band_hi": ("band", adequacy.bands[:, 1]),
        },
        attrs={
            "adequate": int(adequacy.adequate),
            "reasons": json.dumps(list(adequacy.reasons)),
            "reference": adequacy.reference,
            "threshold": adequacy.threshold,
            "noise_level": nan if adequacy.noise_level is None else adequacy.noise_level,
            "limiting_frequency": nan
            if adequacy.limiting_frequency is None
            else adequacy.limiting_frequency,
            "means": "mean |(H - H_model)/sigma|^2 per band, element; see bayesdsm.posterior.adequacy",
        },
    )
    tree["adequacy"] = xr.DataTree(ds)
    tree.attrs["adequate"] = int(adequacy.adequate)
