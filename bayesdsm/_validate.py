"""Validation of public inputs: shapes, finiteness, frequency grid, kind, noise, seed.

All checks of the public boundary live here, so that every public function rejects the
same bad input with the same message, before any work is done.
"""

from __future__ import annotations

import os
from collections.abc import Iterable

import numpy as np

KINDS = ("receptance", "mobility", "accelerance")
#: Power p of ``jω`` in ``H_kind = (jω)^p · H_receptance``.
KIND_POWER = {"receptance": 0, "mobility": 1, "accelerance": 2}

#: Lines whose FRF matrix has a reciprocal condition number below this are singular.
SINGULAR_RCOND = 1e3 * np.finfo(float).eps


def choice(name: str, value: object, options: Iterable[str]) -> str:
    """Return ``value`` if it is one of ``options``, else raise ``ValueError``."""
    options = tuple(options)
    if not isinstance(value, str) or value not in options:
        raise ValueError(f"{name} must be one of {options}; received {value!r}")
    return value


def frf(H: object, name: str = "H", *, square: bool = True) -> np.ndarray:
    """Check an FRF array of shape ``(n_freq, n_out, n_in)`` and return it as complex128.

    Raises
    ------
    TypeError
        If ``H`` is not numeric or is real-valued (an FRF carries phase).
    ValueError
        If ``H`` is not 3-D, empty, not square (when ``square``), or not finite.
    """
    try:
        arr = np.asarray(H)
    except Exception as exc:  # noqa: BLE001 - report any conversion failure uniformly
        raise TypeError(f"{name} must be a complex array; received {type(H).__name__}") from exc
    if arr.dtype == object or not np.issubdtype(arr.dtype, np.number):
        raise TypeError(f"{name} must be a complex array; received dtype {arr.dtype}")
    if not np.iscomplexobj(arr):
        raise TypeError(
            f"{name} must be complex (an FRF has magnitude and phase); received real dtype {arr.dtype}"
        )
    if arr.ndim != 3:
        raise ValueError(
            f"{name} must have shape (n_freq, n_out, n_in); received ndim={arr.ndim} "
            f"with shape {arr.shape}"
        )
    if min(arr.shape) == 0:
        raise ValueError(f"{name} must not be empty; received shape {arr.shape}")
    if square and arr.shape[1] != arr.shape[2]:
        raise ValueError(
            f"{name} must be square in its last two axes (n_out == n_in); received shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise ValueError(
            f"{name} must be finite; received a non-finite value at index {tuple(int(i) for i in bad)}"
        )
    return arr.astype(np.complex128, copy=False)


def freqs(f: object, n_freq: int | None = None, name: str = "freqs") -> np.ndarray:
    """Check a frequency vector in Hz: 1-D, finite, > 0, strictly increasing."""
    if np.iscomplexobj(f):
        raise TypeError(f"{name} must be a real 1-D array in Hz; received complex values")
    try:
        arr = np.asarray(f, dtype=float)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be a 1-D float array in Hz; received {f!r:.80}") from exc
    if arr.ndim != 1:
        raise ValueError(f"{name} must be 1-D; received shape {arr.shape}")
    if arr.size == 0:
        raise ValueError(f"{name} must not be empty")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite; received non-finite values")
    if np.any(arr <= 0):
        raise ValueError(
            f"{name} must be > 0 Hz everywhere (drop the 0 Hz line); received min {arr.min()}"
        )
    if np.any(np.diff(arr) <= 0):
        k = int(np.argmax(np.diff(arr) <= 0))
        raise ValueError(
            f"{name} must be strictly increasing; received {arr[k]} then {arr[k + 1]} at index {k}"
        )
    if n_freq is not None and arr.size != n_freq:
        raise ValueError(
            f"{name} must have one value per frequency line of H; received {arr.size} "
            f"frequencies for {n_freq} lines"
        )
    return arr


def path(value: object, name: str = "path") -> str:
    """Check a file-system path (``str`` or ``os.PathLike``); return it as ``str``."""
    if isinstance(value, os.PathLike) or isinstance(value, str):
        out = os.fspath(value)
        if isinstance(out, str):
            return out
    raise TypeError(f"{name} must be a str or os.PathLike; received {value!r:.80}")


def omega(f: np.ndarray) -> np.ndarray:
    """Circular frequency in rad/s of a frequency vector in Hz."""
    return 2.0 * np.pi * f


def to_receptance(H: np.ndarray, f: np.ndarray, kind: str) -> np.ndarray:
    """Convert mobility or accelerance to receptance: ``H_r = H_kind / (jω)^p``."""
    p = KIND_POWER[choice("kind", kind, KINDS)]
    if p == 0:
        return H
    return H / ((1j * omega(f)) ** p)[:, None, None]


def from_receptance(H: np.ndarray, f: np.ndarray, kind: str) -> np.ndarray:
    """Convert receptance to ``kind``: ``H_kind = (jω)^p · H_r``."""
    p = KIND_POWER[choice("kind", kind, KINDS)]
    if p == 0:
        return H
    return H * ((1j * omega(f)) ** p)[:, None, None]


def nonsingular(H: np.ndarray, f: np.ndarray, name: str = "H") -> np.ndarray:
    """Return the singular values of ``H`` (descending); raise if any line is singular."""
    sv = np.linalg.svd(H, compute_uv=False)
    rcond = sv[:, -1] / np.where(sv[:, 0] > 0, sv[:, 0], 1.0)
    bad = np.flatnonzero((rcond < SINGULAR_RCOND) | (sv[:, 0] == 0))
    if bad.size:
        k = int(bad[0])
        raise ValueError(
            f"{name} is singular (reciprocal condition {rcond[k]:.1e}) at line {k} "
            f"(f = {f[k]:g} Hz) and {bad.size - 1} other line(s); its inverse does not exist"
        )
    return sv


def noise_spec(noise: object, H: np.ndarray, name: str = "noise") -> np.ndarray | None:
    """Absolute complex standard deviation of each element of ``H``, or ``None``.

    Reads the ``noise`` argument of the entry points (see :func:`bayesdsm._prepare.prepare`,
    its only caller); not to be confused with :func:`bayesdsm.noise_std`, which builds
    standard deviations from a level and a reading.

    ``None`` means "estimate it". A float ``r`` means ``r·|H|`` on every line and element
    (real and imaginary parts each ``r·|H|/√2``). An array is broadcast to ``H.shape``
    and taken as absolute standard deviations. A 0-d array counts as a float (relative);
    a string is refused (``TypeError``), not parsed.
    """
    if noise is None:
        return None
    if isinstance(noise, (bool, str, bytes)) or np.iscomplexobj(noise):
        raise TypeError(f"{name} must be None, a float or an array; received {noise!r:.80}")
    if isinstance(noise, (int, float, np.number)) or (
        isinstance(noise, np.ndarray) and noise.ndim == 0
    ):  # a float, or a 0-d array: the same relative level
        try:
            r = float(noise)  # type: ignore[arg-type]
        except (TypeError, ValueError) as exc:
            raise TypeError(f"{name} must be None, a float or an array; received {noise!r}") from exc
        if not np.isfinite(r) or r <= 0:
            raise ValueError(f"{name} as a relative level must be finite and > 0; received {r}")
        return r * np.abs(H)
    arr = std_array(noise, H.shape, name)
    if np.any(arr == 0):
        raise ValueError(f"{name} standard deviations must be finite and > 0")
    return arr


def rng(seed: object, name: str = "seed") -> np.random.Generator:
    """Return a ``numpy.random.Generator`` from an int, a Generator or ``None``."""
    if isinstance(seed, np.random.Generator):
        return seed
    if seed is None or (isinstance(seed, (int, np.integer)) and not isinstance(seed, bool)):
        if seed is not None and seed < 0:
            raise ValueError(f"{name} must be a non-negative int; received {seed}")
        return np.random.default_rng(seed)
    raise TypeError(f"{name} must be an int, a numpy.random.Generator or None; received {seed!r}")


def order(value: object, required: bool, name: str = "order") -> int | None:
    """Check a polynomial order: a non-negative int where required, else ``None``."""
    if not required:
        if value is not None:
            raise ValueError(f"{name} is only used with the 'poly' model; received {value!r}")
        return None
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise ValueError(f"{name} must be a non-negative int for the 'poly' model; received {value!r}")
    return int(value)


def probability(p: object, name: str = "prob") -> float:
    """Check a probability strictly between 0 and 1."""
    try:
        val = float(p)  # type: ignore[arg-type]
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be a float in (0, 1); received {p!r}") from exc
    if not 0.0 < val < 1.0:
        raise ValueError(f"{name} must be in (0, 1); received {val}")
    return val


def positive_int(value: object, name: str, minimum: int = 1) -> int:
    """Check an integer ``>= minimum``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ValueError(f"{name} must be an int >= {minimum}; received {value!r}")
    return int(value)


def numeric_array(
    x: object,
    name: str,
    *,
    ndim: int | None = None,
    shape: tuple[int, ...] | None = None,
    real: bool = False,
) -> np.ndarray:
    """Check a finite numeric array (optionally of a given ndim / shape, or real-valued).

    Returns it as float64, or complex128 when complex values are allowed and present.
    """
    try:
        arr = np.asarray(x)
    except Exception as exc:  # noqa: BLE001 - report any conversion failure uniformly
        raise TypeError(f"{name} must be a numeric array; received {type(x).__name__}") from exc
    if arr.dtype == object or not (np.issubdtype(arr.dtype, np.number) or arr.dtype == bool):
        raise TypeError(f"{name} must be a numeric array; received dtype {arr.dtype}")
    if real and np.iscomplexobj(arr):
        raise TypeError(f"{name} must be real-valued; received complex dtype {arr.dtype}")
    if ndim is not None and arr.ndim != ndim:
        raise ValueError(f"{name} must be {ndim}-D; received shape {arr.shape}")
    if shape is not None and arr.shape != tuple(shape):
        raise ValueError(f"{name} must have shape {tuple(shape)}; received {arr.shape}")
    if arr.size == 0:
        raise ValueError(f"{name} must not be empty; received shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite; received non-finite values")
    return arr.astype(np.complex128 if np.iscomplexobj(arr) else np.float64, copy=False)


def frf_batch(H: object, name: str = "H", *, square: bool = True) -> np.ndarray:
    """Check an FRF array of shape ``(..., n_freq, n_out, n_in)`` (leading batch axes allowed).

    The same checks as :func:`frf` on the last three axes; returns complex128.
    """
    try:
        arr = np.asarray(H)
    except Exception as exc:  # noqa: BLE001 - report any conversion failure uniformly
        raise TypeError(f"{name} must be a complex array; received {type(H).__name__}") from exc
    if arr.ndim < 3:
        raise ValueError(
            f"{name} must have shape (..., n_freq, n_out, n_in); received ndim={arr.ndim} "
            f"with shape {arr.shape}"
        )
    flat = frf(arr.reshape(-1, *arr.shape[-2:]) if arr.ndim > 3 else arr, name, square=square)
    return flat.reshape(arr.shape)


def real(value: object, name: str, *, minimum: float | None = None, strict: bool = False) -> float:
    """Check a finite real scalar, optionally ``>= minimum`` (``> minimum`` if ``strict``)."""
    if isinstance(value, (bool, str, bytes)) or np.ndim(value) != 0 or np.iscomplexobj(value):
        raise TypeError(f"{name} must be a real number; received {value!r}")
    try:
        val = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be a real number; received {value!r}") from exc
    if not np.isfinite(val):
        raise ValueError(f"{name} must be finite; received {val}")
    if minimum is not None and (val < minimum or (strict and val == minimum)):
        raise ValueError(
            f"{name} must be finite and {'>' if strict else '>='} {minimum:g}; received {val}"
        )
    return val


def per_dof(value: object, n: int, name: str, *, minimum: float = 0.0) -> np.ndarray:
    """A real scalar or a length-``n`` vector (one value per dof), finite and ``>= minimum``."""
    if isinstance(value, bool):
        raise TypeError(f"{name} must be a real number or a 1-D array; received {value!r}")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be a real number or a 1-D array; received {value!r:.80}") from exc
    if np.iscomplexobj(np.asarray(value)):
        raise TypeError(f"{name} must be real; received a complex value")
    if arr.ndim > 1 or (arr.ndim == 1 and arr.size != n):
        raise ValueError(
            f"{name} must be a scalar or have {n} values (one per dof); received shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)) or np.any(arr < minimum):
        raise ValueError(f"{name} must be finite and >= {minimum}; received {arr}")
    return np.broadcast_to(arr, (n,)).copy()


def index(value: object, n: int, name: str) -> int:
    """Check an integer index in ``[0, n)`` (negative indices are rejected)."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name} must be an int; received {value!r}")
    if not 0 <= value < n:
        raise ValueError(f"{name} must be in [0, {n}); received {value}")
    return int(value)


def std_array(std: object, shape: tuple[int, ...], name: str = "std") -> np.ndarray:
    """A real standard-deviation array, finite and >= 0, broadcast to ``shape``."""
    if isinstance(std, bool):
        raise TypeError(f"{name} must be a float or a real array >= 0; received {std!r}")
    try:
        arr = np.asarray(std)
    except Exception as exc:  # noqa: BLE001 - report any conversion failure uniformly
        raise TypeError(f"{name} must be a real array; received {type(std).__name__}") from exc
    if arr.dtype == object or not np.issubdtype(arr.dtype, np.number) or np.iscomplexobj(arr):
        raise TypeError(
            f"{name} must be a real array of standard deviations; received dtype {arr.dtype}"
        )
    try:
        arr = np.broadcast_to(arr.astype(float), shape)
    except ValueError as exc:
        raise ValueError(
            f"{name} must broadcast to H's shape {shape}; received shape {arr.shape}"
        ) from exc
    if not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise ValueError(f"{name} must be finite and >= 0 everywhere")
    return arr


def level(
    value: object, shape: tuple[int, ...], *, absolute: bool, name: str = "level"
) -> float | np.ndarray:
    """A noise level: a float >= 0, or (``absolute``) also an array broadcastable to ``shape``."""
    if isinstance(value, (bool, str, bytes)):
        raise TypeError(f"{name} must be a float >= 0; received {value!r:.80}")
    if absolute and np.ndim(value) != 0:
        return std_array(value, shape, name=name)
    try:
        lev = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be a float >= 0; received {value!r:.80}") from exc
    if not np.isfinite(lev) or lev < 0:
        raise ValueError(f"{name} must be finite and >= 0; received {lev}")
    return lev
