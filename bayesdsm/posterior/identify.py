"""``bayesdsm.identify``: posterior distributions of the damping (and K, M) by emcee.

``method="laplace"``: the Laplace approximation at the posterior mode instead
(:func:`bayesdsm.posterior.laplace.laplace_draws`), for many fits on a loaded machine.

Where the noise is unknown (``noise=None``) the error model is chosen by the data
(:mod:`bayesdsm.posterior.noise_choice`); a name forces one; a float or an array gives
the noise (``"given"``).
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Mapping

import numpy as np

from .. import _validate as v
from .._linalg import inv
from .._prepare import Measurement, damping_count, min_lines, prepare
from ..dsm import fit_stiffness
from ..errors import ConvergenceWarning, ModelInadequacyWarning
from ..model import damping
from ..model.datatree import build
from ..model.forward import unwindow
from ..model.layout import Layout
from ..propagation import dsm_data
from ..types import DAMPING_MODELS
from .adequacy import check
from .estimate_likelihood import check_estimate, from_measurement
from .identification import Identification, store_adequacy
from .laplace import LAPLACE_OPTIONS, dsm_mode, laplace_draws
from .leakage import leakage_mode
from .likelihood import DSMLikelihood, FRFLikelihood
from .noise_choice import NOISE_MODELS, Candidate, error_mode, frf_fit, local_mode, select
from .prior import Prior, check_prior, log_posterior, posterior_mode
from .sampler import RHAT_MAX, SAMPLER_DEFAULTS, run_ensembles, sampler_options
from .start import modal_start
from .window_bias import hann_mode

__all__ = ["identify", "NOISE_MODELS", "SETTINGS", "METHODS"]

LIKELIHOODS = ("frf", "dsm")
#: Values of ``method``: emcee's sampler, or the Laplace approximation at the mode.
METHODS = ("mcmc", "laplace")
#: What ``converged`` certifies for ``method="laplace"`` (the root attribute
#: ``converged_means``).
LAPLACE_CONVERGED = (
    "method='laplace' (no sampler; R-hat and ESS not applicable): every requested draw "
    "of the Gaussian at the mode was found inside the prior's support"
)
#: Keys of ``settings`` (as :func:`bayesdsm.criticize`).
SETTINGS = ("exponential_window_tau_s",)
_CHUNK = 256  # parameter sets per batch when computing the pointwise log-likelihood


def identify(
    H: np.ndarray,
    freqs: np.ndarray | None = None,
    *,
    band: tuple[float, float] | None = None,
    settings: Mapping | None = None,
    kind: str = "receptance",
    model: str = "viscous",
    likelihood: str = "frf",
    noise: object = None,
    order: int | None = None,
    seed: object = None,
    progress: bool = False,
    prior: Prior | None = None,
    method: str = "mcmc",
    **sampler: object,
) -> Identification:
    """Posterior distribution of the damping matrix (and K, M) of a measured FRF matrix.

    Parameters
    ----------
    H : ndarray, shape (n_freq, n, n), complex, or FRFData
        Measured FRF matrix, convention ``exp(+jωt)``: ``H = (K − ω²M + jL(ω))⁻¹`` for
        receptance. A conjugated FRF flips the sign of L and violates the PSD prior.
        An :class:`bayesdsm.io.FRFData` gives ``freqs`` and ``kind`` too; one that
        carries the multiple ``coherence`` of a single test (no element filled by
        reciprocity) gives, with ``noise=None``, the H1 error variances
        ``(1 − γ²_o)/γ²_o · ‖H_o‖² / n_averages`` (exact for uncorrelated references of
        equal spectra; :mod:`bayesdsm._coherence_noise`) with a sampled scale, as an
        estimate's covariance (``noise_model`` ``"estimate"``).
    freqs : ndarray, shape (n_freq,), optional
        Frequencies in Hz, strictly increasing, > 0; ``None`` only with an ``FRFData``.
    band : (float, float), optional
        ``(f_lo, f_hi)`` in Hz: only the lines with ``f_lo <= f <= f_hi`` are used.
    settings : dict, optional
        ``{"exponential_window_tau_s": τ}``: the records were multiplied by a known
        exponential window ``e^{−t/τ}`` (an impact test); the model is evaluated at
        ``s = 1/τ + jω``, so the posterior is of the structure's own M, K, C, as in
        :func:`bayesdsm.criticize`. Needs ``model="viscous"`` and ``likelihood="frf"``.
        An :class:`~bayesdsm.testsim.FRFEstimate` whose response window is
        ``("exponential", τ)`` sets it itself. Windowed mobility or accelerance is
        ``s^p H(s)`` and is converted to receptance by ``s^{−p}``.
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
    noise : None, str, float or array
        ``None``: unknown; every error model of :data:`NOISE_MODELS` (but ``"hann"``)
        is fitted and the data choose one by block PSIS-LOO (:mod:`bayesdsm.posterior.noise_choice`;
        ``likelihood="dsm"``: relative only). A name forces that model (see
        :mod:`bayesdsm.model.error_models`; ``|H|`` is the data's; priors flat on the
        log parameters in a wide box):

        - ``"relative"``: std ``s·|H|``, ``s`` sampled (``"noise_scale"``);
        - ``"absolute"``: ``a_ij`` per element (pair-shared), constant in frequency;
        - ``"smooth"``: per output channel, ``log σ`` a quadratic in ``log f``;
        - ``"mixture"``: ``√(σ_i(f)² + r²|H_ij|²)``, the smooth level plus a relative part;
        - ``"local"``: ``σ²`` the local mean of the squared residuals over 9 lines, a
          plug-in estimate then treated as given (its own uncertainty not propagated);
        - ``"row"``: ``√(σ_i(f)² + r_i² mean_l |Δf ∂H_il/∂f|²)``, the smooth level plus
          each output row's leakage (an H1 estimate of a MIMO random test);
        - ``"leakage"``: the rows of each column correlated, ``Σ(f) = diag σ_i² +
          R D Dᴴ R/n`` with ``D = Δf ∂H/∂f`` (:mod:`bayesdsm.posterior.leakage`), ``η``
          a plug-in, its scale sampled (``"noise_scale"``);
        - ``"hann"``: the mixture about the model seen through a Hann window of record
          length ``T``, ``log T`` sampled (:mod:`bayesdsm.posterior.window_bias`);
          viscous model only, fitted only when named (slow to sample).

        The parameters of ``"absolute"``, ``"smooth"``, ``"mixture"``, ``"row"`` and
        ``"hann"`` (``log T`` last) are sampled as
        ``"noise_params"``. A float ``r``: complex noise of std ``r·|H|`` per element and
        line. An array broadcastable to ``H``: absolute standard deviations in the
        units of ``kind`` (both ``"given"``).
    order : int, optional
        Polynomial order; required for, and only for, ``model="poly"``.
    seed : int or numpy.random.Generator, optional
        Source of all randomness; the same seed gives bit-identical results.
    progress : bool
        Show a progress bar.
    prior : Prior, optional
        A proper, weakly informative prior (:class:`bayesdsm.Prior`: Wishart on ``M``,
        ``K`` and the damping blocks around reference matrices, log-normal on the
        noise scale), with ``likelihood="frf"`` and a linear damping model. The
        sampler's start is then the posterior mode under it and emcee draws from
        likelihood × prior; the ``log_likelihood`` group stays the likelihood's.
        ``None`` (default): the flat prior above, results unchanged.
    method : {"mcmc", "laplace"}
        ``"mcmc"`` (default): emcee draws from the posterior (``**sampler``).
        ``"laplace"``: no sampler; independent draws of the Laplace approximation at
        the posterior mode, ``N(θ̂, Σ)``, the mode and covariance the sampler starts
        from (FRF likelihood: the Gauss–Newton covariance at the least-squares mode,
        with the prior's curvature where ``prior`` is given; ``likelihood="dsm"``: the
        exact Gaussian posterior, so with known noise the draws are of the exact
        posterior), truncated to the prior's support (``M`` positive definite,
        ``L(ω)`` PSD, an error model's box) by rejection. The error model, its choice
        and the model check are as for ``"mcmc"``; ``rhat_max`` and ``ess_min`` are
        NaN (the draws are independent), and the root attribute ``laplace_inside``
        is the fraction of Gaussian draws inside the support. A Gaussian at the mode
        is the posterior's shape only where the data are informative: near a bound of
        the support (an undamped rigid-body mode) or with few lines it is not.
    **sampler
        ``n_walkers`` (even; default max(32, min(2·n_par + 2, n_par + 34)); raised to
        ``n_par + 2`` where the chosen error model needs it), ``n_ensembles`` (4),
        ``max_steps`` (20000 per ensemble), ``min_ess`` (400), ``max_draws`` (kept
        per chain, 1000). With ``method="laplace"`` only ``n_ensembles`` (the chains
        the draws are split into) and ``max_draws`` (draws per chain): 4 × 1000 draws
        by default.

    Returns
    -------
    Identification
        Posterior draws in an ArviZ DataTree, with convergence diagnostics;
        ``noise_model`` and ``noise_model_reason`` say which error model was used and
        why; ``method`` how the draws were made.

    Warns
    -----
    ConvergenceWarning
        If R-hat > 1.01 or bulk ESS < ``min_ess`` for some element after ``max_steps``;
        with ``method="laplace"``, if fewer than the requested draws fell inside the
        prior's support (fewer than 1 in 8 of the Gaussian's).

    Raises
    ------
    ValueError, TypeError
        For malformed or singular ``H``, a bad frequency grid, ``band``, ``settings``
        or ``method``, unknown options or sampler arguments (with
        ``method="laplace"``: any but ``n_ensembles`` and ``max_draws``), before any
        work. With ``method="laplace"``, ``ValueError`` also if fewer than 2 draws per
        chain fall inside the prior's support.
    SamplerError
        If the mode or its covariance is not finite (either method).
    """
    v.choice("model", model, DAMPING_MODELS)
    v.choice("method", method, METHODS)
    laplace = method == "laplace"
    _laplace_options(sampler, laplace)
    v.choice("likelihood", likelihood, LIKELIHOODS)
    p = v.order(order, model == "poly")
    if not isinstance(progress, bool):
        raise TypeError(f"progress must be a bool; received {progress!r}")
    gen = v.rng(seed)
    forced, noise_arg = _noise_name(noise, likelihood)
    decay = _decay(_estimate_window(H, settings), model, likelihood)
    lims = _band(band)
    n_damping = damping_count(model, p)
    meas = prepare(H, freqs, kind=kind, noise=noise_arg, n_damping=n_damping, coherence=forced is None)
    if lims is not None:
        meas = _in_band(meas, lims, n_damping)
    meas = _unwindowed_kind(meas, decay)
    Hr, f, w = meas.receptance, meas.freqs, meas.omega
    sigma0 = meas.noise_template()
    # From here on: validated receptance Hr (n_freq, n, n), f (Hz), w (rad/s), sigma0.

    dm = damping.get(model)
    blocks = dm.blocks(p)
    if likelihood == "frf":
        blocks = [("K", 1), ("M", 1), *blocks]
    est = meas.row_cov is not None  # an FRFEstimate: its covariance, a scale sampled
    if est and forced:
        raise ValueError(
            f"noise={forced!r} with an H that carries its error statistics "
            f"({meas.cov_source}); leave noise=None"
        )
    known = meas.noise_std is not None and not est
    layout = Layout(Hr.shape[-1], tuple(blocks), not known)
    prior = check_prior(prior, layout, likelihood)
    sampler_options(sampler, layout.n_par)  # refuse bad options before any work

    start = fit_stiffness(inv(Hr), f, model, p)
    seedseq = np.random.SeedSequence(int(gen.integers(0, 2**63)))
    if likelihood == "frf":
        if est:
            cand, reason = _estimate_candidate(meas, layout, dm, start, blocks, decay)
        else:
            cand, reason = _frf_candidate(
                Hr, f, w, sigma0, layout, dm, start, blocks, known, forced, decay, seedseq
            )
    else:
        y, var = dsm_data(Hr, sigma0)
        lik = DSMLikelihood(y, var, w, layout, model, p)
        name = "given" if known else "estimate" if est else "relative"
        cand = Candidate(name, lik, *dsm_mode(lik))
        reason = {
            "given": "noise given",
            "estimate": f"{meas.cov_source}: standard deviations, with a sampled scale",
            "relative": "likelihood='dsm' has the relative error model only",
        }[name]
    lik, theta_hat, root = cand.lik, cand.theta_hat, cand.root
    logp = lik
    if prior is not None:  # the mode and the density of likelihood × prior
        theta_hat, root = posterior_mode(lik, prior, theta_hat, root)
        cand = dataclasses.replace(cand, theta_hat=theta_hat, root=root)
        logp = log_posterior(lik, prior)
    if laplace:
        opts = sampler_options(sampler, theta_hat.size)
        log_prior = None if prior is None else lambda th: prior.logpdf(th, lik.layout)
        run = laplace_draws(
            lik.pointwise, theta_hat, root, gen, opts["n_ensembles"], opts["max_draws"], log_prior
        )
        converged = run.complete
        if not converged:
            warnings.warn(
                f"method='laplace': only {100 * run.inside:.1f} % of the Gaussian draws at the "
                f"mode fell inside the prior's support, so each chain has {run.theta.shape[1]} "
                f"of the {opts['max_draws']} draws asked for; the Gaussian does not describe "
                "this posterior: use method='mcmc'",
                ConvergenceWarning,
                stacklevel=2,
            )
        diagnostics = {
            "converged_means": LAPLACE_CONVERGED,
            "rhat_max": float("nan"),
            "ess_min": float("nan"),
            "n_ensembles": opts["n_ensembles"],
            "laplace_inside": run.inside,
            "chains": "independent Gaussian draws of the Laplace approximation at the mode, "
            "inside the prior's support, split into chains in the order drawn",
        }
    else:
        opts = sampler_options(_walkers(sampler, theta_hat.size), theta_hat.size)
        run = run_ensembles(logp, theta_hat, root, seedseq, opts, progress)
        converged = bool(run.rhat.max() <= RHAT_MAX and run.ess.min() >= opts["min_ess"])
        if not converged:
            warnings.warn(
                f"identify did not converge in {run.n_steps} steps per ensemble: R-hat max "
                f"{run.rhat.max():.4f} (need <= {RHAT_MAX}), bulk ESS min {run.ess.min():.0f} "
                f"(need >= {opts['min_ess']}); raise max_steps or n_walkers",
                ConvergenceWarning,
                stacklevel=2,
            )
        diagnostics = {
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
            "chains": "independent emcee ensembles; walkers of one ensemble pooled walker-major",
        }
    tree = _datatree(run, lik, cand.lik.layout, Hr, f, converged, "laplace" if laplace else "emcee")
    if cand.error is not None:
        _store_noise_params(tree, run, cand)
    tree.attrs.update(
        {
            "model": model,
            "likelihood": likelihood,
            "kind": kind,
            "noise": _describe(meas, cand),
            "noise_model": cand.name,
            "noise_model_reason": reason,
            "order": -1 if p is None else p,
            "converged": int(converged),
            **diagnostics,
            "convention": "exp(+jwt); H = (K - w^2 M + j L(w))^-1; L = Imag H^-1 PSD; w in rad/s",
        }
    )
    if lims is not None:
        tree.attrs["band"] = np.asarray(lims, dtype=float)
    if prior is not None:
        on = ", ".join(name for name, _ in layout.blocks)
        tree.attrs["prior"] = f"Wishart (dof {prior.dof:g}) on {on}; log-normal noise scale"
    if decay:
        tree.attrs["exponential_window_tau_s"] = 1.0 / decay
    if est and likelihood == "frf":  # judged on the estimate's covariance
        adequacy = check_estimate(run.theta, lik, theta_hat, Hr, f, sigma0, model)
    else:
        adequacy = _check(run, cand, start, likelihood, Hr, f, sigma0, model, known, decay)
    store_adequacy(tree, adequacy)
    if not adequacy.adequate:
        warnings.warn(
            "the identified model does not explain the data, so its estimates are not "
            "credible: " + "; ".join(adequacy.reasons),
            ModelInadequacyWarning,
            stacklevel=2,
        )
    return Identification(tree)


def _frf_candidate(Hr, f, w, sigma0, layout, dm, start, blocks, known, forced, decay, seedseq):
    """The FRF likelihood of the error model used, at its mode, and why it was used.

    The one place the likelihood is built (a given noise, the relative model, the
    others and their choice), so that another data type can branch here.
    """
    lik = FRFLikelihood(Hr, w, sigma0, layout, dm.psd_lines(w), decay)
    starts = [_start_matrices(start, dm, decay)]
    if not decay:
        starts.append(modal_start(Hr, w, blocks))
    theta_hat, root = frf_fit(lik, layout, dm, w, starts)
    if known:
        return Candidate("given", lik, theta_hat, root), "noise given (standard deviations known)"
    rel = Candidate("relative", lik, theta_hat, root)
    if forced == "relative":
        return rel, "forced: noise='relative'"
    base = Layout(layout.n, layout.blocks, False)
    names = [forced] if forced else [m for m in NOISE_MODELS if m not in ("relative", "hann")]
    theta0 = theta_hat[: base.n_par]
    others, failed = [], []
    for m in names:
        try:
            if m == "local":
                others.append(local_mode(Hr, f, w, base, dm, theta0, decay))
            elif m == "leakage":
                others.append(leakage_mode(Hr, f, w, base, dm, theta0, decay))
            elif m == "hann":  # refuses a window or a non-viscous layout itself
                others.append(hann_mode(Hr, f, w, base, dm, theta0, decay))
            else:
                others.append(error_mode(Hr, f, w, base, dm, m, theta0, decay))
        except (ValueError, np.linalg.LinAlgError) as exc:
            if forced:
                raise
            failed.append(f"{m} not fitted ({str(exc)[:80]})")
    if forced:
        return others[0], f"forced: noise={forced!r}"
    chosen, reason = select([rel, *others], seedseq)
    return chosen, reason + "".join(f"; {x}" for x in failed)


def _estimate_candidate(meas: Measurement, layout: Layout, dm, start, blocks, decay: float):
    """The estimator-aware likelihood of an FRFEstimate (:mod:`.estimate_likelihood`) at its mode."""
    w = meas.omega
    lik = from_measurement(meas, layout, dm.psd_lines(w), decay)
    starts = [_start_matrices(start, dm, decay)]
    if not decay:  # the modal start reads the windowed poles
        starts.append(modal_start(meas.receptance, w, blocks))
    theta_hat, root = frf_fit(lik, layout, dm, w, starts)
    return Candidate("estimate", lik, theta_hat, root), (
        f"{meas.cov_source}, with a sampled scale (noise_scale)"
    )


def _check(run, cand: Candidate, start, likelihood: str, Hr, f, sigma0, model, known: bool, decay):
    """The posterior predictive check (:func:`.adequacy.check`) of the run's draws.

    The FRF likelihood is checked at its mode, the DSM likelihood at its posterior mean
    with the DSM fit's K, M (it samples the damping only). An error model with
    parameters ``η`` is checked with its ``σ`` at their posterior mean, as a given
    noise; rule (a) reads the relative level: ``s`` of the relative model, ``r`` of the
    mixture, the median ``σ/|H|`` of ``local``, none for ``absolute`` and ``smooth``.
    """
    layout = cand.lik.layout
    n0 = layout.n_par
    mats = {k: a.reshape(-1, *a.shape[2:]) for k, a in layout.unpack(run.theta[..., :n0]).items()}
    log_s = mats.pop("log_scale", None)
    mats.setdefault("K", start.K)
    mats.setdefault("M", start.M)
    frf = likelihood == "frf"
    if cand.bias is not None:  # "hann": the data less the modelled window bias
        Hr = Hr - cand.bias
    point = layout.unpack(cand.theta_hat[:n0]) if frf else None
    if point is not None:
        point.pop("log_scale", None)
    if cand.check_sigma is not None:  # "leakage": the std of each element, times s
        s = 1.0 if log_s is None else float(np.mean(np.exp(log_s)))
        sigma = cand.check_sigma * s  # rule (a): its median σ/|H|, as for "local"
        return check(
            Hr, f, sigma, mats, model, None, True, point, judge_misfit=frf,
            relative_level=float(np.median(sigma / np.abs(Hr))), decay=decay, fitted_sigma=True,
            row_gain=True,
        )  # fmt: skip
    if cand.error is not None or cand.name == "local":
        if cand.error is None:
            sigma = cand.lik.sigma0
            # a plug-in σ follows any residual: a model that misses shows as a level
            ratio = float(np.median(sigma / np.abs(Hr)))
        else:
            eta = run.theta[..., n0:].reshape(-1, cand.error.k).mean(axis=0)
            sigma = cand.error.sigma(eta)
            # the relative part r of the mixture; an absolute or smooth σ does not scale
            # with |H|, so a miss cannot hide in it as a level (σ/|H| is large wherever
            # |H| is small: 0.42 median on Table 2(c), whose posterior covers 0.90), and
            # shows as a structured misfit against σ (rule b)
            ratio = float(np.exp(eta[-1])) if cand.name == "mixture" else None
        return check(
            Hr, f, sigma, mats, model, None, True, point, judge_misfit=frf, relative_level=ratio,
            decay=decay, fitted_sigma=cand.error is not None, local_sigma=cand.name == "local",
        )  # fmt: skip
    level = None if log_s is None else float(np.mean(np.exp(log_s)))
    return check(Hr, f, sigma0, mats, model, level, known, point, judge_misfit=frf, decay=decay)


def _noise_name(noise: object, likelihood: str) -> tuple[str | None, object]:
    """``(forced error model or None, the noise prepare reads)``; a name means unknown."""
    if not isinstance(noise, str):
        return None, noise
    if noise not in NOISE_MODELS:
        return None, noise  # prepare refuses it, with the message every entry point gives
    if likelihood == "dsm" and noise != "relative":
        raise ValueError(
            f"noise={noise!r} needs likelihood='frf'; the DSM likelihood has the relative "
            f"error model only"
        )
    return noise, None


def _estimate_window(H, settings: Mapping | None) -> Mapping | None:
    """``settings`` with the ``τ`` of an FRFEstimate's exponential response window.

    An impact test's estimate records its windows (``FRFEstimate.window_response``, e.g.
    ``("exponential", τ)``); its ``τ`` becomes ``settings["exponential_window_tau_s"]``
    unless that is given, as in :func:`bayesdsm.criticize`. Without it the posterior
    would be of the windowed structure, whose damping is larger by ``2M/τ``.
    """
    from ..testsim.estimate import FRFEstimate

    if not isinstance(H, FRFEstimate) or not (settings is None or isinstance(settings, Mapping)):
        return settings  # a bad settings is refused by _decay, naming it
    if (settings and "exponential_window_tau_s" in settings) or not H.exponential_tau:
        return settings
    return {**(settings or {}), "exponential_window_tau_s": H.exponential_tau}


def _unwindowed_kind(meas: Measurement, decay: float) -> Measurement:
    """The receptance ``H(s)``, ``s = decay + jω``, of windowed mobility or accelerance.

    A record windowed by ``e^{−t/τ}`` (from rest) has the transform of the structure at
    ``s = 1/τ + jω``: the measured FRF is ``s^p H(s)``, not ``(jω)^p H(s)``, so the
    receptance ``H_measured/(jω)^p`` of :func:`bayesdsm._prepare.prepare` is multiplied
    by ``(jω/s)^p``, and its noise by the modulus of that.
    """
    if not decay or not meas.power:
        return meas
    fac = ((1j * meas.omega) / (decay + 1j * meas.omega)) ** meas.power  # (F,)
    a = np.abs(fac)
    return dataclasses.replace(
        meas,
        receptance=meas.receptance * fac[:, None, None],
        noise_std=None if meas.noise_std is None else meas.noise_std * a[:, None, None],
        row_cov=None
        if meas.row_cov is None
        else meas.row_cov * (a**2).reshape(-1, *(1,) * (meas.row_cov.ndim - 1)),
    )


def _decay(settings: Mapping | None, model: str, likelihood: str) -> float:
    """``1/τ`` of ``settings["exponential_window_tau_s"]`` (0 for none), validated."""
    if settings is None:
        return 0.0
    if not isinstance(settings, Mapping):
        raise TypeError(f"settings must be a dict; received {type(settings).__name__}")
    for k in settings:
        v.choice("settings key", k, SETTINGS)
    if not settings:
        return 0.0
    val = settings["exponential_window_tau_s"]
    try:
        tau = float(val)
    except (TypeError, ValueError) as exc:
        raise TypeError(
            f"settings['exponential_window_tau_s'] must be a float; received {val!r}"
        ) from exc
    if not np.isfinite(tau) or tau <= 0:
        raise ValueError(f"settings['exponential_window_tau_s'] must be finite and > 0; received {tau}")
    if model != "viscous" or likelihood != "frf":
        raise ValueError(
            "an exponential window (settings['exponential_window_tau_s'], or an "
            "FRFEstimate's exponential response window) needs model='viscous' and "
            f"likelihood='frf'; received model={model!r}, likelihood={likelihood!r}"
        )
    return 1.0 / tau


def _band(band: object) -> tuple[float, float] | None:
    """``band`` as ``(f_lo, f_hi)``, finite, ``0 <= f_lo < f_hi`` (Hz), or ``None``."""
    if band is None:
        return None
    try:
        lo, hi = (float(x) for x in band)  # type: ignore[union-attr]
    except (TypeError, ValueError) as exc:
        raise ValueError(f"band must be (f_lo, f_hi) in Hz; received {band!r:.80}") from exc
    if not (np.isfinite(lo) and np.isfinite(hi) and 0 <= lo < hi):
        raise ValueError(f"band must be finite with 0 <= f_lo < f_hi (Hz); received {band!r:.80}")
    return lo, hi


def _in_band(meas: Measurement, lims: tuple[float, float], n_damping: int) -> Measurement:
    """The measurement on the lines inside ``lims`` (ValueError naming ``band`` if too few)."""
    keep = (meas.freqs >= lims[0]) & (meas.freqs <= lims[1])
    need = min_lines(n_damping)
    if keep.sum() < need:
        raise ValueError(
            f"band={lims!r} keeps {int(keep.sum())} of the {meas.freqs.size} lines "
            f"({meas.freqs[0]:.4g}-{meas.freqs[-1]:.4g} Hz); the model needs at least {need}"
        )
    sd = None if meas.noise_std is None else meas.noise_std[keep]
    cov = None if meas.row_cov is None else meas.row_cov[keep]
    return dataclasses.replace(
        meas,
        row_cov=cov,
        H=meas.H[keep],
        receptance=meas.receptance[keep],
        freqs=meas.freqs[keep],
        omega=meas.omega[keep],
        noise_std=sd,
    )


def _laplace_options(sampler: dict, laplace: bool) -> None:
    """Refuse the ``**sampler`` options that have no meaning with ``method="laplace"``."""
    if not laplace:
        return
    moot = sorted(k for k in sampler if k in SAMPLER_DEFAULTS and k not in LAPLACE_OPTIONS)
    if moot:
        raise ValueError(
            f"sampler option(s) {moot} have no meaning with method='laplace' (independent "
            f"Gaussian draws, no sampler); accepted there: {list(LAPLACE_OPTIONS)}"
        )


def _walkers(sampler: dict, n_par: int) -> dict:
    """``sampler`` with ``n_walkers`` raised to the smallest even count ≥ ``n_par + 2``."""
    w = sampler.get("n_walkers")
    if w is None or int(w) >= n_par + 2:
        return sampler
    need = n_par + 2 + (n_par % 2)
    return {**sampler, "n_walkers": need}


def _describe(meas: Measurement, cand: Candidate) -> str:
    if cand.name == "local":
        return "estimated: error model 'local' (local mean of the squared residuals, plug-in)"
    if cand.name == "leakage":
        return "estimated: error model 'leakage' (rows correlated, plug-in; noise_scale sampled)"
    if cand.error is None:
        return meas.describe_noise()
    return f"estimated: error model {cand.name!r} (bayesdsm.model.error_models), noise_params sampled"


def _store_noise_params(tree, run, cand: Candidate) -> None:
    """Posterior ``noise_params`` ``(chain, draw, noise_param)`` of the error model."""
    import xarray as xr

    n0 = cand.lik.n_theta
    k = cand.error.k
    da = xr.DataArray(
        run.theta[..., n0:],
        dims=("chain", "draw", "noise_param"),
        coords={"noise_param": np.arange(k)},
        attrs={"meaning": f"log-std parameters of the {cand.name!r} error model"},
    )
    tree["posterior"]["noise_params"] = da


def _start_matrices(start, dm: damping.DampingModel, decay: float = 0.0) -> dict[str, np.ndarray]:
    """The DSM estimate's K, M and damping blocks (projected by ``frf_fit``).

    With an exponential window (``decay = 1/τ``) the DSM estimate is of the windowed
    system; its viscous K, M, C are unwindowed (:func:`~bayesdsm.model.forward.unwindow`).
    """
    mats = {"K": start.K, "M": start.M, **dm.fields(start)}
    if decay:
        mats["M"], mats["K"], mats["C"] = unwindow(mats["M"], mats["K"], mats["C"], decay)
    return mats


def _datatree(run, lik, layout: Layout, Hr: np.ndarray, f: np.ndarray, converged: bool, method: str):
    E, N, d = run.theta.shape
    flat = run.theta.reshape(-1, d)
    mats = layout.unpack(run.theta[..., : layout.n_par])
    post = {name: mats[name] for name, _ in layout.blocks}
    if layout.log_scale:
        post["noise_scale"] = np.exp(mats["log_scale"])
    ll = getattr(run, "ll", None)  # Laplace draws carry theirs
    if ll is None:
        ll = np.concatenate(
            [lik.pointwise(flat[i : i + _CHUNK]) for i in range(0, flat.shape[0], _CHUNK)]
        )
    return build(
        post, ll.reshape(E, N, -1), f, method=method, converged=converged, lp=run.lp, observed=Hr
    )
