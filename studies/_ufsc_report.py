"""Markdown report and PNG plots of ``studies/ufsc_beam.py`` (formatting only, no computation).

Everything here reads the study's result dict (the JSON it writes) or arrays the study
computed; numbers are formatted, never recomputed.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure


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


# --------------------------------------------------------------------------- plots


def _save(fig: Figure, path: Path) -> str:
    """Write a PNG under ``DIR/ufsc_beam/`` (the report links ``ufsc_beam/<name>``)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    return f"{path.parent.name}/{path.name}"


def plots(out, f, Ah, As, As_lab, nodes, base_lab, ext, band, res, tau) -> None:
    """The three PNGs of the report; ``base_lab``, ``ext``: the shaker column predicted by the
    hammer model (signs, gain) and by the extended model, (n_freq, n_points)."""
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

    show = [nodes.index(n) for n in (2, 3, 10, 25)]
    fig = Figure(figsize=(9, 6), layout="constrained")
    axes = fig.subplots(len(show), 1, sharex=True)
    for ax, j in zip(axes, show, strict=True):
        ax.semilogy(f, np.abs(As[:, j]), "k", lw=0.9, label="shaker measured")
        ax.semilogy(f, np.abs(base_lab[:, j]), lw=0.8, label="hammer model (signs, gain)")
        ax.semilogy(f, np.abs(ext[:, j]), lw=0.8, ls="--", label="extended model")
        ax.set_ylabel(f"|A({nodes[j]},2)|", fontsize=8)
        for lo, hi in ((f[0], band[0]), (band[1], f[-1])):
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
    pk = [m["amplitude_ratio"] for m in res["H32_peaks"] if m["mode_hz"] < cp["band_hz"][1]]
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
        f"{cp['band_hz'][1]:g} Hz.",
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


def compare_tests_section(res: dict) -> list[str]:
    """The causes as ``bayesdsm.compare_tests`` names them (forward selection, K-fold)."""
    ct = res.get("compare_tests")
    if not ct:
        return []
    L = [
        "## The causes by `bayesdsm.compare_tests`",
        "",
        f"`{ct['what']}` ({ct['seconds']:.0f} s): the hammer row's modal model predicts the "
        "30 shaker elements; effects are accepted in turn while ΔELPD over the model before "
        "each exceeds max(4 SE, 4) (exact K-fold over blocks of 5 lines, every fitted "
        "parameter refitted in every fold). Weighted misfit "
        f"{ct['misfit_base']:.3f} (base) → {ct['misfit_final']:.3f} (with the causes).",
        "",
        "| # | effect | point | estimate [90 % interval] | ΔELPD ± SE |",
        "|---|---|---|---|---|",
    ]
    rest = [f for f in ct["findings"] if not f["accepted"]]

    def pm(fd):  # a failed comparison is never printed as a number
        ok = np.isfinite(fd["delta_elpd"]) and np.isfinite(fd["se"])
        return _pm(fd["delta_elpd"], fd["se"]) if ok else "— (failed)"

    for i, fd in enumerate(f for f in ct["findings"] if f["accepted"]):
        est = "; ".join(
            f"{k} = {_fmt(v, 4)} [{_fmt(fd['interval'][k][0], 4)}, {_fmt(fd['interval'][k][1], 4)}]"
            for k, v in fd["estimate"].items()
        )
        where = ", ".join(fd["location"]) or "—"
        L.append(f"| {i + 1} | {fd['effect']} | {where} | {est} | {pm(fd)} |")
    if rest:
        L += ["", "Not accepted (ΔELPD over the final model): " + "; ".join(
            f"{f['effect']} at {', '.join(f['location']) or '—'} {pm(f)}"
            for f in rest
        ) + "."]  # fmt: skip
    return L


def report(res: dict) -> str:
    s, cp, pm = res["signs"], res["cross_prediction"], res["per_mode"]
    L = [
        "# UFSC beam: a hammer row and a shaker column of one FRF matrix",
        "",
        f"_{res['attribution']} Read from `{res['data']}`; not copied into this repository._",
        "",
        "Generated by `python studies/ufsc_beam.py --out DIR"
        + (" --quick" if res["quick"] else "")
        + "`; "
        "every number below is in `ufsc_beam.json`. Convention: `exp(+jωt)`, accelerance "
        "`A = −ω² H` in (m/s²)/N after the reader's explicit g → m/s² conversion (× 9.80665).",
        "",
        *findings(res),
        "",
        *compare_tests_section(res),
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
