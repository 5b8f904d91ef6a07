"""``compare_tests``: one test's modal model predicts a second test; criticise the prediction.

Two tests of one structure measure different rows or columns of its FRF matrix with
different exciters, sensors, windows and channels. The first (``reference``, a row or
a column) is fitted by :func:`bayesdsm.modal.fit_modes` and mass-normalised at its
driving point; that predicts every element of the second (``other``) by
:func:`bayesdsm.modal.predict_column`. What the prediction gets wrong is what differs
between the tests; each candidate is an effect of :mod:`bayesdsm.criticism.modal_effects`
and the selection is :mod:`bayesdsm.criticism.selection`.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import replace

import numpy as np

from .. import _validate as v
from ..io import Dof, FRFData
from ..modal import fit_modes, hanning_table, mass_normalise, peaks
from . import blocks as bk
from .critique import Critique, Finding
from .modal_effects import CrossModel, State, fit_global, point_delay, point_gain
from .selection import Candidate, Selector

#: Effects ``compare_tests`` considers.
CROSS_EFFECTS = (
    "channel_gain",
    "channel_delay",
    "attachment",
    "roving_mass",
    "exponential_window",
    "leakage",
)

#: What one test cannot separate, and what the second test adds (stated in the report).
CROSS_LIMITS = (
    "Within one row (roving hammer) a gain or a reversed polarity at one point is "
    "absorbed by that point's real residues; against a second test it is not: the "
    "second test's model fixes that element's residues, so the gain shows.",
    "An exponential window of unknown tau is, within one test, another passive viscous "
    "system (every pole's decay rate + 1/tau); two tests with different windows differ "
    "by that shift, which is then measured (exponential_window: tau_s > 0 for a window "
    "on `other`'s records, < 0 for one on `reference`'s).",
    "A delay is absorbed by free complex residues; this model's residues are real and "
    "come from the other test, so a channel delay is a phase linear in frequency.",
    "An attachment fixed during a whole test moves every pole of that test; it is seen "
    "only against a test without it (attachment at `other`'s fixed point).",
    "A gain common to every element of `other` (its force channel) is a force "
    "calibration or polarity error of `other` or a mass-normalisation error of "
    "`reference`: the two are not separated.",
    "The ΔELPD is exact K-fold over blocks of neighbouring lines; the residuals are "
    "mostly model error, so read it as a ranking under one error model, not as odds.",
)


def _vector(data: object, name: str) -> tuple[np.ndarray, tuple, Dof, str]:
    """``(Y (n_freq, n_points), points, fixed point, "row" | "column")`` of an FRFData."""
    if not isinstance(data, FRFData):
        raise TypeError(f"{name} must be a bayesdsm.io.FRFData; received {type(data).__name__}")
    n_out, n_in = data.H.shape[1:]
    if n_out == 1 and n_in >= 2:
        return data.H[:, 0, :], data.cols, data.rows[0], "row"
    if n_in == 1 and n_out >= 2:
        return data.H[:, :, 0], data.rows, data.cols[0], "column"
    raise ValueError(
        f"{name} must be one row (1 x n) or one column (n x 1) with n >= 2; received "
        f"H of shape {data.H.shape}"
    )


def match(point: Dof, points: tuple, name: str) -> Dof:
    """The entry of ``points`` equal to ``point``, else the one with its node."""
    if point in points:
        return point
    same = [p for p in points if p.node == point.node]
    if len(same) != 1:
        raise ValueError(f"{name}: point {point} is not among the reference's points")
    return same[0]


def _window(data: FRFData) -> tuple | None:
    """Hann-window table of a test whose response window is Hanning (T = 1/resolution)."""
    for e in data.metadata.get("elements", []):
        acq = e.get("acquisition", {})
        win = (acq.get("response_window") or {}).get("type", "")
        if str(win).lower().startswith("hann") and acq.get("resolution_hz"):
            return hanning_table(1.0 / float(acq["resolution_hz"]))
    return None


def _band(band: object, f: np.ndarray) -> np.ndarray:
    if band is None:
        return np.ones(f.size, dtype=bool)
    try:
        lo, hi = (float(b) for b in band)  # type: ignore[union-attr]
    except (TypeError, ValueError) as exc:
        raise TypeError(f"band must be a (f_lo, f_hi) pair in Hz; received {band!r}") from exc
    if not lo < hi:
        raise ValueError(f"band must have f_lo < f_hi; received {band!r}")
    return (f >= lo) & (f <= hi)


def effects_arg(effects: Iterable[str] | None, allowed: tuple) -> tuple:
    """``effects`` checked against ``allowed`` (all of them for None)."""
    if effects is None:
        return allowed
    out = (effects,) if isinstance(effects, str) else tuple(effects)
    for e in out:
        v.choice("effects", e, allowed)
    if not out:
        raise ValueError("effects must name at least one effect; received an empty list")
    return out


def _estimate(c: Candidate, points: tuple) -> tuple[dict, dict]:
    """Contract estimate keys and 90 % intervals of a candidate."""
    se, cov, iv = bk.jackknife(c.full, c.folds)
    x, lo, hi = c.full, iv[0], iv[1]

    def pair(i):
        return float(lo[i]), float(hi[i])

    if c.effect == "channel_gain":
        return {"gain": float(x[0])}, {"gain": pair(0)}
    if c.effect == "channel_delay":
        return {"delay_s": float(x[0])}, {"delay_s": pair(0)}
    if c.effect == "attachment":
        return (
            {"added_mass": float(x[0]), "added_stiffness": float(x[1])},
            {"added_mass": pair(0), "added_stiffness": pair(1)},
        )
    if c.effect == "roving_mass":
        return {"added_mass": float(x[0])}, {"added_mass": pair(0)}
    if c.effect == "exponential_window":
        d, (a, b) = -float(x[0]), sorted((-float(hi[0]), -float(lo[0])))
        tau = (1 / b, 1 / a) if a * b > 0 else (-np.inf, np.inf)
        return {"tau_s": 1 / d if d else np.inf, "decay_per_s": d}, {"tau_s": tau, "decay_per_s": (a, b)}
    u, (a, b) = float(x[0]), pair(0)
    rec = (1 / b if b > 0 else np.inf, 1 / a if a > 0 else np.inf)
    return {"record_length_s": 1 / u if u > 0 else np.inf}, {"record_length_s": rec}


def location(c: Candidate, points: tuple, fixed: Dof) -> tuple:
    """Location of a candidate: its point, the fixed point (a channel of every element), or ()."""
    if c.kind == "point":
        return (points[c.index],)
    if c.effect in ("channel_gain", "channel_delay", "attachment"):
        return (fixed,)
    return ()


def findings(sel: Selector, cands: list[Candidate], points, fixed, gen, final=None) -> list[Finding]:
    """One :class:`Finding` per candidate: estimates, 90 % intervals, ΔELPD, Pareto k.

    ``final``: the final state; an accepted gain (of the force channel or of a point)
    is reported at its final value (refitted with the later causes), its interval
    moved with it.
    """
    out = []
    for c in cands:
        est, iv = _estimate(c, points)
        if final is not None and c.effect == "channel_gain" and c.kind != "joint_delay":
            # a point's gain starts at 1 and is accepted once, so final.g is its value
            now = final.q[4] if c.kind == "global" else final.g[c.index]
            ref = c.full[0]
            if ref != 0:
                r = now / ref
                est = {"gain": float(now)}
                iv = {"gain": tuple(float(x) for x in sorted((iv["gain"][0] * r, iv["gain"][1] * r)))}
        elif final is not None and c.kind == "global":
            # refitted with the later causes: reported at the final values, intervals moved
            c = replace(c, full=final.values(c.names), folds=c.folds + final.values(c.names) - c.full)
            est, iv = _estimate(c, points)
        _, cov, _ = bk.jackknife(c.full, c.folds)
        k = _pareto(sel, c, cov, gen)
        R0 = sel.resid(sel.cm.predict(c.prev))
        R1 = sel.resid(sel.cm.predict(c.state))
        gain = {"residual_ratio": float(np.linalg.norm(R1) / np.linalg.norm(R0))}
        out.append(Finding(c.effect, location(c, points, fixed), est, iv, c.delta, c.se, gain, k))
    return out


def _pareto(sel: Selector, c: Candidate, cov: np.ndarray, gen) -> float:
    prev, cm, b = c.prev, sel.cm, sel.blocks
    P0 = cm.predict(prev)

    def pred(th):
        if c.kind == "global":
            return cm.predict(c.state.with_values(c.names, th))
        if c.kind == "joint_delay":
            return P0 * np.exp(-2j * np.pi * cm.freqs[:, None] * th[0])
        P = P0.copy()
        f = cm.freqs
        fac = th[0] if c.effect == "channel_gain" else np.exp(-2j * np.pi * f * th[0])
        P[:, c.index] *= fac
        return P

    s2 = bk.scales(sel.resid(pred(c.full)), sel.all)

    def ll_of(th):
        return bk.block_sums(bk.loglik(sel.resid(pred(th)), s2), b).ravel()

    try:
        return bk.psis_k(ll_of, c.full, cov, gen)
    except (ValueError, np.linalg.LinAlgError):
        return float("nan")


def exact_folds(sel: Selector, acc: list[Candidate], final: State) -> list[Candidate]:
    """Accepted global effects with folds refitted exactly, when a truncation is among them.

    The folds of a global candidate are one Gauss-Newton step from the full-data optimum
    (:func:`~bayesdsm.criticism.modal_effects.linearised_folds`). The cost in a record
    length ``T`` is a comb (its valleys about ``1/(4 f_max)`` wide), so a fold's optimum
    moves much farther than one step says: on the UFSC column with a 0.3635 s truncation
    injected, the jackknife's 90 % interval of ``T`` is ±10 µs from the candidate's folds,
    ±25 µs from the final joint model's linearised folds and ±236 µs from exact refits
    (the injected value 35 µs from the estimate). With a truncation accepted, every
    accepted global parameter is therefore refitted jointly without each block (nonlinear
    least squares from the final state, the block's lines given zero weight), and those
    folds give the intervals. Costs about 1 s per block (60 s for 58 blocks, 12 points).
    """
    glob = [c for c in acc if c.kind == "global"]
    if not any(c.effect == "leakage" for c in glob):
        return acc
    names = tuple(dict.fromkeys(n for c in glob for n in c.names))
    s2 = bk.scales(sel.resid(sel.cm.predict(final)), sel.all)
    W = sel.w[:, None] / np.sqrt(s2)
    folds = np.empty((sel.K, len(names)))
    for k in range(sel.K):
        Wk = np.where((sel.blocks == k)[:, None], 0.0, W)
        folds[k] = fit_global(sel.cm, sel.Y, Wk, final, names)[0]
    full = final.values(names)
    out = []
    for c in acc:
        if c.kind == "global":
            ix = [names.index(n) for n in c.names]
            c = replace(c, full=full[ix], folds=folds[:, ix])
        out.append(c)
    return out


def _named_by(sel: Selector, acc: list[Candidate]) -> list[str]:
    """Which rule accepted each cause: the 4-SE rule over cells, or the per-record rule."""
    out = []
    for c in acc:
        rec = sel.named_by.get((c.effect, round(c.delta, 9)))
        out.append(
            "4 SE" if rec is None else f"records ({rec[0]} of {rec[1]} gain, t above the 4-SE tail)"
        )
    return out


def cross_model(
    reference: FRFData, other: FRFData, *, band: tuple | None = None, settings: Mapping | None = None
) -> tuple[CrossModel, np.ndarray, np.ndarray, dict]:
    """The model of ``other`` from ``reference`` (see :func:`compare_tests`), before criticism.

    Returns
    -------
    cm : CrossModel
        On ``other``'s lines inside ``band`` and ``reference``'s span.
    Y : ndarray, complex, shape (n_freq, n_points)
        ``other`` on those lines, in ``reference``'s kind.
    w : ndarray, shape (n_freq,)
        Line weights ``1 / RMS over points of |Y|``.
    info : dict
        ``"state"`` (the base :class:`~bayesdsm.criticism.modal_effects.State`),
        ``"points"`` and ``"fixed"`` (``other``'s Dofs), ``"fit"`` (the reference's
        :class:`~bayesdsm.modal.ModalFit`), ``"reference"``/``"other"`` (``"row"`` or
        ``"column"``), ``"reference_fixed"``, ``"keep"`` (lines of ``other`` used).
    """
    Yr, pts_r, fix_r, shape_r = _vector(reference, "reference")
    _vector(other, "other")
    other = other.to(reference.kind)
    Yo, pts_o, fix_o, shape_o = _vector(other, "other")
    if settings is not None and not isinstance(settings, Mapping):
        raise TypeError(f"settings must be a dict; received {type(settings).__name__}")
    extra = set(settings or {}) - {"exponential_window_tau_s"}
    if extra:
        raise ValueError(f"settings: unknown keys {sorted(extra)}; known: exponential_window_tau_s")
    tau = (settings or {}).get("exponential_window_tau_s")
    shift = 0.0
    if tau is not None:
        shift = 1.0 / v.real(tau, "settings['exponential_window_tau_s']", minimum=0.0, strict=True)
    drive_r = match(fix_r, pts_r, "reference's fixed point")
    fr = reference.freqs
    fit = fit_modes(Yr, fr, peaks(Yr, fr), kind=reference.kind, pole_band_hz=6.0, max_nfev=60)
    model = mass_normalise(fit, drive_r, points=pts_r)
    keep = _band(band, other.freqs) & (other.freqs >= fr[0]) & (other.freqs <= fr[-1])
    if keep.sum() < 8:
        raise ValueError(f"band: {int(keep.sum())} lines of other lie in it and in reference's span")
    f, Y = other.freqs[keep], Yo[keep]
    w = 1.0 / np.sqrt(np.mean(np.abs(Y) ** 2, axis=1))
    if not np.all(np.isfinite(w)):
        raise ValueError("other must not vanish on a whole line of the band")
    cm = CrossModel(
        model,
        f,
        tuple(match(p, pts_r, "other's points") for p in pts_o),
        match(fix_o, pts_r, "other's fixed point"),
        drive_r,
        reference.kind,
        _window(other),
    )
    info = {
        "state": State.neutral(len(pts_o), shift),
        "points": pts_o,
        "fixed": fix_o,
        "fit": fit,
        "reference": shape_r,
        "other": shape_o,
        "reference_fixed": fix_r,
        "keep": keep,
    }
    return cm, Y, w, info


def compare_tests(
    reference: FRFData,
    other: FRFData,
    *,
    seed: object = None,
    band: tuple[float, float] | None = None,
    effects: Iterable[str] | None = None,
    settings: Mapping | None = None,
    block_lines: int = bk.BLOCK_LINES,
    max_causes: int = 6,
) -> Critique:
    """Fit the modal model to ``reference``, predict ``other``, criticise the prediction.

    Parameters
    ----------
    reference, other : FRFData
        One row (``H(s, p)`` over points ``p``, roving hammer) or one column (``H(p, d)``,
        roving sensor) each, of one structure, with point ids (:func:`bayesdsm.io.assemble`).
        ``reference``'s points must include its fixed point (the driving point, where it
        is mass-normalised) and ``other``'s fixed point and roving points (matched by
        ``Dof``, else by node). ``other`` is converted to ``reference``'s ``kind``.
    seed : int or numpy.random.Generator, optional
        Seeds the PSIS diagnostic's draws (nothing else is random).
    band : (f_lo, f_hi), optional
        Lines (Hz) of ``other`` compared; default those inside ``reference``'s span.
    effects : iterable of str, optional
        Subset of :data:`CROSS_EFFECTS` (default all; ``roving_mass`` only for an
        ``other`` column, whose sensor roves).
    settings : dict, optional
        ``"exponential_window_tau_s"``: a known exponential window of ``reference``'s
        records (its decay ``1/τ`` is removed from the base model's poles).
    block_lines : int
        Lines per block of the K-fold (:mod:`bayesdsm.criticism.blocks`): about a
        mode's half-power bandwidth, the span over which neighbouring lines correlate.
    max_causes : int
        At most this many effects are accepted in turn.

    Returns
    -------
    Critique
        ``cause``: the first effect accepted (``"none"`` if none is clear);
        ``checks["causes"]``: every accepted ``(effect, location)`` in order; ``findings``:
        the accepted ones (ΔELPD over the model before each), then the candidates of the
        last round (ΔELPD over the final model); locations are ``Dof`` s of ``other``;
        ``checks["named_by"]``: the rule that accepted each cause (``"4 SE"`` or the
        per-record rule);
        ``checks["point_gain"]``, ``checks["point_delay_s"]`` (n_points,): the least-squares
        gain and delay of every element of ``other`` on the final model (each point's own
        mismatch, named or not);
        ``base``: the reference's :class:`bayesdsm.modal.ModalModel`; ``extended``: the
        final parameters (dict). ``other``'s Hann window (from its headers) is in the
        base model.

    Notes
    -----
    Model, likelihood and scores: :mod:`bayesdsm.criticism.modal_effects`,
    :mod:`bayesdsm.criticism.blocks`. An effect is accepted when its ΔELPD over the
    current model exceeds ``max(4 SE, 4)``, or, for an effect of every element (a
    window, a sensor mass, a truncation, ...), when the ΔELPD of each element (a record
    of the roving test) has a t statistic above the Student-t quantile of the same
    one-sided tail (:func:`bayesdsm.criticism.compare.clear_by_records`:
    ``checks["named_by"]``). Both sides of a comparison are held out:
    the accepted global effects' parameters are refitted with the candidate's in every
    fold, and refitted without it for the current model (a point effect is scored with
    the global parameters at their full-data values on both sides). When no single
    effect is clear, every pair of global effects is fitted jointly and the best clear
    pair is accepted together (a truncated record's ripples move with the poles that
    an attachment moves; neither shows alone). What one test cannot separate and the
    second does: :data:`CROSS_LIMITS` (in the report).
    """
    n_bl = v.positive_int(block_lines, "block_lines")
    n_causes = v.positive_int(max_causes, "max_causes")
    gen = v.rng(seed)
    _vector(reference, "reference")
    shape_o = _vector(other, "other")[3]
    allowed = (
        CROSS_EFFECTS if shape_o == "column" else tuple(e for e in CROSS_EFFECTS if e != "roving_mass")
    )
    names = effects_arg(effects, allowed)
    cm, Y, w, info = cross_model(reference, other, band=band, settings=settings)
    pts_o, fix_o, fit, f = info["points"], info["fixed"], info["fit"], cm.freqs
    shape_r, fix_r = info["reference"], info["reference_fixed"]
    model = cm.model
    n_pts_r = model.n_points
    sel = Selector(cm, Y, w, n_bl, names)
    state0 = info["state"]
    acc, rest, final, base_elpd, cur_elpd, failed = sel.run(state0, n_causes)
    acc = exact_folds(sel, acc, final)
    fds = findings(sel, acc, pts_o, fix_o, gen, final) + findings(sel, rest, pts_o, fix_o, gen)
    na = len(acc)
    notes = [
        f"reference: {shape_r} at {fix_r} ({n_pts_r} points), {fit.natural_hz.size} modes, "
        f"fit residual {fit.rel_residual:.3f}, {int(model.scalable.sum())} modes mass-normalised",
        f"other: {shape_o} at {fix_o} ({len(pts_o)} points), {f.size} lines "
        f"{f[0]:g}-{f[-1]:g} Hz, {sel.K} blocks of {n_bl} lines; Hann-window bias in the "
        f"base: {cm.hanning is not None}",
    ]
    P0, P1 = cm.predict(state0), cm.predict(final)
    checks = {
        "model": "modal",
        "test": "compare_tests",
        "causes": [(fd.effect, fd.location) for fd in fds[:na]],
        "misfit_base": float(np.linalg.norm(sel.resid(P0)) / np.linalg.norm(w[:, None] * Y)),
        "misfit_final": float(np.linalg.norm(sel.resid(P1)) / np.linalg.norm(w[:, None] * Y)),
        "n_accepted": na,
        "named_by": _named_by(sel, acc),
        "failed_models": failed,
        "notes": notes,
        # each point's own mismatch on the final model (closed form; 1 and 0 where the
        # final model explains the element): the baseline an injected effect adds to
        "point_gain": point_gain(Y, P1, w, sel.all),
        "point_delay_s": point_delay(Y, P1, w, f, sel.all),
    }
    return Critique(
        cause=fds[0].effect if na else "none",
        findings=fds,
        base=model,
        extended={"q": final.q, "gain_per_point": final.g, "delay_per_point_s": final.tau, "u": final.u},
        checks=checks,
        settings=dict(settings or {}),
        limits=CROSS_LIMITS,
        curves={
            "freqs": f,
            "elpd_gain": {},
            "blocks": sel.blocks,
            "misfit_base": np.sqrt(np.mean(np.abs(sel.resid(P0)) ** 2, axis=1)),
            "misfit_final": np.sqrt(np.mean(np.abs(sel.resid(P1)) ** 2, axis=1)),
        },
    )
