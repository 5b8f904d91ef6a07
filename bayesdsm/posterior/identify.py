"""``bayesdsm.identify``: posterior distributions of the damping (and K, M) by emcee."""

from __future__ import annotations

import warnings

import numpy as np

from .. import _validate as v
from .._linalg import inv
from .._prepare import damping_count, prepare
from ..dsm import fit_stiffness
from ..errors import ConvergenceWarning, ModelInadequacyWarning
from ..model import damping
from ..model.datatree import build
from ..model.layout import Layout
from ..propagation import dsm_data
from ..types import DAMPING_MODELS
from .adequacy import check
from .estimate_likelihood import check_estimate, from_measurement
from .identification import Identification, store_adequacy
from .laplace import dsm_mode, frf_mode
from .likelihood import DSMLikelihood, FRFLikelihood
from .sampler import RHAT_MAX, run_ensembles, sampler_options
from .start import modal_start

__all__ = ["identify"]

LIKELIHOODS = ("frf", "dsm")
_CHUNK = 256  # parameter sets per batch when computing the pointwise log-likelihood


def identify(
    H: np.ndarray,
    freqs: np.ndarray,
    *,
    kind: str = "receptance",
    model: str = "viscous",
    likelihood: str = "frf",
    noise: object = None,
    order: int | None = None,
    seed: object = None,
    progress: bool = False,
    **sampler: object,
) -> Identification:
    """Posterior distribution of the damping matrix (and K, M) of a measured FRF matrix.

    Parameters
    ----------
    H : ndarray, shape (n_freq, n, n), complex
        Measured FRF matrix, convention ``exp(+jωt)``: ``H = (K − ω²M + jL(ω))⁻¹`` for
        receptance. A conjugated FRF flips the sign of L and violates the PSD prior.
    freqs : ndarray, shape (n_freq,)
        Frequencies in Hz, strictly increasing, > 0.
    kind : {"receptance", "mobility", "accelerance"}
        Units of ``H``; converted to receptance by ``(jω)^-p``.
    model : {"viscous", "structural", "viscous+structural", "poly"}
        ``L(ω) = ωC``, ``D``, ``ωC + D`` or ``Σ_{p=0}^{order} L_coef[p] ω^p`` (ω in rad/s).
    likelihood : {"frf", "dsm"}
        ``"frf"``: complex Gaussian on the measured receptance with ``K``, ``M`` and the
        damping as parameters (priors: flat on every element of the symmetric matrices,
        ``M`` positive definite, ``L(ω)`` positive semidefinite on the band).
        ``"dsm"``: Gaussian on the symmetrised ``Imag H⁻¹`` of every line, variance
        propagated to first order (``δS = −S δH S``); damping only, flat prior, so the
        posterior is exactly Gaussian when the noise is known.
    noise : None, float or array
        ``None``: the relative noise level ``s`` (std ``s·|H|``) is a parameter (flat
        prior on ``log s``; ``"noise_scale"`` in the posterior). A float ``r``: complex
        noise of std ``r·|H|`` per element and line. An array broadcastable to ``H``:
        absolute standard deviations in the units of ``kind``.
    order : int, optional
        Polynomial order; required for, and only for, ``model="poly"``.
    seed : int or numpy.random.Generator, optional
        Source of all randomness; the same seed gives bit-identical results.
    progress : bool
        Show a progress bar.
    **sampler
        ``n_walkers`` (even; default max(32, min(2·n_par + 2, n_par + 34))),
        ``n_ensembles`` (4), ``max_steps`` (20000 per ensemble), ``min_ess`` (400),
        ``max_draws`` (kept per chain, 1000).

    Returns
    -------
    Identification
        Posterior draws in an ArviZ DataTree, with convergence diagnostics.

    Warns
    -----
    ConvergenceWarning
        If R-hat > 1.01 or bulk ESS < ``min_ess`` for some element after ``max_steps``.

    Raises
    ------
    ValueError, TypeError
        For malformed or singular ``H``, a bad frequency grid, unknown options or
        sampler arguments, before any work.
    """
    v.choice("model", model, DAMPING_MODELS)
    v.choice("likelihood", likelihood, LIKELIHOODS)
    p = v.order(order, model == "poly")
    if not isinstance(progress, bool):
        raise TypeError(f"progress must be a bool; received {progress!r}")
    gen = v.rng(seed)
    meas = prepare(H, freqs, kind=kind, noise=noise, n_damping=damping_count(model, p))
    Hr, f, w = meas.receptance, meas.freqs, meas.omega
    sigma0 = meas.noise_template()
    # From here on: validated receptance Hr (n_freq, n, n), f (Hz), w (rad/s), sigma0.

    dm = damping.get(model)
    blocks = dm.blocks(p)
    if likelihood == "frf":
        blocks = [("K", 1), ("M", 1), *blocks]
    layout = Layout(Hr.shape[-1], tuple(blocks), noise is None)
    opts = sampler_options(sampler, layout.n_par)

    start = fit_stiffness(inv(Hr), f, model, p)
    if likelihood == "frf":
        # An FRFEstimate: its row covariance, thinned lines and window bias (estlik).
        lik = from_measurement(meas, layout, dm.psd_lines(w)) or FRFLikelihood(
            Hr, w, sigma0, layout, dm.psd_lines(w)
        )
        theta_hat, root = _best_frf_mode(
            lik, layout, [_start_matrices(start, dm), modal_start(Hr, w, blocks)]
        )
        if not np.isfinite(lik(theta_hat))[0]:
            # The unconstrained least-squares optimum lies outside the prior. Net negative
            # damping (a conjugated FRF, a reversed channel) is refused; otherwise (noise
            # pulls a PSD damping slightly off the cone) the walkers are centred on the
            # optimum's projection onto the support.
            mats = layout.unpack(theta_hat)
            log_scale = mats.pop("log_scale", None)
            if dm.net(mats, w) <= 0:
                raise ValueError(
                    "the least-squares fit of H has net negative damping (trace of L(ω) "
                    "<= 0 on the band), which the passivity prior excludes: is H "
                    "conjugated (the other sign convention) or a channel reversed? See "
                    "bayesdsm.diagnose"
                )
            theta_hat = layout.pack(
                damping.project(mats), None if log_scale is None else float(log_scale)
            )
    else:
        y, var = dsm_data(Hr, sigma0)
        lik = DSMLikelihood(y, var, w, layout, model, p)
        theta_hat, root = dsm_mode(lik)

    seedseq = np.random.SeedSequence(int(gen.integers(0, 2**63)))
    run = run_ensembles(lik, theta_hat, root, seedseq, opts, progress)
    converged = bool(run.rhat.max() <= RHAT_MAX and run.ess.min() >= opts["min_ess"])
    if not converged:
        warnings.warn(
            f"identify did not converge in {run.n_steps} steps per ensemble: R-hat max "
            f"{run.rhat.max():.4f} (need <= {RHAT_MAX}), bulk ESS min {run.ess.min():.0f} "
            f"(need >= {opts['min_ess']}); raise max_steps or n_walkers",
            ConvergenceWarning,
            stacklevel=2,
        )
    tree = _datatree(run, lik, layout, Hr, f, converged)
    tree.attrs.update(
        {
            "model": model,
            "likelihood": likelihood,
            "kind": kind,
            "noise": meas.describe_noise(),
            "order": -1 if p is None else p,
            "converged": int(converged),
            "rhat_max": float(run.rhat.max()),
            "ess_min": float(run.ess.min()),
            "min_ess": opts["min_ess"],
            "n_steps": run.n_steps,
            "burn": run.burn,
            "thin": run.thin,
            "tau": run.tau,
            "n_walkers": opts["n_walkers"],
            "n_ensembles": opts["n_ensembles"],
            "acceptance": run.acceptance,
            "convention": "exp(+jwt); H = (K - w^2 M + j L(w))^-1; L = Imag H^-1 PSD; w in rad/s",
            "chains": "independent emcee ensembles; walkers of one ensemble pooled walker-major",
        }
    )
    if meas.row_cov is not None and likelihood == "frf":  # judged on the estimate's covariance
        adequacy = check_estimate(run.theta, lik, theta_hat, Hr, f, sigma0, model)
    else:
        adequacy = _check(run, layout, start, theta_hat, likelihood, Hr, f, sigma0, model, noise)
    store_adequacy(tree, adequacy)
    if not adequacy.adequate:
        warnings.warn(
            "the identified model does not explain the data, so its estimates are not "
            "credible: " + "; ".join(adequacy.reasons),
            ModelInadequacyWarning,
            stacklevel=2,
        )
    return Identification(tree)


def _check(run, layout: Layout, start, theta_hat, likelihood: str, Hr, f, sigma0, model, noise):
    """The posterior predictive check (:func:`.adequacy.check`) of the run's draws.

    The FRF likelihood is checked at its mode ``theta_hat``, the DSM likelihood at its
    posterior mean with the DSM fit's K, M (it samples the damping only).
    """
    mats = {k: a.reshape(-1, *a.shape[2:]) for k, a in layout.unpack(run.theta).items()}
    log_s = mats.pop("log_scale", None)
    mats.setdefault("K", start.K)
    mats.setdefault("M", start.M)
    level = None if log_s is None else float(np.mean(np.exp(log_s)))
    frf = likelihood == "frf"
    point = layout.unpack(theta_hat) if frf else None
    return check(Hr, f, sigma0, mats, model, level, noise is not None, point, judge_misfit=frf)


def _best_frf_mode(lik: FRFLikelihood, layout: Layout, starts: list) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares FRF fit from each start; the best optimum inside the prior's support.

    ``starts``: dicts of matrices (``None`` entries skipped). Optima inside the support
    are preferred to those outside; among them, the lowest misfit wins (the first
    start on a tie).
    """
    best = None
    for mats in starts:
        if mats is None:
            continue
        theta_hat, root = frf_mode(lik, layout.pack(damping.project(mats)))
        key = (not bool(np.isfinite(lik(theta_hat))[0]), float(np.sum(lik.residuals(theta_hat) ** 2)))
        if best is None or key < best[0]:
            best = (key, theta_hat, root)
    return best[1], best[2]


def _start_matrices(start, dm: damping.DampingModel) -> dict[str, np.ndarray]:
    """The DSM estimate's K, M and damping blocks (projected by ``_best_frf_mode``)."""
    return {"K": start.K, "M": start.M, **dm.fields(start)}


def _datatree(run, lik, layout: Layout, Hr: np.ndarray, f: np.ndarray, converged: bool):
    E, N, d = run.theta.shape
    flat = run.theta.reshape(-1, d)
    mats = layout.unpack(run.theta)
    post = {name: mats[name] for name, _ in layout.blocks}
    if layout.log_scale:
        post["noise_scale"] = np.exp(mats["log_scale"])
    ll = np.concatenate([lik.pointwise(flat[i : i + _CHUNK]) for i in range(0, flat.shape[0], _CHUNK)])
    return build(
        post, ll.reshape(E, N, -1), f, method="emcee", converged=converged, lp=run.lp, observed=Hr
    )
