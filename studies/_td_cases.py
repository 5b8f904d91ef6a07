"""Hidden-effect cases for ``criticize`` from time-domain simulation (not criticism's generator).

Each case runs a test on a small chain with ``bayesdsm.testsim``, simulated at ``Q·FS``
and decimated by SciPy's zero-phase FIR (a DAQ's anti-alias filter) on force and
response alike (the simulator's first-order hold compensated, :func:`_respond`),
acceleration measured, white output noise added after decimation
(``NOISE`` × each channel's RMS over the whole test), and the FRF estimated with
``estimate_frf``. One effect is hidden in the procedure or the structure, or none.
The noise level is not given to ``criticize``. (``bayesdsm.testsim.acquire`` does the
same, but returns only the estimate: the effects here act on the time records.)

Measured 2026-12-21: with the hit 10 ms into the record (inside the precursor's 39 ms)
and the hold uncompensated, the noise-free estimates were off by 0.5 % (median, up to
5 % at 4 Hz); the free–free chain's base fit then had a rigid-body damping of
−1.2 N s/m (noise-free), failed the passivity check in 100 % of draws, and its null
case named ``"leakage"``. Now 3·10⁻⁴ (median, 24 s records), rigid-body damping
+0.05 N s/m noise-free, and that case is ``"none"``.

Systems: a 3-dof fixed–free chain (``"fixed"``) and a 3-dof free–free chain with a
rigid-body mode (``"free"``), modes between about 8 and 60 Hz, ζ ≈ 1–3 %, non-proportional
viscous damping (dashpots between neighbouring masses, and to ground for the fixed
chain, so the free chain's rigid mode is undamped).

Tests:
- ``"impact"``: roving hammer at every dof, one record of ``T`` s each (the hit
  ``PRE/FS`` = 62.5 ms after its start, a pre-trigger longer than the decimator's
  zero-phase precursor), rectangular windows (``T = 6`` s, every other line kept: the
  fixed chain's responses decay to 1e-5, the free chain's first elastic mode to
  4.5e-4, a small real truncation left in its "null" case; keeping every other line
  aliases a record length ``T`` to ``T/2`` in the residual's time profile. The
  ``leakage`` case: ``T = 1`` s, every line: the response cut 0.9355 s after the
  hit's centre).
- ``"random"``: uncorrelated random forces on every dof, Hann windows, H1 over 16
  averages of 4 s with 50 % overlap (a first segment of transient from rest and the
  decimator's end effect discarded).
- ``"burst"``: burst random (half of each 4 s block, after the same pre-trigger),
  rectangular windows, H1 over 8 blocks.

Effects: ``leakage`` (the 1 s impact records), ``exponential_window`` (an
exponential window, τ = 0.3 s, on both channels of 1 s impact records, *not* told to
``criticize``: the expected answer is ``"none"`` with the window's bound covering τ),
``mass_loading`` (a 0.12 kg exciter mass at the excited dof of each column),
``channel_gain`` (response channel 1 scaled by 1.25, or −1: a reversed polarity),
``channel_delay`` (response channel 1 delayed by 3 samples at ``Q·FS``, 1.46 ms),
``unmeasured_mode`` (a 4-dof chain of which dofs 0–2 are measured and excited).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.signal as ss

import bayesdsm as bd
from bayesdsm.systems import System
from bayesdsm.testsim import burst_random, impact, random, simulate

FS, Q = 256.0, 8  # analysis rate (Hz) and oversampling of the simulation
NOISE = 0.002  # output noise, relative to each channel's RMS
#: Low-rate samples of zeros before a hit or a burst: SciPy's FIR decimator (20·Q + 1
#: taps) is zero-phase, so its precursor spans 10 low-rate samples before the force;
#: cut off (a hit 10 ms into the record), it biased H by up to 5 % at 4 Hz and gave the
#: free–free chain a negative rigid-body damping (−1.2 N s/m noise-free).
PRE = 16
BAND = (4.0, 90.0)  # lines kept (Hz): inside the FIR's passband (~0.8·FS/2)

#: (effect, test, system, expected cause) of every case of the full set.
CASES = (
    ("none", "impact", "fixed", "none"),
    ("none", "impact", "free", "none"),
    ("none", "burst", "fixed", "none"),
    ("none", "random", "fixed", "none"),
    ("leakage", "impact", "fixed", "leakage"),
    ("leakage", "impact", "free", "leakage"),
    ("exponential_window", "impact", "fixed", "none"),
    ("mass_loading", "impact", "fixed", "mass_loading"),
    ("channel_gain", "impact", "fixed", "channel_gain"),
    ("channel_gain", "impact", "free", "channel_gain"),
    ("channel_polarity", "impact", "fixed", "channel_gain"),
    ("channel_delay", "impact", "fixed", "channel_delay"),
    ("channel_gain", "burst", "fixed", "channel_gain"),
    ("unmeasured_mode", "impact", "fixed", "unmeasured_mode"),
)


@dataclass(frozen=True, eq=False)
class TDCase:
    """One simulated test: its FRF estimate (accelerance) and the truth.

    Attributes
    ----------
    estimate : FRFEstimate
        As ``estimate_frf`` gave it, lines in ``BAND`` only.
    effect, test, system, expected : str
    truth : dict
        True values of the effect's estimate keys.
    """

    estimate: object
    effect: str
    test: str
    system: str
    expected: str
    truth: dict = field(default_factory=dict)


def chain(n: int, free: bool) -> System:
    """The chains of the module docstring (masses kg, N/m, N·s/m)."""
    m = np.array([1.0, 1.3, 0.8, 1.1, 0.9])[:n]
    k = np.array([2e4, 4e4, 3e4, 5e4, 3.5e4])[: n if not free else n - 1]
    c = np.array([2.0, 3.0] if free else [20.0, 10.0, 4.0, 8.0, 4.0])[: k.size]
    K, C = np.zeros((n, n)), np.zeros((n, n))
    for i, (ki, ci) in enumerate(zip(k, c, strict=True)):
        # free: element i joins masses i and i+1; fixed: element 0 grounds mass 0
        a, b = (i, i + 1) if free else (i - 1, i)
        for A, x in ((K, ki), (C, ci)):
            A[b, b] += x
            if a >= 0:
                A[a, a] += x
                A[a, b] -= x
                A[b, a] -= x
    return System(np.diag(m), K, C)


def _decimate(x: np.ndarray) -> np.ndarray:
    return ss.decimate(x, Q, ftype="fir", zero_phase=True, axis=-2)


def _noisy(y: np.ndarray, gen: np.random.Generator) -> np.ndarray:
    """``y`` plus white noise of ``NOISE`` × each channel's RMS over the whole test.

    One level per channel over every record (a sensor and a DAQ range fixed for the
    test, as ``testsim.acquire`` does); until 2026-12-21 each record had its own.
    """
    rms = np.sqrt(np.mean(y**2, axis=(0, -2), keepdims=True))
    return y + NOISE * rms * gen.standard_normal(y.shape)


def _forces(test: str, n: int, T: float, gen: np.random.Generator) -> np.ndarray:
    """Forces at ``Q·FS``: ``PRE`` low-rate samples of zeros before a hit or a burst."""
    N = int(T * FS * Q)
    if test == "impact":
        return impact(N, FS * Q, duration=0.004, delay=PRE / FS, n_in=n)
    if test == "burst":
        u = burst_random(N, FS * Q, burst=0.5, n_in=n, n_blocks=8, band=(1.0, 110.0), seed=gen)
        return np.concatenate([np.zeros_like(u[:, : PRE * Q]), u[:, : N - PRE * Q]], axis=1)
    n_seg = int(4.0 * FS)  # a settling segment, 8.5 segments (16 Hann averages), a tail
    return random((n_seg * 19 // 2 + PRE) * Q, FS * Q, n_in=n, band=(1.0, 110.0), seed=gen)


def _respond(system: System, u: np.ndarray, inputs=None, outputs=None) -> np.ndarray:
    """Acceleration at ``Q·FS``, the simulator's first-order hold compensated.

    :func:`~bayesdsm.testsim.simulate` is exact for a force linear between samples,
    whose spectrum is the sampled one times ``sinc²(ωh/2) ≈ 1 − (ωh)²/12``: a real
    sensor samples a continuous force, so the dynamics are driven by the force
    pre-filtered by ``[−1, 14, −1]/12`` (gain ``1 + (ωh)²/12``) and the direct term
    ``M⁻¹`` of the acceleration by the force itself (as ``testsim.acquire`` does).
    Without it the sampled FRF is off by ``(ωh)²/12``, 5·10⁻³ at 83 Hz.
    """
    up = u.copy()
    up[..., 1:-1, :] = (14.0 * u[..., 1:-1, :] - u[..., :-2, :] - u[..., 2:, :]) / 12.0
    y = simulate(system, up, FS * Q, inputs=inputs, outputs=outputs, output="acceleration")
    i_in = np.arange(system.n) if inputs is None else np.asarray(inputs)
    i_out = np.arange(system.n) if outputs is None else np.asarray(outputs)
    direct = np.linalg.inv(system.M)[np.ix_(i_out, i_in)]
    return y + np.einsum("...ti,oi->...to", u - up, direct)


def td_case(effect: str, test: str, system: str, expected: str, seed: int) -> TDCase:
    """Simulate one case of :data:`CASES` (see the module docstring)."""
    gen = np.random.default_rng(seed)
    n_sys = 4 if effect == "unmeasured_mode" else 3
    sys_ = chain(n_sys, system == "free")
    meas = np.arange(3)
    T = 1.0 if effect in ("leakage", "exponential_window") else 6.0
    u = _forces(test, n_sys if effect != "unmeasured_mode" else 3, T, gen)
    truth: dict = {}
    if effect == "mass_loading":
        ma = 0.12
        a = np.empty_like(u)
        for j in range(3):  # the exciter's mass moves with it: column j's test
            Mj = sys_.M.copy()
            Mj[j, j] += ma
            a[j] = _respond(System(Mj, sys_.K, sys_.C), u[j])
        truth = {"added_mass": ma}
    else:
        a = _respond(sys_, u, meas, meas)
    if effect in ("channel_gain", "channel_polarity"):
        g = 1.25 if effect == "channel_gain" else -1.0
        a[..., 1] *= g
        truth = {"gain": g}
    if effect == "channel_delay":
        a[..., 1] = np.concatenate([np.zeros_like(a[..., :3, 1]), a[..., :-3, 1]], axis=-1)
        truth = {"delay_s": 3 / (FS * Q)}
    ud, ad = _decimate(u), _decimate(a)
    if test == "random":  # the transient from rest and the filter's end effect cut off
        cut = slice(int(4.0 * FS), int(4.0 * FS) * 19 // 2)
        ud, ad = ud[:, cut], ad[:, cut]
    ad = _noisy(ad, gen)
    if test == "random":
        kw = {"window": "hann", "nperseg": int(4.0 * FS), "overlap": 0.5}
    else:
        kw = {"window": "rect", "nperseg": ud.shape[-2], "overlap": 0.0}
    if effect == "exponential_window":
        kw["window"] = ("exponential", 0.3)  # both channels: H has every pole moved by −1/τ
        truth = {"tau_s": 0.3}
    if effect == "leakage":
        truth = {"record_length_s": T - PRE / FS - 0.002}  # from the hit's centre to the cut
    est = bd.estimate_frf(ud, ad, FS, kind="accelerance", **kw)
    keep = (est.freqs >= BAND[0]) & (est.freqs <= BAND[1])
    if est.freqs[0] < 0.5:  # long records: every other line (speed; still > 5 per mode)
        keep &= np.arange(keep.size) % 2 == 0
    est = est.select(keep)
    return TDCase(est, effect, test, system, expected, truth)


def outcome(case: TDCase, crit) -> str:
    """``"right"``, ``"none"`` (missed) or ``"wrong"`` (another cause named)."""
    if crit.cause == case.expected:
        return "right"
    return "none" if crit.cause == "none" else "wrong"


def rates(results: list[tuple[TDCase, object]]) -> dict:
    """Detection rates of a list of (case, critique): right, nulls named none, wrong."""
    eff = [(c, r) for c, r in results if c.expected != "none"]
    nul = [(c, r) for c, r in results if c.expected == "none"]
    out = [outcome(c, r) for c, r in results]
    return {
        "cause_right": float(np.mean([outcome(c, r) == "right" for c, r in eff])) if eff else None,
        "null_none": float(np.mean([r.cause == "none" for _, r in nul])) if nul else None,
        "wrong": float(np.mean([o == "wrong" for o in out])) if out else None,
        "n": len(results),
    }
