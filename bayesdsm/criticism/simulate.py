"""Hidden-effect test cases: a random structure, one effect of random strength, noise.

Each case draws a random grounded chain (:func:`bayesdsm.systems.random_system`: random
size, masses, stiffnesses, non-proportional damping), hides one effect of random
strength and location in its receptance, adds complex Gaussian noise of a random
relative level, and keeps the truth beside the data. Only ``H`` and ``freqs`` are meant
for :func:`bayesdsm.criticize`. The effects are synthesised directly (a modified
dynamic stiffness inverted line by line; a truncated impulse response summed over
modes), not through the criticism models' own formulas where an independent route
exists.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla

from .. import _validate as v
from ..systems import System, random_system

__all__ = ["HiddenCase", "hidden_case", "SIMULATED_EFFECTS", "case_list", "score"]

SIMULATED_EFFECTS = (
    "none",
    "structural_damping",
    "frequency_dependent_damping",
    "leakage",
    "mass_loading",
    "channel_gain",
    "channel_delay",
    "unmeasured_mode",
)


@dataclass(frozen=True, eq=False)
class HiddenCase:
    """One simulated measurement with a hidden effect.

    Attributes
    ----------
    H : ndarray, shape (n_freq, n, n), complex
        Noisy receptance (m/N).
    freqs : ndarray, shape (n_freq,)
        Lines in Hz.
    effect : str
        The hidden effect (``"none"`` for none).
    location : tuple of int
        Channel of a channel effect, else ``()``.
    truth : dict
        True values of the contract's estimate keys of ``effect``.
    noise : float
        Relative noise level ``r`` used (complex standard deviation ``r·|H|``).
    system : System
        The measured structure (its measured dofs only for ``"unmeasured_mode"``).
    """

    H: np.ndarray
    freqs: np.ndarray
    effect: str
    location: tuple
    truth: dict = field(default_factory=dict)
    noise: float = 0.0
    system: System | None = None


def _band(sys: System, n_freq: int) -> np.ndarray:
    fn = sys.natural_frequencies()
    return np.linspace(0.6 * fn[0], 1.25 * fn[-1], n_freq)


def _loguniform(gen: np.random.Generator, lo: float, hi: float) -> float:
    return float(np.exp(gen.uniform(np.log(lo), np.log(hi))))


def _truncated(sys: System, freqs: np.ndarray, T: float) -> np.ndarray:
    """FRF of the impulse response truncated at ``T``: ``∫₀ᵀ h(t) e^{−jωt} dt``.

    ``h(t) = Cy e^{At} B`` from the first-order form; the integral is evaluated with
    the matrix exponential of the augmented system (Van Loan), independent of any modal
    decomposition: ``∫₀ᵀ e^{(A − jω)t} dt B = (A − jω)⁻¹ (e^{(A − jω)T} − I) B``.
    """
    n = sys.n
    Minv = np.linalg.inv(sys.M)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ sys.K, -Minv @ sys.C]])
    B = np.vstack([np.zeros((n, n)), Minv])
    eAT = sla.expm(A * T)
    w = v.omega(freqs)
    I2 = np.eye(2 * n)
    Aw = A[None] - 1j * w[:, None, None] * I2
    E = eAT[None] * np.exp(-1j * w * T)[:, None, None]
    X = np.linalg.solve(Aw, (E - I2) @ B)
    return X[:, :n, :]


def hidden_case(
    effect: str, seed: object = None, *, n_freq: int = 200, n: int | None = None
) -> HiddenCase:
    """Draw one hidden-effect case.

    Parameters
    ----------
    effect : str
        One of :data:`SIMULATED_EFFECTS`.
    seed : int or numpy.random.Generator, optional
        Seeds everything drawn.
    n_freq : int
        Number of lines, evenly spaced from 0.6× the first to 1.25× the last natural
        frequency.
    n : int, optional
        Number of measured dofs (default: 3 or 4 at random).

    Notes
    -----
    Strengths (chosen to be visible at the noise levels drawn, 0.2–1 %):
    ``structural_damping`` ``D = ηK``, η ∈ [0.01, 0.03]; ``frequency_dependent_damping``
    ``L += a ω₀ (ω/ω₀)^p C_x`` with a random PSD ``C_x`` of the size of ``C``, a ∈ [0.3, 1],
    p ∈ [2, 3]; ``leakage`` record length ``T = κ/σ_min``, κ ∈ [1.5, 4] decay times of the
    slowest mode, on the DFT lines ``k/(pT)`` of the record (zero-padding factor ``p``
    chosen for about ``n_freq`` lines); ``mass_loading`` m_a ∈ [2, 10] % of the mean mass;
    ``channel_gain`` ``|log g|`` ∈ [0.05, 0.25] with random sign, or ``g = −1`` (one case in five);
    ``channel_delay`` τ ∈ [0.1, 1] ms; ``unmeasured_mode`` one dof of an ``n+1``-dof chain
    left unmeasured, ``frequency_hz = √(K_hh/M_hh)/2π`` (its frequency with the measured
    dofs held fixed, the pole of the Schur complement).
    """
    v.choice("effect", effect, SIMULATED_EFFECTS)
    gen = v.rng(seed)
    n = int(gen.integers(3, 5)) if n is None else v.positive_int(n, "n", 2)
    r = _loguniform(gen, 0.002, 0.01)
    truth: dict = {}
    loc: tuple = ()
    if effect == "unmeasured_mode":
        full = random_system(n + 1, gen)
        h = int(gen.integers(0, n + 1))
        a = np.array([i for i in range(n + 1) if i != h])
        f = _band(full, n_freq)
        H = full.frf(f)[:, a][:, :, a]
        sys = System(full.M[np.ix_(a, a)], full.K[np.ix_(a, a)], full.C[np.ix_(a, a)])
        truth["frequency_hz"] = float(np.sqrt(full.K[h, h] / full.M[h, h]) / (2 * np.pi))
        loc = ()
    else:
        sys = random_system(n, gen)
        f = _band(sys, n_freq)
        w = v.omega(f)
        S = sys.S(f)
        if effect == "structural_damping":
            S = S + 1j * _loguniform(gen, 0.01, 0.03) * sys.K
        elif effect == "frequency_dependent_damping":
            d = gen.uniform(0.0, 1.0, n + 1)
            Cx = np.zeros((n, n))
            Cx[np.diag_indices(n)] = d[:n] + d[1:]
            i = np.arange(n - 1)
            Cx[i, i + 1] = Cx[i + 1, i] = -d[1:n]
            Cx *= np.trace(sys.C) / np.trace(Cx)
            w0 = float(np.mean(w))
            a_, p = gen.uniform(0.3, 1.0), gen.uniform(2.0, 3.0)
            S = S + 1j * (a_ * w0 * (w / w0) ** p)[:, None, None] * Cx
        H = np.linalg.inv(S)
        if effect == "leakage":
            sig = -np.max(
                np.linalg.eigvals(
                    np.block(
                        [
                            [np.zeros((n, n)), np.eye(n)],
                            [-np.linalg.solve(sys.M, sys.K), -np.linalg.solve(sys.M, sys.C)],
                        ]
                    )
                ).real
            )
            T = gen.uniform(1.5, 4.0) / sig
            # An FRF estimated from a record of length T sits on the DFT lines k/(pT)
            # (p-fold zero padding; p = 1 without): p is chosen for about n_freq lines.
            pad = max(1, int(round(n_freq / ((f[-1] - f[0]) * T))))
            df = 1.0 / (pad * T)
            f = np.arange(np.ceil(f[0] / df), np.floor(f[-1] / df) + 1) * df
            H = _truncated(sys, f, T)
            truth["record_length_s"] = float(T)
        elif effect == "mass_loading":
            ma = gen.uniform(0.02, 0.10) * float(np.mean(np.diag(sys.M)))
            for j in range(n):
                Sj = S.copy()
                Sj[:, j, j] -= w**2 * ma
                H[:, :, j] = np.linalg.inv(Sj)[:, :, j]
            truth["added_mass"] = float(ma)
        elif effect == "channel_gain":
            c = int(gen.integers(0, n))
            if gen.uniform() < 0.2:
                g = -1.0
            else:
                g = float(np.exp(gen.choice([-1.0, 1.0]) * gen.uniform(0.05, 0.25)))
            H[:, c, :] *= g
            truth["gain"], loc = g, (c,)
        elif effect == "channel_delay":
            c = int(gen.integers(0, n))
            tau = gen.uniform(1e-4, 1e-3)
            H[:, c, :] *= np.exp(-1j * w * tau)[:, None]
            truth["delay_s"], loc = float(tau), (c,)
    noise = (
        r * np.abs(H) / np.sqrt(2.0) * (gen.standard_normal(H.shape) + 1j * gen.standard_normal(H.shape))
    )
    return HiddenCase(
        H=H + noise, freqs=f, effect=effect, location=loc, truth=truth, noise=r, system=sys
    )


def case_list(n_per_effect: int, n_null: int) -> list[tuple[str, int]]:
    """The (effect, seed) pairs of a validation set: ``n_per_effect`` of every effect.

    Seeds are ``1000·i + k``, fixed so that every run of the set sees the same cases.
    """
    out = [("none", 1000 * 0 + k) for k in range(n_null)]
    for i, e in enumerate(SIMULATED_EFFECTS[1:], start=1):
        out += [(e, 1000 * i + k) for k in range(n_per_effect)]
    return out


def score(case: HiddenCase, critique) -> dict:
    """Whether ``critique`` names the hidden cause (and channel), and covers the truth.

    Returns a dict with ``correct`` (cause and, for a channel effect, the channel),
    ``covered`` (every true estimate inside the stated interval; ``None`` when the
    effect has no estimate or the cause is wrong), ``estimate`` and ``truth``.
    """
    correct = critique.cause == case.effect
    top = next((f for f in critique.findings if f.effect == critique.cause), None)
    if correct and case.location:
        correct = top is not None and tuple(top.location) == tuple(case.location)
    covered = None
    if correct and case.truth:
        covered = all(top.interval[k][0] <= t <= top.interval[k][1] for k, t in case.truth.items())
    return {
        "effect": case.effect,
        "cause": critique.cause,
        "tied": list(critique.tied),
        "correct": bool(correct),
        "covered": covered,
        "estimate": dict(top.estimate) if top is not None else {},
        "truth": dict(case.truth),
        "location": list(case.location),
    }
