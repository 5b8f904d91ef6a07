"""UFSC beam case study: one measured row (roving hammer) and one column (shaker) of an FRF matrix.

Data: ``../shared/data/ufsc-beam`` (modal-analysis course of LVA/UFSC, 2021, from
``lucas-schroeder/Master_program_UFSC``, MIT licence, copyright (c) 2021
lucas-schroeder). The data are read from that folder, never copied.

What the study does (public API only: ``bayesdsm``, ``bayesdsm.io``, ``bayesdsm.modal``,
``bayesdsm.criticism.compare``; the report's formatting is in ``_ufsc_report.py``):

1. reads both tests with ``bayesdsm.io``, applies units and direction signs explicitly
   and reports how their headers differ;
2. weighs the evidence on the direction signs (driving-point passivity, sign of the
   modal constants of neighbouring points, the element H(3, 2) measured by both tests);
3. fits a modal model (real modes, shared poles: an M, K, C model in modal coordinates,
   ``H = Φ (Ω² − ω² I + jω diag(2ζΩ))⁻¹ Φᵀ``) to each test by variable projection
   (``bayesdsm.modal.fit_modes``), mass-normalises it through the test's driving point
   (``mass_normalise``) and predicts the other test's measurement (``predict_column``);
4. names the causes of the misfit with the evidence (polarity, force gain, the
   exponential window of the hammer test, the shaker's and the roving accelerometer's
   mass loading, the Hanning window's leakage bias on the shaker test), extends the model
   with them and measures the gain: the misfit and the leave-one-element-out ELPD of each
   step (:func:`loeo_chain`, ΔELPD ± SE over the 30 elements, ``compare.block_elpd``);
   the causes themselves, their estimates, 90 % intervals and ΔELPD are those of the
   package's ``bayesdsm.compare_tests(hammer row, shaker column)`` (:func:`cross_tests`),
   which selects them forward by K-fold over blocks of lines; the hand-built chain is
   kept as the step-by-step misfit decomposition and the window-reading comparison;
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
from _ufsc_report import _eig_line, plots, report  # noqa: F401 - _eig_line: tests reach it here
from scipy.optimize import least_squares

import bayesdsm as bd
import bayesdsm.io as bio
import bayesdsm.modal as bm
from bayesdsm.criticism.compare import block_elpd, delta

ROOT = Path(__file__).resolve().parents[1]
DATA_CANDIDATES = (ROOT.parent / "shared/data/ufsc-beam", ROOT.parents[1] / "shared/data/ufsc-beam")
BAND = (1.0, 800.0)
#: Band of the cross-prediction misfit: above the shaker's low-frequency floor, below the
#: shaker-only modes (nodes near point 3, see the report).
CMP_BAND = (10.0, 590.0)
#: Half-width (Hz) of the lines around each peak used to fit the poles.
POLE_BAND_HZ = 6.0
#: Names the JSON and the report give the cross-prediction's parameters
#: (``bayesdsm.modal.CROSSTEST_PARAMS``, in that order).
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
#: The accelerance data of both tests; the hammer row's driving point and the shaker's.
KIND, HAMMER_DRIVE, SHAKER_DRIVE = "accelerance", 3, 2


def realify(B: np.ndarray) -> np.ndarray:
    """Real over imaginary parts (the least-squares residual vector of complex data)."""
    return np.concatenate([B.real, B.imag])


def fit(f: np.ndarray, A: np.ndarray, nfev: int) -> tuple[bm.ModalFit, np.ndarray]:
    """The modal fit of one test, started at the peaks of its RMS |A|."""
    f0 = bm.peaks(A, f)
    return bm.fit_modes(A, f, f0, kind=KIND, pole_band_hz=POLE_BAND_HZ, max_nfev=nfev), f0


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


# --------------------------------------------------------------------------- the cross-test chain


def cross_tests(ham: list, sh: list, nodes: list[int]) -> dict:
    """``bayesdsm.compare_tests`` of the hammer row (reference) and the shaker column.

    Returns the causes in the order accepted, every finding (estimate, 90 % interval,
    ΔELPD ± SE, max Pareto k), the weighted misfits and the time it took (s).
    """
    import time

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bd.BayesDSMWarning)
        row = bio.assemble(ham, rows=[HAMMER_DRIVE], cols=nodes, band=BAND)
        col = bio.assemble(sh, rows=nodes, cols=[SHAKER_DRIVE], band=BAND)
    t0 = time.perf_counter()
    c = bd.compare_tests(row, col, band=CMP_BAND, seed=0)
    dt = time.perf_counter() - t0

    def loc(fd):
        return [f"{p.node}{p.direction}" for p in fd.location]

    return {
        "what": "bayesdsm.compare_tests(hammer row H(3, j), shaker column H(j, 2), "
        f"band={list(CMP_BAND)}, seed=0)",
        "seconds": dt,
        "cause": c.cause,
        "causes": [[e, [f"{p.node}{p.direction}" for p in lc]] for e, lc in c.checks["causes"]],
        "n_accepted": c.checks["n_accepted"],
        "misfit_base": c.checks["misfit_base"],
        "misfit_final": c.checks["misfit_final"],
        "findings": [
            {
                "effect": fd.effect,
                "location": loc(fd),
                "estimate": fd.estimate,
                "interval": {k: list(v) for k, v in fd.interval.items()},
                "delta_elpd": fd.delta_elpd,
                "se": fd.delta_elpd_se,
                "pareto_k_max": fd.pareto_k_max,
                "accepted": i < c.checks["n_accepted"],
            }
            for i, fd in enumerate(c.findings)
        ],
    }


def loeo_chain(Asc, wtc, pred, fit_fold, names, *, sign, tau, start, optima, nfev) -> dict:
    """LOEO ELPD of every step of the cross-prediction chain and of the window readings.

    Each fold leaves one of the ``n_el`` shaker elements out, refits on the others
    everything the step fits — the ML scale, the closed-form force gain (steps 2–4, as
    in the misfit table: the gain of the unwindowed model), the least-squares parameters
    of steps 5–6 (started at the full-data optimum ``optima``, ``max_nfev=nfev``) — and
    scores the held-out element (``bayesdsm.criticism.compare.block_elpd``). ``names``:
    the seven step labels (0–6) of the misfit table; ``pred(p, hann)``: the column
    predicted with ``p`` (``bayesdsm.modal.CROSSTEST_PARAMS``); ``fit_fold(p0, free,
    keep)``: ``bayesdsm.modal.fit_column`` with the Hanning model on the elements
    ``keep``. Reading B of the exponential window (shift 0) adds steps "4B" and "5B".
    """
    n_line, n_el = Asc.shape
    W = wtc[:, None]
    D = W * Asc
    first5 = np.arange(6) < 5

    def fold_gains(Pw):
        """Closed-form least-squares gain of each fold (without element k), shape (n_el,)."""
        num, den = np.real(np.sum(Pw.conj() * D, axis=0)), np.sum(np.abs(Pw) ** 2, axis=0)
        return (num.sum() - num) / (den.sum() - den)

    Bw = W * pred(np.array([0, 0, 0, 0, 1.0, 0]), False)
    g_k = fold_gains(Bw)  # the step-2 gain, reused by steps 3-4 as in the misfit table

    def with_gain(shift, hann, own=False):
        Pw = W * pred(np.array([0, 0, 0, 0, 1.0, shift]), hann)
        return D[None] - (fold_gains(Pw) if own else g_k)[:, None, None] * Pw[None]

    def full(q, shift):
        return q if shift is None else np.r_[q, shift]

    def fit(x0, shift, keep):
        """Least squares on the elements ``keep``; ``shift`` None: the shift is free too."""
        return fit_fold(full(x0, shift), None if shift is None else first5, keep)

    def refit(x0, shift):
        """Residuals (n_el, n_line, n_el), parameters and nfev of the per-fold least squares."""
        R, X = np.empty((n_el, n_line, n_el), complex), np.empty((n_el, x0.size))
        nf = np.empty(n_el, dtype=int)
        for k in range(n_el):  # a loop over the folds; each fit is vectorised over lines, elements
            sol = fit(x0, shift, np.arange(n_el) != k)
            X[k], nf[k] = sol.x, sol.nfev
            R[k] = D - W * pred(full(sol.x, shift))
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
    elpd = {k: block_elpd(v[0]) for k, v in resid.items()}
    nfev_used = {names[5]: nf5, names[6]: nf6, s5b: nf5b}
    steps = {}
    for k, (R, prev, par) in resid.items():
        rec = {
            "elpd": float(elpd[k].sum()),
            "previous": prev,
            "elpd_per_element": elpd[k].tolist(),
        }
        if prev is not None:
            rec["delta_previous"], rec["se_previous"] = delta(elpd[k], elpd[prev])
        if k not in names[:2]:
            rec["delta_vs_step1"], rec["se_vs_step1"] = delta(elpd[k], elpd[names[1]])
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
        d, se = delta(elpd[x], elpd[y])
        return {"a": x, "b": y, "delta_elpd": d, "se": se}

    def rel(R):
        return float(np.linalg.norm(realify(R)) / np.linalg.norm(realify(D)))

    p_b = np.r_[fit_b.x, 0.0]
    g_all = np.real(np.vdot(Bw, D)) / np.linalg.norm(Bw) ** 2  # the full-data step-2 gain
    own = [block_elpd(with_gain(s, True, own=True)) for s in (a, b)]
    d4_own = delta(*own)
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
            "misfit_step5_reading_B": rel(D - W * pred(p_b)),
            "misfit_step4_reading_B": rel(D - W * pred(np.array([0, 0, 0, 0, g_all, 0.0]))),
            "fit_step5_reading_B": dict(zip(P_NAMES, map(float, p_b), strict=True)),
            "step6_shift_full_data_per_s": float(optima["6"][5]),
            "step6_shift_folds_per_s": [float(X6[:, 5].min()), float(X6[:, 5].max())],
        },
    }


def reverse_prediction(f, Ah, fs: bm.ModalFit, nodes, htab, tau, p_f) -> dict:
    """The shaker-column model, mass-normalised at H(2,2), predicts the hammer row H(3, j) = H(j, 3).

    Corrections, in turn: the fitted force gain; the shaker's Hanning leakage removed
    (σ through the inverse of ``hanning_table``) and the hammer's exponential window
    added (+1/τ); the attachment at point 2 removed (first order, the forward fit's
    stiffness and mass).
    """
    shaker = bm.mass_normalise(fs, SHAKER_DRIVE, points=nodes)
    phi, ok = shaker.shapes, shaker.scalable
    cmp = (f >= CMP_BAND[0]) & (f <= CMP_BAND[1])
    fc, Ahc = f[cmp], Ah[cmp]
    wt = 1.0 / np.sqrt(np.mean(np.abs(Ahc) ** 2, axis=1))
    i2 = nodes.index(2)
    sig_true = np.interp(fs.sigma, htab[1], htab[0])
    W2 = (2 * np.pi * fs.natural_hz) ** 2
    W2_free = W2 * (1 + p_f[0] * phi[:, i2] ** 2) - p_f[1] * phi[:, i2] ** 2

    def predict(sigma, w2):
        m = shaker.with_poles(np.sqrt(w2) / (2 * np.pi), sigma / np.sqrt(w2))
        return bm.predict_column(m, fc, drive=3, fixed=3, kind=KIND)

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
        "shaker model as fitted (gain fitted)": (fs.sigma, W2),
        "+ Hanning leakage removed, exponential window added": (sig_true + 1 / tau, W2),
        "+ attachment at point 2 removed": (sig_true + 1 / tau, W2_free),
    }.items():
        m, g = rel(predict(sg, w2))
        out[name] = {"misfit": m, "gain": g}
    return out


def h32_peaks(f: np.ndarray, a: np.ndarray, b: np.ndarray, modes: np.ndarray) -> list[dict]:
    """Peak frequency and height of two measurements of one FRF near each mode (model-free)."""
    (ha, ya), (hb, yb) = (bm.parabolic_peaks(x, f, modes, half_hz=3.0) for x in (a, b))
    return [
        {
            "mode_hz": float(fr),
            "hammer_peak_hz": float(ha[r]),
            "hammer_peak": float(ya[r]),
            "shaker_peak_hz": float(hb[r]),
            "shaker_peak": float(yb[r]),
            "amplitude_ratio": float(yb[r] / ya[r]),
        }
        for r, fr in enumerate(modes)
    ]


def frequency_vs_point(f, Ah, As, model: bm.ModalModel, fh: bm.ModalFit, nodes) -> dict:
    """Does a mode's frequency depend on the roving point? (roving accelerometer vs roving hammer)."""
    phi = model.shapes
    s = nodes.index(3)
    rows = []
    for r, fr in enumerate(fh.natural_hz):
        if fh.zeta[r] > 0.01 or np.min(np.abs(np.delete(fh.natural_hz, r) - fr)) < 15:
            continue
        strong = np.abs(phi[r]) > 0.3 * np.abs(phi[r]).max()
        fh_j, fs_j = bm.local_poles(Ah, f, fr)[strong], bm.local_poles(As, f, fr)[strong]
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
    (fh, f0h), (fs, f0s) = fit(f, Ah, nfev), fit(f, As, nfev)
    fits = {"hammer": fh, "shaker": fs}
    pairs = bm.pair_modes(fh.natural_hz, fs.natural_hz, rel=0.03, abs_hz=1.0)
    sign_rows = []
    for a, b in pairs:
        sign_rows.append(
            {
                "f_hammer_hz": float(fh.natural_hz[a]),
                "f_shaker_hz": float(fs.natural_hz[b]),
                "hammer_psi32_over_psi33": float(fh.residues[a, i2] / fh.residues[a, i3]),
                "shaker_psi32_over_psi22_labels": float(fs.residues[b, i3] / fs.residues[b, i2]),
                "psi32_hammer_over_shaker_labels": float(
                    fh.residues[a, i2] / (fs.residues[b, i3] / ref_fix)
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
    for name, fm in fits.items():
        res.setdefault("fits", {})[name] = {
            "f_hz": fm.natural_hz.tolist(),
            "zeta": fm.zeta.tolist(),
            "sigma_per_s": fm.sigma.tolist(),
            "rel_residual": fm.rel_residual,
            "nfev": fm.nfev,
            "n_modes": int(fm.natural_hz.size),
            "initial_peaks_hz": (f0h if name == "hammer" else f0s).tolist(),
        }
    model = bm.mass_normalise(fh, HAMMER_DRIVE, points=nodes)
    phi, ok = model.shapes, model.scalable
    wt_s = fs.weights
    acq = next(r for r in ham if r.reference.node == 2).acquisition
    T = 1.0 / acq.resolution_hz
    tau = acq.response_window.parameters["exponent_percent"] / 100.0 * T
    T_sh = 1.0 / next(r for r in sh if r.response.node == 3).acquisition.resolution_hz
    htab = bm.hanning_table(T_sh)
    cmp = (f >= CMP_BAND[0]) & (f <= CMP_BAND[1])
    fc, Asc, wtc = f[cmp], As[cmp], wt_s[cmp]
    scale = np.linalg.norm(realify(wtc[:, None] * Asc))

    def misfit(pred, data=Asc):
        return float(np.linalg.norm(realify(wtc[:, None] * (data - pred))) / scale)

    def pred(p, hann=True, freqs=fc):
        kw = dict(zip(bm.CROSSTEST_PARAMS, p, strict=True))
        return bm.predict_column(
            model,
            freqs,
            drive=SHAKER_DRIVE,
            fixed=HAMMER_DRIVE,
            hanning=htab if hann else None,
            kind=KIND,
            **kw,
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
        lambda p: realify(wtc[:, None] * (Asc - pred(np.r_[p, 1 / tau]))).ravel(),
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
        lambda p: realify(wtc[:, None] * (Asc - pred(p))).ravel(),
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

    def fit_fold(p0, free, keep):
        return bm.fit_column(
            model, fc, Asc, wtc, p0, drive=SHAKER_DRIVE, fixed=HAMMER_DRIVE, bounds=(lo, hi),
            x_scale=xs, free=free, keep=keep, hanning=htab, kind=KIND, max_nfev=nfev,
        )  # fmt: skip

    res["compare_tests"] = cross_tests(ham, sh, nodes)
    res["cross_prediction"]["loeo"] = loeo_chain(
        Asc,
        wtc,
        pred,
        fit_fold,
        list(steps),
        sign=ref_fix,
        tau=tau,
        start=np.array([0.0, 0.0, 0.1, 1e-3, g]),
        optima={"5": p_m[:5], "6": p_f},
        nfev=nfev,
    )
    j32 = i3
    best = pred(p_f)
    res["H32_peaks"] = h32_peaks(f, Ah[:, i2], As[:, i3], fh.natural_hz)
    res["cross_prediction"]["H32_misfit"] = {
        "hammer model (signs fixed)": misfit(base[:, [j32]], Asc[:, [j32]])
        * scale
        / np.linalg.norm(realify(wtc[:, None] * Asc[:, [j32]])),
        "extended model": misfit(best[:, [j32]], Asc[:, [j32]])
        * scale
        / np.linalg.norm(realify(wtc[:, None] * Asc[:, [j32]])),
        "hammer measurement": misfit(Ah[cmp][:, [i2]], Asc[:, [j32]])
        * scale
        / np.linalg.norm(realify(wtc[:, None] * Asc[:, [j32]])),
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
    shaker_only = [float(x) for x in fs.natural_hz if np.min(np.abs(fh.natural_hz - x)) > 0.03 * x + 1]
    res["shaker_only_modes_hz"] = shaker_only
    res["hammer_phi3_at_shaker_only_modes"] = (
        "modes with a node near point 3 are invisible in the hammer row"
    )

    res["hanning_floor_per_s"] = float(htab[1][0])
    res["reverse_prediction"] = reverse_prediction(f, Ah, fs, nodes, htab, tau, p_f)
    res["frequency_vs_point"] = frequency_vs_point(f, Ah, As, model, fh, nodes)

    # ---- 4. causes, per mode: frequency shifts, damping, expected effects
    per_mode = []
    for a, b in pairs:
        if not ok[a]:
            continue
        ph2, ph3 = phi[a, i2], phi[a, i3]
        # first-order shift from the shaker at 2 and from moving the accelerometer off 3
        # (for the element H(j,2) the accelerometer sits at j; the pole of the whole
        # column is taken at its mean, j averaged over the points: see the report)
        sig_h, sig_s = fh.sigma[a], fs.sigma[b]
        per_mode.append(
            {
                "f_hammer_hz": float(fh.natural_hz[a]),
                "f_shaker_hz": float(fs.natural_hz[b]),
                "shift_observed_percent": float(100 * (fs.natural_hz[b] / fh.natural_hz[a] - 1)),
                "shift_attachment_predicted_percent": float(
                    50
                    * (
                        k_s * ph2**2 / (2 * np.pi * fh.natural_hz[a]) ** 2
                        - m_s * ph2**2
                        - m_a * (np.mean(phi[a] ** 2) - ph3**2)
                    )
                ),
                "zeta_hammer": float(fh.zeta[a]),
                "zeta_shaker": float(fs.zeta[b]),
                "sigma_hammer": float(sig_h),
                "sigma_shaker": float(sig_s),
                "zeta_hammer_window_removed": float((sig_h - 1 / tau) / (2 * np.pi * fh.natural_hz[a])),
                "delta_zeta_window_expected": float(1 / tau / (2 * np.pi * fh.natural_hz[a])),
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
    res["dsm_2x2"] = dsm_2x2(ham, sh, sh_raw, model, f)

    # ---- 6. the Bayesian chain, where the package has it
    res["phi2_over_phi3_first_modes"] = [float(x) for x in phi[:2, i2] / phi[:2, i3]]
    res["chain"] = bayes_chain(square_sets(ham, sh, model, tau, fh.rel_residual), args.quick)

    base_lab, ext = pred(np.array([0, 0, 0, 0, g, 0]), False, f), pred(p_f, True, f)
    plots(out, f, Ah, As, As_lab, nodes, base_lab, ext, CMP_BAND, res, tau)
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


def dsm_2x2(ham, sh, sh_raw, model: bm.ModalModel, f) -> dict:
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
    Hm = bm.synthesise(model, f, [2, 3], [2, 3], kind=KIND)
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


def square_sets(ham, sh, model: bm.ModalModel, tau, fit_residual) -> dict:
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
    for name, shift in (
        ("hammer row model (as measured, window in)", 0.0),
        ("hammer row model, exponential window removed", 1.0 / tau),
    ):
        m = model.with_poles(zeta=(model.sigma - shift) / (2 * np.pi * model.natural_hz))
        Hm = bm.synthesise(m, f, [2, 3], [2, 3], kind=KIND)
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
    """``advise_dofs``, ``diagnose``, ``identify``, ``criticize`` on each square set."""
    out: dict = {"ran": [], "band_hz": list(ID_BAND), "sets": {}}
    sampler = {"max_steps": 1000 if quick else 4000}
    for set_name, (H, f, noise, what) in sets.items():
        rec: dict = {"what": what}
        dofs = (0, 1)
        keep = np.ones(f.size, dtype=bool)
        for name, fn, lik, model in CHAIN:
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


if __name__ == "__main__":
    main()
