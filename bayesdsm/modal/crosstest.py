"""Predict a second test of one structure from the modal model of the first.

A roving-hammer row mass-normalised at its driving point gives every element of the
FRF matrix; a shaker test of the same structure measures a column with other
attachments and windows. :func:`predict_column` predicts that column with what differs
between the tests, each a parameter of ``CROSSTEST_PARAMS``:

- ``m_drive``, ``k_drive``, ``c_drive``: the exciter's attachment at the driving point
  (mass kg, stiffness N/m, damping N s/m);
- ``m_sensor``: the roving accelerometer's mass (kg), at the fixed point in the first
  test and at the response point of each element in the second;
- ``gain``: the force channel's gain (second test / first), a reversed polarity ≈ −1;
- ``shift``: a decay rate (1/s) removed from every pole (an exponential window
  ``exp(−t/τ)`` of the first test adds ``1/τ``).

Each element gets its own poles by first-order eigenvalue perturbation of the
mass-normalised modes (shapes unchanged)::

    Ω'_r(j)² = Ω_r² [1 − m_d φ_r(d)² − m_s (φ_r(j)² − φ_r(s)²)] + k_d φ_r(d)²
    σ'_r     = σ_r − shift + c_d φ_r(d)² / 2

and, with ``hanning`` (a table of :func:`bayesdsm.modal.hanning_table`), each σ'_r is
replaced by its apparent value under the second test's Hann-window leakage.
"""

from __future__ import annotations

from collections.abc import Hashable

import numpy as np
from scipy.optimize import OptimizeResult, least_squares

from .. import _validate as v
from ._basis import realify
from .model import ModalModel, kind_factor

#: The parameter vector ``p`` of :func:`predict_column_jac`, in order.
CROSSTEST_PARAMS = ("m_drive", "k_drive", "c_drive", "m_sensor", "gain", "shift")
#: ``p`` of the first test itself (nothing differs).
NEUTRAL = (0.0, 0.0, 0.0, 0.0, 1.0, 0.0)


def _hanning(table: object) -> tuple[np.ndarray, np.ndarray] | None:
    if table is None:
        return None
    try:
        x, y = (np.asarray(a, dtype=float) for a in table)  # type: ignore[union-attr]
    except (TypeError, ValueError) as exc:
        raise TypeError("hanning must be a (sigma_true, sigma_apparent) pair of arrays") from exc
    if x.ndim != 1 or x.shape != y.shape or x.size < 2 or np.any(np.diff(x) <= 0):
        raise ValueError(
            "hanning must be two 1-D arrays of one length, the first increasing; received "
            f"shapes {x.shape}, {y.shape}"
        )
    return x, y


def _params(p: object) -> np.ndarray:
    arr = v.numeric_array(p, "p", shape=(len(CROSSTEST_PARAMS),), real=True)
    return arr


def _forward(model, freqs, p, drive, fixed, hanning, kind):
    """Per-mode terms ``T`` (n_modes, n_points, n_freq), ``Dm``, the σ slope and pieces."""
    if not isinstance(model, ModalModel):
        raise TypeError(f"model must be a ModalModel; received {type(model).__name__}")
    f = v.freqs(freqs)
    fac = kind_factor(f, kind)
    d, s = model.index(drive, "drive"), model.index(fixed, "fixed")
    tab = _hanning(hanning)
    m_d, k_d, c_d, m_s, _, shift = p
    w = 2 * np.pi * f
    w2 = w**2
    phi = model.shapes
    W2 = (2 * np.pi * model.natural_hz) ** 2
    a = phi[:, d] ** 2  # (n_modes,)
    dphi2 = phi**2 - phi[:, [s]] ** 2  # (n_modes, n_points)
    W2j = W2[:, None] * (1 - m_d * a[:, None] - m_s * dphi2) + k_d * a[:, None]
    sig0 = model.sigma - shift + 0.5 * c_d * a
    if tab is None:
        sig, slope = sig0, np.ones_like(sig0)
    else:
        x, y = tab
        sig = np.interp(np.maximum(sig0, x[0]), x, y)
        i = np.clip(np.searchsorted(x, sig0), 1, x.size - 1)
        inside = (sig0 > x[0]) & (sig0 < x[-1])
        slope = np.where(inside, (y[i] - y[i - 1]) / (x[i] - x[i - 1]), 0.0)
    Dm = 1.0 / (W2j[:, :, None] - w2 + 2j * sig[:, None, None] * w)  # (n_modes, n_points, n_freq)
    T = (phi * phi[:, [d]])[:, :, None] * (fac * Dm)
    return T, Dm, slope, a, W2, dphi2, w


def predict_column(
    model: ModalModel,
    freqs: np.ndarray,
    *,
    drive: Hashable,
    fixed: Hashable,
    m_drive: float = 0.0,
    k_drive: float = 0.0,
    c_drive: float = 0.0,
    m_sensor: float = 0.0,
    gain: float = 1.0,
    shift: float = 0.0,
    hanning: tuple[np.ndarray, np.ndarray] | None = None,
    kind: str = "receptance",
) -> np.ndarray:
    """The column ``H(j, drive)`` of a second test, predicted from the first test's modes.

    Parameters
    ----------
    model : ModalModel
        Mass-normalised modes of the first test (e.g. a row mass-normalised at its
        driving point), with the accelerometer of that test at ``fixed``.
    freqs : ndarray, shape (n_freq,)
        Lines in Hz.
    drive, fixed : point id
        The second test's driving point; the first test's fixed sensor point.
    m_drive, k_drive, c_drive, m_sensor, gain, shift : float
        What differs between the tests (module docstring).
    hanning : (sigma_true, sigma_apparent), optional
        The second test's Hann-window leakage (:func:`bayesdsm.modal.hanning_table`); a
        σ' below the table's first entry is clamped to it.
    kind : {"receptance", "mobility", "accelerance"}
        Quantity predicted.

    Returns
    -------
    ndarray, complex, shape (n_freq, n_points)
        Element ``[k, j]`` is the response at ``model.points[j]`` to the force at
        ``drive``, times ``gain``.
    """
    p = _params([m_drive, k_drive, c_drive, m_sensor, gain, shift])
    T = _forward(model, freqs, p, drive, fixed, hanning, kind)[0]
    return p[4] * T.sum(axis=0).T


def predict_column_jac(
    model: ModalModel,
    freqs: np.ndarray,
    p: np.ndarray,
    *,
    drive: Hashable,
    fixed: Hashable,
    hanning: tuple[np.ndarray, np.ndarray] | None = None,
    kind: str = "receptance",
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`predict_column` and its analytic derivatives.

    Parameters
    ----------
    p : ndarray, shape (6,)
        ``(m_drive, k_drive, c_drive, m_sensor, gain, shift)`` (``CROSSTEST_PARAMS``).
    model, freqs, drive, fixed, hanning, kind
        As in :func:`predict_column`.

    Returns
    -------
    prediction : ndarray, complex, shape (n_freq, n_points)
    J : ndarray, complex, shape (6, n_freq, n_points)
        ``J[i] = ∂ prediction / ∂ p_i``. The Hann table enters through the slope of its
        linear interpolation; a pole clamped at the table's floor has zero slope.
    """
    q = _params(p)
    T, Dm, slope, a, W2, dphi2, w = _forward(model, freqs, q, drive, fixed, hanning, kind)
    gain = q[4]
    E = -gain * T * Dm  # ∂(gain T)/∂W2j; ∂/∂σ is E · 2jω
    Es = np.einsum("rpf,f->rpf", E, 2j * w)
    J = np.stack(
        [
            np.einsum("rpf,r->fp", E, -W2 * a),
            np.einsum("rpf,r->fp", E, a),
            np.einsum("rpf,r->fp", Es, 0.5 * a * slope),
            np.einsum("rpf,rp->fp", E, -W2[:, None] * dphi2),
            T.sum(axis=0).T,
            np.einsum("rpf,r->fp", Es, -slope),
        ]
    )
    return gain * J[4], J


def fit_column(
    model: ModalModel,
    freqs: np.ndarray,
    H: np.ndarray,
    weights: np.ndarray,
    p0: np.ndarray,
    *,
    drive: Hashable,
    fixed: Hashable,
    bounds: tuple[np.ndarray, np.ndarray],
    x_scale: np.ndarray,
    free: np.ndarray | None = None,
    keep: np.ndarray | None = None,
    hanning: tuple[np.ndarray, np.ndarray] | None = None,
    kind: str = "receptance",
    max_nfev: int = 60,
) -> OptimizeResult:
    """Weighted least squares of the cross-test parameters to a measured column.

    Minimises ``Σ_{k, j∈keep} |w_k (H[k, j] − prediction[k, j])|²`` over the free entries
    of ``p`` (:func:`predict_column_jac`, analytic Jacobian; ``scipy.optimize.least_squares``,
    trust region reflective with LSMR).

    Parameters
    ----------
    model, freqs, drive, fixed, hanning, kind
        As in :func:`predict_column`.
    H : ndarray, complex, shape (n_freq, n_points)
        The measured column, in ``kind``.
    weights : ndarray, shape (n_freq,)
        Line weights ``w_k``.
    p0 : ndarray, shape (6,)
        Start of the free entries and value of the others (``CROSSTEST_PARAMS``); the
        start is clipped into ``bounds``.
    bounds : tuple of two ndarray, each shape (6,)
        Lower and upper bounds of every parameter (those of the fixed ones are unused).
    x_scale : ndarray, shape (6,)
        Characteristic scale of each parameter.
    free : ndarray of bool, shape (6,), optional
        Which parameters are fitted (default all).
    keep : ndarray of bool, shape (n_points,), optional
        Elements fitted (default all; leave one out for cross-validation).
    max_nfev : int
        Evaluation budget.

    Returns
    -------
    scipy.optimize.OptimizeResult
        ``x`` holds the free parameters, in order.
    """
    n_p = len(CROSSTEST_PARAMS)
    Hm = v.numeric_array(H, "H", ndim=2)
    W = v.numeric_array(weights, "weights", shape=(Hm.shape[0],), real=True)[:, None]
    D = W * Hm
    p_all = _params(p0).copy()
    sel = np.ones(n_p, bool) if free is None else np.asarray(free, dtype=bool)
    el = np.ones(D.shape[1], bool) if keep is None else np.asarray(keep, dtype=bool)
    if sel.shape != (n_p,) or not sel.any():
        raise ValueError(f"free must be a boolean mask of {n_p} with a True; received {free!r}")
    if el.shape != (D.shape[1],) or not el.any():
        raise ValueError(f"keep must be a boolean mask of {D.shape[1]} with a True; received {keep!r}")
    lo, hi = (np.asarray(b, dtype=float)[sel] for b in bounds)
    memo: dict = {}

    def both(q):
        if memo.get("q") is None or not np.array_equal(memo["q"], q):
            p_all[sel] = q
            P, J = predict_column_jac(
                model, freqs, p_all, drive=drive, fixed=fixed, hanning=hanning, kind=kind
            )
            Jw = np.moveaxis(W * J[sel][:, :, el], 0, -1)  # (n_line, n_keep, n_free)
            memo.update(
                q=q.copy(),
                r=realify((D - W * P)[:, el]).ravel(),
                J=-realify(Jw).reshape(-1, Jw.shape[-1]),
            )
        return memo

    return least_squares(
        lambda q: both(q)["r"],
        np.clip(p_all[sel], lo, hi),
        jac=lambda q: both(q)["J"],
        bounds=(lo, hi),
        x_scale=np.asarray(x_scale, dtype=float)[sel],
        max_nfev=v.positive_int(max_nfev, "max_nfev"),
        tr_solver="lsmr",
    )
