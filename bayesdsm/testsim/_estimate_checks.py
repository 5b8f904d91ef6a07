"""Cheap consistency checks of an ``FRFEstimate`` (shapes, finiteness, ranges, grid)."""

from __future__ import annotations

import numpy as np

from .. import _validate as v
from . import windows as win

_COHERENCE_TOL = 1e-9


def _field_array(est: object, name: str, shape: tuple[int, ...]) -> np.ndarray:
    arr = np.asarray(getattr(est, name))
    if not np.issubdtype(arr.dtype, np.number):
        raise ValueError(f"{name} must be numeric; received dtype {arr.dtype}")
    if arr.shape != shape:
        raise ValueError(
            f"{name} must have shape {shape} to match H of shape (n_freq, n_out, n_in) = "
            f"{np.shape(est.H)}; received {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite; received {int((~np.isfinite(arr)).sum())} bad")
    return arr


def _count(value: object, name: str, *, integer: bool) -> float:
    ok = isinstance(value, (int, np.integer)) or (
        not integer and isinstance(value, (float, np.floating))
    )
    if isinstance(value, bool) or not ok or not np.isfinite(value) or value < 1:
        need = "an int >= 1" if integer else "a finite number >= 1"
        raise ValueError(f"{name} must be {need}; received {value!r}")
    return value


def validate_estimate(est: object, methods: tuple[str, ...]) -> None:
    """Cheap consistency checks of an FRFEstimate; ValueError naming the field."""
    H = np.asarray(est.H)
    if H.ndim != 3 or 0 in H.shape:
        raise ValueError(f"H must have shape (n_freq, n_out, n_in); received {H.shape}")
    n_freq, n_out, n_in = H.shape
    f = _field_array(est, "freqs", (n_freq,)).astype(float)
    if np.any(f <= 0) or np.any(np.diff(f) <= 0):
        raise ValueError(
            f"freqs must be > 0 and strictly increasing; received min {f.min()} Hz, "
            f"smallest step {np.diff(f).min() if f.size > 1 else 0.0} Hz"
        )
    _field_array(est, "H", H.shape)
    coh = _field_array(est, "coherence", (n_freq, n_out))
    if np.iscomplexobj(coh) or np.any(coh < -_COHERENCE_TOL) or np.any(coh > 1 + _COHERENCE_TOL):
        raise ValueError(
            f"coherence must be real in [0, 1]; received values in "
            f"[{np.min(coh.real)}, {np.max(coh.real)}]"
        )
    _field_array(est, "Gxx", (n_freq, n_in, n_in))
    _field_array(est, "Gyx", (n_freq, n_out, n_in))
    _field_array(est, "Gyy", (n_freq, n_out, n_out))
    v.choice("method", est.method, methods)
    v.choice("kind", est.kind, v.KINDS)
    _count(est.n_averages, "n_averages", integer=True)
    _count(est.cyclic, "cyclic", integer=True)
    if est.n_effective is None:
        object.__setattr__(est, "n_effective", float(est.n_averages))
    elif (
        isinstance(est.n_effective, bool)
        or not isinstance(est.n_effective, (int, float, np.integer, np.floating))
        or not 0 < est.n_effective <= est.n_averages * (1 + 1e-12)
    ):
        raise ValueError(
            f"n_effective must be in (0, n_averages={est.n_averages}]; received {est.n_effective!r}"
        )
    ov = est.overlap
    if isinstance(ov, bool) or not isinstance(ov, (int, float, np.floating)) or not 0 <= ov < 1:
        raise ValueError(f"overlap must be a fraction in [0, 1); received {ov!r}")
    for side in ("force", "response"):
        if getattr(est, f"window_{side}") is not None:
            win.parse(getattr(est, f"window_{side}"), f"window_{side}")
    if est.fs is not None:
        fs = est.fs
        if (
            isinstance(fs, bool)
            or not isinstance(fs, (int, float, np.number))
            or not (np.isfinite(fs) and fs > 0)
        ):
            raise ValueError(f"fs must be a finite number > 0 Hz; received {fs!r}")
    if est.nperseg is not None:
        _count(est.nperseg, "nperseg", integer=True)
    if est.fs is not None and est.nperseg is not None:
        k = f * est.nperseg / est.fs
        off = np.abs(k - np.round(k)) > 1e-6 * np.maximum(1.0, k)
        if np.any(off) or np.round(k[-1]) > est.nperseg // 2:
            raise ValueError(
                f"freqs must lie on the grid k·fs/nperseg, 1 <= k <= nperseg//2 (fs={est.fs}, "
                f"nperseg={est.nperseg}); received freqs in [{f[0]}, {f[-1]}] Hz"
            )
