"""``criticize``: fit the base model, check it, fit each extended model, compare by LOO."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

import numpy as np

from .. import _validate as v
from .._linalg import inv
from .._prepare import prepare
from ..dsm import fit_arrays
from ..model.datatree import build
from ..model.forward import unwindow
from ..posterior import Identification
from . import _model as m
from .checks import base_checks, channel_candidates
from .compare import clear, delta, loo_pointwise
from .delay import ChannelDelay
from .freqdep import FrequencyDependentDamping
from .gain import ChannelGain
from .leakage import Leakage
from .mass_loading import MassLoading
from .structural import StructuralDamping
from .unmeasured import UnmeasuredMode

__all__ = ["criticize", "Critique", "Finding", "EFFECTS", "SETTINGS"]

#: Effect models by contract name; channel effects are fitted at candidate channels.
_MODELS = {
    "structural_damping": StructuralDamping,
    "frequency_dependent_damping": FrequencyDependentDamping,
    "leakage": Leakage,
    "mass_loading": MassLoading,
    "channel_gain": ChannelGain,
    "channel_delay": ChannelDelay,
    "unmeasured_mode": UnmeasuredMode,
}
_CHANNEL = {"channel_gain", "channel_delay"}
#: Effects seen only through the (broken) reciprocity of a matrix with n >= 2.
_NEEDS_RECIPROCITY = {"channel_gain", "channel_delay", "mass_loading"}

#: Names accepted in ``effects``.
EFFECTS = tuple(_MODELS)

#: Known test settings accepted by ``criticize(settings=...)``.
SETTINGS = ("exponential_window_tau_s",)

#: What H alone cannot tell apart; stated in every report.
LIMITS = (
    "An exponential window exp(-t/tau) on the records is exactly mass-proportional viscous "
    "damping: H_w(w) = H(jw + 1/tau) is the FRF of M, C + 2M/tau, K + C/tau + M/tau^2. "
    "Give settings={'exponential_window_tau_s': tau} to remove it.",
    "A gain (or delay) common to every channel rescales M, K, C (or mimics damping); only "
    "a single channel's gain or delay is seen, through the broken reciprocity.",
    "An exciter mass attached at every dof during every measurement is M + m_a I; only a "
    "roving exciter (one column per attachment) is seen.",
    "Structural and viscous damping are told apart only by the frequency dependence of "
    "L(w) over the band: a band narrower than about an octave leaves them tied.",
    "A hidden dof whose frequency (measured dofs held fixed) lies far above the band is a "
    "quasi-static stiffness correction absorbed by K and M; it is found only in or near "
    "the band.",
)

N_DRAWS = 400
PROB = 0.9


@dataclass(frozen=True, eq=False)
class Finding:
    """One candidate explanation.

    Attributes
    ----------
    effect : str
    location : tuple of int
        Channel of a channel effect, else ``()``.
    estimate : dict of str to float
        The contract's keys for the effect (MAP value), in SI units.
    interval : dict of str to (float, float)
        90 % equal-tailed posterior interval of each estimate.
    delta_elpd, delta_elpd_se : float
        PSIS-LOO ELPD of the extended model minus the base model's, and its SE.
    gain : dict of str to float
        ``residual_ratio`` (fitted noise level extended/base), ``C_change`` and
        ``L_change`` (relative Frobenius change of ``C`` and of ``L(ω)`` over the band).
    pareto_k_max : float
        Largest PSIS Pareto k of the model's LOO (above 0.7: unreliable lines).
    """

    effect: str
    location: tuple
    estimate: dict
    interval: dict
    delta_elpd: float
    delta_elpd_se: float
    gain: dict
    pareto_k_max: float = float("nan")


@dataclass(frozen=True, eq=False)
class Critique:
    """Result of :func:`criticize`.

    Attributes
    ----------
    cause : str
        The named effect, or ``"none"`` when no extended model is clearly better.
    findings : list of Finding
        Every model fitted, best ELPD first.
    base, extended : Identification
        Posterior of the base viscous model and of the named cause's model (the base
        model again when ``cause == "none"``).
    tied : tuple of str
        Effects not clearly worse than the cause (empty when the evidence is clear).
    checks : dict
        Posterior predictive checks of the base fit (see ``criticism.checks``).
    settings : dict
        Known test settings used.
    limits : tuple of str
        Effects that cannot be told apart from H alone.
    curves : dict
        What the plots show: ``freqs`` (Hz), ``elpd_gain`` (effect name → per-line
        ELPD of its model minus the base's, ``(n_freq,)``), ``L_data`` (diagonal of
        ``Imag H⁻¹``, ``(n_freq, n)``), ``L_base`` and ``L_extended`` (the fitted
        structures' ``L(ω)`` diagonals).
    """

    cause: str
    findings: list
    base: object
    extended: object
    tied: tuple = ()
    checks: dict = field(default_factory=dict)
    settings: dict = field(default_factory=dict)
    limits: tuple = LIMITS
    curves: dict = field(default_factory=dict)

    def report(self) -> str:
        """Markdown report: cause, findings table, checks, limits."""
        from .report import markdown

        return markdown(self)

    def save(self, directory) -> list:
        """Write ``criticism.md`` and its plots (PNG) to ``directory``; return the paths."""
        from .report import save

        return save(self, directory)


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
    H: np.ndarray, f: np.ndarray, std: np.ndarray | None, settings: dict
) -> tuple[m.Data, np.ndarray]:
    """Data container and the base model's DSM start (``std``: receptance noise or None)."""
    w = v.omega(f)
    sig = 1.0 / settings["exponential_window_tau_s"] if "exponential_window_tau_s" in settings else 0.0
    p = fit_arrays(inv(H), w, "viscous", None)
    M0, K0, C0 = unwindow(*(0.5 * (A + A.T) for A in (p["M"], p["K"], p["C"])), sig)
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
        noise_known=std is not None,
        scales={"M": sM, "K": sK, "C": sC},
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


def _run(effect: m.Effect, starts: list[np.ndarray], gen: np.random.Generator) -> _Run:
    f = m.fit(effect, starts)
    X, r2 = m.draw(f, gen, N_DRAWS, effect.data.noise_known)
    ll = m.pointwise_loglik(effect, X, r2)
    elpd_i, k = loo_pointwise(ll.reshape(4, -1, ll.shape[1]))
    return _Run(effect, f, X, r2, elpd_i, k)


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
        "noise": "known" if d.noise_known else "relative, level estimated",
        "effect": e.name,
        "convention": "exp(+jwt); H = (K - w^2 M + j L(w))^-1; L = Imag H^-1 PSD; w in rad/s",
        "chains": "independent Laplace (Gauss-Newton) draws split into 4 chains",
    }
    tree = build(post, ll, d.freqs, method="laplace", converged=run.fit.success, attrs=attrs)
    return Identification(tree)


def _finding(run: _Run, base: _Run) -> Finding:
    e = run.effect
    est = {k: float(a[0]) for k, a in e.estimate(run.fit.x[None]).items()}
    draws = e.estimate(run.X)
    lo, hi = (1 - PROB) / 2, (1 + PROB) / 2
    interval = {k: (float(np.quantile(a, lo)), float(np.quantile(a, hi))) for k, a in draws.items()}
    d, se = delta(run.elpd_i, base.elpd_i)
    Cb = m.base_mats(base.fit.x[None], e.data)[2][0]
    Ce = m.base_mats(run.fit.x[None], e.data)[2][0]
    Lb = base.effect.L(base.fit.x[None])[0]
    Le = e.L(run.fit.x[None])[0]
    gain = {
        "residual_ratio": float(np.sqrt(run.fit.sumsq / base.fit.sumsq)),
        "C_change": float(np.linalg.norm(Ce - Cb) / np.linalg.norm(Cb)),
        "L_change": float(np.linalg.norm(Le - Lb) / np.linalg.norm(Lb)),
    }
    return Finding(e.name, e.location, est, interval, d, se, gain, run.k_max)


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
    H : ndarray, shape (n_freq, n, n), complex, or FRFData
        Measured square FRF matrix (convention ``exp(+jωt)``). A row or column of a
        :class:`bayesdsm.io.FRFData` is criticised on its modal fit instead
        (:func:`bayesdsm.criticism.measured.criticize_measured`; ``freqs`` and ``kind``
        from the data, ``noise`` and ``settings`` unused).
    freqs : ndarray, shape (n_freq,)
        Lines in Hz.
    kind : {"receptance", "mobility", "accelerance"}
        Units of ``H`` (converted to receptance by powers of ``jω``).
    noise : None, float or array
        ``None``: relative noise ``r·|H|`` with ``r`` unknown (estimated); else as in the
        contract (a known relative level or absolute standard deviations).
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
    compared by PSIS-LOO over the lines; an effect is named when
    ``ΔELPD > max(4 SE, 4)`` (see ``bayesdsm.criticism.compare``).
    """
    from .measured import dispatch_measured  # a row or column of an FRFData: modal model

    hit = dispatch_measured(H, seed=seed, effects=effects)
    if hit is not None:
        return hit
    names = _effects(effects)
    sets = _settings(settings)
    gen = v.rng(seed)
    # lines: as many as the richest model needs, frequency_dependent_damping (ωC + A₀ + ω²A₂)
    meas = prepare(H, freqs, kind=kind, noise=noise, n_damping=3)
    Hr, f, std = meas.receptance, meas.freqs, meas.noise_std
    n = Hr.shape[-1]
    data, x0 = _data(Hr, f, std, sets)

    gens = gen.spawn(64)
    base_eff = m.Effect(data)
    base = _run(base_eff, [x0], gens[0])
    H_fit = base_eff.forward(base.fit.x[None])[0]
    chk = base_checks(data, H_fit, base.fit.r2 if not data.noise_known else 1.0)

    runs: list[_Run] = []
    failed: list[str] = []
    k = 1
    for name in names:
        if n == 1 and name in _NEEDS_RECIPROCITY:
            failed.append(f"{name}: a 1-dof FRF has no reciprocity to reveal it")
            continue
        locs = [(c,) for c in channel_candidates(chk)] if name in _CHANNEL else [()]
        best = None
        for loc in locs:
            eff = _MODELS[name](data, loc)
            try:
                r = _run(eff, eff.initial(base.fit.x), gens[k])
            except (ValueError, np.linalg.LinAlgError) as exc:
                # A model that cannot be fitted explains nothing; say so in the report.
                failed.append(f"{name}{loc if loc else ''}: {exc}")
                continue
            finally:
                k += 1
            if best is None or r.elpd_i.sum() > best.elpd_i.sum():
                best = r
        if best is not None:
            runs.append(best)
    chk["failed_models"] = failed
    findings = [_finding(r, base) for r in runs]
    order = np.argsort([-fd.delta_elpd for fd in findings], kind="stable")
    runs = [runs[i] for i in order]
    findings = [findings[i] for i in order]

    cause, tied, ext = "none", (), base
    if findings and clear(findings[0].delta_elpd, findings[0].delta_elpd_se):
        top = runs[0]
        tie = [
            r
            for r in runs[1:]
            if clear(r.elpd_i.sum() - base.elpd_i.sum(), delta(r.elpd_i, base.elpd_i)[1])
            and not clear(*delta(top.elpd_i, r.elpd_i))
        ]
        simpler = [r for r in tie if r.effect.name in top.effect.nests]
        if simpler:
            top = simpler[0]
        cause, ext = top.effect.name, top
        tied = tuple(r.effect.name for r in [runs[0], *tie] if r is not top)
    curves = {
        "freqs": f,
        "elpd_gain": {r.effect.name: r.elpd_i - base.elpd_i for r in runs},
        "L_data": np.diagonal(inv(Hr).imag, axis1=1, axis2=2).copy(),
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
    )
