"""A vibration test as a data-acquisition system records it: simulated, filtered, estimated.

:func:`acquire` simulates a random, burst-random or impact test of a viscous
:class:`~bayesdsm.System` in the time domain (:func:`~bayesdsm.testsim.simulate`) at
``oversample`` times the analysis rate, passes force and response through the same
zero-phase FIR anti-alias filter and decimates them (as a DAQ does, so the filter cancels
in ``H``), adds white sensor noise, and estimates the FRF with
:func:`~bayesdsm.estimate_frf` (H1). The simulator's first-order-hold error is
compensated, so the sampled data follow ``System.frf``: :func:`true_frf` is the truth on
the estimate's lines.

Convention ``exp(+jωt)``; forces in N, responses in m, m/s or m/s².
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import scipy.signal as ss

from .. import _validate as v
from ..systems import System
from . import _modal
from . import windows as win
from .effects import exponential_window
from .estimate import FRFEstimate, estimate_frf
from .excitation import impact, random
from .response import OUTPUTS, simulate

__all__ = ["acquire", "true_frf", "TESTS"]

TESTS = ("random", "burst", "impact")
_KIND = {"displacement": "receptance", "velocity": "mobility", "acceleration": "accelerance"}
_POWER = {"receptance": 0, "mobility": 1, "accelerance": 2}
#: Low-rate samples of zeros kept before a burst or a hit: SciPy's FIR decimator has
#: 20·q + 1 taps, so its zero-phase precursor spans 10 samples at the decimated rate.
_PRETRIGGER = 16


def acquire(
    system: System,
    *,
    test: str = "random",
    fs: float = 512.0,
    band: tuple[float, float] | None = None,
    n_averages: int = 16,
    nperseg: int = 2048,
    overlap: float | None = None,
    window: object = None,
    inputs: Sequence[int] | None = None,
    outputs: Sequence[int] | None = None,
    output: str = "acceleration",
    output_noise: float = 1e-3,
    input_noise: float = 0.0,
    oversample: int = 8,
    burst: float = 0.5,
    duration: float | None = None,
    tau: float | None = None,
    realisations: int | None = None,
    seed: object = None,
) -> FRFEstimate | list[FRFEstimate]:
    """Simulate a vibration test in the time domain and estimate its FRF matrix (H1).

    Parameters
    ----------
    system : System
        Viscously damped (``D = 0``); fixed or free–free (undamped rigid-body modes).
    test : {"random", "burst", "impact"}
        - ``"random"``: all inputs driven at once by uncorrelated band-limited Gaussian
          forces; one continuous record (a settling time of ``nperseg`` samples is
          discarded), cut into ``n_averages`` segments overlapping by ``overlap``
          (default 0.5), Hann window.
        - ``"burst"``: all inputs at once, ``n_averages`` independent records of
          ``nperseg`` samples from rest, random force over the first ``burst`` fraction
          after a pre-trigger of 16 samples, rectangular window.
        - ``"impact"``: a roving hammer, ``n_averages`` hits at each input (amplitudes
          uniform in 0.8–1.2 N), half-sine pulses of ``duration`` s after a pre-trigger
          of 16 samples (the anti-alias filter's zero-phase precursor needs 10). A force
          window zeroes the force channel from ``20 + 4·duration·fs`` samples after the
          pre-trigger on; the exponential window ``("exponential", tau)`` is applied to
          both channels, so that ``H`` is exactly the FRF with every pole moved by
          ``−1/τ`` (:func:`true_frf`). With the exponential window on the response only,
          the window's value at the hit, ``e^{−t_hit/τ}``, would scale ``H``.
    fs : float
        Analysis (decimated) sampling rate in Hz.
    band : (f_lo, f_hi), optional
        Band of the random forces in Hz; default ``(0, 0.4·fs)``. Not used by impact.
    n_averages : int
        Segments (random), records (burst) or hits per input (impact).
    nperseg : int
        Samples per segment at ``fs`` (line spacing ``fs/nperseg``).
    overlap : float, optional
        Segment overlap of the random test in [0, 1); default 0.5 (0 for the others).
    window : window spec or pair, optional
        Override the test's windows (as :func:`~bayesdsm.estimate_frf` takes them).
    inputs, outputs : sequence of int, optional
        Excited and measured dofs (default: all).
    output : {"displacement", "velocity", "acceleration"}
        Measured quantity; ``kind`` of the estimate follows (receptance, mobility,
        accelerance).
    output_noise, input_noise : float
        White Gaussian sensor noise added after decimation, with standard deviation this
        fraction of each channel's noise-free RMS over the whole test (every record).
    oversample : int
        Simulation rate ``oversample·fs``; 1 skips the anti-alias filter. The
        simulator's first-order hold is compensated to ``O((ωh)⁴)``, ``h`` the
        simulation step: the sampled FRF follows ``System.frf`` to 3·10⁻⁵ (median,
        2–150 Hz, seed 4-dof, 512 × 8 Hz), against 1.2·10⁻³ uncompensated.
    burst : float
        Fraction of each burst record with force, in (0, 1).
    duration : float, optional
        Hammer contact duration in s; default ``2/fs`` (spectrum within 3 dB up to
        ``0.375·fs``).
    tau : float, optional
        Exponential window time constant in s for impact; default ``nperseg/fs/5``.
    realisations : int, optional
        Return that many estimates of the same simulated test (same forces and noise-free
        responses), each with independent noise: their spread is the error of ``H``
        given the excitation. The first equals the estimate returned without it.
    seed : int or numpy.random.Generator, optional
        Source of all randomness (forces, hit amplitudes, noise); same seed, same bits.

    Returns
    -------
    FRFEstimate or list of FRFEstimate
        H1 on the lines ``k·fs/nperseg``; ``H`` has shape (n_freq, n_out, n_in).

    Raises
    ------
    ValueError, TypeError
        Naming the argument, for a bad option, before any simulation.
    """
    if not isinstance(system, System):
        raise TypeError(f"system must be a bayesdsm.System; received {type(system).__name__}")
    test = v.choice("test", test, TESTS)
    fs = v.real(fs, "fs", minimum=0.0, strict=True)
    n_avg = v.positive_int(n_averages, "n_averages")
    nseg = v.positive_int(nperseg, "nperseg", 16)
    q = v.positive_int(oversample, "oversample")
    kind = _KIND[v.choice("output", output, OUTPUTS)]
    out_noise = v.real(output_noise, "output_noise", minimum=0.0)
    in_noise = v.real(input_noise, "input_noise", minimum=0.0)
    n_rep = 1 if realisations is None else v.positive_int(realisations, "realisations")
    if overlap is None:
        overlap = 0.5 if test == "random" else 0.0
    ov = v.real(overlap, "overlap", minimum=0.0)
    if ov >= 1.0:
        raise ValueError(f"overlap must be in [0, 1); received {overlap!r}")
    if test != "random" and ov != 0.0:
        raise ValueError(f"overlap applies to the random test only; received {overlap!r} for {test!r}")
    frac = v.real(burst, "burst", minimum=0.0, strict=True)
    if frac >= 1.0:
        raise ValueError(f"burst must be a fraction in (0, 1); received {burst!r}")
    dur = 2.0 / fs if duration is None else v.real(duration, "duration", minimum=0.0, strict=True)
    t_exp = nseg / fs / 5 if tau is None else v.real(tau, "tau", minimum=0.0, strict=True)
    if band is None:
        band = (0.0, 0.4 * fs)
    try:
        f_lo, f_hi = (float(b) for b in band)  # type: ignore[union-attr]
    except (TypeError, ValueError) as exc:
        raise ValueError(f"band must be (f_lo, f_hi) in Hz; received {band!r}") from exc
    if not (0.0 <= f_lo < f_hi <= fs / 2):
        raise ValueError(f"band must satisfy 0 <= f_lo < f_hi <= fs/2 = {fs / 2}; received {band!r}")
    i_in = _dofs(system, inputs, "inputs")
    i_out = _dofs(system, outputs, "outputs")
    if window is None:
        window = {
            "random": "hann",
            "burst": "rect",
            "impact": ("exponential", t_exp),
        }[test]
    for spec in window if _is_pair(window) else (window,):
        win.parse(spec)
    if test == "impact" and dur * fs * q < 2:
        raise ValueError(f"duration {dur} s is under two samples at oversample·fs = {q * fs} Hz")
    if test == "burst" and frac * nseg < 4:
        raise ValueError(f"burst {frac} of nperseg = {nseg} holds fewer than 4 samples")

    gen = v.rng(seed)
    g_force, g_noise = gen.spawn(2)
    noise_gens = g_noise.spawn(n_rep)
    u, y, _ = _simulate(
        system, test, fs, q, (f_lo, f_hi), n_avg, nseg, ov, i_in, i_out, output, frac, dur, g_force
    )
    u_rms = np.sqrt(np.mean(u**2, axis=(0, 1), keepdims=True))
    y_rms = np.sqrt(np.mean(y**2, axis=(0, 1), keepdims=True))
    est = []
    # the force window of an impact test: the force channel is zeroed after the pulse
    keep = np.arange(u.shape[1]) < _PRETRIGGER + 20 + 4 * dur * fs
    for g in noise_gens:
        un = u + in_noise * u_rms * g.standard_normal(u.shape) if in_noise else u
        if test == "impact":
            un = un * keep[None, :, None]
        yn = y + out_noise * y_rms * g.standard_normal(y.shape)
        est.append(
            estimate_frf(un, yn, fs, window=window, nperseg=nseg, overlap=ov, kind=kind, method="H1")
        )
    return est[0] if realisations is None else est


def _is_pair(window: object) -> bool:
    return isinstance(window, tuple) and len(window) == 2 and not isinstance(window[0], str)


def _dofs(system: System, dofs: object, name: str) -> np.ndarray:
    if dofs is None:
        return np.arange(system.n)
    try:
        return system.subset(dofs)  # type: ignore[arg-type]
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: {exc}") from exc


def _respond(system, u, fh, i_in, i_out, output):
    """The response to ``u`` at ``fh``, with the first-order hold's sinc² compensated.

    :func:`simulate` is exact for a force linear between samples, whose spectrum below
    ``fh/2`` is the sampled one times ``sinc²(ωh/2) ≈ 1 − (ωh)²/12``: the sampled FRF
    is then ``System.frf`` times that factor (8·10⁻⁴ of |H|, median on 2–120 Hz at
    4096 Hz), plus images. The dynamics are driven by the force pre-filtered by
    ``[−1, 14, −1]/12`` (gain ``1 + (ωh)²/12 + O((ωh)⁴)``), the direct (instantaneous)
    term of the acceleration by the force itself, so that the sampled data follow
    ``System.frf`` to ``O((ωh)⁴)``: 3·10⁻⁵ median at 512 × 8 Hz.
    """
    up = u.copy()
    up[..., 1:-1, :] = (14.0 * u[..., 1:-1, :] - u[..., :-2, :] - u[..., 2:, :]) / 12.0
    y = simulate(system, up, fh, inputs=i_in, outputs=i_out, output=output)
    direct = _modal.modal(system).direct(_POWER[_KIND[output]])[np.ix_(i_out, i_in)]
    return y + np.einsum("...ti,oi->...to", u - up, direct)


def _decimate(x: np.ndarray, q: int) -> np.ndarray:
    """SciPy's zero-phase FIR anti-alias filter and decimation by ``q`` along samples."""
    return x if q == 1 else ss.decimate(x, q, ftype="fir", zero_phase=True, axis=-2)


def _simulate(system, test, fs, q, band, n_avg, nseg, ov, i_in, i_out, output, frac, dur, gen):
    """Noise-free decimated forces and responses ``(n_blocks, n_samples, ·)`` of the test."""
    fh = fs * q
    n_in = i_in.size
    if test == "random":
        step = nseg - int(np.floor(ov * nseg))
        n = nseg + (n_avg - 1) * step
        settle, tail = nseg, _PRETRIGGER  # transient from rest; the filter's end effect
        u = random((settle + n + tail) * q, fh, n_in=n_in, band=band, seed=gen)
        y = _respond(system, u, fh, i_in, i_out, output)
        cut = slice(settle, settle + n)
        return _decimate(u, q)[:, cut], _decimate(y, q)[:, cut], 1
    if test == "burst":
        u = random(nseg * q, fh, n_in=n_in, n_blocks=n_avg, band=band, seed=gen)
        start, stop = _PRETRIGGER * q, _PRETRIGGER * q + int(round(frac * nseg * q))
        u[:, :start] = 0.0
        u[:, stop:] = 0.0
        u[:, start] = 0.0
        y = _respond(system, u, fh, i_in, i_out, output)
        return _decimate(u, q), _decimate(y, q), n_avg
    # impact: block b hits input b % n_in after a pre-trigger of _PRETRIGGER samples
    amp = gen.uniform(0.8, 1.2, n_avg * n_in)
    pulse = impact(nseg * q, fh, duration=dur, delay=_PRETRIGGER / fs, n_in=n_in)
    u = np.tile(pulse, (n_avg, 1, 1)) * amp[:, None, None]
    y = _respond(system, u, fh, i_in, i_out, output)
    return _decimate(u, q), _decimate(y, q), n_avg * n_in


def true_frf(
    system: System,
    estimate: FRFEstimate,
    *,
    inputs: Sequence[int] | None = None,
    outputs: Sequence[int] | None = None,
) -> np.ndarray:
    """The FRF an :func:`acquire` estimate converges to, on its lines.

    ``System.frf`` in the estimate's ``kind``. With an exponential window
    ``exp(−t/τ)`` on both channels (:func:`acquire`'s impact test), the FRF continued to
    ``ω − j/τ``: ``(jω + 1/τ)^p H(ω − j/τ)`` with ``p`` = 0, 1, 2 for receptance,
    mobility, accelerance and ``H(ω − j/τ)`` the receptance of
    :func:`~bayesdsm.testsim.exponential_window` ``(system, τ)``: every pole moved by
    ``−1/τ``.

    Returns
    -------
    ndarray, shape (n_freq, n_out, n_in), complex
        In the units of ``estimate.kind`` (m/N, (m/s)/N or (m/s²)/N).
    """
    if not isinstance(system, System):
        raise TypeError(f"system must be a bayesdsm.System; received {type(system).__name__}")
    if not isinstance(estimate, FRFEstimate):
        raise TypeError(f"estimate must be an FRFEstimate; received {type(estimate).__name__}")
    i_in = _dofs(system, inputs, "inputs")
    i_out = _dofs(system, outputs, "outputs")
    a, resp = 0.0, estimate.window_response
    if resp is not None and win.parse(resp)[0] == "exponential":
        a = 1.0 / win.parse(resp)[1]
        system = exponential_window(system, 1.0 / a)
    f = estimate.freqs
    H = system.frf(f) * ((2j * np.pi * f + a) ** _POWER[estimate.kind])[:, None, None]
    return H[:, i_out][:, :, i_in]
