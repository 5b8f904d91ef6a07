"""Forward selection of the effects of a measured vector, scored by K-fold over line blocks.

Start from the base model (``state``), fit every candidate effect on top of the
current model (each K times, without one block of lines), score it
(:mod:`bayesdsm.criticism.blocks`) and accept the best when it is clear
(``ΔELPD > max(4 SE, 4)``, :func:`bayesdsm.criticism.compare.clear`); repeat with that
effect in the model until no candidate is clear. A channel effect is fitted at every
point at once (one gain or delay per element: closed form or grid, vectorised over
the points) and the best point is the candidate.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from . import blocks as bk
from .compare import clear
from .modal_effects import (
    BOUNDS,
    GLOBAL,
    CrossModel,
    State,
    fit_global,
    linearised_folds,
    point_delay,
    point_gain,
)


@dataclass(frozen=True, eq=False)
class Candidate:
    """One fitted effect: ``kind`` "global", "point" (at element ``index``) or "joint_delay"."""

    effect: str
    kind: str
    index: int | None
    names: tuple
    full: np.ndarray
    folds: np.ndarray
    elpd: np.ndarray  # (n_line, n_el): held-out ELPD of the model with this effect
    state: State
    delta: float
    se: float
    prev: State | None = None


def _apply_point(state: State, effect: str, p: int, val: float) -> State:
    if effect == "channel_gain":
        g = state.g.copy()
        g[p] *= val
        return replace(state, g=g)
    tau = state.tau.copy()
    tau[p] += val
    return replace(state, tau=tau)


class Selector:
    """The data, the model and the candidates of one forward selection."""

    def __init__(self, cm: CrossModel, Y: np.ndarray, w: np.ndarray, block_lines: int, effects):
        self.cm, self.Y, self.w = cm, Y, w
        self.K = max(Y.shape[0] // block_lines, 2)
        self.blocks = bk.line_blocks(Y.shape[0], self.K)
        self.effects = tuple(effects)
        self.all = np.ones(Y.shape[0], dtype=bool)

    def resid(self, P: np.ndarray) -> np.ndarray:
        """Weighted residual ``w (Y − P)``, (n_line, n_el)."""
        return self.w[:, None] * (self.Y - P)

    def base_elpd(self, state: State) -> np.ndarray:
        """Held-out ELPD (n_line, n_el) of ``state`` (only the scales are refitted)."""
        R = self.resid(self.cm.predict(state))
        return bk.kfold(lambda k: R, self.blocks)

    # ----------------------------------------------------------------- candidates
    def global_candidate(self, name, state, cur_elpd, P_cur):
        """A global effect: least squares, linearised folds, K-fold ELPD."""
        names = GLOBAL[name]
        s2 = bk.scales(self.resid(P_cur), self.all)
        Wt = self.w[:, None] / np.sqrt(s2)
        full, J, r = fit_global(self.cm, self.Y, Wt, state, names)
        lo, hi = (np.array([BOUNDS[n][i] for n in names]) for i in (0, 1))
        folds = linearised_folds(full, J, r, self.blocks, lo, hi)
        elpd = bk.kfold(
            lambda k: self.resid(self.cm.predict(state.with_values(names, folds[k]))), self.blocks
        )
        d, se = bk.compare(elpd, cur_elpd, self.blocks)
        return Candidate(
            name, "global", None, names, full, folds, elpd, state.with_values(names, full), d, se
        )

    def point_candidates(self, name, state, cur_elpd, P_cur, skip):
        """Best point of a per-element gain or delay, and the joint delay of every element."""
        f, Y, w, b = self.cm.freqs, self.Y, self.w, self.blocks

        def est(lines, joint=False):
            if name == "channel_gain":
                return point_gain(Y, P_cur, w, lines)
            return point_delay(Y, P_cur, w, f, lines, joint=joint)

        def pred(val):
            if name == "channel_gain":
                return P_cur * val
            return P_cur * np.exp(-2j * np.pi * f[:, None] * val)

        out = []
        modes = [False, True] if name == "channel_delay" else [False]
        for joint in modes:
            full = est(self.all, joint)
            folds = np.array([est(b != k, joint) for k in range(self.K)])
            elpd = bk.kfold(lambda k: self.resid(pred(folds[k])), b)  # noqa: B023
            if joint:
                d, se = bk.compare(elpd, cur_elpd, b)
                st = replace(state, tau=state.tau + full[0])
                out.append(Candidate(name, "joint_delay", None, ("tau",), full, folds, elpd, st, d, se))
                continue
            gains = bk.block_sums(elpd - cur_elpd, b)  # (K, n_el)
            tot = gains.sum(axis=0)
            tot[list(skip)] = -np.inf
            p = int(np.argmax(tot))
            el = cur_elpd.copy()
            el[:, p] = elpd[:, p]
            d, se = bk.compare(el, cur_elpd, b)
            st = _apply_point(state, name, p, full[p])
            out.append(
                Candidate(
                    name, "point", p, ("value",), full[p : p + 1], folds[:, p : p + 1], el, st, d, se
                )
            )
        return out

    def refit_gain(self, state: State, points: list[int]) -> State:
        """The force gain and the gains of ``points`` refitted on every line, in turn.

        Once a force gain is in the model, every later cause is fitted with the gain
        fixed, and the gains are refitted after it is accepted (a few alternations of the
        force gain and the accepted points' own gains, closed form), so that no effect is
        named for the gain change it allows and one reversed point does not bias the
        force gain.
        """
        for _ in range(4):
            s2 = bk.scales(self.resid(self.cm.predict(state)), self.all)
            x = fit_global(self.cm, self.Y, self.w[:, None] / np.sqrt(s2), state, ("gain",))[0]
            state = state.with_values(("gain",), x)
            if points:
                h = point_gain(self.Y, self.cm.predict(state), self.w, self.all)
                g = state.g.copy()
                g[points] *= h[points]
                state = replace(state, g=g)
        return state

    # ----------------------------------------------------------------- the loop
    def run(self, state: State, max_causes: int):
        """Accepted candidates (in order), the last round's others, the final state, notes."""
        cur_elpd = self.base_elpd(state)
        base_elpd = cur_elpd
        accepted: list[Candidate] = []
        failed: list[str] = []
        rest: list[Candidate] = []
        for _ in range(max_causes + 1):
            P_cur = self.cm.predict(state)
            cands: list[Candidate] = []
            done_global = {c.effect for c in accepted if c.kind == "global"}
            for name in self.effects:
                try:
                    if name in ("channel_gain", "channel_delay"):
                        skip = {c.index for c in accepted if c.effect == name and c.kind == "point"}
                        cands += self.point_candidates(name, state, cur_elpd, P_cur, skip)
                    if name in GLOBAL and name not in done_global:
                        cands.append(self.global_candidate(name, state, cur_elpd, P_cur))
                except (ValueError, np.linalg.LinAlgError) as exc:
                    failed.append(f"{name}: {exc}")
            ok = [c for c in cands if np.isfinite(c.delta) and np.isfinite(c.se)]
            failed += [f"{c.effect}: non-finite ΔELPD (a fit failed)" for c in cands if c not in ok]
            ok.sort(key=lambda c: -c.delta)
            good = [c for c in ok if clear(c.delta, c.se)]
            if not good or len(accepted) == max_causes:
                rest = [replace(c, prev=state) for c in ok]
                break
            top = replace(good[0], prev=state)
            accepted.append(top)
            state, cur_elpd = top.state, top.elpd
            if any(c.effect == "channel_gain" and c.kind == "global" for c in accepted):
                pts = [c.index for c in accepted if c.effect == "channel_gain" and c.kind == "point"]
                state = self.refit_gain(state, pts)
                cur_elpd = self.base_elpd(state)  # in-sample gain: a conservative base
        return accepted, rest, state, base_elpd, cur_elpd, sorted(set(failed))
