"""``criticize``: fit the base model, check it, fit each extended model, compare by LOO."""

from __future__ import annotations

import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np
from scipy.special import logsumexp

from .. import _validate as v
from .._linalg import inv
from .._prepare import prepare
from ..dsm import fit_arrays
from ..model.datatree import build
from ..model.forward import unwindow
from ..posterior import Identification
from . import _model as m
from .checks import base_checks, channel_candidates
from .compare import ELPD_FLOOR, block_starts, clear, delta, loo_blocks, loo_pointwise
from .delay import ChannelDelay
from .error_shape import estimate_shape
from .expwindow import ExponentialWindow
from .freqdep import FrequencyDependentDamping
from .gain import ChannelGain
from .honest import adequacy, score
from .leakage import Leakage, pulse_variance
from .mass_loading import MassLoading
from .result import LIMITS, Critique, Finding
from .structural import StructuralDamping
from .unmeasured import UnmeasuredMode

__all__ = ["criticize", "Critique", "Finding", "EFFECTS", "SETTINGS", "LIMITS"]

#: Effect models by contract name; channel effects are fitted at candidate channels.
_MODELS = {
    "structural_damping": StructuralDamping,
    "frequency_dependent_damping": FrequencyDependentDamping,
    "leakage": Leakage,
    "mass_loading": MassLoading,
    "channel_gain": ChannelGain,
    "channel_delay": ChannelDelay,
    "unmeasured_mode": UnmeasuredMode,
    "exponential_window": ExponentialWindow,
}
_CHANNEL = {"channel_gain", "channel_delay"}
#: Effects seen only through the (broken) reciprocity of a matrix with n >= 2.
_NEEDS_RECIPROCITY = {"channel_gain", "channel_delay", "mass_loading"}

#: Names accepted in ``effects``.
EFFECTS = tuple(_MODELS)

#: Known test settings accepted by ``criticize(settings=...)``.
SETTINGS = ("exponential_window_tau_s",)

N_DRAWS = 400
PROB = 0.9


def _effects(effects: Iterable[str] | None) -> tuple[str, ...]:
    if effects is None:
        return EFFECTS
    if isinstance(effects, str):
        effects = (effects,)
    try:
        out = tuple(effects)
    except TypeError as exc:
        raise TypeError(
            f"effects must be None or an iterable of effect names; received {effects!r}"
        ) from exc
    for e in out:
        v.choice("effects", e, EFFECTS)
    if not out:
        raise ValueError("effects must name at least one effect; received an empty list")
    return out


def _settings(settings: Mapping | None) -> dict:
    if settings is None:
        return {}
    if not isinstance(settings, Mapping):
        raise TypeError(f"settings must be a dict; received {type(settings).__name__}")
    out = {}
    for k, val in settings.items():
        v.choice("settings key", k, SETTINGS)
        try:
            x = float(val)
        except (TypeError, ValueError) as exc:
            raise TypeError(f"settings[{k!r}] must be a float; received {val!r}") from exc
        if not np.isfinite(x) or x <= 0:
            raise ValueError(f"settings[{k!r}] must be finite and > 0; received {x}")
        out[k] = x
    return out


def _data(
    H: np.ndarray,
    f: np.ndarray,
    std: np.ndarray | None,
    settings: dict,
    kind: str = "receptance",
    shape: str | None = None,
    dt: float = 0.0,
    pulse_var: np.ndarray | None = None,
) -> tuple[m.Data, np.ndarray]:
    """Data container and the base model's DSM start (``std``: receptance noise or None).

    ``shape``: ``std`` is only the shape of the errors (:mod:`.error_shape`, named so),
    its level estimated in every model as the relative level is. ``dt``: the sampling
    interval (s) when known (an estimate's ``1/fs``), else 0; ``pulse_var``: each hit's
    squared duration about its centre (s², :func:`.leakage.pulse_variance`) or None.

    ``H`` and ``std`` are the receptance ``H_measured/(jω)^p``. Under a known exponential
    window the measured FRF is ``s^p H(s)``, ``s = 1/τ + jω``, so both are multiplied by
    ``(jω/s)^p`` to give ``H(s)``.

    Without ``std`` the weights are the relative shape ``1/|H|``, the level estimated in
    every model, not the error model ``identify(noise=None)`` would choose. Measured
    2026-12-21 with that choice made on the base fit: the time-domain set named 8 of 9
    effects right and 5 of 5 nulls "none", but on criticism's own relative-noise cases,
    whose base fit still holds the effect's misfit, it named a wrong cause twice (a
    hidden gain as "unmeasured_mode", ΔELPD 114; "channel_gain" at 2546 on noise-free
    data) and made a gain's interval 10× too wide (issue 13's note; the code is in the
    history at 6653d3e, ``criticism/error_choice.py``). An ``FRFEstimate`` instead gives
    the shape of its own errors (:mod:`.error_shape`; no choice made on residuals), which
    on the time-domain set named 9 of 9 effects and 5 of 5 nulls "none" (2026-12-21).
    """
    w = v.omega(f)
    sig = 1.0 / settings["exponential_window_tau_s"] if "exponential_window_tau_s" in settings else 0.0
    p = {"receptance": 0, "mobility": 1, "accelerance": 2}[kind]
    if sig and p:
        fac = ((1j * w) / (sig + 1j * w))[:, None, None] ** p
        H = H * fac
        std = None if std is None else std * np.abs(fac)
    fit = fit_arrays(inv(H), w, "viscous", None)
    M0, K0, C0 = unwindow(*(0.5 * (A + A.T) for A in (fit["M"], fit["K"], fit["C"])), sig)
    sM = float(np.mean(np.abs(np.diag(M0)))) or 1.0
    sK = float(np.mean(np.abs(np.diag(K0)))) or 1.0
    sC = max(float(np.mean(np.abs(np.diag(C0)))), 1e-4 * np.sqrt(sK * sM))
    wts = 1.0 / np.abs(H) if std is None else 1.0 / std
    if not np.all(np.isfinite(wts)):
        raise ValueError(
            "H has exactly zero elements: relative noise weights 1/|H| do not exist; "
            "give noise as absolute standard deviations"
        )
    data = m.Data(
        H=H,
        freqs=f,
        omega=w,
        s=sig + 1j * w,
        w=wts,
        noise_known=std is not None and shape is None,
        scales={"M": sM, "K": sK, "C": sC, "wbar": float(np.mean(w))},
        kind=kind,
        error_model=shape or ("given" if std is not None else "relative"),
        dt=float(dt),
        pulse_var=pulse_var,
    )
    return data, m.base_x(M0, K0, C0, data)


@dataclass(frozen=True, eq=False)
class _Run:
    effect: m.Effect
    fit: m.Fit
    X: np.ndarray
    r2: np.ndarray
    elpd_i: np.ndarray
    k_max: float
    elpd_b: np.ndarray = None
    k_b: np.ndarray = None
    lppd: float = float("nan")


def _run(
    effect: m.Effect, starts: list[np.ndarray], gen: np.random.Generator, blocks: np.ndarray
) -> _Run:
    f = m.fit(effect, starts)
    X, r2 = m.draw(f, gen, N_DRAWS, effect.data.noise_known)
    ll = m.pointwise_loglik(effect, X, r2).reshape(4, -1, effect.data.freqs.size)
    elpd_i, k = loo_pointwise(ll)
    elpd_b, k_b = loo_blocks(ll, blocks)
    lppd = float(np.sum(logsumexp(ll.reshape(-1, ll.shape[-1]), axis=0) - np.log(N_DRAWS)))
    return _Run(effect, f, X, r2, elpd_i, k, elpd_b, k_b, lppd)


def _identification(run: _Run):
    e, d = run.effect, run.effect.data
    M, K, C = m.base_mats(run.X, d)
    post = {"M": M, "K": K, "C": C}
    if not d.noise_known:
        post["noise_scale"] = np.sqrt(run.r2)
    post.update(e.posterior_vars(run.X))
    ll = m.pointwise_loglik(e, run.X, run.r2)
    attrs = {
        "model": e.damping,
        "likelihood": "frf",
        "kind": "receptance",
        "noise": "known" if d.noise_known else f"{d.error_model}, level estimated",
        "effect": e.name,
        "convention": "exp(+jwt); H = (K - w^2 M + j L(w))^-1; L = Imag H^-1 PSD; w in rad/s",
        "chains": "independent Laplace (Gauss-Newton) draws split into 4 chains",
    }
    tree = build(post, ll, d.freqs, method="laplace", converged=run.fit.success, attrs=attrs)
    return Identification(tree)


def _finding(run: _Run, base: _Run, sc, names: tuple | None) -> Finding:
    e = run.effect
    est = {k: float(a[0]) for k, a in e.estimate(run.fit.x[None]).items()}
    draws = e.estimate(run.X)
    lo, hi = (1 - PROB) / 2, (1 + PROB) / 2
    interval = {k: (float(np.quantile(a, lo)), float(np.quantile(a, hi))) for k, a in draws.items()}
    Cb = m.base_mats(base.fit.x[None], e.data)[2][0]
    Ce = m.base_mats(run.fit.x[None], e.data)[2][0]
    Lb = base.effect.L(base.fit.x[None])[0]
    Le = e.L(run.fit.x[None])[0]
    gain = {
        "residual_ratio": float(np.sqrt(run.fit.sumsq / base.fit.sumsq)),
        "C_change": float(np.linalg.norm(Ce - Cb) / np.linalg.norm(Cb)),
        "L_change": float(np.linalg.norm(Le - Lb) / np.linalg.norm(Lb)),
    }
    loc = e.location if names is None else tuple(names[i] for i in e.location)
    try:
        ok = adequacy(run).adequate if sc.reliable else None
    except (ValueError, np.linalg.LinAlgError):  # a model whose H cannot be synthesised
        ok = None
    return Finding(
        e.name, loc, est, interval, sc.delta, sc.se, gain, sc.k_max, sc.method, sc.reliable, sc.note, ok
    )


def _window_finding(base: _Run, base_ok: bool) -> Finding:
    """The ``exponential_window`` reading of the base fit (see :mod:`.expwindow`)."""
    e = ExponentialWindow(base.effect.data)
    tau = e.estimate(base.fit.x[None])["tau_s"][0]
    taus = e.estimate(base.X)["tau_s"]
    lo = float(np.sort(taus)[int((1 - PROB) / 2 * taus.size)])  # quantile; inf allowed
    M, _, C = (a[0] for a in m.base_mats(base.fit.x[None], e.data))
    dC = 2.0 * M / tau if np.isfinite(tau) else np.zeros_like(M)
    rel = float(np.linalg.norm(dC) / np.linalg.norm(C))
    gain = {"residual_ratio": 1.0, "C_change": rel, "L_change": rel}
    note = (
        "H alone cannot tell an exponential window from viscous damping: every tau >= tau_min "
        "gives the same H with a passive structure, so ΔELPD is 0 and it is never named; "
        "give the window's tau in settings to remove it"
    )
    k = float(np.max(base.k_b))
    return Finding(
        "exponential_window",
        (),
        {"tau_s": float(tau)},
        {"tau_s": (lo, np.inf)},
        0.0,
        0.0,
        gain,
        k,
        "exact",
        True,
        note,
        base_ok,
    )


def _measurement(H, freqs, kind: str, settings: Mapping | None):
    """``H, freqs, kind, settings`` of an ``FRFEstimate``, else as given.

    The ``τ`` of an exponential response window becomes a known setting unless given.
    """
    from ..testsim.estimate import FRFEstimate

    if not isinstance(H, FRFEstimate):
        return H, freqs, kind, settings
    if freqs is not None:
        raise ValueError("freqs must be None when H is an FRFEstimate (its freqs are used)")
    if kind not in ("receptance", H.kind):
        raise ValueError(f"kind={kind!r} disagrees with FRFEstimate.kind={H.kind!r}; leave it out")
    sets = dict(settings or {})
    if H.exponential_tau and "exponential_window_tau_s" not in sets:
        sets["exponential_window_tau_s"] = H.exponential_tau
    return H.H, H.freqs, H.kind, sets


def _acquisition(H, noise: object) -> tuple[object, dict]:
    """``noise`` and the acquisition an ``FRFEstimate`` records, for :func:`_data`.

    Without a given ``noise``, the estimate's error shape (:mod:`.error_shape`) becomes
    ``noise`` and ``acq["shape"]`` its name (its level is estimated). ``acq["dt"]``: the
    sampling interval ``1/fs`` (0 when unknown); ``acq["pulse_var"]``: the hits' spread
    (:func:`.leakage.pulse_variance`). Empty for anything but an estimate.
    """
    from ..testsim.estimate import FRFEstimate

    if not isinstance(H, FRFEstimate):
        return noise, {}
    shape, name = estimate_shape(H) if noise is None else (None, None)
    acq = {"shape": name, "dt": 1.0 / H.fs if H.fs else 0.0, "pulse_var": pulse_variance(H)}
    return (noise if shape is None else shape), acq


def criticize(
    H: np.ndarray,
    freqs: np.ndarray | None = None,
    *,
    kind: str = "receptance",
    noise: object = None,
    seed: object = None,
    effects: Iterable[str] | None = None,
    settings: Mapping | None = None,
) -> Critique:
    """Find what the viscous model gets wrong, name the cause, fit the extended model.

    Parameters
    ----------
    H : ndarray, shape (n_freq, n, n), complex, or FRFData or FRFEstimate
        Measured square FRF matrix (convention ``exp(+jωt)``). An ``FRFData`` (square:
        the same points as rows and columns) or an ``FRFEstimate`` gives ``freqs`` and
        ``kind``; findings of an ``FRFData`` name its point ids. A row or column of an
        ``FRFData`` is criticised on its modal fit instead
        (:func:`bayesdsm.criticism.measured.criticize_measured`; ``noise`` and
        ``settings`` unused). An ``FRFEstimate`` whose
        response window was exponential gives its ``τ`` as a known setting.
    freqs : ndarray, shape (n_freq,), or None
        Lines in Hz (``None`` only with an ``FRFData`` or ``FRFEstimate``).
    kind : {"receptance", "mobility", "accelerance"}
        Units of ``H`` (converted to receptance by powers of ``jω``): the measured
        quantity, whose record a truncation cuts (``"leakage"``).
    noise : None, float or array
        ``None``: relative noise ``r·|H|`` with ``r`` unknown (estimated), or for an H1
        ``FRFEstimate`` its error shape with the level estimated
        (:mod:`bayesdsm.criticism.error_shape`: the H1 error σ, or white sensor noise
        of one level per channel when there are no more averages than inputs); else
        as in the contract (a known relative level or absolute standard deviations).
    seed : int or numpy.random.Generator, optional
        Seeds the posterior draws.
    effects : iterable of str, optional
        Effects to consider (default: all of :data:`EFFECTS`).
    settings : dict, optional
        Known test settings that remove effects H cannot reveal:
        ``"exponential_window_tau_s"`` (time constant of an exponential window on the
        records; the models are then evaluated at ``s = 1/τ + jω``).

    Returns
    -------
    Critique

    Notes
    -----
    Each model (the viscous base ``K − ω²M + jωC`` with symmetric matrices, or the base
    plus one effect) is fitted by least squares on the whitened complex residual
    ``(Ĥ − H)/σ`` and its posterior is the Laplace approximation at the optimum
    (Gauss–Newton Hessian; the noise level with its exact conditional law). Models are
    compared over blocks of adjacent lines by PSIS-LOO, or by exact K-fold where PSIS is
    unreliable (:mod:`bayesdsm.criticism.honest`); an effect is named when
    ``ΔELPD > max(4 SE, 4)`` and its comparison is reliable (see
    ``bayesdsm.criticism.compare``), or, where the base model fails ``identify``'s model
    check, when its own model passes it with ``ΔELPD > 4`` (evidence confined to a few
    resonance blocks, which the SE over blocks cannot carry; see :func:`_name`).
    ``checks["noise_model"]`` names the error model (``"relative"``, ``"given"``,
    ``"estimate"`` or ``"range"``) and
    ``checks["naming_rule"]`` the rule that named the cause.
    """
    from .measured import dispatch_measured  # a row or column of an FRFData: modal model

    hit = dispatch_measured(H, seed=seed, effects=effects)
    if hit is not None:
        return hit
    noise, acq = _acquisition(H, noise)
    H, freqs, kind, settings = _measurement(H, freqs, kind, settings)
    names = _effects(effects)
    sets = _settings(settings)
    gen = v.rng(seed)
    # lines: as many as the richest model needs, frequency_dependent_damping (ωC + A₀ + ω²A₂)
    # An estimate's error shape is no given noise: prepare's convention vote stays the
    # unweighted one (weighted by the shape, a 1.46 ms channel delay of the TD set read
    # as a conjugated H), and the shape is converted to receptance here, as prepare would.
    shaped = bool(acq.get("shape")) and noise is not None
    meas = prepare(H, freqs, kind=kind, noise=None if shaped else noise, n_damping=3)
    Hr, f, std = meas.receptance, meas.freqs, meas.noise_std
    if shaped:
        std = np.asarray(noise, dtype=float) / (meas.omega**meas.power)[:, None, None]
    n = Hr.shape[-1]
    gen.spawn(1)  # a child once reserved for an error-model choice: kept, so that the seeded
    # results below stay those measured (the 64 children depend on the spawn count)
    data, x0 = _data(Hr, f, std, sets, meas.kind, **acq)
    blocks = block_starts(f.size)
    t_start = time.perf_counter()

    gens = gen.spawn(64)
    base_eff = m.Effect(data)
    base = _run(base_eff, [x0], gens[0], blocks)
    H_fit = base_eff.forward(base.fit.x[None])[0]
    chk = base_checks(data, H_fit, base.fit.r2 if not data.noise_known else 1.0)
    base_adequacy = adequacy(base)

    runs, failed = _fit_effects(names, data, chk, base, gens, blocks, n)
    chk["failed_models"] = failed
    chk["noise_model"] = data.error_model
    scores, t_kfold = score(base, runs, blocks, gens[63], N_DRAWS)
    findings = [_finding(r, base, sc, meas.dofs) for r, sc in zip(runs, scores, strict=True)]
    if "exponential_window" in names:
        findings.append(_window_finding(base, base_adequacy.adequate))
        scores.append(None)
        runs.append(None)
    # reliable comparisons by ΔELPD, best first; then the unreliable ones
    order = sorted(
        range(len(findings)),
        key=lambda i: (not findings[i].reliable, -np.nan_to_num(findings[i].delta_elpd, nan=-np.inf)),
    )
    runs = [runs[i] for i in order]
    scores = [scores[i] for i in order]
    findings = [findings[i] for i in order]

    cause, tied, ext, chk["naming_rule"] = _name(runs, scores, findings, base, base_adequacy.adequate)
    chk["comparison_seconds"] = time.perf_counter() - t_start
    chk["kfold_seconds"] = t_kfold
    curves = {
        "freqs": f,
        "elpd_gain": {r.effect.name: r.elpd_i - base.elpd_i for r in runs if r is not None},
        "L_data": np.diagonal(inv(data.H).imag, axis1=1, axis2=2).copy(),
        "L_base": np.diagonal(base.effect.L(base.fit.x[None])[0], axis1=1, axis2=2).copy(),
        "L_extended": np.diagonal(ext.effect.L(ext.fit.x[None])[0], axis1=1, axis2=2).copy(),
    }
    return Critique(
        cause=cause,
        findings=findings,
        base=_identification(base),
        extended=_identification(ext),
        tied=tied,
        checks=chk,
        settings=sets,
        curves=curves,
        adequacy=base_adequacy,
    )


def _fit_effects(names, data: m.Data, chk: dict, base: _Run, gens, blocks, n: int):
    """Fit each effect (channel effects at the candidate channels, the best kept)."""
    runs: list[_Run] = []
    failed: list[str] = []
    k = 1
    for name in names:
        if name == "exponential_window":
            continue  # nothing to fit beyond the base model (see .expwindow)
        if n == 1 and name in _NEEDS_RECIPROCITY:
            failed.append(f"{name}: a 1-dof FRF has no reciprocity to reveal it")
            continue
        locs = [(c,) for c in channel_candidates(chk)] if name in _CHANNEL else [()]
        best = None
        for loc in locs:
            eff = _MODELS[name](data, loc)
            try:
                r = _run(eff, eff.initial(base.fit.x), gens[k], blocks)
            except (ValueError, np.linalg.LinAlgError) as exc:
                # A model that cannot be fitted explains nothing; say so in the report.
                failed.append(f"{name}{loc if loc else ''}: {exc}")
                continue
            finally:
                k += 1
            if best is None or np.nansum(r.elpd_b) > np.nansum(best.elpd_b):
                best = r
        if best is not None:
            runs.append(best)
    return runs, failed


def _paired(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """``delta`` of two blockwise gains over the blocks both compared (a K-fold may drop one fold)."""
    ok = np.isfinite(a) & np.isfinite(b)
    return delta(a[ok], b[ok]) if ok.sum() >= 2 else (float("nan"), float("nan"))


def _name(runs: list, scores: list, findings: list, base: _Run, base_ok: bool | None = None):
    """The cause, the effects tied with it, its run, and the rule that named it.

    Two rules, in this order, over the reliable comparisons (best ΔELPD first):

    1. ``"delta_elpd"``: the top effect's ``ΔELPD > max(4 SE, 4)`` (:func:`.compare.clear`).
    2. ``"adequacy"``: the base model fails ``identify``'s model check (``base_ok`` is
       False) and the best effect whose own model passes it gains ``ΔELPD > 4``
       (:data:`.compare.ELPD_FLOOR`): that effect is what makes the model adequate.
       The SE over blocks cannot carry evidence that sits in one or two resonance
       blocks (one block of gain ``G`` among zeros gives ``ΔELPD ≈ G ± G``, whatever
       ``G``); the check judges each band and element against the noise instead, with
       a false-alarm rate of at most 1 % under the base model
       (:mod:`bayesdsm.posterior.adequacy`), so on data the base model explains this
       rule fires at most that often, and then only if an effect also gains > 4.

    In either, an effect whose gain is not clearly different from the top's
    (:func:`_paired`, the same 4-SE rule; for rule 2 among the adequate ones) is tied
    with it, and a tie goes to the simpler effect the top nests.
    """
    cand = [i for i, fd in enumerate(findings) if fd.reliable and runs[i] is not None]
    if cand and clear(findings[cand[0]].delta_elpd, findings[cand[0]].delta_elpd_se):
        pool = [i for i in cand if clear(findings[i].delta_elpd, findings[i].delta_elpd_se)]
        rule = "delta_elpd"
    elif base_ok is False:
        pool = [i for i in cand if findings[i].adequate and findings[i].delta_elpd > ELPD_FLOOR]
        rule = "adequacy"
    else:
        pool = []
    if not pool:
        return "none", (), base, "none"
    top = pool[0]
    tie = [i for i in pool[1:] if not clear(*_paired(scores[top].gain_b, scores[i].gain_b))]
    simpler = [i for i in tie if runs[i].effect.name in runs[top].effect.nests]
    pick = simpler[0] if simpler else top
    tied = tuple(runs[i].effect.name for i in [top, *tie] if i != pick)
    return runs[pick].effect.name, tied, runs[pick], rule
