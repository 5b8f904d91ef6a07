"""Accuracy of the damping matrix: DSM regression, regularised inversion, posteriors.

Table 1 system (the seed's 4-dof chain, 2 % modal damping), 240 lines at 0.5..120 Hz
(Δf = 0.5 Hz; the seed does not state its band), complex noise of std r·|H| per element
and line (the package's convention for "r % noise"; the seed says "% of the dynamic
range", which it does not define further), r = 0.01 %, 0.1 %, 1 %. Per seed and level:

* ``dsm``: the seed's Eq. 4 regression on L = Imag H⁻¹ (``bayesdsm.dsm``);
* ``tsvd`` / ``tikhonov``: regularised inversion of H per line (truncated SVD with a
  relative threshold; Tikhonov ``(HᴴH + λ²I)⁻¹Hᴴ`` with λ relative to σ₁), then the
  same regression, each with the regularisation giving the smallest error (chosen in
  hindsight, knowing the truth: an optimistic bound for those methods);
* ``post_frf`` / ``post_dsm``: posterior means of ``bayesdsm.identify`` with the FRF- and
  DSM-domain likelihoods (noise level known).

Error: relative Frobenius error ‖Ĉ − C‖/‖C‖. Also the mean 90 % interval width
(relative to ‖C‖/4, the rms element size) and the coverage of the true elements.

    python studies/bayes_vs_dsm.py --out DIR [--quick]
"""

import argparse
import json
import time
from pathlib import Path

import numpy as np

import bayesdsm

LEVELS = (1e-4, 1e-3, 1e-2)
TSVD_GRID = np.logspace(-6, -0.5, 23)  # keep σ_i > τ σ_1
TIKH_GRID = np.logspace(-7, -1, 25)  # λ = α σ_1


def noisy(H, r, rng):
    e = rng.standard_normal(H.shape) + 1j * rng.standard_normal(H.shape)
    return H + r * np.abs(H) / np.sqrt(2) * e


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


def one(system, f, r, seed):
    w = 2 * np.pi * f
    C = system.C
    H = noisy(system.frf(f), r, np.random.default_rng(seed))
    out = {}
    d = bayesdsm.dsm(H, f)
    out["dsm"] = float(np.linalg.norm(d.C - C) / np.linalg.norm(C))
    out["tsvd"], out["tsvd_choice"] = best_in_hindsight(tsvd_inverses(H), w, C)
    out["tikhonov"], out["tikhonov_choice"] = best_in_hindsight(tikhonov_inverses(H), w, C)
    rms = np.linalg.norm(C) / C.shape[0]
    for lik in ("frf", "dsm"):
        res = bayesdsm.identify(H, f, likelihood=lik, noise=r, seed=seed)
        lo, hi = res.interval("C", 0.9)
        out[f"post_{lik}"] = float(np.linalg.norm(res.mean("C") - C) / np.linalg.norm(C))
        out[f"width_{lik}"] = float(np.mean(hi - lo) / rms)
        out[f"cover_{lik}"] = float(np.mean((lo <= C) & (C <= hi)))
        out[f"converged_{lik}"] = bool(res.converged)
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", required=True)
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    n_seeds = 3 if args.quick else 50
    system = bayesdsm.seed_4dof()
    f = 0.5 * np.arange(1, 241)
    t0 = time.perf_counter()
    methods = ("dsm", "tsvd", "tikhonov", "post_dsm", "post_frf")
    report = {
        "system": "seed 4-dof chain, Table 1 (k = 1e5 N/m, m = 1 kg, 2 % modal damping)",
        "lines": "240 lines, 0.5..120 Hz, df = 0.5 Hz",
        "noise_convention": "complex noise, std r*|H| per element and line "
                            "(real and imaginary parts each r|H|/sqrt 2)",
        "regularised_estimates": "C symmetrised (the dsm row is the seed's unsymmetrised Eq. 4)",
        "regularisation": "best in hindsight per dataset: TSVD relative threshold grid "
                          f"{TSVD_GRID[0]:.0e}..{TSVD_GRID[-1]:.1e}, Tikhonov lambda/sigma_1 grid "
                          f"{TIKH_GRID[0]:.0e}..{TIKH_GRID[-1]:.0e}",
        "error": "relative Frobenius error of C",
        "n_seeds": n_seeds, "levels": {},
    }
    for r in LEVELS:
        rows = [one(system, f, r, seed) for seed in range(n_seeds)]
        lvl = {}
        for m in methods:
            e = np.array([row[m] for row in rows])
            lvl[m] = {"median": float(np.median(e)), "mean": float(e.mean()),
                      "max": float(e.max())}
        for lik in ("frf", "dsm"):
            lvl[f"interval_width_{lik}"] = float(np.mean([row[f"width_{lik}"] for row in rows]))
            lvl[f"coverage_{lik}"] = float(np.mean([row[f"cover_{lik}"] for row in rows]))
            lvl[f"all_converged_{lik}"] = all(row[f"converged_{lik}"] for row in rows)
        lvl["dsm_over_post_frf_median"] = lvl["dsm"]["median"] / lvl["post_frf"]["median"]
        lvl["best_regularised_over_post_frf_median"] = (
            min(lvl["tsvd"]["median"], lvl["tikhonov"]["median"]) / lvl["post_frf"]["median"])
        report["levels"][f"{100 * r:g}%"] = lvl
        print(f"noise {100 * r:g} %: " + ", ".join(f"{m} {lvl[m]['median']:.2e}" for m in methods)
              + f"; DSM/FRF-posterior {lvl['dsm_over_post_frf_median']:.0f}x"
              + f" [{time.perf_counter() - t0:.0f} s]")
    report["seconds"] = time.perf_counter() - t0
    (out / "bayes_vs_dsm.json").write_text(json.dumps(report, indent=2))
    plot(report, out / "bayes_vs_dsm.png")


def plot(report, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = list(report["levels"])
    methods = {"dsm": "DSM regression (Eq. 4)", "tsvd": "TSVD, best in hindsight",
               "tikhonov": "Tikhonov, best in hindsight", "post_dsm": "posterior mean, DSM likelihood",
               "post_frf": "posterior mean, FRF likelihood"}
    fig, ax = plt.subplots(figsize=(7, 4.2))
    x = np.arange(len(labels))
    for i, (m, lab) in enumerate(methods.items()):
        med = [report["levels"][k][m]["median"] for k in labels]
        ax.bar(x + (i - 2) * 0.16, med, width=0.16, label=lab)
    ax.set_yscale("log")
    ax.set_xticks(x, [f"{k} noise" for k in labels])
    ax.set_ylabel("median relative error of C (Frobenius)")
    ax.set_title(f"Table 1 system, {report['n_seeds']} noise seeds per level")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
