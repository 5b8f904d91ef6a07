"""``criticize`` of one measured row or column (an ``FRFData`` of one test) on its modal fit.

Base model: :func:`bayesdsm.modal.fit_modes` of the vector itself (shared poles, real
residues and residual terms per point). What one test can reveal on that base, point by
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
from ..modal._basis import jw_power
from . import blocks as bk
from .critique import Critique
from .crosstests import _band, _vector, effects_arg, findings, match
from .modal_effects import State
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
    "so a channel delay shows as a phase linear in frequency.",
    "The base model's poles and residues are fitted once on every line; the K-fold over "
    "blocks of lines refits only each effect's parameters and the scales.",
)
#: Grid of the roving sensor's mass (kg) before the parabola refinement.
MASS_GRID = np.linspace(-0.02, 0.06, 41)


class _SelfModel:
    """The modal fit of the vector itself, with per-point gain, delay and sensor mass."""

    def __init__(self, fit, model, f, kind):
        self.fit, self.freqs, self.kind = fit, f, kind
        w = 2 * np.pi * f
        p = v.KIND_POWER[kind]
        self.fac, self.w = jw_power(w, p), w
        self.res = fit.lower * jw_power(w, p - 2)[:, None] + fit.upper * self.fac[:, None]
        phi2 = model.shapes**2
        self.dphi2 = phi2 - phi2.mean(axis=1, keepdims=True)  # (n_modes, n_points)

    def modal(self, m: np.ndarray) -> np.ndarray:
        """Prediction for sensor masses ``m`` (n_m,), shape (n_m, n_freq, n_points)."""
        W2 = (2 * np.pi * self.fit.natural_hz) ** 2
        W2p = W2[None, :, None] * (1 - m[:, None, None] * self.dphi2[None])  # (n_m, r, p)
        s2 = 2j * self.fit.sigma[None, :, None, None] * self.w
        D = 1.0 / (W2p[..., None] - self.w**2 + s2)  # (n_m, r, p, f)
        return np.einsum("rp,mrpf->mfp", self.fit.residues, D) * self.fac[:, None] + self.res

    def predict(self, s: State) -> np.ndarray:
        P = self.modal(np.array([s.q[3]]))[0]
        return s.g * np.exp(-2j * np.pi * self.freqs[:, None] * s.tau) * P


class _SelfSelector(Selector):
    def global_candidate(self, name, state, cur_elpd, P_cur):
        """The roving sensor's mass: grid and parabola on the training lines of each fold."""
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
            lambda k: self.resid(self.cm.predict(state.with_values(names, folds[k]))), self.blocks
        )
        d, se = bk.compare(elpd, cur_elpd, self.blocks)
        st = state.with_values(names, full)
        return Candidate(name, "global", None, names, full, folds, elpd, st, d, se)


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
        :class:`bayesdsm.modal.ModalFit`.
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
    fit = fit_modes(Y, f, peaks(Y, f), kind=data.kind, pole_band_hz=6.0, max_nfev=60)
    psi_dd = fit.residues[:, pts.index(drive)]
    flip = -1.0 if np.sum(psi_dd < 0) > psi_dd.size / 2 else 1.0  # shapes of a reversed test
    model = mass_normalise(replace(fit, residues=flip * fit.residues), drive, points=pts)
    cm = _SelfModel(fit, model, f, data.kind)
    w = fit.weights
    sel = _SelfSelector(cm, Y, w, n_bl, names)  # type: ignore[arg-type]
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
        "negative_driving_residues": int(np.sum(psi_dd < 0)),
        "failed_models": failed,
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
        curves={"freqs": f, "elpd_gain": {}, "blocks": sel.blocks},
    )


def dispatch_measured(H: object, **options) -> Critique | None:
    """:func:`criticize_measured` for an ``FRFData`` row or column, else None."""
    if isinstance(H, FRFData) and 1 in H.H.shape[1:] and max(H.H.shape[1:]) >= 2:
        return criticize_measured(H, **options)
    return None
