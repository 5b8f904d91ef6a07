"""Accuracy of the damping matrix: DSM regression, regularised inversion, posteriors.

Table 1 system (the seed's 4-dof chain, 2 % modal damping), 240 lines at 0.5..120 Hz
(Δf = 0.5 Hz; the seed does not state its band), complex noise at r = 0.01 %, 0.1 %, 1 %
under each noise reading of ``bayesdsm.noise_std`` (the seed says "% of the dynamic
range", which it does not define): ``line`` (std r·|H_ij(ω)|, the package's convention),
``range`` (std r·max_ω|H_ij| per element) and ``global`` (std r·max|H| for every
element). The posteriors are given the true noise standard deviations (known noise).
Per reading, seed and level:

* ``dsm``: the seed's Eq. 4 regression on L = Imag H⁻¹ (``bayesdsm.dsm``);
* ``tsvd`` / ``tikhonov``: regularised inversion of H per line (truncated SVD with a
  relative threshold; Tikhonov ``(HᴴH + λ²I)⁻¹Hᴴ`` with λ relative to σ₁), then the
  same regression, each with the regularisation giving the smallest error (chosen in
  hindsight, knowing the truth: an optimistic bound for those methods);
* ``post_frf`` / ``post_dsm``: posterior means of ``bayesdsm.identify`` with the FRF- and
  DSM-domain likelihoods (noise level known).

Error: relative Frobenius error ‖Ĉ − C‖/‖C‖. Also the mean 90 % interval width
(relative to ‖C‖/4, the rms element size) and the coverage of the true elements.

    python studies/bayes_vs_dsm.py --out DIR [--quick] [--workers N | --scheduler ADDRESS]

``--workers`` / ``--scheduler`` run the seeds on a Dask cluster (each seed one task, one
BLAS thread per task, serially too): the numbers are those of the serial run.
"""

import time

import numpy as np
from _common import cluster, parallel_map, study_args, write_json

import bayesdsm

LEVELS = (1e-4, 1e-3, 1e-2)
TSVD_GRID = np.logspace(-6, -0.5, 23)  # keep σ_i > τ σ_1
TIKH_GRID = np.logspace(-7, -1, 25)  # λ = α σ_1


READINGS = ("line", "range", "global")
#: Every level of every reading is run. Until 2026-12-14 the FRF-domain posterior did not
#: converge at 1 % of the dynamic range ("range", "global"; R-hat 1.14 and 1.35 in 20000
#: steps, error 33 and 49 against DSM's 1.9 and 4.0): its least-squares fit started from
#: the DSM estimate, which at that noise synthesises an H with its poles elsewhere, and
#: stopped outside the prior. ``identify`` now also starts from the peaks of H (modal
#: start); the full run (50 seeds) converges in every setting: "range" 1 %, median error
#: 0.116 against DSM's 2.20.


def noisy(H, std, rng):
    """One noisy copy of ``H`` with complex std ``std`` (each part std/√2)."""
    return bayesdsm.add_noise(H, std, seed=rng)


def regress_c(S, w):
    """The seed's Eq. 4 per element: L ≈ ωC by least squares through the origin."""
    return np.einsum("k,...kij->...ij", w, S.imag) / np.sum(w**2)


def tsvd_inverses(H):
    """Truncated-SVD inverses of every line for every threshold: (n_grid, F, n, n)."""
    U, s, Vh = np.linalg.svd(H)
    keep = s[None] > TSVD_GRID[:, None, None] * s[None, :, :1]
    sinv = np.where(keep, 1.0 / s[None], 0.0)
    return np.einsum("kji,gkj,klj->gkil", Vh.conj(), sinv, U.conj())


def tikhonov_inverses(H):
    """Tikhonov inverses ``(HᴴH + λ²I)⁻¹Hᴴ``: (n_grid, F, n, n), via the SVD."""
    U, s, Vh = np.linalg.svd(H)
    lam = TIKH_GRID[:, None, None] * s[None, :, :1]
    filt = s[None] / (s[None] ** 2 + lam**2)
    return np.einsum("kji,gkj,klj->gkil", Vh.conj(), filt, U.conj())


def best_in_hindsight(S_grid, w, C):
    Cs = regress_c(S_grid, w)
    Cs = 0.5 * (Cs + np.swapaxes(Cs, -1, -2))
    err = np.linalg.norm(Cs - C, axis=(-2, -1)) / np.linalg.norm(C)
    g = int(np.argmin(err))
    return float(err[g]), g


def one(system, f, r, reading, seed):
    w = 2 * np.pi * f
    C = system.C
    H0 = system.frf(f)
    std = bayesdsm.noise_std(H0, r, reading=reading)
    H = noisy(H0, std, np.random.default_rng(seed))
    out = {}
    d = bayesdsm.dsm(H, f)
    out["dsm"] = float(np.linalg.norm(d.C - C) / np.linalg.norm(C))
    out["tsvd"], out["tsvd_choice"] = best_in_hindsight(tsvd_inverses(H), w, C)
    out["tikhonov"], out["tikhonov_choice"] = best_in_hindsight(tikhonov_inverses(H), w, C)
    rms = np.linalg.norm(C) / C.shape[0]
    for lik in ("frf", "dsm"):
        res = bayesdsm.identify(H, f, likelihood=lik, noise=std, seed=seed)
        lo, hi = res.interval("C", 0.9)
        out[f"post_{lik}"] = float(np.linalg.norm(res.mean("C") - C) / np.linalg.norm(C))
        out[f"width_{lik}"] = float(np.mean(hi - lo) / rms)
        out[f"cover_{lik}"] = float(np.mean((lo <= C) & (C <= hi)))
        out[f"converged_{lik}"] = bool(res.converged)
    return out


def main(argv: list[str] | None = None) -> None:
    args = study_args(__doc__, argv, parallel=True)
    with cluster(args.workers, args.scheduler) as client:
        run(args, client)


def run(args, client):
    """Every reading and level, the seeds of each on ``client`` (or serially)."""
    out = args.out
    n_seeds = 1 if args.quick else 50
    system = bayesdsm.seed_4dof()
    f = 0.5 * np.arange(1, 241)
    t0 = time.perf_counter()
    methods = ("dsm", "tsvd", "tikhonov", "post_dsm", "post_frf")
    report = {
        "system": "seed 4-dof chain, Table 1 (k = 1e5 N/m, m = 1 kg, 2 % modal damping)",
        "lines": "240 lines, 0.5..120 Hz, df = 0.5 Hz",
        "noise_convention": "complex noise of std sigma (real and imaginary parts each "
        "sigma/sqrt 2); sigma = r*|H_ij(w)| ('line'), r*max_w|H_ij| "
        "('range'), r*max|H| ('global'); the posteriors know sigma",
        "regularised_estimates": "C symmetrised (the dsm row is the seed's unsymmetrised Eq. 4)",
        "regularisation": "best in hindsight per dataset: TSVD relative threshold grid "
        f"{TSVD_GRID[0]:.0e}..{TSVD_GRID[-1]:.1e}, Tikhonov lambda/sigma_1 grid "
        f"{TIKH_GRID[0]:.0e}..{TIKH_GRID[-1]:.0e}",
        "error": "relative Frobenius error of C",
        "n_seeds": n_seeds,
        "readings": {},
    }
    for reading in READINGS:
        report["readings"][reading] = {}
        # every level and seed of one reading at once (one task each on a cluster)
        tasks = [(system, f, r, reading, s) for r in LEVELS for s in range(n_seeds)]
        rows_all = parallel_map(one, tasks, client)
        for i, r in enumerate(LEVELS):
            rows = rows_all[i * n_seeds : (i + 1) * n_seeds]
            lvl = summarise(rows, methods)
            report["readings"][reading][f"{100 * r:g}%"] = lvl
            print(
                f"{reading:>6} noise {100 * r:g} %: "
                + ", ".join(f"{m} {lvl[m]['median']:.2e}" for m in methods)
                + f"; DSM/FRF-posterior {lvl['dsm_over_post_frf_median']:.0f}x"
                + f" [{time.perf_counter() - t0:.0f} s]",
                flush=True,
            )
            report["seconds"] = time.perf_counter() - t0
            write_json(out / "bayes_vs_dsm.json", report)  # after every reading: partial runs
    plot(report, out / "bayes_vs_dsm.png")


def summarise(rows, methods):
    """Median / mean / max error per method, interval widths, coverage, convergence."""
    lvl = {}
    for m in methods:
        e = np.array([row[m] for row in rows])
        lvl[m] = {"median": float(np.median(e)), "mean": float(e.mean()), "max": float(e.max())}
    for lik in ("frf", "dsm"):
        lvl[f"interval_width_{lik}"] = float(np.mean([row[f"width_{lik}"] for row in rows]))
        lvl[f"coverage_{lik}"] = float(np.mean([row[f"cover_{lik}"] for row in rows]))
        lvl[f"all_converged_{lik}"] = all(row[f"converged_{lik}"] for row in rows)
    lvl["dsm_over_post_frf_median"] = lvl["dsm"]["median"] / lvl["post_frf"]["median"]
    lvl["best_regularised_over_post_frf_median"] = (
        min(lvl["tsvd"]["median"], lvl["tikhonov"]["median"]) / lvl["post_frf"]["median"]
    )
    return lvl


def plot(report, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    methods = {
        "dsm": "DSM regression (Eq. 4)",
        "tsvd": "TSVD, best in hindsight",
        "tikhonov": "Tikhonov, best in hindsight",
        "post_dsm": "posterior mean, DSM likelihood",
        "post_frf": "posterior mean, FRF likelihood",
    }
    readings = list(report["readings"])
    fig, axes = plt.subplots(
        1, len(readings), figsize=(5.2 * len(readings), 4.2), sharey=True, squeeze=False
    )
    for ax, reading in zip(axes[0], readings, strict=True):
        levels = report["readings"][reading]
        labels = list(levels)
        x = np.arange(len(labels))
        for i, (m, lab) in enumerate(methods.items()):
            med = [levels[k][m]["median"] for k in labels]
            ax.bar(x + (i - 2) * 0.16, med, width=0.16, label=lab)
        ax.set_yscale("log")
        ax.set_xticks(x, [f"{k} noise" for k in labels])
        ax.set_title(f"reading '{reading}'", fontsize=10)
    axes[0, 0].set_ylabel("median relative error of C (Frobenius)")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle(f"Table 1 system, {report['n_seeds']} noise seeds per level")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
