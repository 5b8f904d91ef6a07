"""Fit shared poles and real residues to a measured row, column or matrix (variable projection)."""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares
from scipy.signal import find_peaks

from .. import _validate as v
from ._basis import design, jw_power, realify, terms
from .model import ModalFit

#: Start and bounds of the damping ratios in :func:`fit_modes`.
ZETA_START, ZETA_BOUNDS = 0.005, (1e-5, 0.2)
#: Weighted residual RMS above which a residual peak gets a mode (``refine``): the fit
#: misses more than half the response there.
REFINE_MISS = 0.5


def _elements(H: object, freqs: object, name: str = "H") -> tuple[np.ndarray, np.ndarray]:
    """``H`` as (n_freq, n_elements) complex and ``freqs`` checked against it."""
    arr = v.numeric_array(H, name)
    if arr.ndim not in (2, 3):
        raise ValueError(
            f"{name} must have shape (n_freq, n_points) or (n_freq, n_out, n_in); received {arr.shape}"
        )
    f = v.freqs(freqs, arr.shape[0])
    return arr.reshape(arr.shape[0], -1).astype(complex), f


def peaks(H: np.ndarray, freqs: np.ndarray, *, prominence: float = 0.5) -> np.ndarray:
    """Frequencies (Hz) of the peaks of the RMS over elements of ``|H|``.

    Parameters
    ----------
    H : ndarray, complex, shape (n_freq, n_points) or (n_freq, n_out, n_in)
        A measured row, column or matrix (any ``kind``).
    freqs : ndarray, shape (n_freq,)
        Lines in Hz.
    prominence : float
        Minimum prominence of a peak of ``log RMS|H|`` (natural log; 0.5 is a factor 1.65).

    Returns
    -------
    ndarray, shape (n_peaks,)
        The peak lines in Hz, ascending: starting values for :func:`fit_modes`.
    """
    A, f = _elements(H, freqs)
    prom = v.real(prominence, "prominence", minimum=0.0, strict=True)
    m = np.sqrt(np.mean(np.abs(A) ** 2, axis=1))
    p, _ = find_peaks(np.log(m), prominence=prom)
    return f[p]


def fit_modes(
    H: np.ndarray,
    freqs: np.ndarray,
    initial_hz: np.ndarray,
    *,
    kind: str = "receptance",
    pole_band_hz: float = 6.0,
    max_nfev: int = 60,
    refine: bool = False,
) -> ModalFit:
    """Shared poles and real residues of a measured row, column or matrix.

    Model of element ``e`` in the quantity ``kind`` (``(jω)^p`` times receptance)::

        H_e(ω) = (jω)^p [Σ_r ψ_re / (Ω_r² − ω² + 2jζ_rΩ_rω) − l_e/ω² + u_e]

    with real residues ``ψ``, a lower (mass-line) residual ``l`` and an upper residual
    ``u`` per element. The poles ``(f_r, ζ_r)`` are fitted by variable projection
    (the linear parameters eliminated by QR; Kaufman's Jacobian) on the lines within
    ``pole_band_hz`` of an initial frequency, with the right-hand sides compressed to
    their ``n_modes + 2`` leading singular vectors; the linear parameters are then
    solved on every line. Each line is weighted by ``1 / RMS over elements of |H|``, so
    the fit is the same (to rounding) whichever ``kind`` the data are given in.

    Parameters
    ----------
    H : ndarray, complex, shape (n_freq, n_points) or (n_freq, n_out, n_in)
        Measured FRFs sharing their poles: a row (roving hammer), a column (roving
        sensor) or a matrix. ``exp(+jωt)`` convention.
    freqs : ndarray, shape (n_freq,)
        Lines in Hz, strictly increasing, > 0.
    initial_hz : ndarray, shape (n_modes,)
        Starting natural frequencies (Hz), e.g. :func:`peaks`; each ``f_r`` is bounded
        to ``[0.97 f0 − 1, 1.03 f0 + 1]`` Hz and ``ζ_r`` to ``ZETA_BOUNDS`` (start
        ``ZETA_START``).
    kind : {"receptance", "mobility", "accelerance"}
        The quantity ``H`` holds.
    pole_band_hz : float
        Half-width of the band around each initial frequency used for the poles.
    max_nfev : int
        Evaluation budget of the pole least squares.
    refine : bool
        One refinement pass (then one refit from the fitted poles and the added starts):

        - a fitted ``f_r`` that left its own pole band (``|f_r − f0| > pole_band_hz``)
          moved to an unresolved neighbour and left its own peak unexplained: a mode is
          started at that ``f0`` too;
        - a mode is started at each peak of the residual's RMS over elements
          (prominence 0.5 in ``log``, as :func:`peaks`) that lies farther than
          ``pole_band_hz`` from every fitted mode and where the weighted residual's RMS
          exceeds ``REFINE_MISS`` (the fit misses more than half the response there).

        Seen on the UFSC hammer row (1-800 Hz): the peak at 642 Hz went to 623 Hz (one
        mode of a 620/643 Hz pair) and modes near 274, 325, 604, 704 and 762 Hz were not
        among the peaks of ``|H|``; the misfit they leave at point 33 (650-800 Hz) was
        read as a 69 µs channel delay of that point.

    Returns
    -------
    ModalFit
        ``residues`` shaped ``(n_modes, *H.shape[1:])``.
    """
    fit = _fit_modes(H, freqs, initial_hz, kind, pole_band_hz, max_nfev)
    if not refine:
        return fit
    f0 = np.asarray(initial_hz, dtype=float)
    band = float(pole_band_hz)
    A, f = _elements(H, freqs)
    B = design(fit.natural_hz, fit.zeta, 2 * np.pi * f, v.KIND_POWER[kind])
    n = fit.natural_hz.size
    x = np.concatenate([fit.residues.reshape(n, -1), fit.lower.reshape(1, -1), fit.upper.reshape(1, -1)])
    R = A - B @ x
    miss = np.sqrt(np.mean(np.abs(R * fit.weights[:, None]) ** 2, axis=1))  # relative
    level = np.sqrt(np.mean(np.abs(R) ** 2, axis=1))
    pk, _ = find_peaks(np.log(np.maximum(level, np.finfo(float).tiny)), prominence=0.5)
    away = np.min(np.abs(f[pk, None] - fit.natural_hz[None]), axis=1) > band
    far = pk[away & (miss[pk] > REFINE_MISS)]
    moved = f0[np.abs(fit.natural_hz - f0) > band]
    if not (far.size or moved.size):
        return fit
    start = np.sort(np.concatenate([fit.natural_hz, moved, f[far]]))
    start = start[np.concatenate([[True], np.diff(start) > 0.5])]  # distinct starts
    return _fit_modes(H, freqs, start, kind, pole_band_hz, max_nfev)


def _fit_modes(H, freqs, initial_hz, kind, pole_band_hz, max_nfev) -> ModalFit:
    """:func:`fit_modes` without ``refine`` (same arguments)."""
    A, f = _elements(H, freqs)
    p = v.KIND_POWER[v.choice("kind", kind, v.KINDS)]
    f0 = v.numeric_array(initial_hz, "initial_hz", ndim=1, real=True)
    if np.any(f0 <= 0) or np.any(np.diff(f0) <= 0):
        raise ValueError(f"initial_hz must be > 0 and strictly increasing; received {f0}")
    band = v.real(pole_band_hz, "pole_band_hz", minimum=0.0, strict=True)
    nfev = v.positive_int(max_nfev, "max_nfev")
    n = f0.size
    w_all = 2 * np.pi * f
    wt_all = 1.0 / np.sqrt(np.mean(np.abs(A) ** 2, axis=1))
    if not np.all(np.isfinite(wt_all)):
        raise ValueError("H must not vanish on a whole line (its weight 1/RMS|H| is infinite)")
    keep = np.any(np.abs(f[:, None] - f0[None]) <= band, axis=1)
    if keep.sum() < 2 * n:
        raise ValueError(
            f"initial_hz: {keep.sum()} lines lie within pole_band_hz={band:g} of the "
            f"{n} initial frequencies; at least {2 * n} are needed"
        )
    w, wt = w_all[keep], wt_all[keep]
    Yr = realify(A[keep] * wt[:, None])
    k = min(n + 2, Yr.shape[1])
    Yr = Yr @ np.linalg.svd(Yr, full_matrices=False)[2][:k].T
    fac = jw_power(w, p)

    def proj(th):
        Br = realify(design(th[:n], th[n:], w, p) * wt[:, None])
        Q, R = np.linalg.qr(Br)
        x = np.linalg.solve(R, Q.T @ Yr)
        return x, Yr - Br @ x, Q

    def jac(th):
        x, _, Q = proj(th)
        wr, z = 2 * np.pi * th[:n], th[n:]
        Dm = terms(th[:n], z, w)
        cols = []
        for dD in (
            -(Dm**2) * (2 * wr[None] + 2j * z[None] * w[:, None]) * 2 * np.pi,
            -(Dm**2) * (2j * wr[None] * w[:, None]),
        ):
            dBr = realify(fac[:, None] * dD * wt[:, None])
            V = -dBr[:, :, None] * x[None, :n, :]
            V = V - np.einsum("ik,kmr->imr", Q, np.einsum("ik,imr->kmr", Q, V))
            cols.append(V.transpose(0, 2, 1).reshape(-1, n))
        return np.concatenate(cols, axis=1)

    th0 = np.concatenate([f0, np.full(n, ZETA_START)])
    lb = np.concatenate([f0 * 0.97 - 1, np.full(n, ZETA_BOUNDS[0])])
    ub = np.concatenate([f0 * 1.03 + 1, np.full(n, ZETA_BOUNDS[1])])
    sol = least_squares(
        lambda th: proj(th)[1].ravel(),
        th0,
        jac=jac,
        bounds=(lb, ub),
        x_scale=np.concatenate([np.ones(n), np.full(n, 1e-3)]),
        max_nfev=nfev,
    )
    fr, zeta = sol.x[:n], sol.x[n:]
    Br = realify(design(fr, zeta, w_all, p) * wt_all[:, None])
    Y = realify(A * wt_all[:, None])
    x = np.linalg.lstsq(Br, Y, rcond=None)[0]
    shape = np.shape(H)[1:]
    return ModalFit(
        natural_hz=fr,
        zeta=zeta,
        residues=x[:n].reshape(n, *shape),
        lower=x[n].reshape(shape),
        upper=x[n + 1].reshape(shape),
        kind=kind,
        rel_residual=float(np.linalg.norm(Y - Br @ x) / np.linalg.norm(Y)),
        weights=wt_all,
        nfev=int(sol.nfev),
    )
