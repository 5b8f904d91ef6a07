"""Excitation signals of a vibration test, in N, as arrays ``(n_blocks, n_samples, n_in)``.

Every generator returns the layout :func:`bayesdsm.estimate_frf` reads: a leading block
axis, then time samples at ``fs``, then one column per excited dof. Random generators
draw only from their ``seed`` (int or ``numpy.random.Generator``).
"""

from __future__ import annotations

import numpy as np

from .. import _validate as v

__all__ = ["impact", "random", "burst_random", "pseudo_random", "TIPS"]

#: Contact durations (s) of typical impact-hammer tips on a metal structure.
TIPS = {"steel": 0.3e-3, "plastic": 1.0e-3, "rubber": 3.0e-3, "soft": 6.0e-3}


def impact(
    n_samples: int,
    fs: float,
    *,
    duration: float | None = None,
    tip: str = "plastic",
    amplitude: float = 1.0,
    delay: float = 0.0,
    n_in: int = 1,
) -> np.ndarray:
    """Half-sine hammer pulses, one block per excited dof (a roving-hammer test plan).

    ``p(t) = amplitude · sin(π (t − delay)/duration)`` for ``delay ≤ t ≤ delay + duration``,
    zero elsewhere; its spectrum is flat to within 3 dB up to about ``0.75/duration`` Hz
    and has its first zero at ``1.5/duration`` Hz.

    Parameters
    ----------
    n_samples : int
        Record length in samples.
    fs : float
        Sampling rate in Hz.
    duration : float, optional
        Contact duration in s; if omitted, ``TIPS[tip]``.
    tip : {"steel", "plastic", "rubber", "soft"}
        Hammer tip, used when ``duration`` is omitted.
    amplitude : float
        Peak force in N.
    delay : float
        Start of the pulse in s (a pre-trigger).
    n_in : int
        Number of excited dofs; block ``j`` hits input ``j``.

    Returns
    -------
    ndarray, shape (n_in, n_samples, n_in)
        Force in N; block ``j`` is zero except in column ``j``.
    """
    n = v.positive_int(n_samples, "n_samples")
    fs = v.real(fs, "fs", minimum=0.0, strict=True)
    n_in = v.positive_int(n_in, "n_in")
    amplitude = v.real(amplitude, "amplitude", minimum=0.0, strict=True)
    if duration is None:
        duration = TIPS[v.choice("tip", tip, TIPS)]
    duration = v.real(duration, "duration", minimum=0.0, strict=True)
    if isinstance(delay, bool) or not isinstance(delay, (int, float, np.integer, np.floating)):
        raise TypeError(f"delay must be a float >= 0 s; received {delay!r}")
    if not np.isfinite(delay) or delay < 0:
        raise ValueError(f"delay must be a finite float >= 0 s; received {delay!r}")
    if duration < 2.0 / fs:
        raise ValueError(
            f"duration {duration} s is shorter than two samples at fs = {fs} Hz: the pulse "
            "would not be resolved; raise fs or use a softer tip"
        )
    if delay + duration > n / fs:
        raise ValueError(f"the pulse (delay + duration = {delay + duration} s) exceeds the record")
    t = np.arange(n) / fs - delay
    pulse = np.where((t >= 0) & (t <= duration), amplitude * np.sin(np.pi * t / duration), 0.0)
    out = np.zeros((n_in, n, n_in))
    out[np.arange(n_in), :, np.arange(n_in)] = pulse
    return out


def _sizes(
    n_samples: object, fs: object, n_in: object, n_blocks: object, rms: object, min_samples: int
) -> tuple[int, float, int, int, float]:
    """The checked record sizes, sampling rate (Hz) and RMS (N) of the random signals."""
    return (
        v.positive_int(n_samples, "n_samples", minimum=min_samples),
        v.real(fs, "fs", minimum=0.0, strict=True),
        v.positive_int(n_in, "n_in"),
        v.positive_int(n_blocks, "n_blocks"),
        v.real(rms, "rms", minimum=0.0, strict=True),
    )


def _band_mask(n: int, fs: float, band: object) -> np.ndarray:
    """Boolean mask of the rfft lines of an ``n``-sample record inside ``band`` (Hz)."""
    f = np.fft.rfftfreq(n, 1.0 / fs)
    if band is None:
        return np.ones(f.size, bool)
    try:
        lo, hi = (float(b) for b in band)  # type: ignore[union-attr]
    except (TypeError, ValueError) as exc:
        raise ValueError(f"band must be (f_lo, f_hi) in Hz; received {band!r}") from exc
    if not (0 <= lo < hi) or not np.isfinite(hi):
        raise ValueError(f"band must satisfy 0 <= f_lo < f_hi; received {band!r}")
    mask = (f >= lo) & (f <= hi)
    if not mask.any():
        raise ValueError(f"band {band!r} holds no line of a {n}-sample record at fs = {fs} Hz")
    return mask


def random(
    n_samples: int,
    fs: float,
    *,
    n_in: int = 1,
    n_blocks: int = 1,
    band: tuple[float, float] | None = None,
    rms: float = 1.0,
    seed: object = None,
) -> np.ndarray:
    """Gaussian random forces, uncorrelated between inputs and blocks.

    Without ``band`` the force is white; with ``band = (f_lo, f_hi)`` each block is
    band-limited by zeroing its DFT lines outside the band (a periodic ideal filter).
    Simulate one long block and cut it with :func:`bayesdsm.testsim.blocks` for a
    continuous random test.

    Returns
    -------
    ndarray, shape (n_blocks, n_samples, n_in)
        Force in N with expected RMS ``rms``.
    """
    n, fs, n_in, n_blocks, rms = _sizes(n_samples, fs, n_in, n_blocks, rms, 1)
    mask = _band_mask(n, fs, band)
    gen = v.rng(seed)
    x = gen.standard_normal((n_blocks, n, n_in))
    if band is None:
        return rms * x
    X = np.fft.rfft(x, axis=1) * mask[None, :, None]
    # A white sequence of unit variance has E|X_k|² = n on every line; keeping a fraction
    # of the (two-sided) lines scales the variance by that fraction.
    frac = (2 * mask.sum() - mask[0] - (mask[-1] if n % 2 == 0 else 0)) / n
    return rms * np.fft.irfft(X, n, axis=1) / np.sqrt(frac)


def burst_random(
    n_samples: int,
    fs: float,
    *,
    burst: float = 0.5,
    n_in: int = 1,
    n_blocks: int = 1,
    band: tuple[float, float] | None = None,
    rms: float = 1.0,
    seed: object = None,
) -> np.ndarray:
    """Burst random: random force over the first ``burst`` fraction of each block, then 0.

    Each block is an independent test from rest (simulate it with the block axis);
    if the response dies out within the block, the estimate has no leakage. The first
    sample of each burst is 0, so the force rises from rest without a jump.

    Returns
    -------
    ndarray, shape (n_blocks, n_samples, n_in)
        Force in N; RMS ``rms`` during the burst.
    """
    b = v.real(burst, "burst", minimum=0.0, strict=True)
    if b > 1:
        raise ValueError(f"burst must be a fraction in (0, 1]; received {burst}")
    x = random(n_samples, fs, n_in=n_in, n_blocks=n_blocks, band=band, rms=rms, seed=seed)
    x[:, int(round(b * x.shape[1])) :, :] = 0.0
    x[:, 0, :] = 0.0
    return x


def pseudo_random(
    n_samples: int,
    fs: float,
    *,
    n_in: int = 1,
    n_blocks: int = 1,
    band: tuple[float, float] | None = None,
    rms: float = 1.0,
    seed: object = None,
) -> np.ndarray:
    """Pseudo-random forces: one period of a flat-spectrum, random-phase multisine.

    ``x(t) = Σ_k A cos(2π k t/T + φ_k)`` on the lines ``k/T`` inside ``band`` (never the
    0 Hz or the Nyquist line), ``T = n_samples/fs``, with phases uniform on [0, 2π)
    drawn independently for each block and input (so that ``n_blocks >= n_in`` blocks
    give an invertible input cross-spectrum in a MIMO test). Use
    :func:`bayesdsm.testsim.periodic_response` for its exact steady-state response.

    Returns
    -------
    ndarray, shape (n_blocks, n_samples, n_in)
        One period per block, in N, with RMS exactly ``rms``.
    """
    n, fs, n_in, n_blocks, rms = _sizes(n_samples, fs, n_in, n_blocks, rms, 4)
    mask = _band_mask(n, fs, band)
    mask[0] = False
    if n % 2 == 0:
        mask[-1] = False
    if not mask.any():
        raise ValueError(f"band {band!r} holds no line strictly between 0 Hz and Nyquist")
    gen = v.rng(seed)
    phase = gen.uniform(0.0, 2 * np.pi, (n_blocks, mask.size, n_in))
    amp = rms * np.sqrt(2.0 / mask.sum())
    # irfft of (n/2)·A·e^{jφ} on line k gives A cos(2π k n/N + φ).
    X = np.where(mask[None, :, None], 0.5 * n * amp * np.exp(1j * phase), 0.0)
    return np.fft.irfft(X, n, axis=1)
