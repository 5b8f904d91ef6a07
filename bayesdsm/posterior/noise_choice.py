"""The error model of ``identify(noise=None)``: fit every candidate, choose by block LOO.

Each candidate of :data:`bayesdsm.model.error_models.ERROR_MODELS` is fitted at its
mode (``"local"``, ``"leakage"`` and ``"hann"``: :func:`local_mode`,
:func:`bayesdsm.posterior.leakage.leakage_mode`,
:func:`bayesdsm.posterior.window_bias.hann_mode`): the matrices by the engine's least
squares with the whitening of the current ``η``, alternated with the maximum-likelihood
``η`` given the residuals (:func:`error_mode`). Its Laplace approximation (matrices:
Gauss–Newton covariance; ``η``: the inverse expected information, orthogonal to the matrices) gives
:data:`N_DRAWS` draws, and PSIS-LOO scores it on blocks of :data:`BLOCK_LINES` adjacent
lines: a window correlates the errors of neighbouring lines (Hann: 2/3 and 1/6 for the
first and second neighbour), so leaving out one line does not leave out its
information, and per-line LOO is not valid; with six-line blocks the correlation
across a block's edge touches 2 of its 6 lines.

Rule (:func:`select`): from the simplest candidate (fewest noise parameters; ties in
the order of :data:`NOISE_MODELS`) up, a richer one replaces the current choice when it
is better in more blocks than a one-sided sign test at ``SIGN_ALPHA`` (2.5 %, as two
standard errors) allows, and its median blockwise gain times the number of blocks
exceeds ``SELECT_FLOOR`` (4; Sivula, Magnusson & Vehtari 2022: below |ΔELPD| ≈ 4 a
difference is not reliable). Not the sum of the blockwise differences with its
standard error: on H1 estimates a few blocks at the resonances, where the window's
bias makes every model's error spike over two or three lines, have Pareto k ≫ 0.7
(PSIS fails there) and differences of thousands of units of either sign; they set the
sum and its SE, while the sign test and the median read the other blocks. Measured on
three MIMO random H1 tests: the local model is best in 26-29 of 40 blocks, the sum
rule chose the mixture or relative model (C error 5-12 × the oracle's), this one the
local model (1.05-1.3 ×). ΔELPD ± SE are reported with the blocks won.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model import damping
from ..model.error_models import ERROR_MODELS, ErrorModel, fisher, fit_eta, make
from ..model.fit import sqrt_cov_scaled
from ..model.layout import Layout
from .laplace import frf_mode
from .likelihood import ErrorModelLikelihood, FRFLikelihood

__all__ = [
    "Candidate",
    "error_mode",
    "local_mode",
    "select",
    "frf_fit",
    "NOISE_MODELS",
    "BLOCK_LINES",
    "LOCAL_LINES",
    "N_DRAWS",
]

#: Every error model ``noise`` names: the parametric ones of
#: :mod:`bayesdsm.model.error_models`, ``"local"`` (:func:`local_mode`), ``"leakage"``
#: (rows correlated by a random test's leakage, :mod:`bayesdsm.posterior.leakage`) and
#: ``"hann"`` (the mixture about the model seen through a Hann window of unknown record
#: length, :mod:`bayesdsm.posterior.window_bias`; fitted only when named: on the
#: realistic suite's random tests the window's bias is below 0.9 of the H1 std on every
#: cell). :func:`select` orders them by their number of noise parameters; this order
#: breaks ties.
NOISE_MODELS = (*ERROR_MODELS, "local", "leakage", "hann")

#: Adjacent lines per left-out block of the LOO comparison.
BLOCK_LINES = 6
#: Adjacent lines over which the ``"local"`` model averages the squared residuals.
LOCAL_LINES = 9
#: Laplace draws per candidate for the comparison. 200, not 400: on a seeded set of 30
#: data sets (4-dof, 1 % range noise x 10 seeds and 1 % line noise x 10 at 120 lines;
#: Table 2(c) x 5; the benchmark's 0.1 % relative noise x 3 at 240 lines; two MIMO
#: random H1 tests) the choice was the same with 400, 200 and 100 draws (absolute,
#: relative, absolute, relative, local), and the comparison costs a third less. The
#: blocks a nested richer model wins move with the draws (mixture against relative on
#: the benchmark's data: 29, 24 and 23 of 40 with 400, 200, 100), but there the median
#: gain stays below :data:`SELECT_FLOOR`.
N_DRAWS = 200
#: One-sided false-switch rate of the sign test, and the ELPD floor, of :func:`select`.
SIGN_ALPHA = 0.025
SELECT_FLOOR = 4.0
_ALTERNATE = 6  # largest number of (matrices, η) alternations
_ETA_TOL = 1e-3  # their stopping change of η (log units)
_DRAW_ROUNDS = 8  # largest number of rounds of Laplace draws to find N_DRAWS inside the prior
#: Largest Laplace sd of an ``η`` (log units): a level at its prior's bound (the ``a`` of
#: a mixture on relative noise) has almost no information, and draws spread over
#: decades would reach where it matters although its posterior stays at the bound.
_ETA_SD_MAX = 0.5


@dataclass(eq=False)
class Candidate:
    """A fitted error model: its likelihood, mode and Laplace root.

    ``name``: the error model (``"given"`` for a given noise); ``error``: the
    :class:`~bayesdsm.model.error_models.ErrorModel` (``None`` for ``"relative"``
    and ``"given"``, sampled through :class:`FRFLikelihood`).
    """

    name: str
    lik: FRFLikelihood
    theta_hat: np.ndarray
    root: np.ndarray
    error: ErrorModel | None = None
    n_noise: int = 1  # noise parameters (the choice's measure of simplicity)
    holdout: np.ndarray | None = None  # "local": σ² of each block from its neighbours
    #: "hann": the modelled bias of H at the mode, (n_freq, n, n) receptance; the model
    #: check judges ``H − bias`` against the unbiased model there
    bias: np.ndarray | None = None
    #: "leakage": the std of every element (n_freq, n, n) at ``s = 1``, which the model
    #: check reads times the sampled scale (its likelihood's rows are correlated)
    check_sigma: np.ndarray | None = None

    @property
    def sigma(self) -> np.ndarray:
        """``σ`` of every element and line at the mode, shape (n_freq, n, n) (receptance).

        For the relative model ``ŝ·|H|``. What another consumer of the same data (the
        base fit of :func:`bayesdsm.criticize`) can take as a given noise so that it
        weighs the data as the identification did.
        """
        if self.error is not None:
            return self.error.sigma(self.eta_hat)
        if self.check_sigma is not None:
            return self.check_sigma * np.exp(self.theta_hat[-1])
        if self.lik.layout.log_scale:
            return self.lik.sigma0 * np.exp(self.theta_hat[-1])
        return self.lik.sigma0

    @property
    def eta_hat(self) -> np.ndarray | None:
        """The error model's parameters at the mode (``None`` without one)."""
        return None if self.error is None else self.theta_hat[self.lik.n_theta :]


def frf_fit(lik: FRFLikelihood, layout: Layout, dm, w: np.ndarray, starts: list):
    """Least-squares mode of ``lik`` from the best of ``starts``, inside the prior.

    Returns ``(theta_hat, root)``. Where the unconstrained optimum lies outside the
    prior: net negative damping (a conjugated FRF, a reversed channel) is refused
    (``ValueError``); otherwise (noise pulls a PSD damping slightly off the cone) the
    mode is projected onto the support.
    """
    best = None
    memo = _Remembered(lik)
    for mats in starts:
        if mats is None:
            continue
        theta_hat, root = frf_mode(memo, layout.pack(damping.project(mats)))
        if not np.isfinite(lik(theta_hat))[0]:  # compare starts inside the prior
            theta_hat = _projected(layout, dm, w, theta_hat)
        key = (not bool(np.isfinite(lik(theta_hat))[0]), float(np.sum(memo.residuals(theta_hat) ** 2)))
        if best is None or key < best[0]:
            best = (key, theta_hat, root)
    (outside, _), theta_hat, root = best
    if outside:
        mats = layout.unpack(theta_hat)
        log_scale = mats.pop("log_scale", None)
        if dm.net(mats, w) <= 0:
            raise ValueError(
                "the least-squares fit of H has net negative damping (trace of L(ω) "
                "<= 0 on the band), which the passivity prior excludes: is H "
                "conjugated (the other sign convention) or a channel reversed? See "
                "bayesdsm.diagnose"
            )
        theta_hat = layout.pack(damping.project(mats), None if log_scale is None else float(log_scale))
    return theta_hat, root


def _projected(layout: Layout, dm, w: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """``theta`` with its damping projected onto the prior's support, if net positive.

    Otherwise unchanged. A free–free start whose rigid-body damping noise made slightly
    negative is then compared with the other starts inside the prior, not discarded for
    a feasible start far worse (measured: max|ΔC| 0.04 against 4e8 N s/m).
    """
    mats = layout.unpack(theta)
    log_scale = mats.pop("log_scale", None)
    if dm.net(mats, w) <= 0:
        return theta
    return layout.pack(damping.project(mats), None if log_scale is None else float(log_scale))


class _Remembered:
    """``lik`` with its last residuals and normal equations remembered, for the fit.

    The Levenberg–Marquardt runs of :func:`bayesdsm.model.fit.least_squares` ask again
    for the normal equations at the point where the previous run ended (the ``JᵀJ`` it
    returns, then the start of the next re-whitened run, whose ``z = 0`` maps back to
    the same ``θ`` bit for bit), and for the residuals at the start of each run: these
    are returned from memory, so the fit is the same to the last bit and one ``JᵀJ``
    (the fit's dominant cost: ``O(n_freq·n⁶)``) is formed per distinct ``θ``. Keyed by
    the bytes of ``θ``; nothing else of ``lik`` changes during a fit.
    """

    _KEEP = 2  # points remembered per quantity

    def __init__(self, lik) -> None:
        self._lik = lik
        self._memo: dict[str, dict[tuple, object]] = {"r": {}, "n": {}}

    def __getattr__(self, name: str):
        return getattr(self._lik, name)

    def _get(self, what: str, theta: np.ndarray, compute):
        theta = np.ascontiguousarray(theta, dtype=float)
        key = (theta.shape, theta.tobytes())
        memo = self._memo[what]
        if key not in memo:
            if len(memo) >= self._KEEP:
                memo.pop(next(iter(memo)))
            memo[key] = compute(theta)
        return memo[key]

    def residuals(self, theta: np.ndarray) -> np.ndarray:
        """As ``lik.residuals`` (a copy: callers may not write into the memory)."""
        return self._get("r", theta, self._lik.residuals).copy()

    def normal_equations(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """As ``lik.normal_equations`` (copies)."""
        A, g = self._get("n", theta, self._lik.normal_equations)
        return A.copy(), g.copy()


#: Fraction of the prior box's width within which a fitted error-model parameter counts
#: as on its edge (:func:`error_mode` then refuses the model).
_EDGE = 1e-6


def refuse_on_edge(name: str, err: ErrorModel, eta: np.ndarray) -> None:
    """``ValueError`` if a parameter of ``eta`` lies within :data:`_EDGE` of ``err``'s box."""
    width = err.hi - err.lo
    edge = (eta - err.lo < _EDGE * width) | (err.hi - eta < _EDGE * width)
    if np.any(edge):
        raise ValueError(
            f"the {name} error model's parameters {np.flatnonzero(edge).tolist()} sit on "
            "the edge of their prior box"
        )


def error_mode(
    H, f, w, layout: Layout, dm, name: str, theta0: np.ndarray, decay: float = 0.0
) -> Candidate:
    """Joint mode of the matrices and the error model ``name``, and its Laplace root.

    ``layout``: the matrices only (no ``log s``); ``theta0``: their start (the
    relative model's mode). Alternates the least-squares fit of the matrices at fixed
    ``η`` with the maximum-likelihood ``η`` at fixed matrices until ``η`` moves less
    than 1e-3 (at most 6 times).
    """
    err = make(name, np.abs(H), f, H)
    theta, eta = np.asarray(theta0, dtype=float), None
    psd = dm.psd_lines(w)
    for _ in range(_ALTERNATE):
        e2 = _residual2(H, w, layout, theta, decay)
        new = fit_eta(err, e2, eta)
        moved = np.inf if eta is None else float(np.max(np.abs(new - eta)))
        eta = new
        lik = FRFLikelihood(H, w, err.sigma(eta), layout, psd, decay)
        theta, root = frf_fit(lik, layout, dm, w, [layout.unpack(theta)])
        if moved < _ETA_TOL:
            break
    # a maximum-likelihood level on the edge of the prior's box (measured: the constant
    # of a channel's smooth level at 10x that channel's max |H|, its shape terms
    # offsetting it): the model does not represent these errors, and the sampler cannot
    # start its walkers inside the box around such a mode
    refuse_on_edge(name, err, eta)
    info = fisher(err, eta)
    cov = np.linalg.pinv(info, hermitian=True)
    sd = np.minimum(np.sqrt(np.clip(np.diag(cov), 0.0, None)), _ETA_SD_MAX)
    corr = cov / np.outer(np.sqrt(np.diag(cov)), np.sqrt(np.diag(cov)))
    root_eta = sqrt_cov_scaled(corr * np.outer(sd, sd), sd)
    P, k = root.shape[0], err.k
    joint = np.zeros((P + k, P + k))
    joint[:P, :P], joint[P:, P:] = root, root_eta
    full = ErrorModelLikelihood(H, w, layout, psd, err, eta, decay)
    return Candidate(name, full, np.concatenate([theta, eta]), joint, err, err.k)


def local_mode(H, f, w, layout: Layout, dm, theta0: np.ndarray, decay: float = 0.0) -> Candidate:
    """The ``"local"`` error model: ``σ²`` the local mean of the squared residuals.

    ``σ²_ij(f_k)`` is the mean of ``|e|²`` of the pair ``(i, j), (j, i)`` over the
    :data:`LOCAL_LINES` lines centred on ``f_k`` (fewer at the band's ends), at the
    fit's residuals, alternated with the fit as :func:`error_mode` does. It follows an
    H1 estimate's error wherever it goes (output noise falling like ``1/ω²``, leakage at
    the resonances), but it is a plug-in estimate (an empirical-Bayes step): the
    posterior treats it as given, so the uncertainty of ``σ`` itself (about
    ``1/√(2·LOCAL_LINES)`` ≈ 24 % in ``σ²``) is not propagated. In the comparison each
    block is scored with ``σ²`` from the lines next to it (``holdout``), never its own.
    """
    theta = np.asarray(theta0, dtype=float)
    psd = dm.psd_lines(w)
    for _ in range(_ALTERNATE):
        e2 = _residual2(H, w, layout, theta, decay)
        e2 = 0.5 * (e2 + np.swapaxes(e2, -1, -2))
        s2 = np.maximum(_moving_mean(e2, LOCAL_LINES), np.finfo(float).tiny)
        lik = FRFLikelihood(H, w, np.sqrt(s2), layout, psd, decay)
        new, root = frf_fit(lik, layout, dm, w, [layout.unpack(theta)])
        step = np.max(np.abs(new - theta) / np.maximum(np.abs(theta), 1e-300))
        theta = new
        if step < 1e-6:
            break
    n_noise = int(np.ceil(H.shape[0] / LOCAL_LINES)) * layout.n_tri
    return Candidate("local", lik, theta, root, None, n_noise, _holdout(e2))


def _moving_mean(x: np.ndarray, m: int) -> np.ndarray:
    """Mean over the ``m`` lines centred on each line (axis 0; fewer at the ends)."""
    c = np.concatenate([np.zeros((1, *x.shape[1:])), np.cumsum(x, axis=0)])
    k = np.arange(x.shape[0])
    lo, hi = np.maximum(k - m // 2, 0), np.minimum(k + m // 2 + 1, x.shape[0])
    return (c[hi] - c[lo]) / (hi - lo)[:, None, None]


def _holdout(e2: np.ndarray) -> np.ndarray:
    """``σ²`` of each line from the lines next to its block, not the block's own.

    The mean of ``e2`` over the ``LOCAL_LINES // 2`` lines each side of the line's
    block of :data:`BLOCK_LINES` (one side at the band's ends): shape (n_freq, n, n).
    """
    F, h = e2.shape[0], LOCAL_LINES // 2
    c = np.concatenate([np.zeros((1, *e2.shape[1:])), np.cumsum(e2, axis=0)])
    s = np.arange(0, F, BLOCK_LINES)
    e = np.minimum(s + BLOCK_LINES, F)
    lo, hi = np.maximum(s - h, 0), np.minimum(e + h, F)
    n = (s - lo) + (hi - e)
    mean = ((c[s] - c[lo]) + (c[hi] - c[e])) / n[:, None, None]
    return np.maximum(np.repeat(mean, e - s, axis=0), np.finfo(float).tiny)


def _residual2(H, w, layout: Layout, theta: np.ndarray, decay: float) -> np.ndarray:
    """``|H − Ĥ(θ)|²`` of every element and line (n_freq, n, n)."""
    from ..model.forward import FRFModel

    Hm = FRFModel(layout, w, decay).receptance(layout.unpack(theta[None]), full=True)[0]
    return np.abs(H - Hm) ** 2


def block_loglik(cand: Candidate, seedseq: np.random.SeedSequence, n_draws: int | None = None):
    """Laplace draws' log-likelihood per block of lines: ``(4, n_draws/4, n_block)``.

    Draws outside the prior's support are dropped (the Laplace approximation of a
    truncated posterior), and the rest trimmed to a multiple of 4 chains.
    ``n_draws``: default :data:`N_DRAWS`.
    """
    n_draws = N_DRAWS if n_draws is None else int(n_draws)
    rng = np.random.default_rng(seedseq)
    parts, have = [], 0
    for _ in range(_DRAW_ROUNDS):  # rejection: the Laplace approximation truncated to the prior
        z = rng.standard_normal((n_draws, cand.theta_hat.size))
        X = cand.theta_hat[None] + z @ cand.root.T
        if cand.error is not None:
            n0 = cand.lik.n_theta
            X[:, n0:] = np.clip(X[:, n0:], cand.error.lo, cand.error.hi)
        if cand.holdout is None:
            ll = np.concatenate([cand.lik.pointwise(X[i : i + 64]) for i in range(0, n_draws, 64)])
        else:
            ll = _holdout_loglik(cand, X)
        parts.append(ll[np.all(np.isfinite(ll), axis=1)])
        have += parts[-1].shape[0]
        if have >= n_draws:
            break
    ll = np.concatenate(parts)[:n_draws]
    ll = ll[: 4 * (ll.shape[0] // 4)]
    if ll.shape[0] < 40:
        raise ValueError(
            f"the Laplace draws of the {cand.name!r} error model fall outside the prior "
            f"(M positive definite, L(ω) PSD) in all but {ll.shape[0]} of "
            f"{_DRAW_ROUNDS * n_draws} cases"
        )
    starts = np.arange(0, ll.shape[1], BLOCK_LINES)
    return np.add.reduceat(ll, starts, axis=1).reshape(4, -1, starts.size)


def _holdout_loglik(cand: Candidate, X: np.ndarray) -> np.ndarray:
    """Per-line log-likelihood ``(D, n_freq)`` of draws ``X`` with the held-out ``σ²``."""
    from ..model.error_models import complex_normal_loglik

    lik = cand.lik
    n = lik.H.shape[-1]
    pair = np.zeros((n, n), dtype=int)
    iu = np.triu_indices(n)
    pair[iu] = np.arange(iu[0].size)
    pair[iu[1], iu[0]] = np.arange(iu[0].size)
    lv = np.log(cand.holdout.reshape(cand.holdout.shape[0], -1))
    out = []
    for i in range(0, X.shape[0], 64):
        mats = lik.layout.unpack(X[i : i + 64])
        ok = lik.feasible(mats)
        e = lik.H.reshape(lik.H.shape[0], -1)[None] - lik.model.receptance(mats)[..., pair.ravel()]
        ll = complex_normal_loglik(e.real**2 + e.imag**2, lv).sum(axis=-1)
        out.append(np.where(ok[:, None], ll, -np.inf))
    return np.concatenate(out)


def _block_loo(lls: dict[str, np.ndarray], failed: list[str]) -> tuple[dict, dict]:
    """PSIS-LOO ELPD of every block and the largest Pareto k of each candidate.

    ``lls``: each candidate's ``(4, n_draw, n_block)`` from :func:`block_loglik`.
    Candidates with the same number of draws go through one ArviZ call, their blocks
    side by side: PSIS smooths each point's weights on its own (the relative efficiency
    comes from the posterior group, the same for all), so the result is that of one
    call per candidate, for one call's overhead. Should that call fail, each candidate
    is scored alone, and one that fails is appended to ``failed``.
    """
    from ..criticism.compare import _psis, loo_pointwise

    elpd, kmax = {}, {}
    for shape in sorted({ll.shape[:2] for ll in lls.values()}):
        names = [m for m, ll in lls.items() if ll.shape[:2] == shape]
        try:
            e, k = _psis(np.concatenate([lls[m] for m in names], axis=-1))
        except ValueError:
            for m in names:
                try:
                    elpd[m], kmax[m] = loo_pointwise(lls[m])
                except ValueError as exc:
                    failed.append(f"{m} not scored ({exc})")
            continue
        edges = np.cumsum([0] + [lls[m].shape[-1] for m in names])
        for m, lo, hi in zip(names, edges[:-1], edges[1:], strict=True):
            elpd[m], kmax[m] = e[lo:hi], float(np.max(k[lo:hi]))
    return elpd, kmax


def _clearly_better(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether blockwise ELPDs ``a`` beat ``b`` clearly (the rule of :func:`select`)."""
    from scipy.stats import binom

    d = a - b
    n = d.size
    need = binom.isf(SIGN_ALPHA, n, 0.5)  # wins beyond this have probability <= alpha by chance
    return bool(np.sum(d > 0) > need and n * np.median(d) > SELECT_FLOOR)


def select(cands: list[Candidate], seedseq: np.random.SeedSequence) -> tuple[Candidate, str]:
    """The chosen candidate by block PSIS-LOO (module docstring) and the comparison text."""
    from ..criticism.compare import delta

    lls, failed = {}, []
    for i, c in enumerate(cands):
        child = np.random.SeedSequence(seedseq.entropy, spawn_key=(7919, i))
        try:
            lls[c.name] = block_loglik(c, child)
        except ValueError as exc:
            failed.append(f"{c.name} not scored ({exc})")
    elpd, kmax = _block_loo(lls, failed)
    cands = [c for c in cands if c.name in elpd]
    if not cands:
        raise ValueError("no error model could be scored: " + "; ".join(failed))
    order = sorted(cands, key=lambda c: (c.n_noise, NOISE_MODELS.index(c.name)))
    chosen = order[0]
    for c in order[1:]:  # a richer model replaces the choice only when clearly better
        if _clearly_better(elpd[c.name], elpd[chosen.name]):
            chosen = c
    rows = []
    for c in order:
        d, se = (0.0, 0.0) if c is chosen else delta(elpd[c.name], elpd[chosen.name])
        won = int(np.sum(elpd[c.name] > elpd[chosen.name]))
        rows.append(
            f"{c.name} {d:+.1f} ± {se:.1f}, better in {won} blocks (Pareto k max {kmax[c.name]:.2f})"
        )
    n_block = elpd[chosen.name].size
    reason = (
        f"{chosen.name!r} chosen by PSIS-LOO over {n_block} blocks of {BLOCK_LINES} adjacent "
        f"lines ({N_DRAWS} Laplace draws each): ΔELPD against it: "
        + "; ".join(rows)
        + f". Rule: from the simplest model up, a richer one replaces the choice when it is "
        f"better in more blocks than a one-sided sign test at {SIGN_ALPHA:g} allows and its "
        f"median blockwise gain times the number of blocks exceeds {SELECT_FLOOR:g}"
        + "".join(f"; {x}" for x in failed)
    )
    return chosen, reason
