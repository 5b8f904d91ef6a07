"""Leakage: the seed's numerical procedure, the exact truncation effect and its closed form.

Three views of the same bias, for the FRF estimated from one record of ``N`` samples at
``fs`` (``T = N/fs``, lines ``f_k = k/T``):

- :func:`seed_leakage`: Ozgen & Kim, Section 2.3.1, steps 1–7, literally: analytic FRF
  × force spectrum, inverse FFT (a periodic, leakage-free record of ``n_samples``),
  re-sampling to a smaller block of ``n_truncated`` samples, FFT and H1, one excited dof
  after the other. Acceleration responses, as in the seed.
- :func:`truncated_frf`: the time-domain computation. The sampled impulse response of
  the measured quantity, cut to ``N`` samples, DFT times ``Δt``.
- :func:`leakage_model`: its closed form, usable in a likelihood. With the pole–residue
  form ``h(t) = D δ(t) + Σ_r G_r e^{λ_r t}`` (``G_r = R_r λ_r^p``) of the measured kind,

      H_T(ω) = D + Σ_r G_r (1 − e^{λ_r T}) · Δt / (1 − e^{(λ_r − jω)Δt})     (sampled)

  exactly on the DFT lines ``ω_k = 2πk/T``, where ``e^{−jω_k T} = 1`` so the truncation
  factor ``1 − e^{−(jω_k − λ_r)T}`` is ``1 − e^{λ_r T}``. The factor
  ``Δt/(1 − e^{−(jω − λ)Δt}) = Σ_m 1/(jω + jmω_s − λ) + Δt/2`` is the modal term
  periodised in frequency (aliasing, ``ω_s = 2π fs``) plus half the ``t = 0`` sample.
  Without ``fs`` the continuous-time truncation ``(1 − e^{(λ−jω)T})/(jω − λ)`` is used
  (valid on and off the lines). If the record is a steady state of period ``T₀`` (the
  seed's periodic record before re-sampling), each mode is periodised first:
  ``G_r → G_r/(1 − e^{λ_r T₀})``.

Conventions: ``exp(+jωt)``; the impulse is applied at ``t = 0`` and the sample at
``t = 0`` takes the right limit ``h(0⁺)`` plus the impulsive part ``D/Δt``; rigid-body
modes are allowed for the measured acceleration (their response is impulsive) and, in
transient records, for velocity and displacement. Results are converted to ``kind``
by powers of ``jω``, as a measured accelerance is converted to receptance.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import _validate as v
from ..systems import System
from . import _modal
from .estimate import estimate_frf
from .excitation import impact
from .response import periodic_response

__all__ = ["seed_leakage", "truncated_frf", "leakage_model", "impulse_response", "LeakageFRF"]


@dataclass(frozen=True, eq=False)
class LeakageFRF:
    """An FRF matrix with leakage and the exact FRF on the same lines.

    Attributes
    ----------
    freqs : ndarray, shape (n_freq,)
        Lines ``k/T`` in Hz, ``k = 1 … n//2`` (0 Hz dropped).
    H : ndarray, shape (n_freq, n, n), complex
        FRF with leakage, as ``kind``.
    H_exact : ndarray, shape (n_freq, n, n), complex
        The analytic FRF ``System.frf(freqs, kind)``.
    kind : str
    record_length_s : float
        Length ``T`` of the truncated record in s.
    """

    freqs: np.ndarray
    H: np.ndarray
    H_exact: np.ndarray
    kind: str
    record_length_s: float


def _lines(n: int, fs: float) -> np.ndarray:
    return np.fft.rfftfreq(n, 1.0 / fs)[1:]


def seed_leakage(
    system: System,
    fs: float,
    n_samples: int,
    n_truncated: int,
    *,
    excitation: str = "impulse",
    pulse_duration: float = 5e-3,
    kind: str = "receptance",
    seed: object = None,
) -> LeakageFRF:
    """The seed's leakage procedure (Ozgen & Kim, Section 2.3.1, steps 1–7).

    1. Analytic accelerance of ``system`` on the ``n_samples``-point DFT lines.
    2. Force at one dof: a unit impulse (one sample of 1 N at ``t = 0``, the seed's
       choice), a half-sine hammer pulse of ``pulse_duration`` (``"impact"``) or Gaussian
       random (``"random"``, from ``seed``); its FFT.
    3. Acceleration spectra = accelerance × force spectrum (at 0 Hz the rigid-body limit).
    4. Inverse FFT: periodic force and acceleration records, free of leakage.
    5. Re-sampling to a smaller block: the first ``n_truncated`` samples; FFT.
    6. H1 from the altered force and acceleration spectra (one block, rectangular window).
    7. Steps 2–6 for each dof in turn give the leakage-contaminated FRF matrix.

    Parameters
    ----------
    system : System
        Any System (the procedure works in the frequency domain).
    fs : float
        Sampling rate in Hz.
    n_samples, n_truncated : int
        Block sizes before and after re-sampling, ``n_truncated <= n_samples``.
    excitation : {"impulse", "impact", "random"}
        Force of step 2.
    pulse_duration : float
        Contact duration (s) of the hammer pulse for ``"impact"``.
    kind : {"receptance", "mobility", "accelerance"}
        Kind of the returned FRFs (converted from the accelerance by powers of ``jω``).
    seed : int or Generator, optional
        For ``excitation="random"``.

    Returns
    -------
    LeakageFRF
        On the lines ``k fs/n_truncated``; ``record_length_s = n_truncated/fs``.

    Notes
    -----
    The seed calls the record length ``T = 1/Δf`` the "sampling period": re-sampling to a
    smaller block keeps ``fs`` and takes the first ``n_truncated`` samples, i.e. a
    rectangular truncation of the periodic record at ``T = n_truncated/fs``.

    Step 1 samples the analytic FRF on ``n_samples//2 + 1`` lines only, so the periodic
    record of step 4 is band-limited: for the unit impulse (flat force spectrum) it
    rings ahead of each impulse like ``1/n``, and cutting the record (step 5) cuts that
    pre-echo even when the response itself has decayed. With a hammer pulse whose
    spectrum is small at Nyquist that artefact vanishes and only the truncation of the
    response remains; :func:`leakage_model` is the artefact-free closed form.
    """
    if not isinstance(system, System):
        raise TypeError(f"system must be a bayesdsm.System; received {type(system).__name__}")
    fs = v.real(fs, "fs", minimum=0.0, strict=True)
    n = v.positive_int(n_samples, "n_samples", 4)
    nt = v.positive_int(n_truncated, "n_truncated", 4)
    if nt > n:
        raise ValueError(f"n_truncated must be <= n_samples = {n}; received {nt}")
    v.choice("excitation", excitation, ("impulse", "impact", "random"))
    v.choice("kind", kind, v.KINDS)
    gen = v.rng(seed)
    m = system.n
    if excitation == "impulse":
        force = np.zeros((m, n, m))
        force[np.arange(m), 0, np.arange(m)] = 1.0
    elif excitation == "impact":
        force = impact(n, fs, duration=pulse_duration, n_in=m)
    else:
        force = np.zeros((m, n, m))
        force[np.arange(m), :, np.arange(m)] = gen.standard_normal((m, n))
    acc = periodic_response(system, force, fs, output="acceleration")  # steps 1-4
    est = estimate_frf(force[:, :nt], acc[:, :nt], fs, window="rect")  # steps 5-7
    f = est.freqs
    H = v.from_receptance(v.to_receptance(est.H, f, "accelerance"), f, kind)
    return LeakageFRF(f, H, system.frf(f, kind), kind, nt / fs)


def impulse_response(system: System, t: np.ndarray, *, output: str = "acceleration") -> np.ndarray:
    """Regular part of the impulse response ``h(t)``, ``t >= 0``, from the pole form.

    ``Σ_r R_r λ_r^p e^{λ_r t}`` plus the rigid-body part (``P t`` for displacement, ``P``
    for velocity); the impulsive term ``D δ(t)`` of the acceleration is not included
    (``D = M⁻¹``). At ``t = 0`` the right limit ``h(0⁺)``.

    Returns
    -------
    ndarray, shape (n_t, n, n)
        In m/(N s), (m/s)/(N s) or (m/s²)/(N s).
    """
    _modal.viscous_only(system, "impulse_response")
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or np.any(t < 0) or not np.all(np.isfinite(t)):
        raise ValueError("t must be a 1-D array of finite times >= 0 s")
    p = _modal.KIND_OF_OUTPUT[v.choice("output", output, _modal.KIND_OF_OUTPUT)]
    mod = _modal.modal(system)
    E = np.exp(np.outer(t, mod.poles))
    h = np.einsum("kr,rij->kij", E * mod.poles**p, mod.residues).real
    if p == 1:
        h = h + mod.rigid[None]
    elif p == 0:
        h = h + t[:, None, None] * mod.rigid[None]
    return h


def truncated_frf(
    system: System,
    fs: float,
    n_samples: int,
    *,
    output: str = "acceleration",
    kind: str = "receptance",
) -> tuple[np.ndarray, np.ndarray]:
    """Exact FRF of an impulse test whose record is cut at ``T = n_samples/fs``.

    The sampled impulse response ``h(nΔt)``, ``n < n_samples`` (plus ``D/Δt`` at
    ``n = 0`` for acceleration), transformed by ``Δt · DFT``: what H1 gives for an ideal
    impulse and a transient record from rest.

    Returns
    -------
    freqs : ndarray, shape (n_samples//2,)
        Lines ``k/T``, k >= 1, in Hz.
    H : ndarray, shape (n_freq, n, n), complex
        As ``kind``, converted from the measured ``output`` by powers of ``jω``.
    """
    fs = v.real(fs, "fs", minimum=0.0, strict=True)
    n = v.positive_int(n_samples, "n_samples", 2)
    h = impulse_response(system, np.arange(n) / fs, output=output)
    p = _modal.KIND_OF_OUTPUT[output]
    h[0] += _modal.modal(system).direct(p) * fs
    f = _lines(n, fs)
    Hm = np.fft.rfft(h, axis=0)[1:] / fs
    return f, _convert(Hm, f, p, kind)


def _convert(H: np.ndarray, f: np.ndarray, p: int, kind: str) -> np.ndarray:
    v.choice("kind", kind, v.KINDS)
    return v.from_receptance(H / ((2j * np.pi * f) ** p)[:, None, None], f, kind)


def leakage_model(
    system: System,
    freqs: np.ndarray,
    record_length: float,
    *,
    fs: float | None = None,
    period: float | None = None,
    output: str = "acceleration",
    kind: str = "receptance",
) -> np.ndarray:
    """Closed-form FRF of a record of length ``T`` of the impulse response (module doc).

    Parameters
    ----------
    system : System
        Viscously damped; rigid-body modes undamped.
    freqs : ndarray, shape (n_freq,)
        Frequencies in Hz (> 0). On the lines ``k/T`` the sampled form equals
        :func:`truncated_frf` exactly.
    record_length : float
        ``T`` in s.
    fs : float, optional
        Sampling rate: the sampled (aliased) form; ``None``: continuous-time truncation.
    period : float, optional
        Period ``T₀ >= T`` of a steady-state periodic impulse response cut at ``T``
        (the seed's procedure); ``None``: a transient from rest.
    output : {"displacement", "velocity", "acceleration"}
        The measured quantity, whose impulse response is truncated.
    kind : {"receptance", "mobility", "accelerance"}
        Kind returned.

    Returns
    -------
    ndarray, shape (n_freq, n, n), complex
    """
    _modal.viscous_only(system, "leakage_model")
    f = v.freqs(freqs)
    T = v.real(record_length, "record_length", minimum=0.0, strict=True)
    p = _modal.KIND_OF_OUTPUT[v.choice("output", output, _modal.KIND_OF_OUTPUT)]
    mod = _modal.modal(system)
    G = mod.residues * (mod.poles**p)[:, None, None]
    if period is not None:
        T0 = v.real(period, "period", minimum=0.0, strict=True)
        if T0 < T * (1 - 1e-12):
            raise ValueError(f"period must be >= record_length = {T}; received {T0}")
        if mod.n_rigid and p < 2:
            raise ValueError("a periodic record with rigid-body modes needs output='acceleration'")
        G = G / (1.0 - np.exp(mod.poles * T0))[:, None, None]
    s = 2j * np.pi * f[:, None]
    lam = mod.poles[None, :]
    if fs is None:
        term = (1.0 - np.exp((lam - s) * T)) / (s - lam)
    else:
        dt = 1.0 / v.real(fs, "fs", minimum=0.0, strict=True)
        N = int(np.round(T / dt))
        if abs(N * dt - T) > 1e-9 * T:
            raise ValueError(f"record_length · fs must be an integer; received {T} s at {fs} Hz")
        # Δt Σ_{n<N} e^{(λ−jω)nΔt}; on the lines e^{−jωNΔt} = 1 leaves (1 − e^{λT}).
        term = dt * (1.0 - np.exp((lam - s) * N * dt)) / (1.0 - np.exp((lam - s) * dt))
    H = np.einsum("kr,rij->kij", term, G) + mod.direct(p)[None]
    if mod.n_rigid and p < 2:
        sc = s[:, 0]
        if fs is None:
            g = (1 - np.exp(-sc * T)) / sc if p == 1 else (1 - np.exp(-sc * T) * (1 + sc * T)) / sc**2
        else:
            w = np.exp(-sc * dt)
            geo = (1 - w**N) / (1 - w)  # Σ_{n<N} w^n
            # Σ_{n<N} n w^n = w (1 − N w^{N−1} + (N−1) w^N)/(1 − w)²
            ar = w * (1 - N * w ** (N - 1) + (N - 1) * w**N) / (1 - w) ** 2
            g = dt * geo if p == 1 else dt**2 * ar
        H = H + g[:, None, None] * mod.rigid[None]
    return _convert(H, f, p, kind)
