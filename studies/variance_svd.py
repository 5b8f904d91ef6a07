"""The seed's Figs. 6-10: variance error of the DSM, singular values, the 2-dof reduced model.

On the seed's 4-dof chain (``bayesdsm.seed_4dof``: k = 1e5 N/m, m = 1 kg, 2 % modal
damping; see ``studies/table1.py``), 240 lines 0.5-120 Hz:

* Fig. 6: ``|H_11|`` and ``Imag S_11`` with 0.01 %, 0.1 %, 1 % noise (seed 1-based).
* Figs. 7-8: singular values of ``H`` and of ``S = H⁻¹`` with 0.01 % noise, and how much
  each is perturbed.
* The effect of the weakest singular values: per line, the Monte Carlo RMS error of
  ``L(ω)`` against the smallest singular value and against the first-order bound
  ``r‖H‖_F / σ_min²``; and the share of ``‖δS‖²`` carried by the weakest singular pair.
* Figs. 9-10: the 2-dof reduced model (seed dofs 2 and 4 = indices 1, 3; the 2×2
  sub-matrix of the full ``H``) against the full model in 0-25 Hz, and the reduced
  model's limiting frequency (lowest anti-resonance of its smallest singular value).

Noise (generated here with numpy, seeded): complex Gaussian with standard deviation
``r·|H|`` per element and line, real and imaginary parts independent, each ``r|H|/√2``
(the contract's relative-per-line reading). Monte Carlo vectorised over realisations.

    python studies/variance_svd.py --out DIR [--quick]
"""

from __future__ import annotations

import numpy as np
from _common import study_args, write_json
from matplotlib.figure import Figure

import bayesdsm as bd
from bayesdsm.plotting import singular_value_plot, spatial_plot

F = np.linspace(0.5, 120.0, 240)
LEVELS = (1e-4, 1e-3, 1e-2)
R_MAIN = 1e-4
REDUCED = [1, 3]
#: The band of the seed's Fig. 10 (its lowest line here is 0.5 Hz).
BAND_HZ = 25.0
SEED = 20261214


def add_noise(H: np.ndarray, r: float, n_real: int, gen: np.random.Generator) -> np.ndarray:
    """``n_real`` noisy copies of ``H``, std ``r|H|`` (each part r|H|/√2): (n_real, *H.shape)."""
    return bd.add_noise(H, bd.noise_std(H, r), seed=gen, size=n_real)


def sub(A: np.ndarray, idx: list[int]) -> np.ndarray:
    """The ``idx × idx`` sub-matrix of the last two axes."""
    return A[..., idx, :][..., :, idx]


def viscous_C(L: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Eq. 4 element by element: least squares ``L(ω) ≈ ωC`` over the lines (axis −3)."""
    return np.einsum("k,...kij->...ij", w, L) / np.sum(w**2)


def rms(x: np.ndarray, axis=None) -> np.ndarray:
    return np.sqrt(np.mean(np.square(x), axis=axis))


def mean_std(x: np.ndarray) -> dict[str, float]:
    return {"mean": float(np.mean(x)), "std": float(np.std(x))}


def pearson(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.corrcoef(a, b)[0, 1])


def main(argv: list[str] | None = None) -> dict:
    args = study_args(__doc__, argv, quick_help="200 realisations instead of 1000")
    n_real = 200 if args.quick else 1000
    gen = np.random.default_rng(SEED)

    system = bd.seed_4dof()
    w = 2 * np.pi * F
    H = system.frf(F)
    S = np.linalg.inv(H)
    L0 = S.imag  # = ωC up to round-off
    sv_H = np.linalg.svd(H, compute_uv=False)
    res: dict = {
        "system": {"name": system.name, **system.info},
        "freqs_hz": [float(F[0]), float(F[-1]), int(F.size)],
        "n_realisations": n_real,
        "seed": SEED,
        "noise": "generated in the study with numpy (default_rng(seed)): complex Gaussian, std "
        "r*|H| per element and line, real and imag parts independent, each r*|H|/sqrt2",
        "indices": "0-based in this JSON; the seed's dof d is index d-1",
        "fig6_element": "[0, 0] (the seed's Fig. 6 caption: 1st diagonal element)",
        "reduced_model": "2x2 sub-matrix H[:, [1,3]][:, :, [1,3]] of the full H (seed dofs 2, 4), "
        "same noise realisation as the full model",
    }
    noisy = {}

    # ---- Fig. 6: noise levels, amplification from H to L
    fig6 = {}
    for r in LEVELS:
        Hn = add_noise(H, r, n_real, gen)
        Ln = np.linalg.inv(Hn).imag
        err_L = rms(Ln - L0) / rms(L0)
        err_H = rms(np.abs(Hn - H)) / rms(np.abs(H))
        e00_L = rms(Ln[..., 0, 0] - L0[:, 0, 0]) / rms(L0[:, 0, 0])
        e00_H = rms(np.abs(Hn[..., 0, 0]) - np.abs(H[:, 0, 0])) / rms(np.abs(H[:, 0, 0]))
        fig6[f"{r:g}"] = {
            "rel_rms_error_H_all": float(err_H),
            "rel_rms_error_L_all": float(err_L),
            "amplification_L_over_H": float(err_L / err_H),
            "rel_rms_error_absH00": float(e00_H),
            "rel_rms_error_L00": float(e00_L),
            "fraction_lines_L00_negative": float(np.mean(Ln[..., 0, 0] < 0)),
            "fraction_lines_any_diag_L_negative": float(
                np.mean(np.any(np.diagonal(Ln, axis1=-2, axis2=-1) < 0, axis=-1))
            ),
        }
        noisy[r] = (Hn[0], Ln[0])
        if r == R_MAIN:
            Hn_main, Ln_main = Hn, Ln
        del Hn, Ln
    res["fig6_noise_levels"] = fig6

    # ---- Figs. 7-8: singular values of H and S with 0.01 % noise
    r = R_MAIN
    sv_Hn = np.linalg.svd(Hn_main, compute_uv=False)  # (R, F, 4)
    rel_sv = np.abs(sv_Hn - sv_H) / sv_H  # S's singular values are 1/σ of H: same relative error
    floor = r * np.linalg.norm(H, axis=(1, 2))  # RMS Frobenius norm of the noise matrix
    res["fig7_8_singular_values"] = {
        "noise_floor": "r*||H||_F per line (E||E||_F^2 = sum r^2|H_ij|^2)",
        "median_rel_perturbation_per_sv_H": np.median(rel_sv, axis=(0, 1)).tolist(),
        "p95_rel_perturbation_per_sv_H": np.quantile(rel_sv, 0.95, axis=(0, 1)).tolist(),
        "note_S": "sigma_i(S) = 1/sigma_(n+1-i)(H): the largest singular value of S carries "
        "the perturbation of the smallest of H",
        "min_ratio_sv_to_floor_per_sv_H": np.min(sv_H / floor[:, None], axis=0).tolist(),
        "fraction_lines_below_floor_per_sv_H": np.mean(sv_H < floor[:, None], axis=0).tolist(),
        "condition_number_H": {
            "min": float(np.min(sv_H[:, 0] / sv_H[:, -1])),
            "max": float(np.max(sv_H[:, 0] / sv_H[:, -1])),
        },
    }

    # ---- the weakest singular values
    e_line = np.sqrt(np.mean(np.sum((Ln_main - L0) ** 2, axis=(-2, -1)), axis=0))  # (F,)
    s_min, s_max = sv_H[:, -1], sv_H[:, 0]
    bound = r * np.linalg.norm(H, axis=(1, 2)) / s_min**2
    slope, icpt = np.polyfit(np.log(bound), np.log(e_line), 1)
    # First-order split of δS = −S E S = −V Σ⁻¹ (Uᴴ E V) Σ⁻¹ Uᴴ: the (a, b) term has weight
    # 1/(σ_a σ_b); share of ‖δS‖_F² from terms touching the weakest (and two weakest) σ.
    U, sig, Vh = np.linalg.svd(H)
    E = Hn_main - H
    G = np.einsum("kia,rkij,kbj->rkab", U.conj(), E, Vh.conj())
    W2 = np.abs(G / (sig[:, :, None] * sig[:, None, :])) ** 2
    tot = W2.sum(axis=(-2, -1))
    touch1 = tot - W2[..., :-1, :-1].sum(axis=(-2, -1))
    touch2 = tot - W2[..., :-2, :-2].sum(axis=(-2, -1))
    res["weakest_singular_values"] = {
        "error_per_line": "e(f) = RMS over realisations of ||L_noisy - L_true||_F (N/m)",
        "predictor": "first-order bound r*||H||_F / sigma_min(H)^2 (N/m)",
        "pearson_log_e_vs_log_sigma_min": pearson(np.log(e_line), np.log(s_min)),
        "pearson_log_e_vs_log_sigma_max": pearson(np.log(e_line), np.log(s_max)),
        "pearson_log_e_vs_log_bound": pearson(np.log(e_line), np.log(bound)),
        "loglog_slope_e_vs_bound": float(slope),
        "ratio_e_to_bound": {
            "min": float(np.min(e_line / bound)),
            "median": float(np.median(e_line / bound)),
            "max": float(np.max(e_line / bound)),
        },
        "line_of_max_error_hz": float(F[np.argmax(e_line)]),
        "share_of_dS2_touching_weakest_sv": {
            "median": float(np.median(touch1 / tot)),
            "min": float(np.min(np.mean(touch1 / tot, axis=0))),
        },
        "share_of_dS2_touching_two_weakest_sv": {
            "median": float(np.median(touch2 / tot)),
            "min": float(np.min(np.mean(touch2 / tot, axis=0))),
        },
        "first_order_check_rel_diff": float(
            rms(np.sqrt(tot) - np.linalg.norm(np.linalg.inv(Hn_main) - S, axis=(-2, -1)))
            / rms(np.sqrt(tot))
        ),
    }
    del G, W2, E

    # ---- Figs. 9-10: reduced model, 0-25 Hz
    band = F <= BAND_HZ
    Hr, Hrn = sub(H, REDUCED), sub(Hn_main, REDUCED)
    Lr0, Lrn = np.linalg.inv(Hr).imag, np.linalg.inv(Hrn).imag
    truth44 = w * system.C[3, 3]
    scale = rms(truth44[band])
    e_red = rms(Lrn[:, band, 1, 1] - Lr0[band, 1, 1])
    e_full = rms(Ln_main[:, band, 3, 3] - L0[band, 3, 3])
    C_full = viscous_C(Ln_main[:, band], w[band])  # (R, 4, 4)
    C_red = viscous_C(Lrn[:, band], w[band])  # (R, 2, 2)
    C_red0 = viscous_C(Lr0[band], w[band])
    check = bd.dsm(Hn_main[0, band], F[band]).C
    sv_r = np.linalg.svd(Hr, compute_uv=False)
    sv_rn = np.linalg.svd(Hrn, compute_uv=False)
    f_fine = np.linspace(0.01, 120.0, 24_000)
    s_fine = np.linalg.svd(sub(system.frf(f_fine), REDUCED), compute_uv=False)[:, -1]
    mins = np.flatnonzero((s_fine[1:-1] < s_fine[:-2]) & (s_fine[1:-1] < s_fine[2:])) + 1
    f_lim_noisy = F[np.argmin(sv_rn[..., -1], axis=1)]
    res["fig9_10_reduced_model"] = {
        "band_hz": [float(F[band][0]), float(F[band][-1]), int(band.sum())],
        "compared": "reduced L[1,1] (seed: 2nd diagonal of the 2-dof model) vs full L[3,3] "
        "(seed: 4th diagonal of the 4-dof model); the same physical dof",
        "rms_variance_error_reduced_L11": float(e_red),
        "rms_variance_error_full_L33": float(e_full),
        "rel_rms_variance_error_reduced": float(e_red / scale),
        "rel_rms_variance_error_full": float(e_full / scale),
        "full_over_reduced_error_ratio": float(e_full / e_red),
        "normalised_by": "RMS of the true omega*C[3,3] over the band (N/m)",
        "incompleteness_bias_rel_rms": float(rms(Lr0[band, 1, 1] - truth44[band]) / scale),
        "total_rel_rms_error_reduced_vs_true_omegaC33": float(
            rms(Lrn[:, band, 1, 1] - truth44[band]) / scale
        ),
        "C33_true": float(system.C[3, 3]),
        "C_from_band_full_C33": mean_std(C_full[:, 3, 3]),
        "C_from_band_reduced_C11": mean_std(C_red[:, 1, 1]) | {"noise_free": float(C_red0[1, 1])},
        "eq4_in_study_matches_bayesdsm_dsm": float(np.max(np.abs(check - C_full[0]))),
        "limiting_frequency_hz_noise_free_fine_grid": float(f_fine[mins[0]]) if mins.size else None,
        "limiting_frequency_fine_grid": [float(f_fine[0]), float(f_fine[-1]), int(f_fine.size)],
        "limiting_frequency_closed_form_hz": float(
            np.sqrt(2 * system.info["k"] / system.info["m"]) / (2 * np.pi)
        ),
        "limiting_frequency_noisy_240_lines_argmin": {
            "median": float(np.median(f_lim_noisy)),
            "p05": float(np.quantile(f_lim_noisy, 0.05)),
            "p95": float(np.quantile(f_lim_noisy, 0.95)),
        },
        "seed_says_hz": 70.0,
        "median_rel_perturbation_per_sv_reduced": np.median(
            np.abs(sv_rn - sv_r) / sv_r, axis=(0, 1)
        ).tolist(),
    }

    ws, rm, f6 = res["weakest_singular_values"], res["fig9_10_reduced_model"], fig6
    sv78 = res["fig7_8_singular_values"]
    lo6, hi6 = f6["0.0001"], f6["0.01"]
    res["findings"] = [
        f"Relative-per-line noise r=0.01 %: the error of L is {lo6['amplification_L_over_H']:.0f}x "
        f"the relative error of H (RMS over all elements and lines); at 1 % it is "
        f"{hi6['amplification_L_over_H']:.0f}x and {100 * hi6['fraction_lines_L00_negative']:.0f} % "
        "of the lines give a negative L[0,0].",
        "Singular values of H at 0.01 %: the relative perturbation grows from the largest to the "
        f"smallest (medians {', '.join(f'{x:.1e}' for x in sv78['median_rel_perturbation_per_sv_H'])}), "
        f"but even the smallest stays >= {sv78['min_ratio_sv_to_floor_per_sv_H'][-1]:.0f}x the noise "
        "floor r||H||_F: with this noise reading the curves of Figs. 7-8 look clean.",
        f"Per line, the error of L follows the first-order bound r||H||_F/sigma_min^2 (Pearson of logs "
        f"{ws['pearson_log_e_vs_log_bound']:.3f}, log-log slope {ws['loglog_slope_e_vs_bound']:.2f}, "
        f"error/bound {ws['ratio_e_to_bound']['min']:.2f}-{ws['ratio_e_to_bound']['max']:.2f}); "
        f"sigma_min alone correlates weakly ({ws['pearson_log_e_vs_log_sigma_min']:.2f}) because it "
        "is nearly flat here while the noise scales with |H|: the error peaks at the first "
        f"resonance ({ws['line_of_max_error_hz']:g} Hz).",
        f"Terms of dS touching the weakest singular value carry a median "
        f"{100 * ws['share_of_dS2_touching_weakest_sv']['median']:.0f} % of ||dS||^2, the two weakest "
        f"{100 * ws['share_of_dS2_touching_two_weakest_sv']['median']:.1f} %.",
        f"0-25 Hz: the RMS variance error of the reduced model's L[1,1] is "
        f"{100 * rm['rel_rms_variance_error_reduced']:.1f} % of RMS(omega C33), the full model's L[3,3] "
        f"{100 * rm['rel_rms_variance_error_full']:.1f} % ({rm['full_over_reduced_error_ratio']:.1f}x); "
        f"but the noise-free reduced L[1,1] is not omega C33: it is a condensed damping, slope "
        f"{rm['C_from_band_reduced_C11']['noise_free']:.2f} vs C33 = {rm['C33_true']:.2f} N s/m "
        f"(bias {100 * rm['incompleteness_bias_rel_rms']:.1f} % RMS).",
        "Limiting frequency of the reduced model: "
        f"{rm['limiting_frequency_hz_noise_free_fine_grid']:.2f} Hz "
        f"(closed form sqrt(2k/m)/2pi = {rm['limiting_frequency_closed_form_hz']:.2f} Hz undamped); the "
        "seed says ~70 Hz.",
    ]
    write_json(args.out / "variance_svd.json", res)
    _plots(
        args.out,
        system,
        H,
        S,
        sv_H,
        sv_Hn[0],
        floor,
        noisy,
        e_line,
        bound,
        (band, Lr0, Lrn, Ln_main, L0, truth44, sv_r, sv_rn[0], f_fine[mins[0]]),
    )
    print("\n".join(res["findings"]))
    return res


def _plots(out, system, H, S, sv_H, sv_Hn0, floor, noisy, e_line, bound, red) -> None:
    # Fig. 6
    fig = Figure(figsize=(12.0, 6.0), layout="constrained")
    axes = fig.subplots(2, len(LEVELS), sharex=True)
    for c, r in enumerate(LEVELS):
        Hn0, Ln0 = noisy[r]
        axes[0, c].plot(F, Ln0[:, 0, 0], ".", ms=2.5, label="with noise")
        axes[0, c].plot(F, S.imag[:, 0, 0], "k-", lw=1, label="original")
        lo, hi = np.quantile(Ln0[:, 0, 0], [0.02, 0.98])
        pad = 0.15 * (max(hi, S.imag[:, 0, 0].max()) - min(lo, S.imag[:, 0, 0].min()))
        axes[0, c].set_ylim(min(lo, S.imag[:, 0, 0].min()) - pad, max(hi, S.imag[:, 0, 0].max()) + pad)
        n_out = int(
            np.sum((Ln0[:, 0, 0] < axes[0, c].get_ylim()[0]) | (Ln0[:, 0, 0] > axes[0, c].get_ylim()[1]))
        )
        axes[0, c].set_title(
            f"Imag S[0,0] (N/m), noise {100 * r:g} %"
            + (f" ({n_out} points off scale)" if n_out else ""),
            fontsize=9,
        )
        axes[1, c].semilogy(F, np.abs(Hn0[:, 0, 0]), ".", ms=2.5, label="with noise")
        axes[1, c].semilogy(F, np.abs(H[:, 0, 0]), "k-", lw=1, label="original")
        axes[1, c].set_title(f"|H[0,0]| (m/N), noise {100 * r:g} %", fontsize=9)
        axes[1, c].set_xlabel("frequency (Hz)")
    axes[0, 0].legend(fontsize=8)
    fig.savefig(out / "variance_svd_fig6.png", dpi=110)

    # Figs. 7-8
    fig = Figure(figsize=(12.0, 4.4), layout="constrained")
    ax1, ax2 = fig.subplots(1, 2)
    singular_value_plot(F, sv_Hn0, ax=ax1, noise_floor=floor)
    ax1.plot(F, sv_H, color="k", ls="--", lw=0.7)
    ax1.set_title("Fig. 7: singular values of H, 0.01 % noise (dashed: noise-free), m/N", fontsize=9)
    sv_S = 1.0 / sv_Hn0[:, ::-1]
    singular_value_plot(F, sv_S, ax=ax2)
    ax2.plot(F, 1.0 / sv_H[:, ::-1], color="k", ls="--", lw=0.7)
    ax2.set_title(
        "Fig. 8: singular values of S = H⁻¹, 0.01 % noise (dashed: noise-free), N/m", fontsize=9
    )
    fig.savefig(out / "variance_svd_fig7_8.png", dpi=110)

    # weakest singular values
    fig = Figure(figsize=(12.0, 4.2), layout="constrained")
    ax1, ax2 = fig.subplots(1, 2)
    ax1.semilogy(F, e_line, label="MC RMS ‖L_noisy − L‖_F")
    ax1.semilogy(F, bound, "--", label="r‖H‖_F / σ_min²")
    ax1b = ax1.twinx()
    ax1b.semilogy(F, sv_H[:, -1], color="C2", lw=0.8, label="σ_min(H) (right axis)")
    ax1b.set_ylabel("σ_min(H) (m/N)", fontsize=8)
    ax1.set_xlabel("frequency (Hz)")
    ax1.set_ylabel("N/m")
    ax1.legend(fontsize=8, loc="upper right")
    ax1b.legend(fontsize=8, loc="lower right")
    ax1.set_title("error of L(ω) per line, 0.01 % noise", fontsize=9)
    ax2.loglog(bound, e_line, ".", ms=4)
    lim = [min(bound.min(), e_line.min()), max(bound.max(), e_line.max())]
    ax2.loglog(lim, lim, "k:", lw=1, label="equality")
    ax2.set_xlabel("first-order bound r‖H‖_F / σ_min² (N/m)")
    ax2.set_ylabel("MC RMS error of L (N/m)")
    ax2.legend(fontsize=8)
    ax2.set_title("one point per frequency line", fontsize=9)
    fig.savefig(out / "variance_svd_weakest.png", dpi=110)

    band, Lr0, Lrn, Ln, L0, truth44, sv_r, sv_rn0, f_lim = red
    # Fig. 9
    fig = Figure(figsize=(6.4, 4.2), layout="constrained")
    ax = singular_value_plot(F, sv_rn0, ax=fig.subplots())
    ax.plot(F, sv_r, color="k", ls="--", lw=0.7)
    ax.axvline(f_lim, color="r", ls=":", lw=1)
    ax.text(
        f_lim + 2, ax.get_ylim()[0] * 2, f"lowest anti-resonance {f_lim:.1f} Hz", fontsize=8, color="r"
    )
    ax.axvspan(0, BAND_HZ, color="0.9", zorder=0)
    ax.set_title("Fig. 9: 2-dof reduced model (dofs 2, 4), 0.01 % noise; grey: 0-25 Hz", fontsize=9)
    fig.savefig(out / "variance_svd_fig9.png", dpi=110)

    # Fig. 10
    fig = Figure(figsize=(11.0, 4.2), layout="constrained")
    left, right = fig.subfigures(1, 2)
    fb = F[band]
    q_red = np.quantile(Lrn[:, band, 1:2, 1:2], [0.05, 0.95], axis=0)
    spatial_plot(
        fb,
        Lrn[0, band, 1:2, 1:2],
        part="real",
        ref=Lr0[band, 1:2, 1:2],
        band=(q_red[0], q_red[1]),
        fig=left,
        labels=("with noise", "noise-free"),
        title="(a) 2-dof reduced model: L[1,1] (N/m), band 5-95 %",
    )
    left.axes[0].plot(fb, truth44[band], color="C3", lw=0.8, ls=":", label="ωC[3,3] (4-dof truth)")
    left.axes[0].legend(fontsize=7)
    left.axes[0].set_title("L[1,1] of the 2x2 sub-matrix (seed: 2nd diagonal, dof 4)", fontsize=8)
    q_full = np.quantile(Ln[:, band, 3:4, 3:4], [0.05, 0.95], axis=0)
    spatial_plot(
        fb,
        Ln[0, band, 3:4, 3:4],
        part="real",
        ref=L0[band, 3:4, 3:4],
        band=(q_full[0], q_full[1]),
        fig=right,
        labels=("with noise", "noise-free"),
        title="(b) 4-dof model: L[3,3] (N/m), band 5-95 %",
    )
    right.axes[0].set_title("L[3,3] of the full 4x4 (seed: 4th diagonal, dof 4)", fontsize=8)
    ylim = right.axes[0].get_ylim()
    left.axes[0].set_ylim(ylim)
    fig.savefig(out / "variance_svd_fig10.png", dpi=110)


if __name__ == "__main__":
    main()
