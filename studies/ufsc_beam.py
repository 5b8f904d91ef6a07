"""UFSC beam case study: one measured row (roving hammer) and one column (shaker) of an FRF matrix.

Data: ``../shared/data/ufsc-beam`` (modal-analysis course of LVA/UFSC, 2021, from
``lucas-schroeder/Master_program_UFSC``, MIT licence, copyright (c) 2021
lucas-schroeder). The data are read from that folder, never copied.

What the study does (public API only: ``bayesdsm``, ``bayesdsm.io``):

1. reads both tests with ``bayesdsm.io``, applies units and direction signs explicitly
   and reports how their headers differ;
2. weighs the evidence on the direction signs (driving-point passivity, sign of the
   modal constants of neighbouring points, the element H(3, 2) measured by both tests);
3. fits a modal model (real modes, shared poles: an M, K, C model in modal coordinates,
   ``H = Φ (Ω² − ω² I + jω diag(2ζΩ))⁻¹ Φᵀ``) to each test by variable-projection least
   squares (``scipy.optimize.least_squares``), mass-normalises it through the test's
   driving point and predicts the other test's measurement;
4. names the causes of the misfit with the evidence (polarity, force gain, the
   exponential window of the hammer test, the shaker's and the roving accelerometer's
   mass loading, the Hanning window's leakage bias on the shaker test), extends the model
   with them and measures the gain: the misfit and the leave-one-element-out ELPD of each
   step (:func:`loeo_chain`, ΔELPD ± SE over the 30 elements);
5. runs ``bayesdsm.dsm`` on the 2 × 2 matrix of points {2, 3} (H(2, 3) by reciprocity),
   and ``identify`` / ``advise_dofs`` / ``diagnose`` / ``criticize`` where the package
   has them (the report says which ran).

Conventions: ``exp(+jωt)``; accelerance ``A = −ω² H`` (receptance H in m/N). Where the
Testlab header is ambiguous — "Window exponent 100 %" — the study reads it as the time
constant of ``w(t) = exp(−t/τ)`` in per cent of the record length ``T = 1/Δf``
(τ = 1.00 s, reading A), scores the other reading (the window's value at the end of the
record, 100 %: no decay, reading B) by its LOEO ELPD, and reports the data's own estimate
of the shift.

The committed ``docs/ufsc_beam.md`` and ``docs/ufsc_beam/*.png`` are the output of
``PYTHONPATH=. python studies/ufsc_beam.py --out docs`` from the repository root (full
run, this checkout's ``bayesdsm``; the JSON is not committed).

    python studies/ufsc_beam.py --out DIR [--quick] [--data FOLDER]
"""

from __future__ import annotations

import argparse
import json
import warnings
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from scipy.optimize import least_squares
from scipy.signal import find_peaks

import bayesdsm as bd
import bayesdsm.io as bio

ROOT = Path(__file__).resolve().parents[1]
DATA_CANDIDATES = (ROOT.parent / "shared/data/ufsc-beam", ROOT.parents[1] / "shared/data/ufsc-beam")
BAND = (1.0, 800.0)
#: Band of the cross-prediction misfit: above the shaker's low-frequency floor, below the
#: shaker-only modes (nodes near point 3, see the report).
CMP_BAND = (10.0, 590.0)
#: Half-width (Hz) of the lines around each peak used to fit the poles.
POLE_BAND_HZ = 6.0
#: The cross-prediction's parameter vector ``p``: keyword arguments of
#: :func:`predict_column`, and the names the JSON and the report give them.
P_KEYS = ("m_drive", "k_drive", "c_drive", "m_sensor", "gain", "shift")
P_NAMES = (
    "shaker_mass_kg",
    "shaker_stiffness_N_per_m",
    "shaker_damping_Ns_per_m",
    "accelerometer_mass_kg",
    "force_gain",
    "window_shift_per_s",
)
ATTRIBUTION = (
    "Data: LVA/UFSC modal-analysis course (2021), lucas-schroeder/Master_program_UFSC, "
    "MIT licence, copyright (c) 2021 lucas-schroeder."
)


# --------------------------------------------------------------------------- reading


def find_data(arg: Path | None) -> Path:
    for p in [arg] if arg else DATA_CANDIDATES:
        if p is not None and (p / "hammer").is_dir() and (p / "shaker").is_dir():
            return p
    raise SystemExit(
        f"UFSC beam data not found (tried {[str(p) for p in DATA_CANDIDATES]}); pass --data FOLDER"
    )


def stack(records: list, axis_node: str) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """(n_freq, n_points) accelerance of one row/column in the band, and its point ids."""
    f = records[0].freqs
    keep = (f >= BAND[0]) & (f <= BAND[1])
    nodes = [getattr(r, axis_node).node for r in records]
    return f[keep], np.stack([r.H[keep] for r in records], axis=1), nodes


def header_table(ham: list, sh: list) -> dict:
    """Acquisition fields that differ between the hammer H(3,2) and the shaker H(3,2)."""
    a = next(r for r in ham if r.reference.node == 2).acquisition.summary()
    b = next(r for r in sh if r.response.node == 3).acquisition.summary()
    return {k: {"hammer": a[k], "shaker": b[k]} for k in a if a[k] != b[k] and k != "run"}


# --------------------------------------------------------------------------- modal model


def peaks(f: np.ndarray, A: np.ndarray, prominence: float = 0.5) -> np.ndarray:
    """Peak lines of the RMS over elements of |A| (log prominence > ``prominence``)."""
    m = np.sqrt(np.mean(np.abs(A) ** 2, axis=1))
    p, _ = find_peaks(np.log(m), prominence=prominence)
    return f[p]


def modal_terms(fr: np.ndarray, zeta: np.ndarray, w: np.ndarray) -> np.ndarray:
    """``1 / (Ω_r² − ω² + 2jζ_r Ω_r ω)``, shape (n_freq, n_modes); ``w`` may be complex."""
    wr = 2 * np.pi * fr
    return 1.0 / (wr[None] ** 2 - w[:, None] ** 2 + 2j * zeta[None] * wr[None] * w[:, None])


def design(fr: np.ndarray, zeta: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Accelerance basis: ``−ω² D_r`` per mode, a constant (mass line), ``−ω²`` (flexibility)."""
    Dm = modal_terms(fr, zeta, w)
    return np.concatenate([-(w[:, None] ** 2) * Dm, np.ones((w.size, 1)), -(w[:, None] ** 2) + 0j], 1)


def _realify(B: np.ndarray) -> np.ndarray:
    return np.concatenate([B.real, B.imag])


def fit_modes(f: np.ndarray, A: np.ndarray, f0: np.ndarray, max_nfev: int) -> dict:
    """Shared poles, real modal constants, by variable projection (Kaufman Jacobian).

    Model per element ``j``: ``A_j(ω) = −ω² Σ_r ψ_rj / (Ω_r² − ω² + 2jζ_rΩ_rω) + a_j − ω² u_j``.
    Poles are fitted on the lines within ``POLE_BAND_HZ`` of each peak, with the
    right-hand sides compressed to their leading singular vectors; the modal constants
    are then solved on every line. Weight of a line: 1 / RMS over elements of |A|.
    """
    w_all = 2 * np.pi * f
    wt_all = 1.0 / np.sqrt(np.mean(np.abs(A) ** 2, axis=1))
    keep = np.any(np.abs(f[:, None] - f0[None]) <= POLE_BAND_HZ, axis=1)
    w, wt = w_all[keep], wt_all[keep]
    Yr = _realify(A[keep] * wt[:, None])
    k = min(f0.size + 2, Yr.shape[1])
    Yr = Yr @ np.linalg.svd(Yr, full_matrices=False)[2][:k].T
    n = f0.size

    def proj(th):
        Br = _realify(design(th[:n], th[n:], w) * wt[:, None])
        Q, R = np.linalg.qr(Br)
        x = np.linalg.solve(R, Q.T @ Yr)
        return x, Yr - Br @ x, Q

    def jac(th):
        x, _, Q = proj(th)
        wr, z = 2 * np.pi * th[:n], th[n:]
        Dm = modal_terms(th[:n], z, w)
        cols = []
        for dD in (
            -(Dm**2) * (2 * wr[None] + 2j * z[None] * w[:, None]) * 2 * np.pi,
            -(Dm**2) * (2j * wr[None] * w[:, None]),
        ):
            dBr = _realify(-(w[:, None] ** 2) * dD * wt[:, None])
            V = -dBr[:, :, None] * x[None, :n, :]
            V = V - np.einsum("ik,kmr->imr", Q, np.einsum("ik,imr->kmr", Q, V))
            cols.append(V.transpose(0, 2, 1).reshape(-1, n))
        return np.concatenate(cols, axis=1)

    th0 = np.concatenate([f0, np.full(n, 0.005)])
    lb = np.concatenate([f0 * 0.97 - 1, np.full(n, 1e-5)])
    ub = np.concatenate([f0 * 1.03 + 1, np.full(n, 0.2)])
    sol = least_squares(
        lambda th: proj(th)[1].ravel(),
        th0,
        jac=jac,
        bounds=(lb, ub),
        x_scale=np.concatenate([np.ones(n), np.full(n, 1e-3)]),
        max_nfev=max_nfev,
    )
    fr, zeta = sol.x[:n], sol.x[n:]
    Br = _realify(design(fr, zeta, w_all) * wt_all[:, None])
    Y = _realify(A * wt_all[:, None])
    x = np.linalg.lstsq(Br, Y, rcond=None)[0]
    return {
        "f": fr,
        "zeta": zeta,
        "sigma": 2 * np.pi * fr * zeta,
        "psi": x[:n],
        "mass_line": x[n],
        "flex": x[n + 1],
        "rel_residual": float(np.linalg.norm(Y - Br @ x) / np.linalg.norm(Y)),
        "weights": wt_all,
        "nfev": int(sol.nfev),
    }


def mass_normalise(fit: dict, nodes: list[int], drive: int) -> tuple[np.ndarray, np.ndarray]:
    """Mode shapes φ_r(j) from one row/column ψ_r(drive, j) = φ_r(drive) φ_r(j).

    Returns ``(phi (n_modes, n_points), ok (n_modes,))``; a mode whose driving-point
    constant is not positive cannot be scaled (``ok`` False, its φ set to 0).
    """
    psi_dd = fit["psi"][:, nodes.index(drive)]
    ok = psi_dd > 0
    phi = np.where(ok[:, None], fit["psi"] / np.sqrt(np.where(ok, psi_dd, 1.0))[:, None], 0.0)
    return phi, ok


def receptance(
    phi: np.ndarray, fr: np.ndarray, zeta: np.ndarray, w: np.ndarray, rows: np.ndarray, cols: np.ndarray
) -> np.ndarray:
    """Modal receptance ``H[k, a, b] = Σ_r φ_r(rows[a]) φ_r(cols[b]) D_r(ω_k)`` (indices into phi)."""
    Dm = modal_terms(fr, zeta, w)
    return np.einsum("ra,kr,rb->kab", phi[:, rows], Dm, phi[:, cols])


def hanning_kernel(T: float, nfine: int = 6, half_bins: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """Offsets ν (Hz) and weights of the normalised spectral power ``|W(ν)|²`` of a Hanning window.

    For a white-noise force and the H1 estimator, the expected FRF estimate is the true
    FRF convolved with this kernel (records of ``T`` s; side lobes beyond ``half_bins``
    lines carry ~1e-3 of the power and are dropped).
    """
    nu = np.arange(-half_bins * nfine, half_bins * nfine + 1) / (T * nfine)
    t = (np.arange(2048) + 0.5) / 2048 * T
    W = np.exp(-2j * np.pi * nu[:, None] * t[None]) @ (np.sin(np.pi * t / T) ** 2)
    K = np.abs(W) ** 2
    return nu, K / K.sum()


def predict_column(
    model: dict,
    f: np.ndarray,
    nodes: list[int],
    *,
    drive: int,
    fixed: int,
    m_drive: float = 0.0,
    k_drive: float = 0.0,
    c_drive: float = 0.0,
    m_sensor: float = 0.0,
    shift: float = 0.0,
    gain: float = 1.0,
    hanning: tuple | None = None,
) -> np.ndarray:
    """The shaker column ``A(j, drive)`` (n_freq, n_points) predicted from the hammer-row model.

    The hammer system carries the accelerometer (mass ``m_sensor``) at ``fixed``; the
    shaker system for element (j, drive) carries the shaker attachment (mass ``m_drive``,
    stiffness ``k_drive``, damping ``c_drive``) at ``drive`` and the roving accelerometer
    at ``j``. Each element gets its own poles by first-order eigenvalue perturbation of
    the mass-normalised modes (shapes unchanged)::

        Ω'_r(j)² = Ω_r² + k_d φ_r(d)² − Ω_r² [m_d φ_r(d)² + m_s (φ_r(j)² − φ_r(fixed)²)]
        σ'_r     = σ_r − shift + c_d φ_r(d)² / 2

    ``shift``: decay rate removed from every pole (the hammer's exponential window,
    ``1/τ``). ``hanning``: the shaker's Hanning-window leakage as the table
    (true σ, apparent σ) of :func:`hanning_table`: each pole's σ' is replaced by its
    apparent value (the leakage broadens a lightly damped peak like added damping).
    ``gain``: force-channel gain (measured/true).
    """
    w = 2 * np.pi * f
    w2 = w**2
    phi = model["phi"]
    d, s = nodes.index(drive), nodes.index(fixed)
    W2 = (2 * np.pi * model["f"]) ** 2
    out = np.zeros((len(nodes), f.size), dtype=complex)
    for r in range(W2.size):  # a loop over the handful of modes, vectorised over lines and points
        W2j = (
            W2[r] * (1 - m_drive * phi[r, d] ** 2 - m_sensor * (phi[r] ** 2 - phi[r, s] ** 2))
            + k_drive * phi[r, d] ** 2
        )  # (n_points,)
        sig = model["sigma"][r] - shift + 0.5 * c_drive * phi[r, d] ** 2
        if hanning is not None:
            sig = np.interp(max(sig, hanning[0][0]), *hanning)
        Dm = 1.0 / (W2j[:, None] - w2[None] + 2j * sig * w[None])  # (n_points, n_freq)
        out += (phi[r] * phi[r, d])[:, None] * (-w2[None] * Dm)
    return gain * out.T


def predict_column_jac(
    model: dict,
    f: np.ndarray,
    nodes: list[int],
    p: np.ndarray,
    *,
    drive: int,
    fixed: int,
    hanning: tuple | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`predict_column` and its derivatives, vectorised over modes, lines and points.

    ``p = (m_drive, k_drive, c_drive, m_sensor, gain, shift)``. Returns the prediction
    (n_freq, n_points) and ``J`` (6, n_freq, n_points), ``J[i] = ∂ prediction / ∂ p_i``
    (the Hanning table enters through the slope of its linear interpolation; a pole
    clamped at the table's floor has zero slope).
    """
    m_d, k_d, c_d, m_s, gain, shift = p
    w = 2 * np.pi * f
    w2 = w**2
    phi = model["phi"]
    d, s = nodes.index(drive), nodes.index(fixed)
    W2 = (2 * np.pi * model["f"]) ** 2
    a = phi[:, d] ** 2  # (n_modes,)
    dW2_ms = -W2[:, None] * (phi**2 - phi[:, [s]] ** 2)  # (n_modes, n_points)
    W2j = W2[:, None] * (1 - m_d * a[:, None]) + m_s * dW2_ms + k_d * a[:, None]
    sig0 = model["sigma"] - shift + 0.5 * c_d * a
    if hanning is None:
        sig, slope = sig0, np.ones_like(sig0)
    else:
        x, y = hanning
        sig = np.interp(np.maximum(sig0, x[0]), x, y)
        i = np.clip(np.searchsorted(x, sig0), 1, x.size - 1)
        inside = (sig0 > x[0]) & (sig0 < x[-1])
        slope = np.where(inside, (y[i] - y[i - 1]) / (x[i] - x[i - 1]), 0.0)
    Dm = 1.0 / (W2j[:, :, None] - w2 + 2j * sig[:, None, None] * w)  # (n_modes, n_points, n_freq)
    T = (phi * phi[:, [d]])[:, :, None] * (-w2 * Dm)
    E = -gain * T * Dm  # ∂(gain T)/∂W2j; ∂/∂σ is E · 2jω
    Es = np.einsum("rpf,f->rpf", E, 2j * w)
    J = np.stack(
        [
            np.einsum("rpf,r->fp", E, -W2 * a),
            np.einsum("rpf,r->fp", E, a),
            np.einsum("rpf,r->fp", Es, 0.5 * a * slope),
            np.einsum("rpf,rp->fp", E, dW2_ms),
            T.sum(axis=0).T,
            np.einsum("rpf,r->fp", Es, -slope),
        ]
    )
    return gain * J[4], J


def weighted_rel(A: np.ndarray, B: np.ndarray, wt: np.ndarray) -> float:
    """Relative weighted misfit ``‖wt (A − B)‖ / ‖wt A‖`` over lines and elements."""
    return float(np.linalg.norm(wt[:, None] * (A - B)) / np.linalg.norm(wt[:, None] * A))


# --------------------------------------------------------------------------- LOEO scores


def loeo_elpd(R: np.ndarray) -> np.ndarray:
    """Leave-one-element-out ELPD of each element under complex Gaussian residuals.

    Likelihood of one line ℓ of element ``k``: ``r`` complex Gaussian of variance ``s²``,
    ``log p = −log(π s²) − |r|²/s²``, with one scale per model and per fold.

    Parameters
    ----------
    R : ndarray, complex, shape (n_fold, n_line, n_el)
        Weighted residuals on every element; ``R[k]`` is the model fitted without element
        ``k`` (``n_fold == n_el``). ``n_fold == 1``: a model whose only fitted quantity is
        the scale (the same residuals in every fold).

    Returns
    -------
    elpd : ndarray, shape (n_el,)
        ``elpd_k = Σ_ℓ [−log(π s_k²) − |R[k, ℓ, k]|²/s_k²]``, ``s_k²`` the ML scale of fold
        ``k``: the mean of ``|R[k]|²`` over the lines and the other ``n_el − 1`` elements.
    """
    n_line, n_el = R.shape[1:]
    a2 = np.broadcast_to(np.abs(R) ** 2, (n_el, n_line, n_el))
    k = np.arange(n_el)
    own = a2[k, :, k].sum(axis=1)  # (n_el,): the held-out element's Σ_ℓ |r|²
    s2 = (a2.sum(axis=(1, 2)) - own) / (n_line * (n_el - 1))
    return -n_line * np.log(np.pi * s2) - own / s2


def delta_elpd(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """``ΔELPD = Σ_j (a_j − b_j)`` over elements and its SE ``√(n var_j(a − b))`` (ddof = 1).

    The same convention as ``bayesdsm.criticism``, with elements instead of lines as blocks.
    """
    d = np.asarray(a) - np.asarray(b)
    return float(d.sum()), float(np.sqrt(d.size * np.var(d, ddof=1)))


def loeo_chain(
    Asc: np.ndarray,
    wtc: np.ndarray,
    pred,
    pred_jac,
    names: list[str],
    *,
    sign: float,
    tau: float,
    start: np.ndarray,
    optima: dict,
    bounds: tuple,
    x_scale: np.ndarray,
    nfev: int,
) -> dict:
    """LOEO ELPD of every step of the cross-prediction chain and of the window readings.

    Each fold leaves one of the ``n_el`` shaker elements out, refits on the others
    everything the step fits — the ML scale, the closed-form force gain (steps 2–4, as
    in the misfit table: the gain of the unwindowed model), the least-squares parameters
    of steps 5–6 (started at the full-data optimum ``optima``, ``max_nfev=nfev``) — and
    scores the held-out element (:func:`loeo_elpd`). ``names``: the seven step labels
    (0–6) of the misfit table; ``pred(p, hann)``: the column predicted with
    ``p = (m_drive, k_drive, c_drive, m_sensor, gain, shift)``; ``pred_jac(p)``: the same
    with the Hanning model and its Jacobian (:func:`predict_column_jac`).
    Reading B of the exponential window (shift 0) adds steps "4B" and "5B".
    """
    n_line, n_el = Asc.shape
    W = wtc[:, None]
    D = W * Asc
    lo, hi = (np.asarray(b, dtype=float) for b in bounds)

    def fold_gains(Pw):
        """Closed-form least-squares gain of each fold (without element k), shape (n_el,)."""
        num, den = np.real(np.sum(Pw.conj() * D, axis=0)), np.sum(np.abs(Pw) ** 2, axis=0)
        return (num.sum() - num) / (den.sum() - den)

    Bw = W * pred(np.array([0, 0, 0, 0, 1.0, 0]), False)
    g_k = fold_gains(Bw)  # the step-2 gain, reused by steps 3-4 as in the misfit table

    def with_gain(shift, hann, own=False):
        Pw = W * pred(np.array([0, 0, 0, 0, 1.0, shift]), hann)
        return D[None] - (fold_gains(Pw) if own else g_k)[:, None, None] * Pw[None]

    def fit(x0, shift, keep):
        """Least squares on the elements ``keep`` (analytic Jacobian); ``shift`` None: free."""
        sl = slice(None) if shift is None else slice(0, 5)
        full = (lambda q: q) if shift is None else (lambda q: np.r_[q, shift])
        memo: dict = {}

        def both(q):
            if memo.get("q") is None or not np.array_equal(memo["q"], q):
                P, J = pred_jac(full(q))
                Jw = np.moveaxis(W * J[sl][:, :, keep], 0, -1)  # (n_line, n_keep, n_par)
                memo.update(
                    q=q.copy(),
                    r=_realify((D - W * P)[:, keep]).ravel(),
                    J=-_realify(Jw).reshape(-1, Jw.shape[-1]),
                )
            return memo

        return least_squares(
            lambda q: both(q)["r"],
            np.clip(x0, lo[sl], hi[sl]),
            jac=lambda q: both(q)["J"],
            bounds=(lo[sl], hi[sl]),
            x_scale=x_scale[sl],
            max_nfev=nfev,
            tr_solver="lsmr",
        )

    def refit(x0, shift):
        """Residuals (n_el, n_line, n_el), parameters and nfev of the per-fold least squares."""
        full = (lambda q: q) if shift is None else (lambda q: np.r_[q, shift])
        R, X = np.empty((n_el, n_line, n_el), complex), np.empty((n_el, x0.size))
        nf = np.empty(n_el, dtype=int)
        for k in range(n_el):  # a loop over the folds; each fit is vectorised over lines, elements
            sol = fit(x0, shift, np.arange(n_el) != k)
            X[k], nf[k] = sol.x, sol.nfev
            R[k] = D - W * pred(full(sol.x))
        return R, X, nf

    # step 5 under reading B (shift 0) on all elements: its optimum starts its folds
    fit_b = fit(start, 0.0, np.ones(n_el, dtype=bool))
    a, b = 1.0 / tau, 0.0
    R5, X5, nf5 = refit(optima["5"], a)
    R5b, X5b, nf5b = refit(fit_b.x, b)
    R6, X6, nf6 = refit(optima["6"], None)
    s4b = "4B + shaker Hanning leakage, exponential window reading B (shift 0)"
    s5b = "5B + attachment and accelerometer mass fitted, window reading B (shift 0)"
    gk = {"force_gain": g_k}
    resid = {  # label -> (residuals (n_fold, n_line, n_el), previous step, per-fold parameters)
        names[0]: ((W * sign * Asc - Bw)[None], None, None),
        names[1]: ((D - Bw)[None], names[0], None),
        names[2]: (with_gain(b, False), names[1], gk),
        names[3]: (with_gain(a, False), names[2], gk),
        names[4]: (with_gain(a, True), names[3], gk),
        names[5]: (R5, names[4], X5),
        names[6]: (R6, names[5], X6),
        s4b: (with_gain(b, True), names[2], gk),  # step 3 under reading B is step 2
        s5b: (R5b, s4b, X5b),
    }
    elpd = {k: loeo_elpd(v[0]) for k, v in resid.items()}
    nfev_used = {names[5]: nf5, names[6]: nf6, s5b: nf5b}
    steps = {}
    for k, (R, prev, par) in resid.items():
        rec = {
            "elpd": float(elpd[k].sum()),
            "previous": prev,
            "elpd_per_element": elpd[k].tolist(),
        }
        if prev is not None:
            rec["delta_previous"], rec["se_previous"] = delta_elpd(elpd[k], elpd[prev])
        if k not in names[:2]:
            rec["delta_vs_step1"], rec["se_vs_step1"] = delta_elpd(elpd[k], elpd[names[1]])
        if R.shape[0] == 1:
            rec["sse_per_element"] = np.sum(np.abs(R[0]) ** 2, axis=0).tolist()
        if isinstance(par, dict):
            rec["fitted_per_fold"] = {n: v.tolist() for n, v in par.items()}
        elif par is not None:
            rec["fitted_per_fold"] = {
                n: par[:, i].tolist() for i, n in enumerate(P_NAMES[: par.shape[1]])
            }
            rec["nfev_per_fold"] = nfev_used[k].tolist()
        steps[k] = rec

    def cmp(x, y):
        d, se = delta_elpd(elpd[x], elpd[y])
        return {"a": x, "b": y, "delta_elpd": d, "se": se}

    p_b = np.r_[fit_b.x, 0.0]
    g_all = np.real(np.vdot(Bw, D)) / np.linalg.norm(Bw) ** 2  # the full-data step-2 gain
    d4_own = delta_elpd(loeo_elpd(with_gain(a, True, own=True)), loeo_elpd(with_gain(b, True, own=True)))
    return {
        "what": "leave-one-element-out cross-validation over the shaker elements: each fold refits "
        "the step's scale, gain and least-squares parameters on the other elements and scores the "
        "held-out element",
        "likelihood": "weighted residual r = wtc (A_shaker - A_pred) complex Gaussian, variance s^2 "
        "(ML per model and fold): log p = -log(pi s^2) - |r|^2/s^2 per line; the Jacobian term "
        "log wtc^2 is the same for every model and cancels in differences (left out)",
        "se": "sqrt(n var_j(d_j)), ddof 1, over the per-element differences d_j (blocks = elements: "
        "correlation along frequency within an element is accounted for, correlation between "
        "elements is not)",
        "n_elements": int(n_el),
        "n_lines": int(n_line),
        "weighted_data_norm2": float(np.sum(np.abs(D) ** 2)),
        "max_nfev_per_fold": int(nfev),
        "steps": steps,
        "window_readings": {
            "A": "Testlab 'Window exponent 100 %' as tau = 100 % of the record: shift 1/tau",
            "B": "100 % as the value of the window at the end of the record (no decay): shift 0",
            "step 3 (no Hanning, no attachment): A - B": cmp(names[3], names[2]),
            "step 4 (Hanning, no attachment): A - B": cmp(names[4], s4b),
            "step 4, gain refitted for each reading: A - B": dict(
                zip(("delta_elpd", "se"), d4_own, strict=True)
            ),
            "step 5 (attachment refitted): A - B": cmp(names[5], s5b),
            "step 6 (shift free) - step 5 A": cmp(names[6], names[5]),
            "step 6 (shift free) - step 5 B": cmp(names[6], s5b),
            "misfit_step5_reading_B": float(
                np.linalg.norm(_realify(D - W * pred(p_b))) / np.linalg.norm(_realify(D))
            ),
            "misfit_step4_reading_B": float(
                np.linalg.norm(_realify(D - W * pred(np.array([0, 0, 0, 0, g_all, 0.0]))))
                / np.linalg.norm(_realify(D))
            ),
            "fit_step5_reading_B": dict(zip(P_NAMES, map(float, p_b), strict=True)),
            "step6_shift_full_data_per_s": float(optima["6"][5]),
            "step6_shift_folds_per_s": [float(X6[:, 5].min()), float(X6[:, 5].max())],
        },
    }


# --------------------------------------------------------------------------- windows


def hanning_bias(sigma: float, fr: float, T: float) -> float:
    """Apparent decay rate (1/s) of one mode measured with a Hanning window on records of ``T`` s.

    The mode's FRF convolved with :func:`hanning_kernel` (white-noise force, H1, many
    averages), sampled every ``1/T`` Hz within ±10 lines of ``fr``, refitted by one mode.
    """
    nu, K = hanning_kernel(T, nfine=16, half_bins=4)
    f = fr + np.arange(-10, 11) / T
    wr = 2 * np.pi * fr
    wf = 2 * np.pi * (f[:, None] - nu[None])
    Hs = (1.0 / (wr**2 - wf**2 + 2j * sigma * wf)) @ K
    w = 2 * np.pi * f

    def res(th):
        m = 1.0 / ((2 * np.pi * th[0]) ** 2 - w**2 + 2j * th[1] * w)
        c = np.vdot(m, Hs) / np.vdot(m, m)
        return _realify((Hs - c * m)[:, None]).ravel() / np.abs(Hs).max()

    return float(least_squares(res, [fr, sigma], x_scale=[1.0, sigma]).x[1])


def hanning_table(T: float) -> tuple[np.ndarray, np.ndarray]:
    """True vs apparent decay rate under the Hanning leakage bias (monotone), for interpolation."""
    sig = np.geomspace(0.05, 400.0, 36)
    return sig, np.array([hanning_bias(x, 300.0, T) for x in sig])


def local_poles(f: np.ndarray, A: np.ndarray, fr: float, half: float = 3.0) -> np.ndarray:
    """Per-element natural frequency (Hz) of the mode near ``fr``, by a local linear (Levy) fit.

    On the lines within ``half`` Hz of ``fr``: ``A (Ω² + 2jσω) + ω² ψ = A ω²`` solved for
    real ``Ω², σ`` and complex ``ψ``, element by element. Returns (n_points,).
    """
    k = np.abs(f - fr) <= half
    w = 2 * np.pi * f[k]
    out = np.empty(A.shape[1])
    for j in range(A.shape[1]):  # a loop over elements; each is a 4-unknown least squares
        a = A[k, j]
        X = np.concatenate(
            [
                np.stack([a.real, -2 * a.imag * w, w**2, 0 * w], 1),
                np.stack([a.imag, 2 * a.real * w, 0 * w, w**2], 1),
            ]
        )
        y = np.concatenate([a.real * w**2, a.imag * w**2])
        sol = np.linalg.lstsq(X, y, rcond=None)[0]
        out[j] = np.sqrt(max(sol[0], 0.0)) / (2 * np.pi)
    return out


def reverse_prediction(f, Ah, fs, nodes, htab, tau, p_f) -> dict:
    """The shaker-column model, mass-normalised at H(2,2), predicts the hammer row H(3, j) = H(j, 3).

    Corrections, in turn: the fitted force gain; the shaker's Hanning leakage removed
    (σ through the inverse of ``hanning_table``) and the hammer's exponential window
    added (+1/τ); the attachment at point 2 removed (first order, the forward fit's
    stiffness and mass).
    """
    phi, ok = mass_normalise(fs, nodes, 2)
    cmp = (f >= CMP_BAND[0]) & (f <= CMP_BAND[1])
    fc, Ahc = f[cmp], Ah[cmp]
    wt = 1.0 / np.sqrt(np.mean(np.abs(Ahc) ** 2, axis=1))
    i2 = nodes.index(2)
    sig_true = np.interp(fs["sigma"], htab[1], htab[0])
    W2 = (2 * np.pi * fs["f"]) ** 2
    W2_free = W2 * (1 + p_f[0] * phi[:, i2] ** 2) - p_f[1] * phi[:, i2] ** 2

    def predict(sigma, w2):
        m = {"phi": phi, "f": np.sqrt(w2) / (2 * np.pi), "zeta": sigma / np.sqrt(w2), "sigma": sigma}
        return predict_column(m, fc, nodes, drive=3, fixed=3)

    def rel(pred):
        g = (
            np.real(np.vdot(pred * wt[:, None], Ahc * wt[:, None]))
            / np.linalg.norm(pred * wt[:, None]) ** 2
        )
        return float(
            np.linalg.norm(wt[:, None] * (Ahc - g * pred)) / np.linalg.norm(wt[:, None] * Ahc)
        ), float(g)

    out = {"modes_scalable": int(ok.sum()), "modes": int(ok.size), "band_hz": list(CMP_BAND)}
    for name, (sg, w2) in {
        "shaker model as fitted (gain fitted)": (fs["sigma"], W2),
        "+ Hanning leakage removed, exponential window added": (sig_true + 1 / tau, W2),
        "+ attachment at point 2 removed": (sig_true + 1 / tau, W2_free),
    }.items():
        m, g = rel(predict(sg, w2))
        out[name] = {"misfit": m, "gain": g}
    return out


def h32_peaks(f: np.ndarray, a: np.ndarray, b: np.ndarray, modes: np.ndarray) -> list[dict]:
    """Peak frequency and height of two measurements of one FRF near each mode (model-free).

    The peak of |A| within ±3 Hz of the mode, refined by a parabola through the largest
    line and its neighbours.
    """
    out = []
    for fr in modes:
        k = np.flatnonzero(np.abs(f - fr) <= 3)
        row = {"mode_hz": float(fr)}
        for name, x in (("hammer", a), ("shaker", b)):
            m = np.abs(x[k])
            i = int(np.clip(np.argmax(m), 1, m.size - 2))
            y0, y1, y2 = m[i - 1], m[i], m[i + 1]
            den = y0 - 2 * y1 + y2
            d = 0.5 * (y0 - y2) / den if den < 0 else 0.0
            row[f"{name}_peak_hz"] = float(f[k[i]] + d * (f[1] - f[0]))
            row[f"{name}_peak"] = float(y1 - 0.25 * (y0 - y2) * d)
        row["amplitude_ratio"] = row["shaker_peak"] / row["hammer_peak"]
        out.append(row)
    return out


def frequency_vs_point(f, Ah, As, model, fits, nodes) -> dict:
    """Does a mode's frequency depend on the roving point? (roving accelerometer vs roving hammer)."""
    fh = fits["hammer"]
    phi = model["phi"]
    s = nodes.index(3)
    rows = []
    for r, fr in enumerate(fh["f"]):
        if fh["zeta"][r] > 0.01 or np.min(np.abs(np.delete(fh["f"], r) - fr)) < 15:
            continue
        strong = np.abs(phi[r]) > 0.3 * np.abs(phi[r]).max()
        fh_j, fs_j = local_poles(f, Ah, fr)[strong], local_poles(f, As, fr)[strong]
        x = phi[r, strong] ** 2 - phi[r, s] ** 2
        # f_j^2 = Omega^2 (1 - m_a (phi_j^2 - phi_3^2)): slope of f_j^2 / mean on x is -m_a
        X = np.stack([np.ones_like(x), x], 1)
        c = np.linalg.lstsq(X, fs_j**2 / np.mean(fs_j**2), rcond=None)[0]
        ch = np.linalg.lstsq(X, fh_j**2 / np.mean(fh_j**2), rcond=None)[0]
        rows.append(
            {
                "f_hz": float(fr),
                "n_points": int(strong.sum()),
                "hammer_row_spread_hz": float(np.std(fh_j)),
                "shaker_column_spread_hz": float(np.std(fs_j)),
                "accelerometer_mass_from_shaker_kg": float(-c[1]),
                "same_regression_on_hammer_row_kg": float(-ch[1]),
                "corr_shaker_f_vs_phi2": float(np.corrcoef(x, fs_j)[0, 1]) if x.std() > 0 else None,
            }
        )
    return {
        "modes": rows,
        "method": "local Levy fit per element within 3 Hz of the mode; modes with "
        "zeta < 1 % and no neighbour within 15 Hz; points with |phi| > 30 % of the mode's max",
    }


# --------------------------------------------------------------------------- main


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--quick", action="store_true", help="fewer optimiser iterations")
    ap.add_argument("--data", type=Path, default=None, help="the ufsc-beam folder")
    args = ap.parse_args(argv)
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    data = find_data(args.data)
    nfev = 15 if args.quick else 60
    res: dict = {
        "data": "/".join(data.parts[-3:]),
        "attribution": ATTRIBUTION,
        "band_hz": list(BAND),
        "quick": bool(args.quick),
        "convention": "exp(+jwt); accelerance A = -w^2 H (m/s^2/N)",
    }

    # ---- 1. read, units, signs, header differences
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bd.BayesDSMWarning)
        ham = bio.read(data / "hammer")  # labels applied (directions="global")
        sh = bio.read(data / "shaker")
        sh_raw = bio.read(data / "shaker", directions="as_measured")
    res["reading"] = {
        "hammer": {"n_files": len(ham), "applied": ham[0].metadata["applied"], "notes": ham[0].notes},
        "shaker": {
            "n_files": len(sh),
            "applied": next(r for r in sh if r.response.node == 2).metadata["applied"],
            "notes": next(r for r in sh if r.response.node == 2).notes,
        },
        "header_differences_H32": header_table(ham, sh),
    }
    f, Ah, nodes_h = stack(ham, "reference")  # row 3: Ah[:, j] = A(3, nodes_h[j])
    _, As_lab, nodes_s = stack(sh, "response")  # column 2 with the labels applied
    _, As_raw, _ = stack(sh_raw, "response")  # as exported
    assert nodes_h == nodes_s, "the row and the column must share their points"
    nodes = nodes_h
    w = 2 * np.pi * f
    i2, i3 = nodes.index(2), nodes.index(3)

    # ---- 2. direction signs: the evidence
    passive = {
        "hammer_H33_as_exported": float(np.mean(Ah[:, i3].imag > 0)),
        "shaker_H22_as_exported": float(np.mean(As_raw[:, i2].imag > 0)),
        "shaker_H22_labels_applied": float(np.mean(As_lab[:, i2].imag > 0)),
    }
    r_lab = complex(np.vdot(As_lab[:, i3], Ah[:, i2]) / np.vdot(As_lab[:, i3], As_lab[:, i3]))
    # corrected: shaker reference (force cell) sign -Z instead of the labelled +Z, response
    # labels kept (2: -Z, others +Z): the whole labelled column changes sign
    ref_fix = -1.0
    As = ref_fix * As_lab
    fits = {}
    f0h, f0s = peaks(f, Ah), peaks(f, As)
    fits["hammer"] = fit_modes(f, Ah, f0h, nfev)
    fits["shaker"] = fit_modes(f, As, f0s, nfev)
    fh, fs = fits["hammer"], fits["shaker"]
    # pair modes of the two tests by frequency
    pairs = [(a, int(np.argmin(np.abs(fs["f"] - fa)))) for a, fa in enumerate(fh["f"])]
    pairs = [(a, b) for a, b in pairs if abs(fs["f"][b] - fh["f"][a]) < 0.03 * fh["f"][a] + 1]
    sign_rows = []
    for a, b in pairs:
        sign_rows.append(
            {
                "f_hammer_hz": float(fh["f"][a]),
                "f_shaker_hz": float(fs["f"][b]),
                "hammer_psi32_over_psi33": float(fh["psi"][a, i2] / fh["psi"][a, i3]),
                "shaker_psi32_over_psi22_labels": float(fs["psi"][b, i3] / fs["psi"][b, i2]),
                "psi32_hammer_over_shaker_labels": float(
                    fh["psi"][a, i2] / (fs["psi"][b, i3] / ref_fix)
                ),
            }
        )
    strong = [r for r in sign_rows if r["f_hammer_hz"] < 300]
    res["signs"] = {
        "driving_point_passive_fraction": passive,
        "H32_hammer_over_shaker_labels_lsq": [r_lab.real, r_lab.imag],
        "H32_hammer_over_shaker_corrected_lsq": [(-r_lab).real, (-r_lab).imag],
        "modal_constants_per_mode": sign_rows,
        "low_modes_same_sign_32_33_hammer": int(sum(r["hammer_psi32_over_psi33"] > 0 for r in strong)),
        "low_modes_same_sign_32_22_shaker_labels": int(
            sum(r["shaker_psi32_over_psi22_labels"] > 0 for r in strong)
        ),
        "n_low_modes": len(strong),
        "correction": "shaker reference (force cell at point 2) read as -Z instead of the labelled +Z; "
        "response labels kept (2: -Z, others +Z): H(2,2) x +1 (as exported), H(j,2) x -1",
    }

    # ---- 3. fits and the cross-prediction
    for name, fit in fits.items():
        res.setdefault("fits", {})[name] = {
            "f_hz": fit["f"].tolist(),
            "zeta": fit["zeta"].tolist(),
            "sigma_per_s": fit["sigma"].tolist(),
            "rel_residual": fit["rel_residual"],
            "nfev": fit["nfev"],
            "n_modes": int(fit["f"].size),
            "initial_peaks_hz": (f0h if name == "hammer" else f0s).tolist(),
        }
    phi, ok = mass_normalise(fh, nodes, 3)
    model = {"phi": phi, "f": fh["f"], "zeta": fh["zeta"], "sigma": fh["sigma"]}
    wt_s = fs["weights"]
    acq = next(r for r in ham if r.reference.node == 2).acquisition
    T = 1.0 / acq.resolution_hz
    tau = acq.response_window.parameters["exponent_percent"] / 100.0 * T
    T_sh = 1.0 / next(r for r in sh if r.response.node == 3).acquisition.resolution_hz
    htab = hanning_table(T_sh)
    cmp = (f >= CMP_BAND[0]) & (f <= CMP_BAND[1])
    fc, Asc, wtc = f[cmp], As[cmp], wt_s[cmp]
    scale = np.linalg.norm(_realify(wtc[:, None] * Asc))

    def misfit(pred, data=Asc):
        return float(np.linalg.norm(_realify(wtc[:, None] * (data - pred))) / scale)

    def pred(p, hann=True):
        return predict_column(
            model,
            fc,
            nodes,
            drive=2,
            fixed=3,
            hanning=htab if hann else None,
            **dict(zip(P_KEYS, p, strict=True)),
        )

    steps = {}
    base = pred([0, 0, 0, 0, 1, 0], hann=False)
    steps["0 hammer model, shaker labels as written"] = misfit(base, ref_fix * Asc)
    steps["1 + shaker reference sign -Z"] = misfit(base)
    g = float(
        np.real(np.vdot(base * wtc[:, None], Asc * wtc[:, None]))
        / np.linalg.norm(base * wtc[:, None]) ** 2
    )
    steps["2 + force gain (least squares)"] = misfit(g * base)
    steps[f"3 + hammer exponential window removed (header: tau = {tau:g} s)"] = misfit(
        pred([0, 0, 0, 0, g, 1 / tau], False)
    )
    steps[f"4 + shaker Hanning leakage (header: T = {T_sh:g} s)"] = misfit(
        pred([0, 0, 0, 0, g, 1 / tau])
    )
    xs = np.array([1e-3, 1e3, 1.0, 1e-3, 0.1, 0.3])
    lo, hi = [-0.1, -1e5, 0.0, 0.0, 0.3, -5.0], [0.5, 1e6, 200.0, 0.05, 3.0, 5.0]
    fit_mkg = least_squares(
        lambda p: _realify(wtc[:, None] * (Asc - pred(np.r_[p, 1 / tau]))).ravel(),
        [0.0, 0.0, 0.1, 1e-3, g],
        bounds=(lo[:5], hi[:5]),
        x_scale=xs[:5],
        max_nfev=nfev,
    )
    p_m = np.r_[fit_mkg.x, 1 / tau]
    steps[
        "5 + attachment at point 2 (mass, stiffness, damping) and roving accelerometer mass, fitted"
    ] = misfit(pred(p_m))
    fit_all = least_squares(
        lambda p: _realify(wtc[:, None] * (Asc - pred(p))).ravel(),
        p_m,
        bounds=(lo, hi),
        x_scale=xs,
        max_nfev=nfev,
    )
    p_f = fit_all.x
    steps["6 + window shift fitted instead of the header's"] = misfit(pred(p_f))
    # the same chain without the sign fix: how much of the misfit the labels alone cause
    res["cross_prediction"] = {
        "what": "hammer-row modal model, mass-normalised at H(3,3), predicts the 30 shaker FRFs H(j,2); "
        f"weighted relative misfit (weight 1/RMS|A| per line) on {CMP_BAND[0]:g}-{CMP_BAND[1]:g} Hz",
        "band_hz": list(CMP_BAND),
        "modes_scalable": int(ok.sum()),
        "modes": int(ok.size),
        "steps": steps,
        "force_gain_step2": g,
        "fit_attachment": dict(zip(P_NAMES, map(float, p_m), strict=True)),
        "fit_all": dict(zip(P_NAMES, map(float, p_f), strict=True)),
        "window": {
            "tau_s": tau,
            "record_s": T,
            "expected_shift_per_s": 1.0 / tau,
            "reading": "Testlab 'Window exponent 100 %' read as tau = 100 % of the record length",
        },
        "hanning_record_s": T_sh,
    }
    res["cross_prediction"]["loeo"] = loeo_chain(
        Asc,
        wtc,
        pred,
        lambda p: predict_column_jac(model, fc, nodes, p, drive=2, fixed=3, hanning=htab),
        list(steps),
        sign=ref_fix,
        tau=tau,
        start=np.array([0.0, 0.0, 0.1, 1e-3, g]),
        optima={"5": p_m[:5], "6": p_f},
        bounds=(lo, hi),
        x_scale=xs,
        nfev=nfev,
    )
    j32 = i3
    best = pred(p_f)
    res["H32_peaks"] = h32_peaks(f, Ah[:, i2], As[:, i3], fh["f"])
    res["cross_prediction"]["H32_misfit"] = {
        "hammer model (signs fixed)": misfit(base[:, [j32]], Asc[:, [j32]])
        * scale
        / np.linalg.norm(_realify(wtc[:, None] * Asc[:, [j32]])),
        "extended model": misfit(best[:, [j32]], Asc[:, [j32]])
        * scale
        / np.linalg.norm(_realify(wtc[:, None] * Asc[:, [j32]])),
        "hammer measurement": misfit(Ah[cmp][:, [i2]], Asc[:, [j32]])
        * scale
        / np.linalg.norm(_realify(wtc[:, None] * Asc[:, [j32]])),
    }
    res["cross_prediction"]["per_element_misfit"] = {
        str(n): {
            "base": float(
                np.linalg.norm(wtc * (Asc[:, j] - g * base[:, j])) / np.linalg.norm(wtc * Asc[:, j])
            ),
            "extended": float(
                np.linalg.norm(wtc * (Asc[:, j] - best[:, j])) / np.linalg.norm(wtc * Asc[:, j])
            ),
        }
        for j, n in enumerate(nodes)
    }
    m_s, k_s, m_a = p_f[0], p_f[1], p_f[3]
    shaker_only = [float(x) for x in fs["f"] if np.min(np.abs(fh["f"] - x)) > 0.03 * x + 1]
    res["shaker_only_modes_hz"] = shaker_only
    res["hammer_phi3_at_shaker_only_modes"] = (
        "modes with a node near point 3 are invisible in the hammer row"
    )

    res["hanning_floor_per_s"] = float(htab[1][0])
    res["reverse_prediction"] = reverse_prediction(f, Ah, fs, nodes, htab, tau, p_f)
    res["frequency_vs_point"] = frequency_vs_point(f, Ah, As, model, fits, nodes)

    # ---- 4. causes, per mode: frequency shifts, damping, expected effects
    per_mode = []
    for a, b in pairs:
        if not ok[a]:
            continue
        ph2, ph3 = phi[a, i2], phi[a, i3]
        # first-order shift from the shaker at 2 and from moving the accelerometer off 3
        # (for the element H(j,2) the accelerometer sits at j; the pole of the whole
        # column is taken at its mean, j averaged over the points: see the report)
        sig_h, sig_s = fh["sigma"][a], fs["sigma"][b]
        per_mode.append(
            {
                "f_hammer_hz": float(fh["f"][a]),
                "f_shaker_hz": float(fs["f"][b]),
                "shift_observed_percent": float(100 * (fs["f"][b] / fh["f"][a] - 1)),
                "shift_attachment_predicted_percent": float(
                    50
                    * (
                        k_s * ph2**2 / (2 * np.pi * fh["f"][a]) ** 2
                        - m_s * ph2**2
                        - m_a * (np.mean(phi[a] ** 2) - ph3**2)
                    )
                ),
                "zeta_hammer": float(fh["zeta"][a]),
                "zeta_shaker": float(fs["zeta"][b]),
                "sigma_hammer": float(sig_h),
                "sigma_shaker": float(sig_s),
                "zeta_hammer_window_removed": float((sig_h - 1 / tau) / (2 * np.pi * fh["f"][a])),
                "delta_zeta_window_expected": float(1 / tau / (2 * np.pi * fh["f"][a])),
                "sigma_shaker_hanning_expected": float(
                    np.interp(max(sig_h - 1 / tau, htab[0][0]), *htab)
                ),
                "sigma_shaker_hanning_removed": float(np.interp(sig_s, htab[1], htab[0])),
            }
        )
    res["per_mode"] = per_mode
    # the window shift the poles ask for: hammer sigma - d, through the Hanning model, vs shaker sigma
    sh_sig = np.array([m["sigma_hammer"] for m in per_mode])
    ss_sig = np.array([m["sigma_shaker"] for m in per_mode])
    sel = np.array([m["f_hammer_hz"] for m in per_mode]) < CMP_BAND[1]
    grid = np.linspace(-3.0, 4.0, 141)

    def log_rms(dd):
        return float(
            np.sqrt(
                np.mean(np.log(np.interp(np.maximum(sh_sig - dd, htab[0][0]), *htab) / ss_sig)[sel] ** 2)
            )
        )

    errs = np.array([log_rms(dd) for dd in grid])
    res["window_from_poles"] = {
        "method": "shift d minimising the RMS log ratio of Hanning(sigma_hammer - d) to "
        "sigma_shaker over the paired "
        f"modes below {CMP_BAND[1]:g} Hz",
        "best_shift_per_s": float(grid[np.argmin(errs)]),
        "rms_log_error_best": float(errs.min()),
        "rms_log_error_header_shift": log_rms(1.0 / tau),
        "rms_log_error_no_shift": log_rms(0.0),
        "rms_log_error_no_hanning_no_shift": float(np.sqrt(np.mean(np.log(sh_sig / ss_sig)[sel] ** 2))),
    }

    # ---- 5. DSM on the 2 x 2 matrix of points {2, 3}
    res["dsm_2x2"] = dsm_2x2(ham, sh, sh_raw, model, nodes, w, f)

    # ---- 6. the Bayesian chain, where the package has it
    res["phi2_over_phi3_first_modes"] = [float(x) for x in phi[:2, i2] / phi[:2, i3]]
    res["chain"] = bayes_chain(square_sets(ham, sh, model, nodes, tau, fh["rel_residual"]), args.quick)

    plots(out, f, Ah, As, As_lab, nodes, model, p_f, g, htab, res, tau)
    (out / "ufsc_beam.json").write_text(json.dumps(res, indent=2, default=float))
    (out / "ufsc_beam.md").write_text(report(res))
    return res


def _flipped(records: list, factor: float, why: str) -> list:
    """Copies of ``records`` with ``H`` multiplied by ``factor`` (recorded in metadata)."""
    from dataclasses import replace

    out = []
    for r in records:
        md = dict(r.metadata)
        md["applied"] = [*md.get("applied", []), f"x {factor:+g}: {why}"]
        out.append(replace(r, H=factor * r.H, metadata=md))
    return out


def _dsm_summary(H: np.ndarray, f: np.ndarray) -> dict:
    out = {}
    for name, (lo, hi) in (("1-800 Hz", BAND), ("1-100 Hz", (1.0, 100.0))):
        k = (f >= lo) & (f <= hi)
        r = bd.dsm(H[k], f[k], kind="accelerance")
        Ls = 0.5 * (r.L + np.swapaxes(r.L, -1, -2))
        ev = np.linalg.eigvalsh(Ls)
        sv = np.linalg.svd(H[k], compute_uv=False)
        out[name] = {
            "lines": int(k.sum()),
            "fraction_lines_L_not_psd": float(np.mean(ev[:, 0] < 0)),
            "C_Ns_per_m": r.C.tolist(),
            "C_eigenvalues": np.linalg.eigvalsh(0.5 * (r.C + r.C.T)).tolist(),
            "K_N_per_m": r.K.tolist(),
            "M_kg": r.M.tolist(),
            "median_condition_H": float(np.median(sv[:, 0] / sv[:, -1])),
        }
    return out


def dsm_2x2(ham, sh, sh_raw, model, nodes, w, f) -> dict:
    """``bayesdsm.dsm`` on H of points {2, 3}: measured mix (two sign readings) and the model's."""
    out = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bd.BayesDSMWarning)
        sh_fix = _flipped(sh, -1.0, "shaker reference sign -Z (evidence in ufsc_beam.md)")
        for name, recs in (
            ("measured, labels as written", ham + sh),
            ("measured, shaker reference sign corrected", ham + sh_fix),
        ):
            data = bio.assemble(
                recs, rows=[2, 3], cols=[2, 3], reciprocity=True, duplicates="first", band=BAND
            )
            out[name] = {
                "elements": {
                    f"H({e['row']},{e['col']})": f"{e['via']}: {Path(e['source']).parent.name}/"
                    f"{Path(e['source']).name}"
                    for e in data.metadata["elements"]
                },
                **_dsm_summary(data.H, data.freqs),
            }
            if name.startswith("measured, labels"):
                out["header_differences"] = data.metadata["differences"]
    idx = np.array([nodes.index(2), nodes.index(3)])
    Hm = -(w**2)[:, None, None] * receptance(model["phi"], model["f"], model["zeta"], w, idx, idx)
    out["hammer modal model (consistent, passive by construction)"] = _dsm_summary(Hm, f)
    return out


#: Band of the Bayesian identification on {2, 3}: the first two modes (17, 69 Hz), where a
#: 2-dof reduced model can hold.
ID_BAND = (1.0, 100.0)
#: ``identify`` is run below ``diagnose``'s limiting frequency when that keeps at least the
#: first mode (17 Hz) and a few lines above it.
MIN_ID_BAND_HZ = 25.0


def _idn_summary(idn, name: str = "C") -> dict:
    lo, hi = idn.interval(name, 0.9)
    out = {
        "mean": np.asarray(idn.mean(name)).tolist(),
        "lo90": np.asarray(lo).tolist(),
        "hi90": np.asarray(hi).tolist(),
        "converged": bool(idn.converged),
        "rhat_max": float(idn.rhat_max),
        "ess_min": float(idn.ess_min),
        "eig_halves": _eig_halves(idn, name),
    }
    try:
        import arviz as az

        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            loo = az.loo(idn.idata)
        if caught:
            out["elpd_warnings"] = sorted({str(w.message)[:90] for w in caught})
        out["elpd_loo"] = float(loo.elpd)
        out["elpd_loo_se"] = float(loo.se)
    except Exception as exc:  # noqa: BLE001 - ELPD is reported where ArviZ can compute it
        out["elpd_error"] = f"{type(exc).__name__}: {exc}"
    return out


def _eig_halves(idn, name: str = "C") -> dict:
    """Eigenvalues of ``name`` (median, 5 %, 95 %) in the first and second half of the kept draws.

    Which combination the data bound: on a chain that has not converged, a stable
    smallest eigenvalue with a growing largest one says that the damping of the points'
    common motion is determined and that of their difference is not (walkers drifting
    along an unbounded direction of the flat prior). Draws are pooled walker-major, so
    each chain is reshaped to (walker, step) before it is split in time.
    """
    a = idn.idata["posterior"][name].values  # (chain, walker-major draw, n, n)
    W = int(idn.idata.attrs["n_walkers"])
    n_t = a.shape[1] // W
    ev = np.linalg.eigvalsh(a[:, : W * n_t].reshape(a.shape[0], W, n_t, *a.shape[2:]))
    out = {}
    for half, sl in (("first", slice(0, n_t // 2)), ("second", slice(n_t // 2, n_t))):
        e = ev[:, :, sl].reshape(-1, ev.shape[-1])
        out[half] = {
            "smallest": np.quantile(e[:, 0], [0.5, 0.05, 0.95]).tolist(),
            "largest": np.quantile(e[:, -1], [0.5, 0.05, 0.95]).tolist(),
        }
    return out


def _eig_line(set_name: str, step: str, r: dict) -> str:
    """One report line on a non-converged run: what is stable, what drifts."""
    h = r["eig_halves"]

    def q(x):
        return f"{x[0]:.3g} [{x[1]:.3g}, {x[2]:.3g}]"

    verdict = []
    for which in ("smallest", "largest"):
        ratio = h["second"][which][0] / h["first"][which][0]
        state = "stable" if 0.8 <= ratio <= 1.25 else f"moves by x{ratio:.2g}"
        verdict.append(f"{which} {q(h['first'][which])} → {q(h['second'][which])} ({state})")
    return (
        f"- {set_name}, `{step}` (not converged): eigenvalues of C, median [5 %, 95 %], "
        "first → second half of the kept draws: " + "; ".join(verdict) + "."
    )


def square_sets(ham, sh, model, nodes, tau, fit_residual) -> dict:
    """Square 2 x 2 matrices of points {2, 3} on ``ID_BAND``: (H, freqs, noise, what)."""
    out = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bd.BayesDSMWarning)
        sh_fix = _flipped(sh, -1.0, "shaker reference sign -Z (evidence in ufsc_beam.md)")
        for name, recs in (
            ("measured mix, labels as written", ham + sh),
            ("measured mix, shaker reference sign corrected", ham + sh_fix),
        ):
            d = bio.assemble(
                recs, rows=[2, 3], cols=[2, 3], reciprocity=True, duplicates="first", band=ID_BAND
            )
            out[name] = (
                d.H,
                d.freqs,
                None,
                "H(2,2) shaker; H(3,3), H(3,2) hammer; H(2,3) by reciprocity",
            )
    f = d.freqs
    w = 2 * np.pi * f
    idx = np.array([nodes.index(2), nodes.index(3)])
    for name, shift in (
        ("hammer row model (as measured, window in)", 0.0),
        ("hammer row model, exponential window removed", 1.0 / tau),
    ):
        m = dict(model, sigma=model["sigma"] - shift)
        m["zeta"] = m["sigma"] / (2 * np.pi * m["f"])
        Hm = -(w**2)[:, None, None] * receptance(m["phi"], m["f"], m["zeta"], w, idx, idx)
        out[name] = (
            Hm,
            f,
            fit_residual,
            "all four elements from the mass-normalised hammer-row model; "
            f"noise: its fit residual, relative {fit_residual:.3f}",
        )
    return out


#: The chain's steps on each square set: (step, function, likelihood, damping model).
CHAIN = (
    ("advise_dofs", "advise_dofs", None, None),
    ("diagnose", "diagnose", None, None),
    ("identify dsm viscous", "identify", "dsm", "viscous"),
    ("identify dsm viscous+structural", "identify", "dsm", "viscous+structural"),
    ("identify frf viscous", "identify", "frf", "viscous"),
    ("criticize", "criticize", None, None),
)


def _call(fn: str, lik, model, H, f, noise, dofs, sampler):
    sub = H[:, dofs][:, :, dofs]
    if fn == "advise_dofs":
        return bd.advise_dofs(H, f, kind="accelerance", noise=noise)
    if fn == "diagnose":
        return bd.diagnose(sub, f, kind="accelerance", noise=noise)
    if fn == "identify":
        return bd.identify(
            sub, f, kind="accelerance", likelihood=lik, model=model, noise=noise, seed=1, **sampler
        )
    return bd.criticize(sub, f, kind="accelerance", noise=noise, seed=1)


def bayes_chain(sets: dict, quick: bool) -> dict:
    """``advise_dofs``, ``diagnose``, ``identify``, ``criticize`` on each square set, where present."""
    have = {name: hasattr(bd, name) for name in ("advise_dofs", "diagnose", "identify", "criticize")}
    out: dict = {
        "available": have,
        "ran": [],
        "skipped": [k for k, v in have.items() if not v],
        "band_hz": list(ID_BAND),
        "sets": {},
    }
    sampler = {"max_steps": 1000 if quick else 4000}
    for set_name, (H, f, noise, what) in sets.items():
        rec: dict = {"what": what}
        dofs = (0, 1)
        keep = np.ones(f.size, dtype=bool)
        for name, fn, lik, model in CHAIN:
            if not have[fn]:
                continue
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", bd.BayesDSMWarning)
                    if fn in ("advise_dofs", "diagnose"):
                        r = _call(fn, lik, model, H, f, noise, dofs, sampler)
                    else:
                        r = _call(fn, lik, model, H[keep], f[keep], noise, dofs, sampler)
            except Exception as exc:  # noqa: BLE001 - a study reports what failed and carries on
                rec[name] = {"error": f"{type(exc).__name__}: {exc}"}
                continue
            if fn == "advise_dofs":
                dofs = tuple(r.ranking[0].dofs)
                rec[name] = {
                    "best": [[2, 3][k] for k in dofs],
                    "predicted_error": float(r.ranking[0].predicted_error),
                }
            elif fn == "diagnose":
                lim = r.limiting_frequency
                if lim is not None and lim >= MIN_ID_BAND_HZ:
                    keep = f <= lim  # the DSM model holds below the limiting frequency
                rec["identify_band_hz"] = [float(f[keep][0]), float(f[keep][-1])]
                rec[name] = {
                    "ill_conditioned": bool(r.ill_conditioned),
                    "limiting_frequency": r.limiting_frequency,
                    "flags": [
                        {
                            "kind": x.kind,
                            "message": x.message,
                            "band": None if x.band is None else [float(b) for b in x.band],
                        }
                        for x in r.flags
                    ],
                }
            elif fn == "criticize":
                rec[name] = {
                    "cause": r.cause,
                    "findings": [
                        {
                            "effect": x.effect,
                            "delta_elpd": float(x.delta_elpd),
                            "delta_elpd_se": float(x.delta_elpd_se),
                            "estimate": {k: float(v) for k, v in x.estimate.items()},
                        }
                        for x in r.findings
                    ],
                }
            else:
                rec[name] = _idn_summary(r)
            if name not in out["ran"]:
                out["ran"].append(name)
        out["sets"][set_name] = rec
    return out


# --------------------------------------------------------------------------- plots


def _save(fig: Figure, path: Path) -> str:
    """Write a PNG under ``DIR/ufsc_beam/`` (the report links ``ufsc_beam/<name>``)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    return f"{path.parent.name}/{path.name}"


def plots(out, f, Ah, As, As_lab, nodes, model, p_f, g, htab, res, tau) -> None:
    i2, i3 = nodes.index(2), nodes.index(3)
    files = {}
    fig = Figure(figsize=(8, 5.2), layout="constrained")
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    ax1.semilogy(f, np.abs(Ah[:, i2]), lw=0.9, label="hammer H(3,2)")
    ax1.semilogy(f, np.abs(As[:, i3]), lw=0.9, alpha=0.8, label="shaker H(3,2)")
    ax1.set_ylabel("|A| (m/s²/N)")
    ax1.legend(fontsize=8)
    ax2.plot(f, Ah[:, i2].imag, lw=0.9, label="hammer")
    ax2.plot(f, As_lab[:, i3].imag, lw=0.9, alpha=0.8, label="shaker, labels as written")
    ax2.plot(f, As[:, i3].imag, lw=0.7, ls="--", label="shaker, reference sign corrected")
    ax2.set_xlim(1, 300)
    ax2.set_ylabel("Imag A")
    ax2.set_xlabel("frequency (Hz)")
    ax2.legend(fontsize=7)
    fig.suptitle("H(3,2) measured by both tests (accelerance)", fontsize=10)
    files["H32"] = _save(fig, out / "ufsc_beam" / "ufsc_H32.png")

    base_lab = predict_column(model, f, nodes, drive=2, fixed=3, gain=g)
    ext = predict_column(
        model, f, nodes, drive=2, fixed=3, hanning=htab, **dict(zip(P_KEYS, p_f, strict=True))
    )
    show = [nodes.index(n) for n in (2, 3, 10, 25)]
    fig = Figure(figsize=(9, 6), layout="constrained")
    axes = fig.subplots(len(show), 1, sharex=True)
    for ax, j in zip(axes, show, strict=True):
        ax.semilogy(f, np.abs(As[:, j]), "k", lw=0.9, label="shaker measured")
        ax.semilogy(f, np.abs(base_lab[:, j]), lw=0.8, label="hammer model (signs, gain)")
        ax.semilogy(f, np.abs(ext[:, j]), lw=0.8, ls="--", label="extended model")
        ax.set_ylabel(f"|A({nodes[j]},2)|", fontsize=8)
        for lo, hi in ((f[0], CMP_BAND[0]), (CMP_BAND[1], f[-1])):
            ax.axvspan(lo, hi, color="0.9", zorder=0)
    axes[0].legend(fontsize=7, ncol=3)
    axes[-1].set_xlabel("frequency (Hz)")
    fig.suptitle("shaker column predicted from the hammer row", fontsize=10)
    files["cross"] = _save(fig, out / "ufsc_beam" / "ufsc_cross_prediction.png")

    pm = res["per_mode"]
    fig = Figure(figsize=(9, 3.6), layout="constrained")
    ax1, ax2 = fig.subplots(1, 2)
    fh = [m["f_hammer_hz"] for m in pm]
    ax1.plot(fh, [m["shift_observed_percent"] for m in pm], "o", label="observed (shaker vs hammer)")
    ax1.plot(
        fh, [m["shift_attachment_predicted_percent"] for m in pm], "x", label="attachment model (fitted)"
    )
    ax1.axhline(0, color="0.6", lw=0.6)
    ax1.set_xlabel("mode frequency (Hz)")
    ax1.set_ylabel("frequency shift (%)")
    ax1.legend(fontsize=7)
    ax2.semilogy(fh, [100 * m["zeta_hammer"] for m in pm], "o", label="hammer")
    ax2.semilogy(
        fh,
        [100 * max(m["zeta_hammer_window_removed"], 1e-4) for m in pm],
        "s",
        mfc="none",
        label=f"hammer, window removed (τ={tau:g} s)",
    )
    ax2.semilogy(fh, [100 * m["zeta_shaker"] for m in pm], "^", label="shaker")
    hb = [
        (m["f_hammer_hz"], 100 * m["sigma_shaker_hanning_expected"] / (2 * np.pi * m["f_hammer_hz"]))
        for m in pm
        if m["sigma_shaker_hanning_expected"] is not None
    ]
    if hb:
        ax2.semilogy(*zip(*hb, strict=True), "v", mfc="none", label="shaker expected (Hanning bias)")
    ax2.set_xlabel("mode frequency (Hz)")
    ax2.set_ylabel("ζ (%)")
    ax2.legend(fontsize=7)
    files["modes"] = _save(fig, out / "ufsc_beam" / "ufsc_modes.png")
    res["plots"] = files


# --------------------------------------------------------------------------- report


def _fmt(x: object, nd: int = 3) -> str:
    if isinstance(x, float):
        return f"{x:.{nd}g}"
    if isinstance(x, dict) and "type" in x:
        return f"{x['type']} {x.get('parameters', {})}"
    return str(x)


def _bounded(x: float) -> str:
    """A fitted value, or "0 (at its bound)" for one the optimiser pinned at zero."""
    return "0 (at its bound)" if abs(x) < 1e-9 else f"{x:.3g}"


def _damping_finding(res: dict) -> list[str]:
    sets = res["chain"].get("sets", {})
    mix = sets.get("measured mix, shaker reference sign corrected", {}).get("identify dsm viscous", {})
    a = sets.get("hammer row model (as measured, window in)", {}).get("identify dsm viscous", {})
    b = sets.get("hammer row model, exponential window removed", {}).get("identify dsm viscous", {})
    if not all("mean" in x for x in (mix, a, b)):
        return [
            "8. **Identified damping with intervals**: not available in this version of the package "
            "(see §6)."
        ]

    def cell(r, i, j):
        return f"{r['mean'][i][j]:.3g} [{r['lo90'][i][j]:.3g}, {r['hi90'][i][j]:.3g}]"

    r0, r1 = res["phi2_over_phi3_first_modes"]
    return [
        "8. **Identified damping on {2, 3}** (`identify`, dsm likelihood, 90 % intervals, N s/m; "
        "bands in §6): the measured square set mixes the tests and is not passive — "
        f"C(2,2) = {cell(mix, 0, 0)} even with the signs corrected. The hammer-row model's set gives "
        f"C(3,3) = {cell(a, 1, 1)}, C(2,3) = {cell(a, 0, 1)}; removing the exponential window changes "
        f"them to {cell(b, 1, 1)} and {cell(b, 0, 1)}. Points 2 and 3 are 5 cm apart near the end: "
        "the 2 × 2 set is ill-conditioned (`diagnose`) and the intervals are wide. The FRF "
        f"likelihood: {_frf_verdict(res)} Its first two mode shapes at points 2 and 3 are "
        f"nearly parallel (φ(2)/φ(3) = {r0:.3f} and {r1:.3f}): a 2-dof M, K, C represents the two "
        "modes exactly (`tests/test_posterior.py` builds this set and recovers C), but at the "
        f"noise declared here ({100 * res['fits']['hammer']['rel_residual']:.0f} % of |H|, the "
        "hammer fit's relative residual) the data do not bound M, K and C along the "
        "difference of the two points, and under the flat prior the walkers drift along it"
        f"{_common_mode(res)}. "
        "(An earlier version refused these sets: its start clipped the small eigenvalues of "
        "this ill-conditioned M to 1e-3 of the largest.)",
    ]


def _common_mode(res: dict) -> str:
    """What the non-converged FRF runs on the model sets still bound (from ``_eig_halves``)."""
    bits = []
    for name, label in (
        ("hammer row model (as measured, window in)", "window in"),
        ("hammer row model, exponential window removed", "window removed"),
    ):
        r = res["chain"].get("sets", {}).get(name, {}).get("identify frf viscous", {})
        if "eig_halves" not in r or r["converged"]:
            continue
        a, b = r["eig_halves"]["first"], r["eig_halves"]["second"]
        bits.append(
            f"{label}: smallest {b['smallest'][0]:.3g} [{b['smallest'][1]:.3g}, "
            f"{b['smallest'][2]:.3g}] N s/m (first half of the draws {a['smallest'][0]:.3g}), "
            f"largest x{b['largest'][0] / a['largest'][0]:.2g} between the halves"
        )
    if not bits:
        return ""
    return (
        " — what the draws of the model sets do bound is the smallest eigenvalue of C, the "
        "damping of the points' common motion (second half of the draws, median [5 %, 95 %]; "
        + "; ".join(bits)
        + ")"
    )


def _frf_verdict(res: dict) -> str:
    """One sentence on what the FRF-likelihood runs of §6 gave."""
    runs = {
        name: rec.get("identify frf viscous", {}) for name, rec in res["chain"].get("sets", {}).items()
    }
    bits = []
    for name, r in runs.items():
        if "error" in r:
            bits.append(f"{name}: refused ({r['error'].split(':')[1].split(',')[0].strip()})")
        elif r:
            ok = "converged" if r["converged"] else f"not converged (R-hat {r['rhat_max']:.3g})"
            bits.append(f"{name}: {ok}")
    return "; ".join(bits) + "."


def findings(res: dict) -> list[str]:
    """The summary: each cause, its evidence and what modelling it gains."""
    cp, s, wp = res["cross_prediction"], res["signs"], res["window_from_poles"]
    st = list(cp["steps"].values())
    pm = res["per_mode"]
    fa, fv = cp["fit_all"], res["frequency_vs_point"]["modes"]
    good = [m for m in fv if max(m["hammer_row_spread_hz"], m["shaker_column_spread_hz"]) < 0.5]
    ma = np.array([1000 * m["accelerometer_mass_from_shaker_kg"] for m in good])
    mh = np.array([1000 * m["same_regression_on_hammer_row_kg"] for m in good])
    low = [m for m in pm if m["f_hammer_hz"] < 100]
    rv = [v["misfit"] for v in res["reverse_prediction"].values() if isinstance(v, dict)]
    rv0, rv1 = rv[0], rv[1]
    pk = [m["amplitude_ratio"] for m in res["H32_peaks"] if m["mode_hz"] < CMP_BAND[1]]
    lo = list(cp["loeo"]["steps"].values())  # steps 0-6, 4B, 5B
    wr = cp["loeo"]["window_readings"]

    def dl(i: int) -> str:
        return f"ΔELPD {_pm(lo[i]['delta_previous'], lo[i]['se_previous'])}"

    def da(key: str) -> str:
        return _pm(wr[key]["delta_elpd"], wr[key]["se"])

    return [
        "## Findings",
        "",
        "The hammer-row model predicts the shaker column with a weighted relative misfit of "
        f"{st[0]:.2f} as the files are labelled, {st[-1]:.2f} once the causes below are modelled "
        f"({cp['band_hz'][0]:g}–{cp['band_hz'][1]:g} Hz, 30 elements). Each cause's gain is also "
        "given as the change of the leave-one-element-out ELPD (± its SE over the 30 elements; "
        "§3). In order of weight:",
        "",
        f"1. **Polarity of the shaker's force channel** (misfit {st[0]:.2f} → {st[1]:.2f}, {dl(1)}). "
        f"Evidence: the "
        f"labelled H(2,2) is active on "
        f"{1 - s['driving_point_passive_fraction']['shaker_H22_labels_applied']:.0%} "
        f"of its lines; H(3,2) of the two tests has the ratio "
        f"{s['H32_hammer_over_shaker_labels_lsq'][0]:+.2f}; "
        "the low modes' constants keep the labelled relative sign of H(2,2) and H(3,2). Reading: "
        "the force cell "
        "is −Z (labelled +Z) and the response labels are right — or, equivalently, every response label "
        "of the column is reversed: the data fix only the product of the signs.",
        f"2. **Shaker attachment at point 2** (misfit {st[4]:.2f} → {st[5]:.2f}, {dl(5)}, jointly "
        "with the accelerometer mass): the shaker test's "
        f"modes sit "
        + ", ".join(f"{m['shift_observed_percent']:+.1f} %" for m in low)
        + f" above the hammer test's below 100 Hz — a stiffening, not a mass loading. Fitted: stiffness "
        f"{fa['shaker_stiffness_N_per_m']:.3g} N/m, mass {1000 * fa['shaker_mass_kg']:.1f} g, damping "
        f"{_bounded(fa['shaker_damping_Ns_per_m'])} N s/m at point 2 (5 cm from the end of the beam: a "
        f"change of the "
        "end condition between the tests would look the same).",
        f"3. **Hanning leakage of the shaker test** (misfit {st[3]:.2f} → {st[4]:.2f}, {dl(4)}; "
        f"without the exponential-window shift {st[2]:.2f} → {wr['misfit_step4_reading_B']:.2f}, "
        f"{dl(7)}): 1 s records "
        f"and 1 Hz "
        f"lines give an undamped mode an apparent decay rate of {res['hanning_floor_per_s']:.2f} "
        f"1/s; the "
        "shaker's damping of the lightly damped modes is leakage-limited (table in §4). Model-free: the "
        f"shaker's H(3,2) peaks are {np.median(pk):.2f} (median) of the hammer's below "
        f"{CMP_BAND[1]:g} Hz.",
        "4. **Exponential window of the hammer test** (header: “Window exponent 100 %”). Reading A "
        f"(this study's): τ = 100 % of the record, τ = {cp['window']['tau_s']:g} s, "
        f"Δσ = {cp['window']['expected_shift_per_s']:.2f} 1/s on every pole (Δζ = 1/(τΩ): "
        + ", ".join(f"{100 * m['delta_zeta_window_expected']:.2f} %" for m in pm[:3])
        + " on the first modes). Reading B (the window's value at the end of the record): no decay. "
        "Neither could be confirmed from documentation available here. ΔELPD(A − B): "
        f"{da('step 3 (no Hanning, no attachment): A - B')} without the Hanning model (misfit "
        f"{st[2]:.3f} → {st[3]:.3f}), {da('step 4 (Hanning, no attachment): A - B')} with it "
        f"({wr['misfit_step4_reading_B']:.3f} → {st[4]:.3f}), "
        f"{da('step 5 (attachment refitted): A - B')} with the attachment refitted "
        f"({wr['misfit_step5_reading_B']:.3f} → {st[5]:.3f}); a free shift fits "
        f"{fa['window_shift_per_s']:.2f} 1/s (misfit {st[6]:.3f}; ΔELPD "
        f"{da('step 6 (shift free) - step 5 B')} against reading B). The poles of the two tests, "
        f"with the Hanning model, ask for {wp['best_shift_per_s']:.2f} 1/s (RMS log error "
        f"{wp['rms_log_error_best']:.2f} vs {wp['rms_log_error_header_shift']:.2f} at reading A and "
        f"{wp['rms_log_error_no_shift']:.2f} at B). "
        + _window_verdict(res)
        + f" In the reverse prediction the window corrections do not help ({rv0:.3f} → {rv1:.3f}).",
        f"5. **Force gain** (misfit {st[1]:.2f} → {st[2]:.2f}, {dl(2)}): weighted least squares "
        f"gives {cp['force_gain_step2']:.2f} (shaker / hammer model), "
        f"the fit of everything {fa['force_gain']:.2f}, the unweighted ratio on H(3,2) "
        f"{1 / abs(s['H32_hammer_over_shaker_corrected_lsq'][0]):.2f}: a gain difference of order "
        f"10 %, not the "
        "factor 2.02 between the two sensitivity entries of the same force cell — both entries are "
        "plausible.",
        "6. **Roving accelerometer mass**: not resolved. Per-mode regressions of the shaker "
        f"column's frequencies on φ(j)² ({len(good)} modes whose local fits scatter < 0.5 Hz) give "
        f"median {np.median(ma):+.1f} g (range {ma.min():+.1f} … {ma.max():+.1f} g); the same "
        f"regression "
        f"on the hammer row, where nothing with mass roves, gives {np.median(mh):+.1f} g "
        f"({mh.min():+.1f} … {mh.max():+.1f} g). The joint FRF fit puts it at "
        f"{_bounded(1000 * fa['accelerometer_mass_kg'])} g (scored only jointly with the "
        "attachment, item 2).",
        f"7. **Modes missing from the row**: "
        f"{', '.join(f'{x:.0f} Hz' for x in res['shaker_only_modes_hz'])} appear "
        "only in the column (nodes near point 3); below 10 Hz the shaker's FRFs are at their noise "
        "floor.",
        *_damping_finding(res),
    ]


def _step_id(label: str) -> str:
    """The step number of a chain label ("4B + ..." -> "4B")."""
    return label.split(" ", 1)[0]


def _pm(d: float, se: float) -> str:
    return f"{d:+.0f} ± {se:.0f}" if abs(d) >= 10 else f"{d:+.1f} ± {se:.1f}"


def _window_verdict(res: dict) -> str:
    """What the LOEO comparisons of the two window readings and the poles say, from their signs."""
    wr, wp = res["cross_prediction"]["loeo"]["window_readings"], res["window_from_poles"]
    ds = [wr[k] for k in wr if k.startswith("step ") and k.endswith("A - B")]
    clear = all(abs(d["delta_elpd"]) > 4 * d["se"] for d in ds)
    if all(d["delta_elpd"] < 0 for d in ds):
        out = "The cross-prediction favours reading B (no decay) at every level of the model"
    elif all(d["delta_elpd"] > 0 for d in ds):
        out = "The cross-prediction favours reading A at every level of the model"
    else:
        out = "The cross-prediction's preference changes with the model"
    out += " (every |Δ| > 4 SE)" if clear else " (not every |Δ| > 4 SE)"
    poles = wp["best_shift_per_s"]
    header = res["cross_prediction"]["window"]["expected_shift_per_s"]
    lean = "A" if abs(poles - header) < abs(poles) else "B"
    agree = (lean == "B") == (ds[-1]["delta_elpd"] < 0)
    return (
        out
        + f"; the poles lean to reading {lean}"
        + (
            ": the two agree."
            if agree
            else ": the two disagree (the FRF comparison weighs the whole response of the 30 "
            "elements through the gain, attachment and leakage models; the pole comparison only "
            "the decay rates of the paired modes through the leakage model)."
        )
    )


def _loeo_section(res: dict) -> list[str]:
    """The LOEO table of the chain and the window readings (markdown lines)."""
    cp = res["cross_prediction"]
    lo, wr = cp["loeo"], cp["loeo"]["window_readings"]
    misfit = dict(cp["steps"])
    for k in lo["steps"]:
        if _step_id(k) in ("4B", "5B"):
            misfit[k] = wr[f"misfit_step{_step_id(k)[0]}_reading_B"]
    L = [
        f"Predictive score of each step: leave-one-element-out cross-validation (LOEO) over the "
        f"{lo['n_elements']} shaker elements ({lo['n_lines']} lines each). Each fold refits, on the "
        "other elements, everything the step fits — the residual scale, the force gain (closed form; "
        "steps 3–4 reuse the gain of step 2's model, as in the misfit table), the least-squares "
        f"parameters of steps 5–6 (started at the full-data optimum, at most {lo['max_nfev_per_fold']} "
        "evaluations) — and scores the held-out element. Likelihood per line: the weighted residual "
        "`r = wt (A_shaker − A_pred)` is complex Gaussian of variance s² (maximum likelihood per "
        "model and fold), `log p = −log(π s²) − |r|²/s²`; the Jacobian term `log wt²` of the data is "
        "the same for every model and cancels in every difference (left out of the ELPD). "
        "SE(Δ) = √(n var_j d_j) over the per-element differences d_j (ddof 1): elements are the "
        "blocks, so the correlation of the residuals along frequency within an element is "
        "accounted for; correlation between elements (one model error seen at every point) is "
        "not, and the SEs are to that extent optimistic. The residuals are mostly model error, "
        "not noise: read ΔELPD as a ranking of the corrections under one common error model, not "
        "as calibrated odds.",
        "",
        "| model | misfit | ELPD | ΔELPD vs previous ± SE | ΔELPD vs step 1 ± SE |",
        "|---|---|---|---|---|",
    ]
    for k, v in lo["steps"].items():
        prev = (
            f"{_pm(v['delta_previous'], v['se_previous'])} (vs {_step_id(v['previous'])})"
            if v["previous"]
            else "—"
        )
        vs1 = _pm(v["delta_vs_step1"], v["se_vs_step1"]) if "delta_vs_step1" in v else "—"
        L.append(f"| {k} | {misfit[k]:.3f} | {v['elpd']:.0f} | {prev} | {vs1} |")
    c3, c4, c4g, c5 = (
        wr[k]
        for k in (
            "step 3 (no Hanning, no attachment): A - B",
            "step 4 (Hanning, no attachment): A - B",
            "step 4, gain refitted for each reading: A - B",
            "step 5 (attachment refitted): A - B",
        )
    )
    s6a, s6b = wr["step 6 (shift free) - step 5 A"], wr["step 6 (shift free) - step 5 B"]
    lo6, hi6 = wr["step6_shift_folds_per_s"]
    L += [
        "",
        "**Reading of “Window exponent 100 %”.** Reading A (this study's): τ = 100 % of the record "
        f"length, a shift 1/τ = {cp['window']['expected_shift_per_s']:.2f} 1/s on every pole. Reading "
        "B (listed by Fladung as one commercial convention: the value of the exponential at the end "
        "of the record, in per cent): 100 % is no decay, shift 0. Neither reading could be "
        "confirmed from documentation available here. The data, ΔELPD(A − B) ± SE: without the "
        f"Hanning model {_pm(c3['delta_elpd'], c3['se'])} (step 3 vs 2); with it "
        f"{_pm(c4['delta_elpd'], c4['se'])} (step 4 vs 4B; {_pm(c4g['delta_elpd'], c4g['se'])} with "
        "the gain refitted for each reading); with the attachment and accelerometer mass refitted "
        f"{_pm(c5['delta_elpd'], c5['se'])} (step 5 vs 5B). A free shift (step 6) fits "
        f"{wr['step6_shift_full_data_per_s']:.3f} 1/s ({lo6:.3f} … {hi6:.3f} over the folds); its "
        f"ΔELPD is {_pm(s6a['delta_elpd'], s6a['se'])} against reading A and "
        f"{_pm(s6b['delta_elpd'], s6b['se'])} against reading B. The poles of §4 ask for "
        f"{res['window_from_poles']['best_shift_per_s']:.2f} 1/s. " + _window_verdict(res),
    ]
    return L


def _describe_step(step: str, r: dict) -> str:
    """One line of markdown for an advise_dofs / diagnose / criticize record."""
    if "error" in r:
        return f"failed ({r['error'][:160]})"
    if step == "advise_dofs":
        return f"best set {r['best']} (predicted relative error of C {r['predicted_error']:.3g})"
    if step == "diagnose":
        kinds: dict = {}
        for x in r["flags"]:
            kinds.setdefault(x["kind"], []).append(x["band"])
        flags = "; ".join(
            f"{k} ×{len(b)}"
            + (
                f" ({', '.join(f'{lo:g}–{hi:g} Hz' for lo, hi in b[:3] if lo)}"
                f"{'…' if len(b) > 3 else ''})"
                if any(b)
                else ""
            )
            for k, b in kinds.items()
        )
        return (
            f"ill-conditioned {r['ill_conditioned']}, limiting frequency {r['limiting_frequency']} Hz; "
            f"flags: {flags or 'none'}"
        )
    top = "; ".join(
        f"{x['effect']} ΔELPD {x['delta_elpd']:+.1f} ± {x['delta_elpd_se']:.1f}"
        + (
            f" ({', '.join(f'{k} = {v:.4g}' for k, v in x['estimate'].items())})"
            if x["estimate"]
            else ""
        )
        for x in r["findings"][:3]
    )
    return f"cause **{r['cause']}**; top findings: {top}"


def report(res: dict) -> str:
    s, cp, pm = res["signs"], res["cross_prediction"], res["per_mode"]
    L = [
        "# UFSC beam: a hammer row and a shaker column of one FRF matrix",
        "",
        f"_{ATTRIBUTION} Read from `{res['data']}`; not copied into this repository._",
        "",
        "Generated by `python studies/ufsc_beam.py --out DIR"
        + (" --quick" if res["quick"] else "")
        + "`; "
        "every number below is in `ufsc_beam.json`. Convention: `exp(+jωt)`, accelerance "
        "`A = −ω² H` in (m/s²)/N after the reader's explicit g → m/s² conversion (× 9.80665).",
        "",
        *findings(res),
        "",
        "## 1. The two tests",
        "",
        "Hammer: accelerometer fixed at point 3, hammer roving → row H(3, j). Shaker: shaker and "
        "force cell "
        "at point 2, accelerometer roving → column H(j, 2). 30 points each; H(3, 2) is measured by "
        "both. "
        "Header fields that differ for H(3, 2):",
        "",
        "| field | hammer | shaker |",
        "|---|---|---|",
    ]
    for k, v in res["reading"]["header_differences_H32"].items():
        L.append(f"| {k} | {_fmt(v['hammer'])} | {_fmt(v['shaker'])} |")
    L += [
        "",
        "Both force-cell entries name the same transducer (sn 21697) with sensitivities 22.7 and "
        "11.24 mV/N (ratio 2.02): an amplifier setting or a wrong entry. A wrong entry would show as a "
        "factor 2 between the tests; the data show ≈ 0.94 (below), so both entries are consistent "
        "to ~6 %.",
        "",
        "## 2. Direction signs: the evidence",
        "",
    ]
    p = s["driving_point_passive_fraction"]
    L += [
        f"- Driving points, fraction of lines with the passive sign (Imag A > 0): hammer H(3,3) as "
        f"exported "
        f"{p['hammer_H33_as_exported']:.0%}; shaker H(2,2) as exported "
        f"{p['shaker_H22_as_exported']:.0%}, "
        f"with its labels applied (response −Z, reference +Z) {p['shaker_H22_labels_applied']:.0%}.",
        f"- Neighbouring points 2 and 3 (5 cm apart, 5 and 10 cm from the end at x = 0) move in "
        f"phase in the "
        f"low modes: the modal constants ψ(3,2)/ψ(3,3) of the hammer row are positive in "
        f"{s['low_modes_same_sign_32_33_hammer']} of {s['n_low_modes']} modes below 300 Hz, and "
        f"ψ(3,2)/ψ(2,2) "
        f"of the shaker column with its labels in {s['low_modes_same_sign_32_22_shaker_labels']} of "
        f"{s['n_low_modes']}: the labels' relative sign between H(2,2) and H(j,2) is right (a typo "
        f"in the 2-2 "
        f"response label would make these negative).",
        f"- H(3,2) measured by both tests: least-squares ratio hammer/shaker with the labels "
        f"{s['H32_hammer_over_shaker_labels_lsq'][0]:+.3f}{s['H32_hammer_over_shaker_labels_lsq'][1]:+.3f}j.",
        "",
        "All three agree on one reading: the shaker's **reference** (force cell) sign is −Z, not the "
        "labelled +Z; with the response labels kept, the whole labelled column changes sign, H(2,2) "
        "becomes "
        "passive and H(3,2) agrees with the hammer's in sign. The study applies that correction "
        f"(`{s['correction']}`).",
        "",
        "![H(3,2)](ufsc_beam/ufsc_H32.png)",
        "",
        "## 3. Fitted models and what they get wrong on the other test",
        "",
    ]
    fh, fs = res["fits"]["hammer"], res["fits"]["shaker"]
    L += [
        f"Modal model (real modes, shared poles; an M, K, C model in modal coordinates) fitted by "
        f"variable "
        f"projection to each test, 1–800 Hz: hammer {fh['n_modes']} modes, weighted relative residual "
        f"{fh['rel_residual']:.3f}; shaker {fs['n_modes']} modes, {fs['rel_residual']:.3f}. The "
        f"hammer row, "
        f"mass-normalised at its driving point H(3,3) ({cp['modes_scalable']} of {cp['modes']} "
        f"modes scalable), "
        "predicts every element, hence the shaker's column. Misfit of that prediction (weighted "
        "relative, "
        f"30 elements, {cp['band_hz'][0]:g}–{cp['band_hz'][1]:g} Hz; shaded in the plot: outside that "
        "band), step by step as the causes are added:",
        "",
        "| model | misfit |",
        "|---|---|",
    ]
    for k, v in cp["steps"].items():
        L.append(f"| {k} | {v:.3f} |")
    mf, ff = cp["fit_attachment"], cp["fit_all"]
    L += [
        "",
        "Fitted parameters (step 5: window shift from the header, reading A; 5B: reading B, "
        "shift 0; step 6: all free):",
        "",
        "| parameter | step 5 | step 5B | step 6 |",
        "|---|---|---|---|",
    ]
    mb = cp["loeo"]["window_readings"]["fit_step5_reading_B"]
    for k in mf:
        L.append(f"| {k} | {mf[k]:.4g} | {mb[k]:.4g} | {ff[k]:.4g} |")
    L += [
        "",
        f"Expected window shift from the header: {cp['window']['expected_shift_per_s']:.2f} 1/s "
        f"({cp['window']['reading']}).",
        "",
        *_loeo_section(res),
        "",
        "H(3,2) alone (weighted relative misfit against the shaker's measurement): "
        + "; ".join(f"{k} {v:.3f}" for k, v in cp["H32_misfit"].items())
        + ". Its peaks, measured by both tests (parabolic interpolation of |A| on the 1 Hz lines; "
        "no model):",
        "",
        "| mode (Hz) | peak, hammer (Hz) | peak, shaker (Hz) | shift (Hz) | height, shaker / hammer |",
        "|---|---|---|---|---|",
        *[
            f"| {m['mode_hz']:.1f} | {m['hammer_peak_hz']:.2f} | {m['shaker_peak_hz']:.2f} | "
            f"{m['shaker_peak_hz'] - m['hammer_peak_hz']:+.2f} | {m['amplitude_ratio']:.2f} |"
            for m in res["H32_peaks"]
        ],
        "",
        "![cross prediction](ufsc_beam/ufsc_cross_prediction.png)",
        "",
        "The other way round: the shaker-column model, mass-normalised at H(2,2) "
        f"({res['reverse_prediction']['modes_scalable']} of {res['reverse_prediction']['modes']} modes "
        "scalable), predicts the hammer row H(3, j) = H(j, 3) (reciprocity of the model):",
        "",
        "| model | misfit | gain |",
        "|---|---|---|",
        *[
            f"| {k} | {v['misfit']:.3f} | {v['gain']:.3f} |"
            for k, v in res["reverse_prediction"].items()
            if isinstance(v, dict)
        ],
        "",
        "## 4. Per mode: frequency shifts and the identified damping",
        "",
        "Poles of the two fits paired by frequency. ζ hammer, window removed: σ − 1/τ. ζ shaker, "
        "Hanning "
        "removed: the apparent σ inverted through the leakage model (`hanning_table`); † marks a "
        "shaker mode "
        f"at the leakage floor (apparent σ < 1.2 × {res['hanning_floor_per_s']:.2f} 1/s, the "
        f"apparent decay of "
        "an undamped mode with a 1 s Hanning record), whose true damping the shaker test cannot "
        "resolve.",
        "",
        "| f hammer (Hz) | f shaker (Hz) | shift obs. (%) | shift, attachment model (%) | ζ hammer "
        "(%) | "
        "ζ hammer, window removed (%) | ζ shaker (%) | ζ shaker, Hanning removed (%) | "
        "ζ shaker expected from the hammer (%) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for m in pm:
        wr = 2 * np.pi * m["f_hammer_hz"]
        floor = "†" if m["sigma_shaker"] < 1.2 * res["hanning_floor_per_s"] else ""
        L.append(
            f"| {m['f_hammer_hz']:.1f} | {m['f_shaker_hz']:.1f} | {m['shift_observed_percent']:+.2f} | "
            f"{m['shift_attachment_predicted_percent']:+.2f} | {100 * m['zeta_hammer']:.3f} | "
            f"{100 * m['zeta_hammer_window_removed']:.3f} | {100 * m['zeta_shaker']:.3f} | "
            f"{100 * m['sigma_shaker_hanning_removed'] / wr:.3f}{floor} | "
            f"{100 * m['sigma_shaker_hanning_expected'] / wr:.3f} |"
        )
    wp = res["window_from_poles"]
    L += [
        "",
        f"Window shift from the poles ({wp['method']}): best {wp['best_shift_per_s']:.2f} 1/s (RMS log "
        f"error {wp['rms_log_error_best']:.3f}); the header's 1/τ = "
        f"{cp['window']['expected_shift_per_s']:.2f} 1/s: "
        f"{wp['rms_log_error_header_shift']:.3f}; no shift: {wp['rms_log_error_no_shift']:.3f}; "
        f"neither window "
        f"modelled: {wp['rms_log_error_no_hanning_no_shift']:.3f}.",
    ]
    fv = res["frequency_vs_point"]["modes"]
    L += [
        "",
        "Does a mode's frequency depend on where the accelerometer is? Local per-element fits "
        f"({res['frequency_vs_point']['method']}); the hammer row (one fixed accelerometer) is the "
        f"control:",
        "",
        "| mode (Hz) | points | spread, hammer row (Hz) | spread, shaker column (Hz) | "
        "accelerometer mass from the shaker column (g) | same regression on the hammer row (g) |",
        "|---|---|---|---|---|---|",
    ]
    for m in fv:
        L.append(
            f"| {m['f_hz']:.1f} | {m['n_points']} | {m['hammer_row_spread_hz']:.2f} | "
            f"{m['shaker_column_spread_hz']:.2f} | "
            f"{1000 * m['accelerometer_mass_from_shaker_kg']:+.1f} | "
            f"{1000 * m['same_regression_on_hammer_row_kg']:+.1f} |"
        )
    L += [
        "",
        f"Modes in the shaker column with no partner in the hammer row: "
        f"{', '.join(f'{x:.0f} Hz' for x in res['shaker_only_modes_hz']) or 'none'} "
        "(a node of those modes near point 3 hides them from a row measured at 3; the row-fitted "
        "model cannot "
        "predict them, hence the comparison band stops at "
        f"{cp['band_hz'][1]:g} Hz).",
        "",
    ]
    L += [
        "",
        "![modes](ufsc_beam/ufsc_modes.png)",
        "",
        "## 5. DSM on the 2 × 2 matrix of points {2, 3}",
        "",
        "H(2,2) from the shaker, H(3,3) and H(3,2) from the hammer, H(2,3) = H(3,2) by reciprocity "
        "(`bayesdsm.io.assemble(..., reciprocity=True, duplicates='first')`), "
        "`bayesdsm.dsm(kind='accelerance')`.",
        "",
        "| matrix | band | lines with L(ω) not PSD | eig C (N s/m) | median cond H |",
        "|---|---|---|---|---|",
    ]
    for name, d in res["dsm_2x2"].items():
        if name == "header_differences":
            continue
        for band in ("1-800 Hz", "1-100 Hz"):
            b = d[band]
            L.append(
                f"| {name} | {band} | {b['fraction_lines_L_not_psd']:.0%} | "
                f"{', '.join(f'{x:.3g}' for x in b['C_eigenvalues'])} | {b['median_condition_H']:.3g} |"
            )
    L += [
        "",
        "Mixing the two tests in one square matrix leaves L(ω) indefinite on most lines even with the "
        "signs corrected: H(2,2) comes from the shaker's state of the structure (stiffened at point 2, "
        "leakage-smoothed), H(3,3) and H(3,2) from the hammer's. The model's matrix is consistent and "
        "passive by construction, but two points 5 cm apart near the end make it ill-conditioned "
        "(median condition number above), so its C is poorly determined.",
    ]
    ch = res["chain"]
    L += ["", "## 6. Bayesian identification, dof advice, diagnosis, criticism", ""]
    if ch["skipped"]:
        L.append(
            "Not in this version of the package (skipped; rerun the study when they land): "
            + ", ".join(f"`bayesdsm.{k}`" for k in ch["skipped"])
            + "."
        )
        L.append("")
    if ch["ran"]:
        L += [
            f"Square 2 × 2 sets of points {{2, 3}} on {ch['band_hz'][0]:g}–{ch['band_hz'][1]:g} Hz "
            "(below `diagnose`'s limiting frequency where it has one), accelerance, "
            "`bayesdsm.identify(..., seed=1)`; posterior mean of "
            "C (N s/m) with its "
            "90 % equal-tailed interval, and the PSIS-LOO ELPD of each fit (ArviZ):",
            "",
            "| set | step | band (Hz) | C(2,2) | C(3,3) | C(2,3) | converged | ELPD (se) |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for set_name, rec in ch["sets"].items():
            bb = rec.get("identify_band_hz", ch["band_hz"])
            band = f"{bb[0]:g}–{bb[1]:g}"
            for step, r in rec.items():
                if not step.startswith("identify ") or not isinstance(r, dict):
                    continue
                if "error" in r:
                    L.append(
                        f"| {set_name} | {step[9:]} | {band} | — | — | — | "
                        f"failed: {r['error'][:140]} | — |"
                    )
                    continue
                if not r["converged"]:  # draws of a chain that has not mixed are not a posterior
                    L.append(
                        f"| {set_name} | {step[9:]} | {band} | — | — | — | "
                        f"no (R-hat {r['rhat_max']:.3g}, ESS {r['ess_min']:.0f}) | — |"
                    )
                    continue
                cell = [
                    f"{r['mean'][a][b]:.3g} [{r['lo90'][a][b]:.3g}, {r['hi90'][a][b]:.3g}]"
                    for a, b in ((0, 0), (1, 1), (0, 1))
                ]
                elpd = f"{r['elpd_loo']:.1f} ({r['elpd_loo_se']:.1f})" if "elpd_loo" in r else "—"
                L.append(f"| {set_name} | {step[9:]} | {band} | {' | '.join(cell)} | yes | {elpd} |")
        L.append("")
        for set_name, rec in ch["sets"].items():
            for step, r in rec.items():
                if step.startswith("identify ") and isinstance(r, dict) and r.get("converged") is False:
                    L.append(_eig_line(set_name, step, r))
            v, vs = rec.get("identify dsm viscous", {}), rec.get("identify dsm viscous+structural", {})
            if "elpd_loo" in v and "elpd_loo" in vs:
                L.append(
                    f"- {set_name}: ΔELPD (viscous+structural − viscous, dsm likelihood) = "
                    f"{vs['elpd_loo'] - v['elpd_loo']:+.1f}."
                )
            L += [
                f"- {set_name}, `{step}`: {_describe_step(step, rec[step])}"
                for step in ("advise_dofs", "diagnose", "criticize")
                if step in rec
            ]
        L += ["", "Sets: " + "; ".join(f"**{k}**: {rec['what']}" for k, rec in ch["sets"].items()) + "."]
    return "\n".join(L) + "\n"


if __name__ == "__main__":
    main()
