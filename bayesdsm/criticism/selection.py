"""Forward selection of the effects of a measured vector, scored by K-fold over line blocks.

Start from the base model (``state``), fit every candidate effect on top of the
current model (each K times, without one block of lines), score it
(:mod:`bayesdsm.criticism.blocks`) and accept the best when it is clear
(``ΔELPD > max(4 SE, 4)``, :func:`bayesdsm.criticism.compare.clear`); repeat with that
effect in the model until no candidate is clear. A channel effect is fitted at every
point at once (one gain or delay per element: closed form or grid, vectorised over
the points) and the best point is the candidate.

Every parameter fitted is held out: a global candidate is fitted jointly with the
global effects already accepted, in every fold, and compared with the current model
refitted the same way (:meth:`Selector.current`). When no single effect is clear,
pairs of global effects are tried jointly (:meth:`Selector.pairs`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from . import blocks as bk
from .compare import clear, clear_by_records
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
        #: the current model's per-fold predictions (None: the base, nothing fitted), with
        #: every parameter refitted (P_folds) or only the accepted point effects (P_in),
        #: and the held-out ELPD of the latter (the base of a point candidate)
        self.P_folds: list | None = None
        self.P_in: list | None = None
        self.cur_in: np.ndarray | None = None
        #: accepted point effects (indices): refitted in every fold of every comparison
        self.pt_gain: list[int] = []
        self.pt_delay: list[int] = []
        #: whether accepted global effects are refitted in each fold (False: the model
        #: has no joint least-squares fit, its accepted parameters stay at their values)
        self.refit_joint = True
        #: (effect, ΔELPD) -> (records that gain, records) of the candidates clear only by
        #: the per-record rule
        self.named_by: dict = {}

    def fold_points(self, P: np.ndarray, k: int) -> np.ndarray:
        """``P`` with the accepted point gains and delays refitted without block ``k``."""
        if not (self.pt_gain or self.pt_delay):
            return P
        train, P = self.blocks != k, P.copy()
        if self.pt_gain:
            h = point_gain(self.Y, P, self.w, train)
            P[:, self.pt_gain] *= h[self.pt_gain]
        if self.pt_delay:
            d = point_delay(self.Y, P, self.w, self.cm.freqs, train)[self.pt_delay]
            P[:, self.pt_delay] *= np.exp(-2j * np.pi * self.cm.freqs[:, None] * d)
        return P

    def current(self, state: State, joint: tuple) -> tuple[State, np.ndarray]:
        """The current model's held-out ELPD (n_line, n_el), every fitted parameter refitted.

        The accepted global parameters ``joint`` (least squares, linearised folds) and
        the accepted point gains and delays (closed form or grid) are refitted without
        each block, as each candidate's are: the base and the candidate of a comparison
        are both held out, so that neither keeps an in-sample advantage (on real data a
        fitted attachment's in-sample gain over its held-out fit is of order 100).
        Returns the state (``joint`` at its full-data optimum) and the ELPD; sets
        :attr:`P_folds`.
        """
        if joint and self.refit_joint:
            s2 = bk.scales(self.resid(self.cm.predict(state)), self.all)
            x, J, r = fit_global(self.cm, self.Y, self.w[:, None] / np.sqrt(s2), state, joint)
            state = state.with_values(joint, x)
            lo, hi = (np.array([BOUNDS[n][i] for n in joint]) for i in (0, 1))
            folds = linearised_folds(x, J, r, self.blocks, lo, hi)
            P_k = [self.cm.predict(state.with_values(joint, folds[k])) for k in range(self.K)]
        else:
            P_k = [self.cm.predict(state)] * self.K
        self.P_folds = [self.fold_points(P, k) for k, P in enumerate(P_k)]
        # a point effect is scored given the global parameters (at their full-data values
        # in the base and in the candidate alike): its evidence lies in one element,
        # which the refolded globals would only add noise to
        P = self.cm.predict(state)
        self.P_in = [self.fold_points(P, k) for k in range(self.K)]
        self.cur_in = bk.kfold(lambda k: self.resid(self.P_in[k]), self.blocks)
        return state, bk.kfold(lambda k: self.resid(self.P_folds[k]), self.blocks)

    def resid(self, P: np.ndarray) -> np.ndarray:
        """Weighted residual ``w (Y − P)``, (n_line, n_el)."""
        return self.w[:, None] * (self.Y - P)

    def base_elpd(self, state: State) -> np.ndarray:
        """Held-out ELPD (n_line, n_el) of ``state`` (only the scales are refitted)."""
        R = self.resid(self.cm.predict(state))
        return bk.kfold(lambda k: R, self.blocks)

    # ----------------------------------------------------------------- candidates
    def global_candidate(self, name, state, cur_elpd, P_cur, joint=(), partner=None):
        """A global effect: least squares, linearised folds, K-fold ELPD.

        ``joint``: the parameters of the global effects already accepted, refitted with
        this effect's (on every line and in every fold), so that an effect accepted
        earlier does not keep what it absorbed of this one (an attachment's mass takes
        the mean of a roving sensor's mass change, and keeps it unless refitted).
        ``partner``: a second global effect fitted with this one (:meth:`pair`); then a
        list of two candidates (this effect's, the partner's) with the pair's ΔELPD.
        """
        own = GLOBAL[name]
        two = own + (GLOBAL[partner] if partner else ())
        names = tuple(n for n in joint if n not in two) + two
        s2 = bk.scales(self.resid(P_cur), self.all)
        Wt = self.w[:, None] / np.sqrt(s2)
        x, J, r = fit_global(self.cm, self.Y, Wt, state, names)
        lo, hi = (np.array([BOUNDS[n][i] for n in names]) for i in (0, 1))
        folds = linearised_folds(x, J, r, self.blocks, lo, hi)
        elpd = bk.kfold(
            lambda k: self.resid(
                self.fold_points(self.cm.predict(state.with_values(names, folds[k])), k)
            ),
            self.blocks,
        )
        d, se = bk.compare(elpd, cur_elpd, self.blocks)
        st = state.with_values(names, x)
        out = []
        for eff in (name, partner) if partner else (name,):
            ix = [names.index(n) for n in GLOBAL[eff]]
            out.append(Candidate(eff, "global", None, GLOBAL[eff], x[ix], folds[:, ix], elpd, st, d, se))
        return out if partner else out[0]

    def pairs(self, state, cur_elpd, P_cur, joint, done) -> list[list[Candidate]]:
        """Every pair of the global effects not yet in the model, each pair fitted jointly.

        Used when no single effect is clear: one effect's model can depend on another's
        parameters so much that neither shows alone (a truncated record's ripples
        ``e^{λT}`` turn with the poles that an attachment moves: at T = 0.2 s a 1 Hz
        shift of the poles turns them by 1.3 rad).
        """
        free = [e for e in self.effects if e in GLOBAL and e not in done and e != "channel_gain"]
        out = []
        for i, a in enumerate(free):
            for b in free[i + 1 :]:
                out.append(self.global_candidate(a, state, cur_elpd, P_cur, joint, partner=b))
        return out

    def point_candidates(self, name, state, cur_elpd, P_cur, skip):
        """Best point of a per-element gain or delay, and the joint delay of every element."""
        f, Y, w, b = self.cm.freqs, self.Y, self.w, self.blocks
        P_k = self.P_in if self.P_in is not None else [P_cur] * self.K

        def est(P, lines, joint=False):
            if name == "channel_gain":
                return point_gain(Y, P, w, lines)
            return point_delay(Y, P, w, f, lines, joint=joint)

        def pred(P, val):
            if name == "channel_gain":
                return P * val
            return P * np.exp(-2j * np.pi * f[:, None] * val)

        out = []
        modes = [False, True] if name == "channel_delay" else [False]
        for joint in modes:
            full = est(P_cur, self.all, joint)
            # each fold on its own base (the current model's parameters refitted without it)
            folds = np.array([est(P_k[k], b != k, joint) for k in range(self.K)])
            elpd = bk.kfold(lambda k: self.resid(pred(P_k[k], folds[k])), b)  # noqa: B023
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

    def is_clear(self, c: Candidate, cur_elpd: np.ndarray) -> bool:
        """The 4-SE rule over cells, or for a global effect the per-record rule.

        :func:`bayesdsm.criticism.compare.clear_by_records` on the ΔELPD of each element
        (a record of the roving test); which rule named a cause: :attr:`named_by`.
        """
        if clear(c.delta, c.se):
            return True
        gain = (c.elpd - cur_elpd).sum(axis=0)
        if c.kind == "global" and clear_by_records(gain):
            self.named_by[(c.effect, round(c.delta, 9))] = (gain > 0).sum(), gain.size
            return True
        return False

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
            joint = tuple(n for c in accepted if c.kind == "global" for n in c.names)
            for name in self.effects:
                try:
                    if name in ("channel_gain", "channel_delay"):
                        skip = {c.index for c in accepted if c.effect == name and c.kind == "point"}
                        base = cur_elpd if self.cur_in is None else self.cur_in
                        cands += self.point_candidates(name, state, base, P_cur, skip)
                    if name in GLOBAL and name not in done_global:
                        cands.append(self.global_candidate(name, state, cur_elpd, P_cur, joint))
                except (ValueError, np.linalg.LinAlgError) as exc:
                    failed.append(f"{name}: {exc}")
            ok = [c for c in cands if np.isfinite(c.delta) and np.isfinite(c.se)]
            failed += [f"{c.effect}: non-finite ΔELPD (a fit failed)" for c in cands if c not in ok]
            ok.sort(key=lambda c: -c.delta)
            good = [c for c in ok if self.is_clear(c, cur_elpd)]
            two: list[Candidate] = []
            if not good and self.refit_joint and len(accepted) + 2 <= max_causes:
                try:
                    prs = self.pairs(state, cur_elpd, P_cur, joint, done_global)
                except (ValueError, np.linalg.LinAlgError) as exc:
                    failed.append(f"pairs: {exc}")
                    prs = []
                prs = [p for p in prs if np.isfinite(p[0].delta) and clear(p[0].delta, p[0].se)]
                if prs:
                    two = max(prs, key=lambda p: p[0].delta)
            if not (good or two) or len(accepted) == max_causes:
                rest = [replace(c, prev=state) for c in ok]
                break
            if two:  # accepted together, each with the pair's ΔELPD
                accepted += [replace(c, prev=state) for c in two]
                state = two[0].state
            else:
                top = replace(good[0], prev=state)
                accepted.append(top)
                state = top.state
            pts = [c.index for c in accepted if c.effect == "channel_gain" and c.kind == "point"]
            self.pt_gain = pts
            self.pt_delay = [
                c.index for c in accepted if c.effect == "channel_delay" and c.kind == "point"
            ]
            if any(c.effect == "channel_gain" and c.kind == "global" for c in accepted):
                state = self.refit_gain(state, pts)
            joint = tuple(n for c in accepted if c.kind == "global" for n in c.names)
            state, cur_elpd = self.current(state, joint)
        return accepted, rest, state, base_elpd, cur_elpd, sorted(set(failed))
