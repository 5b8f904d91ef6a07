"""Honest comparisons and the model check of each fitted model.

- :func:`score`: the ELPD gain of each model over the base, by PSIS-LOO over blocks of
  adjacent lines where that is reliable (every block's Pareto k ≤ ``K_MAX`` in both
  models, finite), else by exact K-fold over the same blocks (:mod:`.kfold`), except
  where the in-sample gain Δlppd already bounds ΔELPD below the naming floor
  (``"bound"``: each effect nests the base with more parameters, so its LOO penalty is
  at least the base's). A gain
  that is non-finite or absurd (:func:`.compare.absurd`) means a fit or its draws failed:
  it is marked unreliable and never ranked or named.
- :func:`adequacy`: the posterior predictive check of ``identify``
  (:func:`bayesdsm.posterior.adequacy.check`) applied to any model's fit. The check
  synthesises the viscous ``(K − ω²M + jωC)⁻¹`` of the fitted structure; it is given the
  data with the model's own effect taken out, ``H − Ĥ_model + Ĥ_structure``, so its
  residuals are exactly the model's ``H − Ĥ_model`` and its passivity and incompleteness
  rules see the structure (its damping law as ``identify`` names it).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .._linalg import inv
from ..model import damping
from ..posterior.adequacy import Adequacy, check
from . import _model as m
from .compare import BLOCK_LINES, ELPD_FLOOR, K_MAX, absurd, delta
from .kfold import MAX_DROPPED_FOLDS, N_FOLDS, kfold_blocks, usable


@dataclass(frozen=True, eq=False)
class Score:
    """The comparison of one model with the base model.

    Attributes
    ----------
    gain_b : ndarray, shape (n_block,)
        ELPD gain of each block of lines over the base model.
    delta, se : float
        Their sum and its SE (NaN when the comparison failed).
    k_max : float
        Largest PSIS Pareto k of either model's blocks.
    method : str
        ``"psis-loo"`` or ``"k-fold"``.
    reliable : bool
    note : str
    """

    gain_b: np.ndarray
    delta: float
    se: float
    k_max: float
    method: str
    reliable: bool
    note: str


def psis_ok(run) -> bool:
    """Whether a run's leave-one-block-out PSIS estimate is finite with every k ≤ ``K_MAX``."""
    return bool(np.all(np.isfinite(run.elpd_b)) and np.max(run.k_b) <= K_MAX)


def score(base, runs: list, starts: np.ndarray, gen: np.random.Generator, n_draws: int):
    """A :class:`Score` per run, and the seconds spent in K-fold refits.

    ``base``, ``runs``: fitted models with ``elpd_b``, ``k_b`` (blocks ``starts``), ``effect``
    and ``fit``. The K-fold draws are seeded by ``gen`` (one child per model, in order).
    """
    d = base.effect.data
    n_el = d.n**2
    cache: dict[int, tuple[np.ndarray, bool]] = {}
    seconds = 0.0

    def kfold(run):
        nonlocal seconds
        if id(run) not in cache:
            t0 = time.perf_counter()
            cache[id(run)] = kfold_blocks(run.effect, run.fit.x, starts, gen.spawn(1)[0], n_draws)
            seconds += time.perf_counter() - t0
        return cache[id(run)]

    out = []
    for r in runs:
        k_all = np.concatenate([r.k_b, base.k_b])
        k_max = float(np.max(k_all)) if np.all(np.isfinite(k_all)) else float("nan")
        gain_in = r.lppd - base.lppd
        if psis_ok(r) and psis_ok(base):
            g, method, ok, note = r.elpd_b - base.elpd_b, "psis-loo", True, ""
        elif gain_in <= ELPD_FLOOR:
            # Every effect nests the base model with more parameters, so its LOO penalty
            # is at least the base's and ΔELPD ≤ Δlppd (the in-sample gain): below the
            # naming floor already, whatever K-fold would give. Not recomputed.
            g = r.elpd_b - base.elpd_b
            if not (np.all(np.isfinite(g)) and g.sum() <= gain_in):
                g = np.full(g.shape, gain_in / g.size)  # the bound itself, spread evenly
            method, ok = "bound", True
            note = (
                f"PSIS-LOO unreliable; not recomputed: the in-sample gain Δlppd = {gain_in:.3g} "
                f"<= {ELPD_FLOOR:g} bounds ΔELPD below the naming floor"
            )
        else:
            (eb, okb, cvb), (er, okr, cvr) = kfold(base), kfold(r)
            keep, ok = usable(okb, okr)
            n_stop = int(np.unique(np.flatnonzero(~cvb & okb) % N_FOLDS).size)
            n_stop_r = int(np.unique(np.flatnonzero(~cvr & okr) % N_FOLDS).size)
            g, method = np.where(keep, er - eb, np.nan), "k-fold"
            why = f"Pareto k up to {k_max:.3g} > {K_MAX}" if np.isfinite(k_max) else "non-finite"
            note = (
                f"PSIS-LOO unreliable ({why}); recomputed by exact {N_FOLDS}-fold over blocks "
                f"of {BLOCK_LINES} lines"
            )
            if not ok:
                note += (
                    f"; more than {MAX_DROPPED_FOLDS} fold's refit failed, so the K-fold "
                    "value is not trusted"
                )
            elif not keep.all():
                note += (
                    f"; one fold's refit failed: its {int(np.sum(~keep))} of {keep.size} "
                    "blocks are left out of the comparison"
                )
            if n_stop or n_stop_r:
                note += (
                    f"; refits that stopped on their iteration limit (kept): base {n_stop}, "
                    f"this model {n_stop_r} of {N_FOLDS}"
                )
        fin = g[np.isfinite(g)]
        with np.errstate(over="ignore", invalid="ignore"):  # overflow: non-finite, not ranked
            dl, se = delta(fin, np.zeros_like(fin)) if fin.size >= 2 else (np.nan, np.nan)
        if method != "k-fold" and fin.size < g.size:
            dl, se = np.nan, np.nan
        if absurd(dl, d.freqs.size, n_el, max(abs(gain_in), _rescaled_gain(base, r))):
            ok = False
            note = (note + "; " if note else "") + (
                f"the comparison gave a {'non-finite' if not np.isfinite(dl) else 'absurd'} "
                "ΔELPD: a fit or its posterior draws failed, so it is not ranked"
            )
            dl, se = np.nan, np.nan
        if not ok:  # an untrusted comparison has no ΔELPD to print or rank
            dl, se = np.nan, np.nan
        out.append(Score(g, float(dl), float(se), k_max, method, bool(ok), note))
    return out, seconds


def _rescaled_gain(base, run) -> float:
    """The base's in-sample misfit gain measured on ``run``'s own fitted noise level.

    With the level estimated in each model, the in-sample gain Δlppd grows only with the
    log of the residuals' ratio (each model's level absorbs its own misfit), but a
    held-out block the base misfits is scored against the level fitted without it,
    which grows with the square: the 1 s roving-hammer records of the free–free chain
    under the ``"range"`` error shape gave a K-fold ΔELPD of 2.5e5 against Δlppd 5.0e3
    (residual ratio 0.04), an honest value that ``2|Δlppd|`` called absurd. The bound
    is ``(Σ|R_base|² − Σ|R_run|²)/σ²_run`` (in ``run``'s whitening), 0 when the
    noise was given or a fit is missing.
    """
    fb, fr = getattr(base, "fit", None), getattr(run, "fit", None)
    if fb is None or fr is None or getattr(run.effect.data, "noise_known", True):
        return 0.0
    return float(max(fb.sumsq - fr.sumsq, 0.0) / fr.r2)


def adequacy(run) -> Adequacy:
    """The model check of ``identify`` for one fitted model (module docstring)."""
    e, d = run.effect, run.effect.data
    names = damping.get(e.damping).names
    x = run.fit.x[None]

    def mats(X):
        M, K, C = m.base_mats(X, d)
        blocks = {"C": C, **e.posterior_vars(X)}
        return {"K": K, "M": M, **{b: blocks[b] for b in names}}

    point = {k: a[0] for k, a in mats(x).items()}
    w = d.omega[:, None, None]
    with np.errstate(all="ignore"):
        H_fit = e.forward(x)[0]
        H_struct = inv(point["K"][None] - w**2 * point["M"][None] + 1j * e.L(x)[0])
    Hc = d.H - H_fit + H_struct
    if d.noise_known or d.error_model == "relative":
        level = None if d.noise_known else float(np.sqrt(run.fit.r2))
        return check(Hc, d.freqs, 1.0 / d.w, mats(run.X), e.damping, level, d.noise_known, point)
    # an estimate's error shape times its fitted level, checked as a given σ (as identify
    # checks a fitted error model); its level is no relative miss (rule a not applied),
    # and the "range" shape's level is fitted to these residuals (rule b')
    sigma = np.sqrt(run.fit.r2) / d.w
    return check(
        Hc, d.freqs, sigma, mats(run.X), e.damping, None, True, point,
        fitted_sigma=d.error_model == "range",
    )  # fmt: skip
