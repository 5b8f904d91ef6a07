"""Table 2 of the seed as distributions: Monte Carlo of the identified C under FRF noise.

The seed (Ozgen & Kim, Sec. 2.2.1) adds "0.01 %, 0.1 % and 1 % of the dynamic range of
the signal" of random noise to the 16 FRFs of its 4-dof chain and prints ONE identified C
per level (Table 2). It states neither the noise distribution, nor what the percentage
is of, nor the band or the number of lines. This study runs ``bayesdsm.monte_carlo`` for
each combination of

- noise reading: ``"line"`` (σ = level·|H_ij(ω)|), ``"range"`` (σ = level·max_ω|H_ij|,
  per element), ``"global"`` (σ = level·max_{ω,i,j}|H_ij|, one absolute σ for all);
  σ is the complex std (circular Gaussian, real and imaginary parts σ/√2 each);
- band 0–100 Hz or 0–200 Hz (lines k·Δf, k = 1..N, the 0 Hz line dropped);
- N = 200, 400, 800, 1600 lines;

and reports, per configuration and level, the mean, std and 5–95 % band of every element
of C, the percentile of every Table 2 entry in its element's distribution, the relative
Frobenius error ‖C − C_true‖/‖C_true‖ (median and 5–95 %) against the error of the
paper's matrix, and how the error scales with the level. Truth: ``bayesdsm.seed_4dof()``
(k = 1e5 N/m, m = 1 kg, 2 % modal damping; reproduces Table 1, see studies/table1.py).

    python studies/table2.py --out DIR [--quick]
"""

from __future__ import annotations

import time

import numpy as np
from _common import study_args, write_json
from matplotlib.figure import Figure
from scipy.stats import chi2

import bayesdsm as bd

TABLE1 = np.array(
    [
        [17.2, -4.9, -0.9, -0.4],
        [-4.9, 16.3, -5.4, -1.3],
        [-0.9, -5.4, 15.8, -6.3],
        [-0.4, -1.3, -6.3, 10.9],
    ]
)
#: The seed's Table 2 (N s/m), (a) 0.01 %, (b) 0.1 %, (c) 1 % noise, copied from the text.
TABLE2 = {
    1e-4: np.array(
        [
            [17.3, -4.7, -0.9, -0.4],
            [-4.9, 16.3, -5.3, -1.3],
            [-0.6, -5.3, 16.1, -6.2],
            [-0.5, -1.0, -6.2, 10.9],
        ]
    ),
    1e-3: np.array(
        [
            [18.5, -3.6, -2.5, -1.5],
            [-4.3, 16.8, -5.8, -3.3],
            [-2.2, -2.4, 15.5, -6.3],
            [-2.2, -1.1, -4.3, 12.5],
        ]
    ),
    1e-2: np.array(
        [
            [6.8, 4.5, -13.5, 6.7],
            [-6.6, 7.2, 4.9, -1.3],
            [-9.5, -6.8, 17.9, -19.3],
            [0.7, 7.3, -6.6, 5.9],
        ]
    ),
}
LEVELS = (1e-4, 1e-3, 1e-2)
READINGS = ("line", "range", "global")
#: Variance of the rounding of a table entry to 0.1 (uniform on ±0.05).
ROUND_VAR = 0.1**2 / 12


def rel_fro(C: np.ndarray, C0: np.ndarray) -> np.ndarray:
    return np.linalg.norm(C - C0, axis=(-2, -1)) / np.linalg.norm(C0)


def run_config(H, f, reading, level, n_real, seed):
    return bd.monte_carlo(H, f, level=level, reading=reading, n_real=n_real, seed=seed)


def summarise(res, C_true, level):
    C = res.C
    lo, hi = res.interval("C", 0.9)
    T2 = TABLE2[level]
    pct = 100.0 * np.mean(C <= T2, axis=0)
    err = rel_fro(C, C_true)
    paper_err = float(rel_fro(T2, C_true))
    z = (T2 - res.mean("C")) / np.sqrt(res.std("C") ** 2 + ROUND_VAR)
    # The same with the MC spread rescaled so that its median error equals the paper's:
    # tests the PATTERN of the errors over the elements, whatever their overall scale.
    k = paper_err / float(np.median(err))
    z_pat = (T2 - C_true - k * (res.mean("C") - C_true)) / np.sqrt((k * res.std("C")) ** 2 + ROUND_VAR)
    return {
        "mean": res.mean("C").tolist(),
        "std": res.std("C").tolist(),
        "p05": lo.tolist(),
        "p50": np.median(C, axis=0).tolist(),
        "p95": hi.tolist(),
        "table2_percentile": pct.tolist(),
        "table2_fraction_in_5_95": float(np.mean((pct >= 5) & (pct <= 95))),
        "table2_mean_z2": float(np.mean(z**2)),
        "table2_mean_z2_rescaled": float(np.mean(z_pat**2)),
        "rescale_to_paper_error": k,
        "error_median": float(np.median(err)),
        "error_p05": float(np.quantile(err, 0.05)),
        "error_p95": float(np.quantile(err, 0.95)),
        "paper_error": paper_err,
        "paper_error_percentile": float(100.0 * np.mean(err <= paper_err)),
    }


def main(argv: list[str] | None = None) -> None:
    args = study_args(__doc__, argv)
    t0 = time.perf_counter()

    n_real = 200 if args.quick else 1000
    grids = (
        {100.0: (200, 800), 200.0: (400,)}
        if args.quick
        else {100.0: (200, 400, 800, 1600), 200.0: (400, 1600)}
    )
    system = bd.seed_4dof()
    C_true = system.C
    configs = []
    for band, n_lines in grids.items():
        for n in n_lines:
            f = band / n * np.arange(1, n + 1)
            H = system.frf(f)
            for reading in READINGS:
                cfg = {
                    "reading": reading,
                    "band_hz": band,
                    "n_lines": n,
                    "df_hz": band / n,
                    "levels": {},
                }
                for i, level in enumerate(LEVELS):
                    res = run_config(H, f, reading, level, n_real, seed=1000 + i)
                    cfg["levels"][f"{level:g}"] = summarise(res, C_true, level)
                med = [cfg["levels"][f"{lv:g}"]["error_median"] for lv in LEVELS]
                cfg["error_slope_1e-4_to_1e-3"] = float(np.log10(med[1] / med[0]))
                cfg["error_slope_1e-3_to_1e-2"] = float(np.log10(med[2] / med[1]))
                paper = [cfg["levels"][f"{lv:g}"]["paper_error"] for lv in LEVELS]
                cfg["log10_error_mismatch"] = float(np.mean(np.abs(np.log10(np.divide(med, paper)))))
                cfg["log10_error_mismatch_low_levels"] = float(
                    np.mean(np.abs(np.log10(np.divide(med[:2], paper[:2]))))
                )
                # error ∝ σ/sqrt(N) in the linear regime: the line count that would give
                # the paper's 0.01 % and 0.1 % errors with this reading and band
                cfg["equivalent_n_lines"] = float(n * np.mean(np.divide(med[:2], paper[:2]) ** 2))
                cfg["pattern_mean_z2_rescaled_low_levels"] = float(
                    np.mean([cfg["levels"][f"{lv:g}"]["table2_mean_z2_rescaled"] for lv in LEVELS[:2]])
                )
                cfg["paper_errors_all_in_5_95"] = bool(
                    all(5 <= cfg["levels"][f"{lv:g}"]["paper_error_percentile"] <= 95 for lv in LEVELS)
                )
                configs.append(cfg)

    ranked = sorted(configs, key=lambda c: c["log10_error_mismatch"])
    # Pattern test: with the MC spread rescaled to the paper's error, mean z² over the 32
    # Table 2(a, b) entries is ~ chi²_32/32 if the paper's matrices are draws of that noise
    # model (entries treated as independent): accept inside its central 95 %.
    pattern_band = (float(chi2.ppf(0.025, 32) / 32), float(chi2.ppf(0.975, 32) / 32))
    for c in configs:
        z2 = c["pattern_mean_z2_rescaled_low_levels"]
        c["pattern_consistent"] = bool(pattern_band[0] <= z2 <= pattern_band[1])
    consistent = [c for c in ranked if c["pattern_consistent"]]
    best = consistent[0] if consistent else ranked[0]
    paper_errors = {f"{lv:g}": float(rel_fro(TABLE2[lv], C_true)) for lv in LEVELS}
    out = {
        "study": "table2",
        "quick": args.quick,
        "n_real": n_real,
        "convention": (
            "complex circular Gaussian noise added to the receptance; sigma is the complex "
            "std (real and imaginary parts sigma/sqrt(2) each). Readings: 'line' sigma = "
            "level*|H_ij(w)|; 'range' sigma = level*max_w|H_ij| per element; 'global' sigma = "
            "level*max_{w,i,j}|H_ij|. Lines k*df, k=1..N (no 0 Hz line). C by Eq. 4 over all "
            "lines, not symmetrised. A level read as the std of EACH part would be sqrt(2) "
            "larger: the errors scale linearly with the level at 0.01-0.1 %."
        ),
        "truth": "bayesdsm.seed_4dof(): k=1e5 N/m, m=1 kg, zeta=2% (reproduces Table 1)",
        "C_true": C_true.tolist(),
        "table1": TABLE1.tolist(),
        "table2": {f"{lv:g}": TABLE2[lv].tolist() for lv in LEVELS},
        "paper_errors_vs_exact_C": paper_errors,
        "paper_errors_vs_table1": {f"{lv:g}": float(rel_fro(TABLE2[lv], TABLE1)) for lv in LEVELS},
        "paper_error_ratio_0.1_over_0.01": paper_errors["0.001"] / paper_errors["0.0001"],
        "configs": configs,
        "ranking_by_log10_error_mismatch": [
            {
                k: c[k]
                for k in (
                    "reading",
                    "band_hz",
                    "n_lines",
                    "log10_error_mismatch",
                    "log10_error_mismatch_low_levels",
                    "paper_errors_all_in_5_95",
                    "equivalent_n_lines",
                    "pattern_mean_z2_rescaled_low_levels",
                    "pattern_consistent",
                )
            }
            for c in ranked
        ],
        "pattern_band_chi2_32": pattern_band,
        "best_by_scale": {
            k: ranked[0][k] for k in ("reading", "band_hz", "n_lines", "log10_error_mismatch")
        },
        "best": {
            k: best[k]
            for k in (
                "reading",
                "band_hz",
                "n_lines",
                "log10_error_mismatch",
                "pattern_mean_z2_rescaled_low_levels",
                "equivalent_n_lines",
            )
        },
        "best_rule": (
            "smallest mean |log10(MC median error / paper error)| over the three "
            "levels among configurations whose error pattern is consistent "
            "(pattern_mean_z2_rescaled_low_levels inside pattern_band_chi2_32)"
        ),
        "seconds": None,
    }

    out["findings"] = findings(configs, best, paper_errors)
    plot_errors(configs, paper_errors, args.out / "table2_error_vs_level.png")
    plot_elements(best, C_true, args.out / "table2_best_elements.png")
    plot_percentiles(best, args.out / "table2_best_percentiles.png")
    out["seconds"] = time.perf_counter() - t0
    write_json(args.out / "table2.json", out, indent=1)
    print("reading  band  lines  scale-mismatch  equiv.lines  pattern-z2  consistent")
    for c in ranked:
        print(
            f"{c['reading']:7s} {c['band_hz']:5.0f} {c['n_lines']:6d} "
            f"{c['log10_error_mismatch']:14.2f} {c['equivalent_n_lines']:12.0f} "
            f"{c['pattern_mean_z2_rescaled_low_levels']:11.2f}  {c['pattern_consistent']}"
        )
    print(
        f"best match: reading={best['reading']!r}, band 0-{best['band_hz']:g} Hz, "
        f"{best['n_lines']} lines (mean |log10 error ratio| {best['log10_error_mismatch']:.2f})"
    )
    for lv in LEVELS:
        s = best["levels"][f"{lv:g}"]
        print(
            f"  level {100 * lv:g} %: MC median error {s['error_median']:.3f} "
            f"[{s['error_p05']:.3f}, {s['error_p95']:.3f}], paper {s['paper_error']:.3f} "
            f"(percentile {s['paper_error_percentile']:.0f}); Table 2 entries in 5-95 %: "
            f"{100 * s['table2_fraction_in_5_95']:.0f} %"
        )
    for line in out["findings"]:
        print("-", line)
    print(f"wrote {args.out / 'table2.json'} in {out['seconds']:.1f} s")


def findings(configs, best, paper_errors):
    """The study's conclusions as sentences, every number taken from ``configs``."""

    def pick(reading, band):
        return [c for c in configs if c["reading"] == reading and c["band_hz"] == band]

    out = []
    line = pick("line", 100.0)
    ratio = [paper_errors["0.0001"] / c["levels"]["0.0001"]["error_median"] for c in line]
    out.append(
        f"reading 'line' (sigma = level*|H| per line) gives errors {min(ratio):.0f}-"
        f"{max(ratio):.0f}x smaller than the paper's at 0.01 % on 0-100 Hz grids of "
        f"{min(c['n_lines'] for c in line)}-{max(c['n_lines'] for c in line)} lines: it "
        "would need fewer than one line to reach the paper's scale."
    )
    for reading in ("range", "global"):
        c100 = pick(reading, 100.0)
        c200 = pick(reading, 200.0)
        eq = [c["equivalent_n_lines"] for c in c100]
        z2 = [c["pattern_mean_z2_rescaled_low_levels"] for c in c100]
        out.append(
            f"reading '{reading}', 0-100 Hz: the error scales as level/sqrt(N) (every grid "
            f"gives the same equivalent N): the paper's 0.01 % and 0.1 % errors correspond to "
            f"N ~ {min(eq):.0f}-{max(eq):.0f} lines; "
            f"error pattern over the elements (rescaled mean z^2, 1 if consistent): "
            f"{min(z2):.2f}-{max(z2):.2f}."
        )
        if c200:
            e200 = min(c["levels"]["0.0001"]["error_median"] for c in c200)
            out.append(
                f"reading '{reading}', 0-200 Hz: median error at 0.01 % is at least "
                f"{e200 / paper_errors['0.0001']:.0f}x the paper's (the lines above the last "
                "mode have a tiny |H| against a band-wide sigma)."
            )
    out.append(
        "scale alone constrains only level^2/N (and a level read as the std of each part "
        "instead of the complex std doubles N); the error pattern separates the readings."
    )
    out.append(
        f"best: reading '{best['reading']}', 0-{best['band_hz']:g} Hz, {best['n_lines']} lines: "
        + "; ".join(
            f"{100 * lv:g} %: paper error at MC percentile "
            f"{best['levels'][f'{lv:g}']['paper_error_percentile']:.0f}, "
            f"{100 * best['levels'][f'{lv:g}']['table2_fraction_in_5_95']:.0f} % of Table 2 "
            "entries inside the element's 5-95 % band"
            for lv in LEVELS
        )
    )
    return out


def plot_errors(configs, paper_errors, path):
    fig = Figure(figsize=(13, 4.2), layout="constrained")
    axes = fig.subplots(1, len(READINGS), sharey=True)
    lv = np.array(LEVELS) * 100
    for ax, reading in zip(axes, READINGS, strict=True):
        for c in (c for c in configs if c["reading"] == reading):
            s = [c["levels"][f"{x:g}"] for x in LEVELS]
            med = [x["error_median"] for x in s]
            lo = [x["error_p05"] for x in s]
            hi = [x["error_p95"] for x in s]
            ls = "-" if c["band_hz"] == 100 else "--"
            (line,) = ax.plot(
                lv, med, ls, marker="o", ms=3, label=f"0-{c['band_hz']:g} Hz, {c['n_lines']} lines"
            )
            ax.fill_between(lv, lo, hi, color=line.get_color(), alpha=0.08)
        ax.plot(lv, [paper_errors[f"{x:g}"] for x in LEVELS], "k*", ms=12, label="seed Table 2")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_title(f"reading '{reading}'")
        ax.set_xlabel("noise level (%)")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("relative Frobenius error of C (median, 5-95 %)")
    axes[-1].legend(fontsize=7, loc="lower right")
    fig.suptitle("Identified C of the seed 4-dof chain: Monte Carlo error vs the paper's matrices")
    fig.savefig(path, dpi=110)


def plot_elements(best, C_true, path):
    fig = Figure(figsize=(11, 9), layout="constrained")
    axes = fig.subplots(4, 4)
    x = np.arange(len(LEVELS))
    for i in range(4):
        for j in range(4):
            ax = axes[i, j]
            for k, lv in enumerate(LEVELS):
                s = best["levels"][f"{lv:g}"]
                c0 = C_true[i, j]
                med, lo, hi = s["p50"][i][j] - c0, s["p05"][i][j] - c0, s["p95"][i][j] - c0
                ax.errorbar(
                    k,
                    med,
                    yerr=[[med - lo], [hi - med]],
                    fmt="o",
                    color="C0",
                    capsize=3,
                    label="MC median, 5-95 %" if k == 0 else None,
                )
                ax.plot(k, TABLE2[lv][i, j] - c0, "rx", ms=8, label="Table 2" if k == 0 else None)
            ax.axhline(0.0, color="k", lw=0.8, ls="--")
            ax.set_yscale("symlog", linthresh=0.1, linscale=0.5)
            ax.set_ylim(-30, 30)
            ax.set_yticks([-10, -1, -0.1, 0, 0.1, 1, 10], ["-10", "-1", "-0.1", "0", "0.1", "1", "10"])
            ax.set_xticks(x, [f"{100 * lv:g}%" for lv in LEVELS], fontsize=7)
            ax.tick_params(axis="y", labelsize=7)
            ax.set_title(f"C[{i + 1},{j + 1}] − {C_true[i, j]:.2f}", fontsize=8)
    axes[0, 0].legend(fontsize=6)
    fig.suptitle(
        f"Best-matching convention: reading '{best['reading']}', band "
        f"0-{best['band_hz']:g} Hz, {best['n_lines']} lines: error of C (N s/m, symlog)"
    )
    fig.savefig(path, dpi=110)


def plot_percentiles(best, path):
    fig = Figure(figsize=(11, 3.6), layout="constrained")
    axes = fig.subplots(1, len(LEVELS))
    for ax, lv in zip(axes, LEVELS, strict=True):
        pct = np.array(best["levels"][f"{lv:g}"]["table2_percentile"])
        im = ax.imshow(pct, vmin=0, vmax=100, cmap="coolwarm")
        for (i, j), p in np.ndenumerate(pct):
            ax.text(j, i, f"{p:.0f}", ha="center", va="center", fontsize=9)
        ax.set_xticks(range(4), range(1, 5))
        ax.set_yticks(range(4), range(1, 5))
        ax.set_title(f"{100 * lv:g} %: percentile of Table 2 entry", fontsize=9)
    fig.colorbar(im, ax=axes, shrink=0.8)
    fig.suptitle(f"reading '{best['reading']}', 0-{best['band_hz']:g} Hz, {best['n_lines']} lines")
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    main()
