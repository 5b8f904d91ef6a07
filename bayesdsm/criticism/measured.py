"""``criticize`` of one measured row or column (an ``FRFData`` of one test) on its modal fit.

Base model: :func:`bayesdsm.modal.fit_modes` of the vector itself (shared poles, real
residues and residual terms per point; ``refine=True``: modes the peaks of ``|H|`` miss
are added where the first fit's residual peaks). What one test can reveal on that base, point by
point (locations are ``Dof`` s):

- ``channel_delay`` at a point (or of every point: the fixed channel): real residues
  cannot make a phase linear in frequency;
- ``roving_mass`` (a column, whose sensor roves): each element's poles move with
  ``φ_r(p)²`` of the point, ``Ω_r(p)² = Ω_r² (1 − m (φ_r(p)² − mean_p φ_r²))``.

What it cannot (:data:`SINGLE_LIMITS`, in the report): a gain or a reversed polarity at
one point (absorbed by that point's residues; only the driving point's sign shows, as
negative driving-point residues), an exponential window of unknown τ (another passive
viscous system), an attachment fixed during the whole test (every pole moved alike).
:func:`bayesdsm.compare_tests` finds those against a second test.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import replace

import numpy as np

from .. import _validate as v
from ..io import FRFData
from ..modal import fit_modes, mass_normalise, peaks
from ..modal._basis import design, jw_power, realify
from . import blocks as bk
from .critique import Critique
from .crosstests import _band, _named_by, _vector, effects_arg, findings, match
from .modal_effects import DELAY_GRID, State
from .selection import Candidate, Selector

SINGLE_EFFECTS = ("channel_delay", "roving_mass")

SINGLE_LIMITS = (
    "A gain or a reversed polarity at one point of a row or column is absorbed by that "
    "point's residues (free real residues; no shape continuity is imposed): one test "
    "cannot see it. Only the driving point's polarity shows (negative driving-point "
    "residues, reported below). compare_tests against a second test finds it.",
    "An exponential window of unknown tau is another passive viscous system (every "
    "pole's decay + 1/tau): one test cannot see it; a second test with another window can.",
    "An attachment fixed during the whole test moves every pole alike: absorbed by the "
    "poles; a second test without it shows it (compare_tests: attachment).",
    "A delay would be absorbed by free complex residues; this fit's residues are real, "
    "so a channel delay shows as a phase linear in frequency. The real residues still "
    "absorb the real part of exp(-j w_r tau) at each mode, so a point's delay is read "
    "with that point's residues refitted for each trial delay. A phase the real residues "
    "cannot make is not always a delay (complex modes, a mode missing from the base): a "
    "delay is scored against a frequency-independent phase of the same element(s) "
    "where that beats the base, and named only if it is clearly better.",
    "The base model's poles and residues are fitted once on every line; the K-fold over "
    "blocks of lines refits only each effect's parameters and the scales.",
)
#: Grid of the constant phase (rad) of a delay's alternative (:func:`_delay_candidate`).
PHASE_GRID = np.linspace(-np.pi / 2, np.pi / 2, 181)
#: Grid of the roving sensor's mass (kg) before the parabola refinement.
MASS_GRID = np.linspace(-0.02, 0.06, 41)


class _SelfModel:
    """The modal fit of the vector itself, with per-point gain, delay and sensor mass.

    A point with a delay ``τ_p`` keeps its real residues and residual terms refitted
    to ``Y_p e^{+jωτ_p}`` (linear least squares on the fit's shared poles): a delay
    read off residues fitted to the delayed element would be read against residues
    that already absorbed what they could of it (the real part of ``e^{−jω_rτ}`` at
    each mode).
    """

    def __init__(self, fit, model, f, kind, Y):
        self.fit, self.freqs, self.kind, self.Y = fit, f, kind, Y
        w = 2 * np.pi * f
        p = v.KIND_POWER[kind]
        self.fac, self.w = jw_power(w, p), w
        self.res = fit.lower * jw_power(w, p - 2)[:, None] + fit.upper * self.fac[:, None]
        phi2 = model.shapes**2
        self.dphi2 = phi2 - phi2.mean(axis=1, keepdims=True)  # (n_modes, n_points)
        #: the basis of every element, (n_freq, n_modes + 2), and its weighted real form
        self.B = design(fit.natural_hz, fit.zeta, w, p)
        self.Bw = realify(self.B * fit.weights[:, None])

    def refit(self, tau: np.ndarray, lines: np.ndarray, phase: bool = False) -> np.ndarray:
        """Prediction (n_freq, n_points, n_tau) of each element with delay ``tau`` (s).

        ``tau``: (n_tau,) for every element, or (n_points, n_tau) per element. Residues
        and residual terms refitted on ``lines`` to ``Y e^{+jωτ}``, then delayed:
        ``B x(τ) e^{−jωτ}`` on every line. ``phase``: ``tau`` holds constant phases
        ``φ`` (rad) instead, the rotation ``e^{−jφ}`` on every line.
        """
        tau = np.broadcast_to(tau, (self.Y.shape[1], np.shape(tau)[-1]))
        if phase:
            rot = np.broadcast_to(np.exp(1j * tau)[None], (self.freqs.size, *tau.shape))
        else:
            rot = np.exp(2j * np.pi * self.freqs[:, None, None] * tau[None])  # (n_freq, n_p, n_tau)
        wt = self.fit.weights[lines, None, None]
        T = self.Y[lines, :, None] * rot[lines] * wt  # (n_l, n_p, n_tau)
        Bw = realify(self.B[lines] * self.fit.weights[lines, None])
        x = np.linalg.lstsq(Bw, realify(T).reshape(Bw.shape[0], -1), rcond=None)[0]
        P = (self.B @ x).reshape(self.freqs.size, *T.shape[1:])
        return P / rot

    def modal(self, m: np.ndarray) -> np.ndarray:
        """Prediction for sensor masses ``m`` (n_m,), shape (n_m, n_freq, n_points)."""
        W2 = (2 * np.pi * self.fit.natural_hz) ** 2
        W2p = W2[None, :, None] * (1 - m[:, None, None] * self.dphi2[None])  # (n_m, r, p)
        s2 = 2j * self.fit.sigma[None, :, None, None] * self.w
        D = 1.0 / (W2p[..., None] - self.w**2 + s2)  # (n_m, r, p, f)
        return np.einsum("rp,mrpf->mfp", self.fit.residues, D) * self.fac[:, None] + self.res

    def predict(self, s: State) -> np.ndarray:
        P = self.modal(np.array([s.q[3]]))[0]
        for p in np.flatnonzero(s.tau):
            P[:, p] = self.refit(s.tau[p : p + 1], np.ones(self.freqs.size, bool))[:, p, 0]
        return s.g * P * np.where(s.tau != 0, 1.0, np.exp(-2j * np.pi * self.freqs[:, None] * s.tau))


class _SelfSelector(Selector):
    def point_candidates(self, name, state, cur_elpd, P_cur, skip):
        """The joint delay as for two tests; a point's delay with its residues refitted."""
        out = super().point_candidates(name, state, cur_elpd, P_cur, skip)
        if name != "channel_delay":
            return out
        skip = set(skip) | set(np.flatnonzero(state.tau))
        joint = [_joint_against_phase(self, c, cur_elpd, P_cur) for c in out if c.kind == "joint_delay"]
        return joint + [_delay_candidate(self, state, cur_elpd, skip)]

    def global_candidate(self, name, state, cur_elpd, P_cur, joint=()):
        """The roving sensor's mass: grid and parabola on the training lines of each fold.

        ``joint`` is unused: the mass is the only global effect of one test.
        """
        Y, w = self.Y, self.w
        s2 = bk.scales(self.resid(P_cur), self.all)
        per_line = np.concatenate(  # (n_m, n_freq), in chunks of the grid to bound memory
            [
                (np.abs(w[None, :, None] * (Y[None] - _predict_many(self.cm, state, m))) ** 2 / s2).sum(
                    2
                )
                for m in np.array_split(MASS_GRID, 8)
            ]
        )

        def best(lines):
            c = per_line[:, lines].sum(axis=1)
            i = int(np.clip(np.argmin(c), 1, MASS_GRID.size - 2))
            y0, y1, y2 = c[i - 1 : i + 2]
            den = y0 - 2 * y1 + y2
            off = 0.5 * (y0 - y2) / den if den > 0 else 0.0
            return MASS_GRID[i] + np.clip(off, -1, 1) * (MASS_GRID[1] - MASS_GRID[0])

        full = np.array([best(self.all)])
        folds = np.array([[best(self.blocks != k)] for k in range(self.K)])
        names = ("m_sensor",)
        elpd = bk.kfold(
            lambda k: self.resid(
                self.fold_points(self.cm.predict(state.with_values(names, folds[k])), k)
            ),
            self.blocks,
        )
        d, se = bk.compare(elpd, cur_elpd, self.blocks)
        st = state.with_values(names, full)
        return Candidate(name, "global", None, names, full, folds, elpd, st, d, se)


def _delay_candidate(sel: _SelfSelector, state: State, cur_elpd: np.ndarray, skip) -> Candidate:
    """The best point's delay, each element's residues refitted with it (:class:`_SelfModel`).

    Full data: a grid (:data:`DELAY_GRID`) and a parabola per element. Each fold: the
    residues and the delay refitted on its training lines (a local grid around the
    full-data delay); the base's residues are refitted per fold too (delay 0), so both
    sides of the comparison hold the element's residues out.

    A delay is a phase linear in frequency. Its alternative is a phase the real residues
    cannot make but that is not linear in frequency (complex modes, a mode missing from
    the base): represented by a frequency-independent phase ``e^{−jφ}`` of the element,
    fitted the same way (:data:`PHASE_GRID`). The delay is scored against the base or
    against that alternative, whichever scores higher at the point (the uninjected UFSC
    row read 69 µs at point 33 from the 650-800 Hz misfit of missing modes alone: every
    50 Hz band below 650 Hz lost with it).
    """
    cm, b, K = sel.cm, sel.blocks, sel.K
    n_p = sel.Y.shape[1]

    def scored(grid, phase):
        full = refit_delay(cm, sel.Y, sel.w, sel.all, grid, phase)
        local = np.arange(-5, 6) * (grid[1] - grid[0])
        folds = np.empty((K, n_p))
        P_k = []
        for k in range(K):
            tr = b != k
            folds[k] = refit_delay(cm, sel.Y, sel.w, tr, full[:, None] + local[None], phase)
            P_k.append(sel.fold_points(cm.refit(folds[k][:, None], tr, phase)[..., 0] * state.g, k))
        return full, folds, bk.kfold(lambda k: sel.resid(P_k[k]), b)

    base_k = []
    for k in range(K):
        P0 = cm.refit(np.zeros(1), b != k)[..., 0]
        base_k.append(sel.fold_points(P0 * state.g, k))
    e0 = bk.kfold(lambda k: sel.resid(base_k[k]), b)
    full, folds, e1 = scored(DELAY_GRID, False)
    e_ph = scored(PHASE_GRID, True)[2]
    # per element, the better of the base and the constant-phase alternative
    use_ph = bk.block_sums(e_ph - e0, b).sum(axis=0) > 0
    alt = np.where(use_ph[None], e_ph, e0)
    tot = bk.block_sums(e1 - alt, b).sum(axis=0)
    tot[list(skip)] = -np.inf
    p = int(np.argmax(tot))
    el0, el1 = cur_elpd.copy(), cur_elpd.copy()
    el0[:, p], el1[:, p] = alt[:, p], e1[:, p]
    d, se = bk.compare(el1, el0, b)
    tau = state.tau.copy()
    tau[p] = full[p]
    st = replace(state, tau=tau)
    return Candidate(
        "channel_delay", "point", p, ("value",), full[p : p + 1], folds[:, p : p + 1], el1, st, d, se
    )


def _joint_against_phase(
    sel: _SelfSelector, c: Candidate, cur_elpd: np.ndarray, P_cur: np.ndarray
) -> Candidate:
    """The joint delay scored against a common constant phase where that beats the base.

    The phase ``φ`` of every element at once, closed form per fold on the current
    model's predictions: ``φ = arg Σ w² conj(Y) P`` (the rotation ``e^{−jφ}``), the
    alternative of :func:`_delay_candidate` for the fixed channel.
    """
    b, Y, w = sel.blocks, sel.Y, sel.w
    P_k = sel.P_in if sel.P_in is not None else [P_cur] * sel.K

    def rot(k):
        tr = b != k
        z = np.sum(w[tr, None] ** 2 * np.conj(Y[tr]) * P_k[k][tr])
        return P_k[k] * np.exp(-1j * np.angle(z))

    e_ph = bk.kfold(lambda k: sel.resid(rot(k)), b)
    if e_ph.sum() <= cur_elpd.sum():
        return c
    d, se = bk.compare(c.elpd, e_ph, b)
    return replace(c, delta=d, se=se)


def refit_delay(
    cm: _SelfModel,
    Y: np.ndarray,
    w: np.ndarray,
    lines: np.ndarray,
    grid: np.ndarray,
    phase: bool = False,
) -> np.ndarray:
    """Least-squares delay (s) of every element, its residues refitted with each trial delay.

    ``grid``: (n_tau,) for every element or (n_points, n_tau) per element, uniform steps;
    the best grid point is refined by a parabola. ``phase``: constant phases (rad)
    instead of delays (:meth:`_SelfModel.refit`). Returns (n_points,).
    """
    n_p = Y.shape[1]
    grid = np.broadcast_to(grid, (n_p, np.shape(grid)[-1]))
    P = cm.refit(grid, lines, phase)  # (n_freq, n_p, n_tau)
    c = np.sum(np.abs(w[lines, None, None] * (Y[lines, :, None] - P[lines])) ** 2, axis=0)
    i = np.clip(np.argmin(c, axis=1), 1, grid.shape[1] - 2)
    cols = np.arange(n_p)
    y0, y1, y2 = c[cols, i - 1], c[cols, i], c[cols, i + 1]
    den = y0 - 2 * y1 + y2
    off = np.where(den > 0, 0.5 * (y0 - y2) / np.where(den > 0, den, 1.0), 0.0)
    return grid[cols, i] + np.clip(off, -1, 1) * (grid[:, 1] - grid[:, 0])


def _predict_many(cm: _SelfModel, s: State, m: np.ndarray) -> np.ndarray:
    return s.g * np.exp(-2j * np.pi * cm.freqs[:, None] * s.tau) * cm.modal(m)


def criticize_measured(
    data: FRFData,
    *,
    seed: object = None,
    effects: Iterable[str] | None = None,
    band: tuple[float, float] | None = None,
    block_lines: int = bk.BLOCK_LINES,
    max_causes: int = 4,
) -> Critique:
    """Criticise one measured row or column on its own modal fit (module docstring).

    Parameters
    ----------
    data : FRFData
        One row ``(n_freq, 1, n)`` (roving hammer) or one column ``(n_freq, n, 1)``
        (roving sensor) with point ids; its fixed point must be among its points.
    seed : int or numpy.random.Generator, optional
        Seeds the PSIS diagnostic's draws.
    effects : iterable of str, optional
        Subset of :data:`SINGLE_EFFECTS` (``roving_mass`` only for a column).
    band : (f_lo, f_hi), optional
        Lines (Hz) used.
    block_lines, max_causes : int
        As in :func:`bayesdsm.compare_tests`.

    Returns
    -------
    Critique
        As :func:`bayesdsm.compare_tests` returns; ``base`` is the
        :class:`bayesdsm.modal.ModalFit`; ``checks["point_delay_s"]`` (n_points,): each
        element's own delay (s) with its residues refitted (:func:`refit_delay`, named
        or not), the baseline an injected delay adds to.
    """
    Y, pts, fixed, shape = _vector(data, "H")
    allowed = SINGLE_EFFECTS if shape == "column" else ("channel_delay",)
    names = effects_arg(effects, allowed)
    n_bl = v.positive_int(block_lines, "block_lines")
    n_causes = v.positive_int(max_causes, "max_causes")
    gen = v.rng(seed)
    keep = _band(band, data.freqs)
    f, Y = data.freqs[keep], Y[keep]
    drive = match(fixed, pts, "the fixed point")
    fit = fit_modes(Y, f, peaks(Y, f), kind=data.kind, pole_band_hz=6.0, max_nfev=60, refine=True)
    psi_dd = fit.residues[:, pts.index(drive)]
    flip = -1.0 if np.sum(psi_dd < 0) > psi_dd.size / 2 else 1.0  # shapes of a reversed test
    model = mass_normalise(replace(fit, residues=flip * fit.residues), drive, points=pts)
    cm = _SelfModel(fit, model, f, data.kind, Y)
    w = fit.weights
    sel = _SelfSelector(cm, Y, w, n_bl, names)  # type: ignore[arg-type]
    sel.refit_joint = False  # the sensor mass is a grid fit, kept at its value once accepted
    state0 = State.neutral(len(pts))
    acc, rest, final, _, _, failed = sel.run(state0, n_causes)
    fds = findings(sel, acc + rest, pts, fixed, gen)
    notes = [
        f"{shape} at {fixed} ({len(pts)} points), {fit.natural_hz.size} modes, fit residual "
        f"{fit.rel_residual:.3f}, {f.size} lines {f[0]:g}-{f[-1]:g} Hz, {sel.K} blocks of "
        f"{n_bl} lines",
        f"driving-point residues negative in {int(np.sum(psi_dd < 0))} of {psi_dd.size} "
        "modes (all negative: a reversed polarity of the driving point or of the test)",
    ]
    P0 = cm.predict(state0)
    checks = {
        "model": "modal",
        "test": "criticize",
        "causes": [(fd.effect, fd.location) for fd in fds[: len(acc)]],
        "misfit_base": float(np.linalg.norm(sel.resid(P0)) / np.linalg.norm(w[:, None] * Y)),
        "misfit_final": float(
            np.linalg.norm(sel.resid(cm.predict(final))) / np.linalg.norm(w[:, None] * Y)
        ),
        "n_accepted": len(acc),
        "named_by": _named_by(sel, acc),
        "negative_driving_residues": int(np.sum(psi_dd < 0)),
        "failed_models": failed,
        # each point's own delay, its residues refitted (named or not): the baseline an
        # injected delay adds to (the real records read 10-50 us at most points)
        "point_delay_s": refit_delay(cm, Y, w, sel.all, DELAY_GRID),
        "notes": notes,
    }
    ext = {"gain_per_point": final.g, "delay_per_point_s": final.tau, "m_sensor": final.q[3]}
    return Critique(
        cause=fds[0].effect if acc else "none",
        findings=fds,
        base=fit,
        extended=ext,
        checks=checks,
        limits=SINGLE_LIMITS,
        curves={
            "freqs": f,
            "elpd_gain": {},
            "blocks": sel.blocks,
            "misfit_base": np.sqrt(np.mean(np.abs(sel.resid(P0)) ** 2, axis=1)),
            "misfit_final": np.sqrt(np.mean(np.abs(sel.resid(cm.predict(final))) ** 2, axis=1)),
        },
    )


def dispatch_measured(H: object, **options) -> Critique | None:
    """:func:`criticize_measured` for an ``FRFData`` row or column, else None."""
    if isinstance(H, FRFData) and 1 in H.H.shape[1:] and max(H.H.shape[1:]) >= 2:
        return criticize_measured(H, **options)
    return None
