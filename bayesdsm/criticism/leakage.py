"""Leakage: the FRF of the measured signal's impulse response truncated at the record length.

A record of length ``T`` truncates the impulse response of the *measured* quantity
(displacement, velocity or acceleration, ``p = 0, 1, 2`` as the data's ``kind`` says).
In the first-order form ``ẋ = Ax + Bf``, ``x = (q, q̇)``, ``A = [[0, I], [−M⁻¹K, −M⁻¹C]]``,
``B = [0; M⁻¹]``, the measured impulse response is ``h_p(t) = D_p δ(t) + C_p e^{At} B``
(``C_0 = [I, 0]``, ``C_1 = [0, I]``, ``C_2 = [−M⁻¹K, −M⁻¹C]``, ``D_2 = M⁻¹``, else 0),
and exactly

    H_T,p(s) = ∫₀ᵀ h_p(t) e^{−st} dt = D_p + C_p (sI − A)⁻¹ (I − e^{−sT} e^{AT}) B,

``s = jω`` (or ``σ + jω`` under a known exponential window). When the sampling interval
``Δ`` is known (an estimate's ``1/fs``), the record is a sum over samples: the response
before ``T`` is band-limited by the anti-alias filter (its sampled transform is
``H(s)``), but the cut-off tail is ``Δ Σ_{n≥N} h(nΔ) e^{−snΔ}``, so

    H_T,p(s) = D_p + C_p [(sI − A)⁻¹ − Δ (I − e^{(A − sI)Δ})⁻¹ e^{−sT} e^{AT}] B

(the continuous form as ``Δ → 0``). Measured 2026-12-21 on 1 s roving-hammer records
of the free–free chain at 256 Hz (``studies/_td_cases.py``): the continuous form left
the driving point misfit by 9.1× the noise at 81–90 Hz (``ωΔ`` = 2.2 there), the
sampled tail 6.1×. The rest was the hammer's pulse: the tail after a pulse ``u`` of
centre ``t̄`` is ``e^{AT}∫e^{−A(τ−t̄)}u dτ B``, not ``e^{AT} U(s) B``; to second order in
the pulse's spread ``σ_u`` about ``t̄`` (``t̄`` shifts ``T``) it is
``e^{AT}(I + (A² − s²)σ_u²/2) B U(s)`` per input, with ``σ_u²`` read from the force
spectrum's roll-off ``|U(ω)| ≈ |U(0)|(1 − ω²σ_u²/2)`` (:func:`pulse_variance`). With
it, and with a 1 ms pulse (σ_u = 0.18 ms) without it, the worst cell is 2.2×. No modal decomposition is
needed: the formula holds for any ``A`` (rigid-body modes of a free–free structure, a
double pole at 0, included). The model returns ``H_T,p(s)/s^p``, the receptance the data
were converted to (``criticize`` divides the measured FRF by ``s^p``). On the DFT lines of
the record, ``f_k = k/T``, ``e^{−jωT} = 1``: the DFT-line form of
``bayesdsm.testsim.leakage`` without its sampling terms.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from .._linalg import inv
from ..modal.decomposition import pole_residue
from ..model.layout import tri
from ..systems import modal_damping
from ._model import Effect, base_mats, base_x, fd_jacobian, stiffness, sumsq

#: Largest number of record lengths tried by the final grid refinement.
_MAX_GRID = 401
#: Bound on ``|ln T|`` in the forward model: beyond e^50 s no record truncates anything.
_LN_T_MAX = 50.0


def modal(M: np.ndarray, K: np.ndarray, C: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Poles ``(B, 2n)`` and residue matrices ``(B, 2n, n, n)`` of ``(s²M + sC + K)⁻¹``."""
    try:
        pr = pole_residue(M, K, C)
    except np.linalg.LinAlgError as exc:
        raise ValueError(f"a matrix of shape {M.shape[-2:]} in the stack is singular") from exc
    return pr.poles, pr.residues


#: Power of jω from receptance to each measured kind.
_POWER = {"receptance": 0, "mobility": 1, "accelerance": 2}


def truncated(
    M: np.ndarray,
    K: np.ndarray,
    C: np.ndarray,
    s: np.ndarray,
    T: np.ndarray,
    p: int,
    dt: float = 0.0,
    pulse_var: np.ndarray | None = None,
) -> np.ndarray:
    """``H_T,p(s)/s^p`` (module docstring) of each set, shape ``(B, n_freq, n, n)``.

    Parameters
    ----------
    M, K, C : ndarray, shape (B, n, n)
        Mass, stiffness and viscous damping of each set.
    s : ndarray, shape (n_freq,), complex
        Laplace variable of each line.
    T : ndarray, shape (B,)
        Record length (s).
    p : int
        Measured quantity: 0 displacement, 1 velocity, 2 acceleration.
    dt : float
        Sampling interval (s); 0: the continuous form.
    pulse_var : ndarray, shape (n,), optional
        Each input's pulse variance ``σ_u²`` (s²); ``None``: impulses.
    """
    nb, n = M.shape[:2]
    Mi = np.linalg.inv(M)
    A = np.zeros((nb, 2 * n, 2 * n))
    A[:, :n, n:] = np.eye(n)
    A[:, n:, :n] = -Mi @ K
    A[:, n:, n:] = -Mi @ C
    Bm = np.concatenate([np.zeros((nb, n, n)), Mi], axis=1)
    # e^{AT} of a trial with an unstable pole may overflow: it is then a failed model.
    with np.errstate(all="ignore"):
        E = sla.expm(A * T[:, None, None])
        EB = E @ Bm  # (B, 2n, n)
        decay = np.exp(-s[None, :] * T[:, None])  # (B, F)
        if pulse_var is not None:  # the tail after a pulse of spread σ_u (module docstring)
            h = 0.5 * np.asarray(pulse_var, float)[None, None, :]  # (1, 1, n) per input
            EA2B = E @ A @ A @ Bm
            s2 = (s**2)[None, :, None, None]
            tail = EB[:, None] + h[:, :, None] * (EA2B[:, None] - s2 * EB[:, None])
        else:
            tail = EB[:, None]  # (B, 1, 2n, n)
        eye = np.eye(2 * n)
        if dt > 0:  # the tail as a sum over samples (module docstring)
            Q = (eye - np.exp(-s * dt)[None, :, None, None] * sla.expm(A * dt)[:, None]) / dt
            Y = np.linalg.solve(s[None, :, None, None] * eye - A[:, None], Bm[:, None])
            Y = Y - np.linalg.solve(Q, decay[..., None, None] * tail)
        else:
            G = Bm[:, None] - decay[..., None, None] * tail
            Y = np.linalg.solve(s[None, :, None, None] * eye - A[:, None], G)  # (B, F, 2n, n)
        if p == 2:  # acceleration: C_2 = A's lower half, D_2 = M⁻¹
            H = np.einsum("bij,bfjk->bfik", A[:, n:], Y) + Mi[:, None]
        else:  # displacement or velocity: the upper or lower half of the state
            H = Y[:, :, p * n : (p + 1) * n]
        return H / s[None, :, None, None] ** p


def pulse_variance(est) -> np.ndarray | None:
    """Each input's hit spread ``σ_u²`` (s²) from an impact estimate's force spectrum, or None.

    For a pulse ``u`` of spread ``σ_u`` about its centre, ``|U(ω)| = |U(0)|(1 − ω²σ_u²/2
    + O(ω⁴σ_u⁴))``: ``σ_u²`` is the least-squares slope of ``2(1 − |U(ω)|/|U(ω₀)|)``
    against ``ω² − ω₀²`` over the lines (``ω₀`` the first). Only for an impact-like
    estimate: no Hann force window, one input per record (``G_xx`` diagonal to 1e-6), a
    roll-off that the expansion describes (``ω²σ_u²/2 ≤ 0.3`` at the last line, and the
    line fits ``2(1 − |U|/|U₀|)`` to 30 % rms); else None (random and burst forces are
    no pulses, and their spectra are no smooth roll-off).
    """
    if est.window_force == "hann":
        return None
    gxx = np.asarray(est.Gxx)
    d = np.real(np.einsum("kjj->kj", gxx))
    off = np.abs(gxx - np.einsum("kj,jl->kjl", d, np.eye(d.shape[1])))
    if d.shape[0] < 3 or np.any(d <= 0) or off.max() > 1e-6 * d.max():
        return None
    w2 = (2 * np.pi * np.asarray(est.freqs)) ** 2
    x = w2 - w2[0]
    y = 2.0 * (1.0 - np.sqrt(d / d[:1]))  # (F, n_in)
    var = (x @ y) / (x @ x)
    if np.any(var <= 0) or np.any(0.5 * w2[-1] * var > 0.3):
        return None
    misfit = np.sqrt(np.mean((y - x[:, None] * var) ** 2, axis=0) / np.mean(y**2, axis=0))
    return var if np.all(misfit < 0.3) else None


#: Peak-to-median ratio of the residual's time profile below which no truncation
#: signature is seen. For white residuals each value is a sum of ~2n² squared
#: Gaussians (relative spread ~1/n), so the largest of ~10³ values stays within a few
#: times the median; a truncated record gives a peak of 10²–10⁴ times the median.
PEAK_RATIO = 10.0


def time_profile(z: np.ndarray, freqs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``|Σ_k z_k e^{jω_k t}|²`` summed over elements, for ``t`` from 2/bandwidth to 1/Δf.

    The residual of a truncated record holds ``e^{−jωT} G(ω)`` with ``G`` smooth, so the
    profile peaks at ``t = T`` (resolution ~1/bandwidth; beyond 1/Δf the lines alias).
    Returns ``t`` (s) and the profile.
    """
    w = 2 * np.pi * freqs
    bw = freqs[-1] - freqs[0]
    t = np.arange(2.0 / bw, 1.0 / np.max(np.diff(freqs)), 0.25 / bw)
    prof = np.zeros(t.size)
    zf = z.reshape(freqs.size, -1)
    for a in range(0, t.size, 256):
        E = np.exp(1j * np.outer(t[a : a + 256], w))
        prof[a : a + 256] = np.sum(np.abs(E @ zf) ** 2, axis=1)
    return t, prof


class Leakage(Effect):
    """Base model seen through a record of length ``T`` (parameter ``ln T``, T in s)."""

    name = "leakage"

    @property
    def n_extra(self) -> int:  # noqa: D102
        return 1

    def T(self, X: np.ndarray) -> np.ndarray:
        """Record length of each draw, shape ``(B,)`` (s)."""
        return np.exp(np.clip(self.extra(X)[:, 0], -_LN_T_MAX, _LN_T_MAX))

    def forward(self, X: np.ndarray) -> np.ndarray:  # noqa: D102
        M, K, C = base_mats(X, self.data)
        d = self.data
        return truncated(M, K, C, d.s, self.T(X), _POWER[d.kind], d.dt, d.pulse_var)

    def jacobian_H(self, x: np.ndarray) -> np.ndarray:  # noqa: D102
        # The truncated modal sum is not (S + ΔS)⁻¹: differences in every column.
        return fd_jacobian(self, x, np.arange(x.size))

    def initial(self, xb: np.ndarray) -> list[np.ndarray]:  # noqa: D102
        # The truncation leaves in the base fit's residual a term e^{−jωT} G(ω) with G
        # smooth: the residual's "time profile" |Σ_k z_k e^{jω_k t}|² peaks at t = T.
        # Its resolution is ~1/bandwidth; beyond 1/Δf the lines alias it.
        d = self.data
        z = (_base_H(self, xb) - d.H) * d.w
        t, prof = time_profile(z, d.freqs)
        peaks = np.flatnonzero((prof[1:-1] >= prof[:-2]) & (prof[1:-1] >= prof[2:])) + 1
        cand = list(t[peaks[np.argsort(-prof[peaks])][:3]])
        # On DFT lines of the record itself (f_k = k/T) the ripple e^{−jωT} is 1 on
        # every line and the profile shows nothing: T = 1/Δf is then the candidate.
        dft = _dft_record_length(d.freqs)
        if not cand and dft is None:
            return [np.concatenate([xb, [0.0]])]
        # The base model itself (a record long enough for every mode to die out) is
        # always a start, so the fit is never worse than the base model's.
        M, K, C = base_mats(xb[None], d)
        try:
            rate = -modal(M, K, C)[0].real
        except ValueError:  # rigid-body modes of a free–free fit: a defective pole at 0
            rate = np.zeros(1)
        slow = (
            float(rate[rate > 1e-9 * d.omega[0]].min())
            if np.any(rate > 1e-9 * d.omega[0])
            else float(d.omega[0])
        )
        null = [np.concatenate([xb, [np.log(60.0 / slow)]])]
        if not cand or prof.max() < PEAK_RATIO * np.median(prof):
            # No truncation ripple in the residual: cheap starts, no refinement.
            self._refine = False
            return null + [np.concatenate([xb, [np.log(T)]]) for T in (dft, *cand[:1]) if T]
        self._refine = True
        if dft is not None:
            cand.insert(0, dft)
        # Strong truncation can wreck the base fit of the slowest mode (lost to a real
        # pole pair). Restart from the base M, K with lost modes put back at the data's
        # unexplained peaks, and light modal damping.
        starts = []
        Mp = _pd(M[0])
        for Mk, Kk in ((Mp, K[0]), _repaired(Mp, K[0], d)):
            for zeta in (0.01, 0.03):
                xm = base_x(Mk, Kk, modal_damping(Mk, Kk, zeta), d)
                starts += [np.concatenate([xm, [np.log(T)]]) for T in cand[:2]]
        return null + [np.concatenate([xb, [np.log(T)]]) for T in cand] + starts

    def refine(self, x: np.ndarray) -> np.ndarray:  # noqa: D102
        # The truncation phase e^{−(s−λ_r)T} makes the cost ripple in each mode's
        # frequency with period ~1/T: grid each mode's frequency (±3 %, 0.1 % steps) and
        # damping ratio (0.3–15 %) in turn, others fixed, before the final fit.
        if not getattr(self, "_refine", True):
            return x
        d = self.data
        x = self._grid_T(x)
        M, K, C = (a[0] for a in base_mats(x[None], d))
        if np.linalg.eigvalsh(M).min() <= 0:
            return x
        lam, phi = sla.eigh(0.5 * (K + K.T), M)
        if np.any(lam <= 0):
            return x
        Cm = phi.T @ C @ phi
        fac = np.linspace(0.97, 1.03, 61)
        zeta = np.geomspace(0.003, 0.15, 12)
        zz = np.repeat(zeta[None], fac.size, 0).ravel()
        for r in range(lam.size):
            om = (np.sqrt(lam[r]) * fac[:, None] * np.ones_like(zeta)[None]).ravel()
            # Mode r alone moves: rank-one updates of K and C along M φ_r.
            u = M @ phi[:, r]
            uu = np.outer(u, u)
            Kg = K[None] + (om**2 - lam[r])[:, None, None] * uu
            Cg = C[None] + (2 * zz * om - Cm[r, r])[:, None, None] * uu
            X = np.concatenate(
                [
                    np.repeat(m_base(M, d)[None], om.size, 0),
                    tri(Kg) / d.scales["K"],
                    tri(Cg) / d.scales["C"],
                    np.repeat(x[None, 3 * d.nt :], om.size, 0),
                ],
                axis=1,
            )
            with np.errstate(all="ignore"):
                cost = sumsq(self, X)
            cost[~np.isfinite(cost)] = np.inf
            i = int(np.argmin(cost))
            if cost[i] < sumsq(self, x[None])[0]:
                x = X[i]
                K, C = Kg[i], Cg[i]
                lam[r], Cm[r, r] = om[i] ** 2, 2 * zz[i] * om[i]
        return self._grid_T(x)

    def _grid_T(self, x: np.ndarray) -> np.ndarray:
        """Best ``ln T`` on a grid of ±2 % (phase steps < 0.1 rad at the top line).

        The grid has at most ``_MAX_GRID`` points: a record so long that finer steps would
        be needed (noise-free or barely truncated data) leaks too little for the phase to
        matter, and an unbounded grid exhausted memory (seen: 54924 × 800 lines).
        """
        if not x[-1] < _LN_T_MAX:
            # The fit ran along the flat direction of an absent truncation (seen: ln T =
            # 3445): the forward model clips ln T there, so every grid point costs the
            # same, and exp(ln T) would overflow.
            return x
        T = float(np.exp(x[-1]))
        n = int(min(np.ceil(0.04 * T * self.data.omega[-1] / 0.1) + 1, _MAX_GRID))
        grid = np.log(T * np.linspace(0.98, 1.02, n))
        X = np.repeat(x[None], grid.size, axis=0)
        X[:, -1] = grid
        with np.errstate(all="ignore"):
            cost = sumsq(self, X)
        cost[~np.isfinite(cost)] = np.inf
        return X[int(np.argmin(cost))]

    def estimate(self, X: np.ndarray) -> dict[str, np.ndarray]:  # noqa: D102
        return {"record_length_s": self.T(X)}


def _base_H(effect: Effect, xb: np.ndarray) -> np.ndarray:
    """Receptance of the base parameters ``xb`` alone, ``(n_freq, n, n)``."""
    M, K, C = base_mats(xb[None], effect.data)
    return inv(stiffness(M, K, C, effect.data.s))[0]


def m_base(M: np.ndarray, d) -> np.ndarray:
    """Scaled upper triangle of ``M``."""
    return tri(M) / d.scales["M"]


def _dft_record_length(freqs: np.ndarray) -> float | None:
    """``1/Δf`` if the lines are evenly spaced multiples of ``Δf``, else ``None``."""
    df = np.diff(freqs)
    if np.ptp(df) > 1e-6 * df.mean():
        return None
    k = freqs / df.mean()
    return float(1.0 / df.mean()) if np.allclose(k, np.round(k), atol=1e-6) else None


def _pd(M: np.ndarray) -> np.ndarray:
    """Symmetric positive definite matrix nearest ``M`` with a floor of 1e-3 of its norm."""
    lam, U = np.linalg.eigh(0.5 * (M + M.T))
    floor = 1e-3 * max(float(np.abs(lam).max()), 1e-300)
    return (U * np.clip(lam, floor, None)) @ U.T


def _repaired(M: np.ndarray, K: np.ndarray, d) -> tuple[np.ndarray, np.ndarray]:
    """``M, K`` with modes below the band (or unstable) moved to unexplained data peaks."""
    Ms = _pd(M)
    lam, phi = sla.eigh(0.5 * (K + K.T), Ms)
    f_mode = np.sqrt(np.clip(lam, 0, None)) / (2 * np.pi)
    bad = f_mode < 0.5 * d.freqs[0]
    amp = np.sum(np.abs(d.H), axis=(1, 2))
    pk = np.flatnonzero((amp[1:-1] >= amp[:-2]) & (amp[1:-1] >= amp[2:])) + 1
    good = f_mode[~bad]
    free = [
        d.freqs[k]
        for k in pk[np.argsort(-amp[pk])]
        if good.size == 0 or np.min(np.abs(good - d.freqs[k])) > 0.05 * d.freqs[k]
    ]
    for i, fi in zip(np.flatnonzero(bad), free, strict=False):
        lam[i] = (2 * np.pi * fi) ** 2
    Kr = Ms @ phi @ np.diag(lam) @ phi.T @ Ms
    return Ms, 0.5 * (Kr + Kr.T)
