"""Dof selection: the seed's 4 -> 2 dof improvement and a 12 -> 6 dof beam reduction.

Part A reproduces Ozgen & Kim, Sec. 2.2.3 (Figs. 7-10): the 4-dof chain with 0.01 %
noise, reduced to its dofs 2 and 4, compared below 25 Hz. Part B is the analog of the
damped beam (Figs. 18-21): the free-free FE beam with a constrained-layer treatment
(``bayesdsm.fe_beam``), measured at 12 equally spaced points, reduced to 6: the seed's
every other point against the advisor's choice.

For every subset the advisor's predicted error (from one noisy measurement) is put next
to the error measured by Monte Carlo over repeated noisy measurements.

Run: python studies/dof_selection.py --out DIR [--quick]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from scipy.stats import spearmanr

import bayesdsm as bd
from bayesdsm.plotting import plot_advice, plot_diagnosis

SEED = 20261214


def cnoise(rng, shape):
    return (rng.standard_normal(shape) + 1j * rng.standard_normal(shape)) / np.sqrt(2)


def c_of(H, F, band):
    """Viscous C by the seed's Eq. 4 over the band, vectorised over leading axes."""
    sel = (F >= band[0]) & (F <= band[1])
    w = 2 * np.pi * F[sel]
    L = np.linalg.inv(H[..., sel, :, :]).imag
    return np.einsum("k,...kij->...ij", w, L) / np.sum(w**2)


def measured_errors(H, sd, F, subsets, band, n_real, rng, chunk=25):
    """RMS relative Frobenius error of C against the noise-free reduced model's C.

    Vectorised over realisations and lines; realisations in chunks to bound memory.
    """
    sel = (F >= band[0]) & (F <= band[1])
    H, sd, F = H[sel], sd[sel], F[sel]
    C0 = {tuple(s): c_of(H[:, np.asarray(s)][:, :, np.asarray(s)], F, (F[0], F[-1])) for s in subsets}
    sq = {k: 0.0 for k in C0}
    for start in range(0, n_real, chunk):
        Hn = H + sd * cnoise(rng, (min(chunk, n_real - start), *H.shape))
        for k in C0:
            ix = np.asarray(k)
            Cr = c_of(Hn[:, :, ix][:, :, :, ix], F, (F[0], F[-1]))
            sq[k] += float(np.sum((Cr - C0[k]) ** 2))
    return {k: float(np.sqrt(sq[k] / n_real) / np.linalg.norm(C0[k])) for k in C0}


def compare(adv, measured):
    """Per size: Spearman rho and predicted/measured ratios over the ranked candidates."""
    rows = {}
    for size, cands in adv.by_size.items():
        pred = np.array([c.predicted_error for c in cands])
        meas = np.array([measured[c.dofs] for c in cands])
        ratio = pred / meas
        rho = float(spearmanr(pred, meas).statistic) if len(cands) >= 3 else None
        rows[size] = {
            "n_subsets": len(cands),
            "spearman_rho": rho,
            "ratio_min": float(ratio.min()),
            "ratio_max": float(ratio.max()),
            "best_predicted": list(cands[0].dofs),
            "best_measured": list(cands[int(np.argmin(meas))].dofs),
        }
    return rows


def cand_json(c, measured=None):
    out = {
        "dofs": list(c.dofs),
        "predicted_error": c.predicted_error,
        "limiting_frequency_hz": c.limiting_frequency,
        "coverage": c.coverage,
        "complete_in_band": c.complete_in_band,
        "margin": c.margin,
    }
    if measured is not None and c.dofs in measured:
        out["measured_error"] = measured[c.dofs]
    return out


# ----------------------------------------------------------------------------- part A


def part_a(out_dir, quick, rng):
    import matplotlib.pyplot as plt

    s = bd.seed_4dof()
    F = np.linspace(0.5, 110.0, 440)
    band = (0.5, 25.0)  # the seed compares 0-25 Hz, below the 2-dof limit of ~70 Hz
    H = s.frf(F)
    # "0.01 % of the dynamic range": sd = 1e-4 x max_k |H_ij(f_k)|, per FRF (absolute).
    level = 1e-4
    sd = level * np.abs(H).max(axis=0, keepdims=True) * np.ones_like(H.real)
    Hn = H + sd * cnoise(rng, H.shape)
    d4 = bd.diagnose(Hn, F, noise=sd)
    sub = (1, 3)  # the seed's dofs 2 and 4
    d2 = bd.diagnose(Hn[:, sub][:, :, sub], F, noise=sd[:, sub][:, :, sub])
    adv = bd.advise_dofs(Hn, F, noise=sd, band=band, top=100)
    adv_est = bd.advise_dofs(Hn, F, band=band, top=100)  # noise estimated from the data
    n_real = 100 if quick else 400
    measured = measured_errors(H, sd, F, [c.dofs for c in adv.ranking], band, n_real, rng)

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    plot_diagnosis(d4, ax=axes[0])
    axes[0].set_title("4-dof chain, 0.01 % noise (seed Fig. 7)", fontsize=9)
    plot_diagnosis(d2, ax=axes[1])
    axes[1].set_title("2-dof reduced model, dofs 2 and 4 (seed Fig. 9)", fontsize=9)
    fig.tight_layout()
    fig.savefig(out_dir / "dof_selection_seed_singular_values.png", dpi=120)
    plt.close(fig)

    # Fig. 10 analog: the diagonal damping element of dof 4 in both models
    sel = (F >= band[0]) & (F <= band[1])
    L4 = np.linalg.inv(Hn).imag[:, 3, 3]
    L2 = np.linalg.inv(Hn[:, sub][:, :, sub]).imag[:, 1, 1]
    L2_true = np.linalg.inv(H[:, sub][:, :, sub]).imag[:, 1, 1]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    for ax, L, title in (
        (axes[0], L2, "(a) 2-dof reduced model"),
        (axes[1], L4, "(b) 4-dof original model"),
    ):
        ax.plot(F[sel], L[sel], "b-", lw=1, label="with noise")
        ref = L2_true if L is L2 else 2 * np.pi * F * s.C[3, 3]
        ax.plot(F[sel], ref[sel], "k:", lw=1.5, label="noise-free")
        ax.set_title(f"{title}: L of dof 4 (seed Fig. 10)", fontsize=9)
        ax.set_xlabel("frequency (Hz)")
        ax.legend(fontsize=8)
    axes[0].set_ylabel("L_44 = Imag H⁻¹ (N/m)")
    fig.tight_layout()
    fig.savefig(out_dir / "dof_selection_seed_L44.png", dpi=120)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6, 4))
    _tradeoff_plot(ax, adv, measured, "seed 4-dof chain, band 0.5-25 Hz")
    fig.tight_layout()
    fig.savefig(out_dir / "dof_selection_seed_tradeoff.png", dpi=120)
    plt.close(fig)

    two = sorted(adv.by_size[2], key=lambda c: c.predicted_error)
    rank24 = [c.dofs for c in two].index(sub) + 1
    c_full = adv.best(4)
    c24 = next(c for c in two if c.dofs == sub)
    return {
        "system": "seed_4dof (k = 1e5 N/m, m = 1 kg, 2 % modal damping)",
        "noise": "absolute, sd = 1e-4 x max_f |H_ij| per FRF ('0.01 % of the dynamic range')",
        "freqs_hz": [float(F[0]), float(F[-1]), int(F.size)],
        "band_hz": list(band),
        "n_monte_carlo": n_real,
        "limiting_frequency_2dof_hz": d2.limiting_frequency,
        "limiting_frequency_2dof_seed_hz": 70.0,
        "flags_4dof": list(d4.kinds()),
        "flags_2dof": list(d2.kinds()),
        "lines_below_floor_4dof": int(np.sum(d4.singular_values[:, -1] < d4.noise_floor)),
        "lines_below_floor_2dof": int(np.sum(d2.singular_values[:, -1] < d2.noise_floor)),
        "predicted_error_4dof": c_full.predicted_error,
        "measured_error_4dof": measured[c_full.dofs],
        "predicted_error_dofs_2_4": c24.predicted_error,
        "measured_error_dofs_2_4": measured[sub],
        "rank_of_dofs_2_4_among_2dof_subsets": rank24,
        "advisor_best_2dof": list(adv.best(2).dofs),
        "noise_estimated_from_data": {
            "model": adv_est.noise_model,
            "median_sd_over_true": float(np.median(adv_est.noise_std / sd)),
            "best_2dof": list(adv_est.best(2).dofs),
            "predicted_error_4dof": adv_est.best(4).predicted_error,
            "predicted_error_dofs_2_4": next(
                c.predicted_error for c in adv_est.by_size[2] if c.dofs == sub
            ),
        },
        "recommended_max_error_0.05": _rec(adv, 0.05),
        "validation_by_size": compare(adv, measured),
        "candidates": [cand_json(c, measured) for c in adv.ranking],
    }


def _rec(adv, tol):
    c = adv.recommend(tol)
    return None if c is None else list(c.dofs)


def _tradeoff_plot(ax, adv, measured, title):
    plot_advice(adv, ax=ax)
    for size, cands in adv.by_size.items():
        m = [measured[c.dofs] for c in cands if c.dofs in measured]
        if m:
            ax.scatter([size + 0.15] * len(m), m, marker="x", c="tab:red", s=14, alpha=0.6)
    ax.scatter([], [], marker="x", c="tab:red", label="measured (Monte Carlo)")
    ax.legend(fontsize=7)
    ax.set_title(title + " (dots: predicted)", fontsize=9)


# ----------------------------------------------------------------------------- part B


def part_b(out_dir, quick, rng):
    import matplotlib.pyplot as plt

    beam = bd.fe_beam(points=12, damping="cld")
    desc = (
        f"bayesdsm.fe_beam(points=12, damping='cld'): {beam.system.name}, 12 equally "
        f"spaced measured translations; params {beam.params}"
    )
    F = np.linspace(5.0, 420.0, 400 if quick else 800)
    band = (5.0, 420.0)  # the first three flexible modes, as in the seed's test
    H = beam.frf(F)
    level = 1e-3
    sd = level * np.abs(H)
    Hn = H + sd * cnoise(rng, H.shape)
    d12 = bd.diagnose(Hn, F)
    every_other = (0, 2, 4, 6, 8, 10)  # the seed's Fig. 20 selection
    d6 = bd.diagnose(Hn[:, every_other][:, :, every_other], F)
    sizes = [3, 4, 6, 8, 12] if quick else list(range(2, 13))
    t0 = time.perf_counter()
    adv = bd.advise_dofs(Hn, F, sizes=sizes, band=band, top=10)
    t_adv = time.perf_counter() - t0
    subsets = {c.dofs for c in adv.ranking} | {every_other, (1, 3, 5, 7, 9, 11)}
    n_real = 60 if quick else 200
    measured = measured_errors(H, sd, F, sorted(subsets), band, n_real, rng)

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    plot_diagnosis(d12, ax=axes[0])
    axes[0].set_title("FE beam, 12 points, 0.1 % noise (seed Fig. 19 analog)", fontsize=9)
    plot_diagnosis(d6, ax=axes[1])
    axes[1].set_title("6 dofs, every other point (seed Fig. 20)", fontsize=9)
    for ax in axes:
        ax.get_legend().remove()
    fig.tight_layout()
    fig.savefig(out_dir / "dof_selection_beam_singular_values.png", dpi=120)
    plt.close(fig)

    # Fig. 21 vs Fig. 18 analog: a diagonal damping element in the 6- and 12-dof models
    L12 = np.linalg.inv(Hn).imag[:, 10, 10]
    L6 = np.linalg.inv(Hn[:, every_other][:, :, every_other]).imag[:, 5, 5]
    L6_true = np.linalg.inv(H[:, every_other][:, :, every_other]).imag[:, 5, 5]
    L12_true = np.linalg.inv(H).imag[:, 10, 10]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    axes[0].plot(F, L12, "b-", lw=0.8, label="12 dofs, with noise")
    axes[0].plot(F, L12_true, "k:", label="noise-free")
    axes[1].plot(F, L6, "b-", lw=0.8, label="6 dofs, with noise")
    axes[1].plot(F, L6_true, "k:", label="noise-free reduced model")
    lo = F <= 300.0  # below the reduced model's steep rise towards the 4th flexible mode
    for ax, ref in ((axes[0], L12_true), (axes[1], L6_true)):
        top = 3.0 * np.abs(ref[lo]).max()
        ax.set_ylim(-top, top)
    for ax, t in zip(
        axes, ("12-dof model (Fig. 18 analog)", "6-dof model (Fig. 21 analog)"), strict=True
    ):
        ax.set_title(f"L of point 11: {t}", fontsize=9)
        ax.set_xlabel("frequency (Hz)")
        ax.set_ylabel("Imag H⁻¹ (N/m)")
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out_dir / "dof_selection_beam_L.png", dpi=120)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6, 4))
    _tradeoff_plot(ax, adv, measured, "FE beam, 12 points, 5-420 Hz")
    fig.tight_layout()
    fig.savefig(out_dir / "dof_selection_beam_tradeoff.png", dpi=120)
    plt.close(fig)

    return {
        "system": desc,
        "natural_frequencies_hz": [float(x) for x in beam.system.natural_frequencies()[:6]],
        "noise": f"relative, sd = {level:g} x |H| (contract float); estimated from the data "
        f"by the advisor: {adv.noise_level:.3g}",
        "freqs_hz": [float(F[0]), float(F[-1]), int(F.size)],
        "band_hz": list(band),
        "n_monte_carlo": n_real,
        "advisor_seconds_under_load": t_adv,
        "sizes": sizes,
        "search": {str(k): v for k, v in adv.search.items()},
        "flags_12dof": list(d12.kinds()),
        "flags_6dof_every_other": list(d6.kinds()),
        "lines_below_floor_12dof": int(np.sum(d12.singular_values[:, -1] < d12.noise_floor)),
        "lines_below_floor_6dof": int(np.sum(d6.singular_values[:, -1] < d6.noise_floor)),
        "measured_error_12dof": measured[tuple(range(12))],
        "predicted_error_12dof": adv.best(12).predicted_error,
        "measured_error_every_other_6": measured[every_other],
        "measured_error_odd_points_6": measured[(1, 3, 5, 7, 9, 11)],
        "advisor_best_6": cand_json(adv.best(6), measured),
        "recommended_max_error_0.05": _rec(adv, 0.05),
        "validation_top10_by_size": compare(adv, measured),
        "tradeoff": [cand_json(adv.best(k), measured) for k in sizes],
    }


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", required=True, type=Path)
    p.add_argument("--quick", action="store_true")
    args = p.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(SEED)
    t0 = time.perf_counter()
    res = {
        "study": "dof_selection",
        "quick": args.quick,
        "convention": "exp(+jwt); receptance; noise circular complex Gaussian; C by the seed's "
        "Eq. 4 over the band; errors are RMS relative Frobenius errors against "
        "the noise-free reduced model's C (variance error only)",
        "part_a_seed_4_to_2": part_a(args.out, args.quick, rng),
        "part_b_beam_12_to_6": part_b(args.out, args.quick, rng),
    }
    res["seconds_under_load"] = time.perf_counter() - t0
    (args.out / "dof_selection.json").write_text(json.dumps(res, indent=2))
    a, b = res["part_a_seed_4_to_2"], res["part_b_beam_12_to_6"]
    print(
        f"A: 4-dof error {a['measured_error_4dof']:.3g} (pred {a['predicted_error_4dof']:.3g}); "
        f"dofs 2,4: {a['measured_error_dofs_2_4']:.3g} (pred {a['predicted_error_dofs_2_4']:.3g}); "
        f"f_lim {a['limiting_frequency_2dof_hz']}"
    )
    if "skipped" not in b:
        print(
            f"B: 12 dofs {b['measured_error_12dof']:.3g}, every other 6 "
            f"{b['measured_error_every_other_6']:.3g}, advisor's 6 {b['advisor_best_6']}"
        )
    print(f"wrote {args.out / 'dof_selection.json'} in {res['seconds_under_load']:.1f} s")


if __name__ == "__main__":
    main()
