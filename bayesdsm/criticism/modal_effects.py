"""Effects of a measured row or column on a modal model: the forward map and its fits.

The model of a measured vector of FRF elements ``Y[ℓ, p]`` (lines ``ℓ``, roving points
``p``; a row ``H(s, p)`` read by reciprocity as the column ``H(p, s)``) is the modal
prediction of :func:`bayesdsm.modal.predict_column` (mass-normalised shapes, per-element
poles moved by the attachment at the driving point and the roving sensor's mass, the
window shift, the Hann-window bias) times what the channels add::

    P[ℓ, p] = g_p · exp(−jω_ℓ τ_p) · (Ĥ_p(ω_ℓ; q) + u-truncation term)

- ``q`` (``CROSSTEST_PARAMS``): ``m_drive``, ``k_drive``, ``c_drive``, ``m_sensor``, the
  force channel's ``gain`` (a reversed polarity ≈ −1) and the decay ``shift`` (1/s);
- ``g_p``, ``τ_p``: the gain and delay of the response channel at point ``p``;
- ``u = 1/T``: the record of the measured quantity (``kind``) truncated at ``T`` s.
  Each pole term ``A/(jω − λ)`` of the receptance is, in the quantity ``(jω)^k H``, a
  polynomial in ``jω`` (the impulse at ``t = 0``, untouched) plus ``A λ^k/(jω − λ)``,
  whose impulse response ``A λ^k e^{λt}`` truncated at ``T`` loses
  ``A λ^k e^{(λ − jω)T}/(jω − λ)``: exact for every mode, including rigid ones.

Likelihood (what :mod:`bayesdsm.criticism.blocks` scores): the weighted residual
``w_ℓ (Y − P)`` of element ``p`` is complex Gaussian with its own variance ``s_p²``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from scipy.optimize import least_squares

from ..modal import CROSSTEST_PARAMS, NEUTRAL, ModalModel, predict_column, predict_column_jac

#: Effects with one parameter set for the whole vector: name -> entries of ``q`` (or "u").
GLOBAL = {
    "channel_gain": ("gain",),
    "attachment": ("m_drive", "k_drive"),
    "roving_mass": ("m_sensor",),
    "exponential_window": ("shift",),
    "leakage": ("u",),
}
#: Scales and bounds of the parameters (SI; ``u`` in 1/s).
SCALE = {"m_drive": 1e-2, "k_drive": 1e4, "m_sensor": 1e-3, "gain": 0.1, "shift": 0.3, "u": 0.1}
BOUNDS = {
    "m_drive": (-0.5, 2.0),
    "k_drive": (-1e6, 1e7),
    "m_sensor": (-0.05, 0.2),
    "gain": (-10.0, 10.0),
    "shift": (-20.0, 20.0),
    "u": (0.0, 20.0),
}
#: Record lengths (s) of the start grid of a truncation fit: the cost has a narrow valley
#: in ``u = 1/T`` (a 0.3 s record is missed by a start at 0.2 s or 0.5 s).
RECORD_GRID_S = np.geomspace(0.05, 5.0, 61)
#: Grid of the per-channel delay search (s): ±3 ms in 20 µs steps, refined by a parabola.
DELAY_GRID = np.linspace(-3e-3, 3e-3, 301)


@dataclass(frozen=True, eq=False)
class State:
    """Parameters of the forward map (module docstring); ``g``, ``tau`` shape (n_points,)."""

    q: np.ndarray
    g: np.ndarray
    tau: np.ndarray
    u: float = 0.0

    @classmethod
    def neutral(cls, n: int, shift: float = 0.0) -> State:
        """Nothing differs between the tests (but a known decay ``shift``), ``n`` points."""
        q = np.array(NEUTRAL, dtype=float)
        q[5] = shift
        return cls(q, np.ones(n), np.zeros(n), 0.0)

    def with_values(self, names: tuple[str, ...], x: np.ndarray) -> State:
        """A copy with the parameters ``names`` (of ``q``, or ``"u"``) set to ``x``."""
        q, u = self.q.copy(), self.u
        for n, val in zip(names, x, strict=True):
            if n == "u":
                u = float(val)
            else:
                q[CROSSTEST_PARAMS.index(n)] = val
        return replace(self, q=q, u=u)

    def values(self, names: tuple[str, ...]) -> np.ndarray:
        """The parameters ``names`` as an array."""
        return np.array([self.u if n == "u" else self.q[CROSSTEST_PARAMS.index(n)] for n in names])


@dataclass(frozen=True, eq=False)
class CrossModel:
    """A modal model predicting the elements ``H(p, drive)`` over ``points``.

    ``model`` holds the shapes (its points include ``points``, ``drive`` and ``fixed``),
    ``fixed`` is the reference test's fixed sensor point, ``hanning`` the other test's
    Hann-window table or None, ``kind`` the quantity of the data.
    """

    model: ModalModel
    freqs: np.ndarray
    points: tuple
    drive: object
    fixed: object
    kind: str
    hanning: tuple | None = None
    cols: np.ndarray = field(default=None)  # type: ignore[assignment]

    def __post_init__(self) -> None:
        object.__setattr__(self, "cols", self.model.indices(self.points, "points"))

    def _modal(self, s: State, jac: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
        if not jac:
            P = predict_column(
                self.model,
                self.freqs,
                drive=self.drive,
                fixed=self.fixed,
                hanning=self.hanning,
                kind=self.kind,
                **dict(zip(CROSSTEST_PARAMS, s.q, strict=True)),
            )
            return P[:, self.cols], None
        P, J = predict_column_jac(
            self.model,
            self.freqs,
            s.q,
            drive=self.drive,
            fixed=self.fixed,
            hanning=self.hanning,
            kind=self.kind,
        )
        return P[:, self.cols], J[:, :, self.cols]

    def poles(self, s: State) -> tuple[np.ndarray, np.ndarray]:
        """``Ω'²`` (n_modes, n_points) and ``σ'`` (n_modes,) of every element (as predicted)."""
        m_d, k_d, c_d, m_s, _, shift = s.q
        phi = self.model.shapes
        d = self.model.index(self.drive, "drive")
        f0 = self.model.index(self.fixed, "fixed")
        W2 = (2 * np.pi * self.model.natural_hz) ** 2
        a = phi[:, d] ** 2
        dphi2 = (phi**2 - phi[:, [f0]] ** 2)[:, self.cols]
        W2j = W2[:, None] * (1 - m_d * a[:, None] - m_s * dphi2) + k_d * a[:, None]
        sig = self.model.sigma - shift + 0.5 * c_d * a
        if self.hanning is not None:
            x, y = self.hanning
            sig = np.interp(np.maximum(sig, x[0]), x, y)
        return W2j, sig

    def _trunc_parts(self, s: State):
        """Per-mode pieces of :meth:`truncation`: ``λ`` and ``B`` (2, n_modes, n_points, n_freq)."""
        W2j, sig = self.poles(s)
        wd = np.sqrt(np.maximum(W2j - sig[:, None] ** 2, 1e-12))[..., None]
        k = {"receptance": 0, "mobility": 1, "accelerance": 2}[self.kind]
        shp = self.model.shapes
        d = self.model.index(self.drive, "drive")
        amp = (shp * shp[:, [d]])[:, self.cols] * s.q[4]  # (n_modes, n_points)
        jw = 2j * np.pi * self.freqs
        lam = np.stack([-sig[:, None, None] + 1j * sgn * wd for sgn in (1.0, -1.0)])
        sgn = np.array([1.0, -1.0])[:, None, None, None]
        B = amp[..., None] * lam**k / (2j * sgn * wd * (jw - lam))  # (2, r, p, f)
        return lam, B, jw

    def truncation(self, s: State, du: bool = False):
        """The loss of a record truncated at ``T = 1/u`` (module docstring), (n_freq, n_points).

        ``du``: also its derivative in ``u``.
        """
        if s.u <= 0:
            z = np.zeros((self.freqs.size, self.cols.size), complex)
            return (z, z) if du else z
        lam, B, jw = self._trunc_parts(s)
        term = np.exp((lam - jw) / s.u) * B
        out = -np.einsum("srpf->fp", term)
        if du:
            return out, np.einsum("srpf->fp", term * (lam - jw)) / s.u**2
        return out

    def truncation_many(self, s: State, T: np.ndarray) -> np.ndarray:
        """:meth:`truncation` at every record length ``T`` (n_T,) s, shape (n_T, n_freq, n_points).

        ``e^{(λ − jω)T} = e^{λT} e^{−jωT}``: one product of the per-mode factors.
        """
        lam, B, jw = self._trunc_parts(s)
        E = np.exp(lam[None, ..., 0] * T[:, None, None, None])  # (n_T, 2, r, p)
        out = -np.einsum("tsrp,srpf->tfp", E, B)
        return out * np.exp(-jw[None, :, None] * T[:, None, None])

    def predict(self, s: State) -> np.ndarray:
        """``P`` (n_freq, n_points) of the state ``s``."""
        P = self._modal(s, jac=False)[0] + self.truncation(s)
        return s.g * np.exp(-2j * np.pi * self.freqs[:, None] * s.tau) * P


def fit_global(
    cm: CrossModel,
    Y: np.ndarray,
    W: np.ndarray,
    state: State,
    names: tuple[str, ...],
    max_nfev: int = 30,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Least squares of the parameters ``names`` on every line (the others at ``state``).

    ``W`` (n_freq, n_points): whitening weights ``w_ℓ / s_p``. Analytic Jacobian
    (:func:`bayesdsm.modal.predict_column_jac`; the truncation's in ``u`` and the gain).

    Returns
    -------
    x : ndarray, shape (n_par,)
    J : ndarray, shape (n_freq, 2 n_points, n_par)
        ``∂r/∂x`` at ``x`` of the real-stacked whitened residual ``r`` of each line.
    r : ndarray, shape (n_freq, 2 n_points)
    """
    fac = state.g * np.exp(-2j * np.pi * cm.freqs[:, None] * state.tau)
    fixed_modal = set(names) <= {"u", "gain"}
    unit = replace(state, q=np.where(np.arange(state.q.size) == 4, 1.0, state.q))
    P_unit = cm._modal(unit, jac=False)[0] if fixed_modal else None
    memo: dict = {}

    def both(x):
        if memo.get("x") is None or not np.array_equal(memo["x"], x):
            s = state.with_values(names, x)
            if fixed_modal:
                P0, J = s.q[4] * P_unit, P_unit[None].repeat(6, 0)
            else:
                P0, J = cm._modal(s)
            Tr, dTr = cm.truncation(s, du=True)
            cols = []
            for n in names:
                if n == "u":
                    cols.append(dTr)
                elif n == "gain":
                    cols.append(J[4] + (Tr / s.q[4] if s.q[4] else 0))
                else:
                    cols.append(J[CROSSTEST_PARAMS.index(n)])
            Jw = -(W * fac)[..., None] * np.stack(cols, axis=-1)  # (n_freq, n_points, n_par)
            r = W * (Y - fac * (P0 + Tr))
            memo.update(
                x=x.copy(),
                r=np.concatenate([r.real, r.imag], axis=1),
                J=np.concatenate([Jw.real, Jw.imag], axis=1),
            )
        return memo

    lo = np.array([BOUNDS[n][0] for n in names])
    hi = np.array([BOUNDS[n][1] for n in names])
    x0 = np.clip(state.values(names), lo, hi)
    if "u" in names:  # start at the best of a fine grid of record lengths (start_u)
        i = names.index("u")
        s0 = state.with_values(names, x0)
        x0[i] = start_u(cm, Y, W, s0, fac, x0[i])
    sol = least_squares(
        lambda x: both(x)["r"].ravel(),
        x0,
        jac=lambda x: both(x)["J"].reshape(-1, len(names)),
        bounds=(lo, hi),
        x_scale=np.array([SCALE[n] for n in names]),
        max_nfev=max_nfev,
    )
    m = both(sol.x)
    return sol.x, m["J"], m["r"]


def start_u(cm: CrossModel, Y: np.ndarray, W: np.ndarray, s: State, fac: np.ndarray, u0: float) -> float:
    """Best ``u = 1/T`` of a grid of record lengths and ``u0`` (the others at ``s``).

    The cost is a comb in ``T``: ``e^{(λ−jω)T}`` turns by ``ω_r δT`` when ``T`` moves
    by ``δT``, so its valleys are about ``1/(4 f_max)`` s wide and a local start misses
    them (a 0.3 s record is not found from 0.29 s on a 300 Hz band, nor a 0.2005 s one
    on a 1.7 ms grid). The grid steps by ``0.15/f_max`` over 0.05 s to ``1.05/Δf`` (a
    record cannot be truncated past its own length ``1/Δf``), scored on at most 4
    elements (evenly spread); its 8 best record lengths are scored on every element.
    """
    f = cm.freqs
    df = float(np.median(np.diff(f))) if f.size > 1 else 1.0
    T = np.arange(0.05, max(1.05 / df, 0.1), 0.15 / f[-1])
    P0 = cm._modal(s, jac=False)[0]
    base = W * (Y - fac * P0)
    Wf = W * fac

    def costs(Tc, cols):
        sub = replace(cm, points=tuple(cm.points[c] for c in cols))
        Tr = sub.truncation_many(s, Tc)
        return np.sum(np.abs(base[None, :, cols] - Wf[..., cols] * Tr) ** 2, axis=(1, 2))

    n_p = Y.shape[1]
    few = np.unique(np.linspace(0, n_p - 1, min(4, n_p)).round().astype(int))
    chunk = max(1, 4_000_000 // (Y.shape[0] * few.size * 8))
    c = np.concatenate([costs(T[k : k + chunk], few) for k in range(0, T.size, chunk)])
    top = T[np.argsort(c)[:8]]
    every = np.arange(n_p)
    c_top = costs(top, every)
    c0 = float(np.sum(np.abs(base - Wf * cm.truncation(replace(s, u=u0))) ** 2))
    j = int(np.argmin(c_top))
    return 1.0 / top[j] if c_top[j] < c0 else u0


def linearised_folds(
    x: np.ndarray, J: np.ndarray, r: np.ndarray, blocks: np.ndarray, lo=None, hi=None
) -> np.ndarray:
    """Each fold's parameters: one Gauss–Newton step from ``x`` without the fold's lines.

    ``J`` (n_freq, m, n_par) and ``r`` (n_freq, m) at the full-data optimum ``x``;
    returns (n_blocks, n_par).
    """
    n_b = int(blocks.max()) + 1
    A_l = np.einsum("lmi,lmj->lij", J, J)
    g_l = np.einsum("lmi,lm->li", J, r)
    A_b, g_b = np.zeros((n_b, *A_l.shape[1:])), np.zeros((n_b, g_l.shape[1]))
    np.add.at(A_b, blocks, A_l)
    np.add.at(g_b, blocks, g_l)
    A, g = A_b.sum(0) - A_b, g_b.sum(0) - g_b
    ridge = 1e-12 * np.trace(A, axis1=1, axis2=2)[:, None, None] * np.eye(x.size)
    step = np.linalg.solve(A + ridge, g[..., None])[..., 0]
    out = x - step
    if lo is not None:
        out = np.clip(out, lo, hi)
    return out


def point_gain(Y: np.ndarray, P: np.ndarray, w: np.ndarray, lines: np.ndarray) -> np.ndarray:
    """Real least-squares gain of every element on ``lines``: ``Y[:, p] ≈ h_p P[:, p]``."""
    a = w[lines, None] ** 2
    num = np.real(np.sum(a * np.conj(P[lines]) * Y[lines], axis=0))
    den = np.sum(a * np.abs(P[lines]) ** 2, axis=0)
    return num / np.where(den > 0, den, 1.0)


def point_delay(
    Y: np.ndarray, P: np.ndarray, w: np.ndarray, freqs: np.ndarray, lines: np.ndarray, joint=False
) -> np.ndarray:
    """Least-squares delay (s) of every element (``joint``: one for all) on ``lines``.

    Maximises ``Re Σ_ℓ w² conj(Y) P e^{−jωτ}`` over :data:`DELAY_GRID`, refined by a
    parabola through the best grid point and its neighbours.
    """
    a = (w[:, None] ** 2 * np.conj(Y) * P)[lines]
    E = np.exp(-2j * np.pi * DELAY_GRID[:, None] * freqs[lines][None])  # (G, L)
    c = np.real(E @ a)  # (G, n_points)
    if joint:
        c = c.sum(axis=1, keepdims=True)
    i = np.clip(np.argmax(c, axis=0), 1, DELAY_GRID.size - 2)
    cols = np.arange(c.shape[1])
    y0, y1, y2 = c[i - 1, cols], c[i, cols], c[i + 1, cols]
    den = y0 - 2 * y1 + y2
    off = np.where(den < 0, 0.5 * (y0 - y2) / np.where(den < 0, den, -1.0), 0.0)
    h = DELAY_GRID[1] - DELAY_GRID[0]
    return DELAY_GRID[i] + np.clip(off, -1, 1) * h
