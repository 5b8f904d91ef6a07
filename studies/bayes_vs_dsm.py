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
  DSM-domain likelihoods (noise level known);
* ``post_frf_unknown``: the FRF-domain posterior with ``noise=None``, as a user calls it
  (the error model is then the package's default, whatever the data's reading).

``global`` is the absolute reading: one σ for every element and line.

Error: relative Frobenius error ‖Ĉ − C‖/‖C‖, and the largest element error
max|Ĉ − C| (N s/m). Also the mean 90 % interval width (relative to ‖C‖/4, the rms
element size) and the coverage of the true elements.

``table2c_unknown_noise``: the seed's Table 2(c) reading (1 % of each element's range,
the "range" setting at 1 %), median over the seeds of the largest element error of C
for the known-noise posterior (the limit: its per-element sd is reported) and for
``noise=None``. Issue 12's target: the unknown within 1.5x of the known.

``conventional``: the seed's conventional baseline (Sec. 3.2.2.3, Eq. 13, Table 5) on
random 4-dof chains with non-proportional damping (``bayesdsm.systems.random_system``),
240 lines from 0.5 f₁ to 1.2 f₄, noise 0.1 % of |H| per line: M and K from Eq. 14 (the
real part of the DSM regression), the modal masses M_r and undamped frequencies Ω_r from
them, and damping ratios ξ_r = −Re λ_r/|λ_r| put through Eq. 13 with the real modes Ψ of
(M, K) (``bayesdsm.modal.conventional_from_frf``). Three sources of ξ:

* ``conv_exact``: the best case: the true poles and the noise-free H (Eq. 14 is then
  exact); its error is the bias of assuming proportional damping;
* ``conv_modal_fit``: the poles of a modal fit of the noisy H (``fit_modes`` started at
  every mode of Eq. 14's (M, K), as a stabilisation diagram would find them), as a test
  engineer would obtain them (``n_peaks``: how many modes ``bayesdsm.modal.peaks``
  finds; peak picking alone misses close modes);
* ``conv_frf``: the poles of the DSM-identified (M, K, C) (the function's default);

against ``dsm`` (Eq. 4), ``post_frf`` (noise known) and ``post_frf_unknown`` on the same
data. A proportionally damped control (the seed's 4-dof chain) must give ``conv_exact``
equal to C to rounding.

    python studies/bayes_vs_dsm.py --out DIR [--quick] [--workers N | --scheduler ADDRESS]

``--workers`` / ``--scheduler`` run the seeds on a Dask cluster (each seed one task, one
BLAS thread per task, serially too): the numbers are those of the serial run.
``--quick``: one seed, two random systems and a shorter sampler (``QUICK_SAMPLER``,
recorded in the JSON): a smoke run, not converged-quality numbers.
"""

import time
import warnings

import numpy as np
import scipy.linalg as sla
from _common import cluster, parallel_map, study_args, write_json

import bayesdsm
from bayesdsm.modal import conventional_from_frf, fit_modes, peaks, pole_residue
from bayesdsm.systems import random_system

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

#: Sampler settings of ``--quick`` (``identify``'s keyword arguments); the full run uses
#: the defaults.
QUICK_SAMPLER = {"n_ensembles": 2, "max_steps": 3000, "min_ess": 100}
#: Noise of the conventional comparison: 0.1 % of |H| per line ("line" reading), known.
CONV_LEVEL = 1e-3
#: Issue 12's target for Table 2(c): unknown-noise error within this factor of the known.
TABLE2C_TARGET = 1.5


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


def posterior(H, f, C, seed, sampler, **kw):
    """Posterior-mean errors, 90 % interval width and coverage of ``identify(H, f, **kw)``.

    Warnings are recorded (their class names), not raised: a study reports them.
    """
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = bayesdsm.identify(H, f, seed=seed, **kw, **sampler)
    lo, hi = res.interval("C", 0.9)
    Cm = res.mean("C")
    iu = np.triu_indices(C.shape[0])
    return {
        "err": float(np.linalg.norm(Cm - C) / np.linalg.norm(C)),
        "maxerr": float(np.max(np.abs(Cm - C))),
        "width": float(np.mean(hi - lo) / (np.linalg.norm(C) / C.shape[0])),
        "cover": float(np.mean((lo <= C) & (C <= hi))),
        "sd_upper": [float(x) for x in res.draws("C").reshape(-1, *C.shape).std(axis=0)[iu]],
        "converged": bool(res.converged),
        "adequate": bool(res.adequate),
        # Identification.noise_model is issue 12's addition; before it, noise=None is relative
        "noise_model": str(getattr(res, "noise_model", "relative" if kw["noise"] is None else "given")),
        "warnings": sorted({type(w.message).__name__ for w in caught}),
    }


def one(system, f, r, reading, seed, sampler=None):
    sampler = sampler or {}
    w = 2 * np.pi * f
    C = system.C
    H0 = system.frf(f)
    std = bayesdsm.noise_std(H0, r, reading=reading)
    H = noisy(H0, std, np.random.default_rng(seed))
    out = {}
    d = bayesdsm.dsm(H, f)
    out["dsm"] = float(np.linalg.norm(d.C - C) / np.linalg.norm(C))
    out["maxerr_dsm"] = float(np.max(np.abs(d.C - C)))
    out["tsvd"], out["tsvd_choice"] = best_in_hindsight(tsvd_inverses(H), w, C)
    out["tikhonov"], out["tikhonov_choice"] = best_in_hindsight(tikhonov_inverses(H), w, C)
    runs = {
        "frf": {"likelihood": "frf", "noise": std},
        "dsm": {"likelihood": "dsm", "noise": std},
        "frf_unknown": {"likelihood": "frf", "noise": None},
    }
    for name, kw in runs.items():
        out.update(_keys(posterior(H, f, C, seed, sampler, **kw), name))
    return out


#: Row keys of one posterior run (``<key>_<run name>``) and the field of :func:`posterior`.
_RUN_KEYS = {
    "post": "err",
    "maxerr_post": "maxerr",
    "width": "width",
    "cover": "cover",
    "converged": "converged",
    "adequate": "adequate",
    "sd_upper": "sd_upper",
    "noise_model": "noise_model",
    "warnings": "warnings",
}


def _keys(p: dict, name: str) -> dict:
    """The row entries of the posterior run ``p`` named ``name``."""
    return {f"{key}_{name}": p[field] for key, field in _RUN_KEYS.items()}


def table2c_row(seed, sampler=None):
    """Table 2(c) with the noise known and unknown, one seed: FRF-domain posteriors only.

    Seed 4-dof chain, 240 lines 0.5..120 Hz, complex noise of std 1 % of each element's
    largest |H| ("range"). Returns the keys of :func:`one` for those two posteriors.
    """
    system = bayesdsm.seed_4dof()
    f = 0.5 * np.arange(1, 241)
    H0 = system.frf(f)
    std = bayesdsm.noise_std(H0, 1e-2, reading="range")
    H = noisy(H0, std, np.random.default_rng(seed))
    out = {"maxerr_dsm": float(np.max(np.abs(bayesdsm.dsm(H, f).C - system.C)))}
    for name, noise in (("frf", std), ("frf_unknown", None)):
        p = posterior(H, f, system.C, seed, sampler or {}, likelihood="frf", noise=noise)
        out.update(_keys(p, name))
    return out


def table2c_summary(rows):
    """Median over seeds of the largest element error, known noise against ``noise=None``."""
    known = np.array([row["maxerr_post_frf"] for row in rows])
    unknown = np.array([row["maxerr_post_frf_unknown"] for row in rows])
    sd = np.array([row["sd_upper_frf"] for row in rows])
    dsm = np.array([row["maxerr_dsm"] for row in rows])
    ratio = float(np.median(unknown) / np.median(known))
    return {
        "setting": "seed 4-dof, 240 lines 0.5..120 Hz, noise 1 % of each element's max|H| "
        "('range'), FRF likelihood",
        "n_seeds": len(rows),
        "max_element_error_known_median": float(np.median(known)),
        "max_element_error_unknown_median": float(np.median(unknown)),
        "max_element_error_dsm_median": float(np.median(dsm)),
        "max_element_error_known": known.tolist(),
        "max_element_error_unknown": unknown.tolist(),
        "known_posterior_sd_upper_range": [float(sd.min()), float(sd.max())],
        "coverage_known": float(np.mean([row["cover_frf"] for row in rows])),
        "coverage_unknown": float(np.mean([row["cover_frf_unknown"] for row in rows])),
        "adequate_unknown_fraction": float(np.mean([row["adequate_frf_unknown"] for row in rows])),
        "noise_models_unknown": sorted({row["noise_model_frf_unknown"] for row in rows}),
        "unknown_over_known": ratio,
        "target": TABLE2C_TARGET,
        "target_met": bool(ratio <= TABLE2C_TARGET),
    }


def table2c(seeds, sampler=None):
    """:func:`table2c_summary` of :func:`table2c_row` over ``seeds``."""
    return table2c_summary([table2c_row(s, sampler) for s in seeds])


def conventional_estimates(system, f, H):
    """The conventional (Eq. 13) damping matrices of ``system`` from its noisy FRF ``H``.

    ``conv_exact``: the true poles through Eq. 13 with M, K from Eq. 14 on the noise-free
    FRF; ``conv_modal_fit``: the poles of a modal fit of ``H`` (``fit_modes`` started at
    the undamped frequencies of Eq. 14's (M, K)); ``conv_frf``: the poles of the
    DSM-identified model. Also the number of peaks ``bayesdsm.modal.peaks`` finds (fewer
    than n: peak picking alone would miss a mode).
    """
    lam = pole_residue(system.M, system.K, system.C).poles
    out = {"conv_exact": conventional_from_frf(system.frf(f), f, poles=lam[lam.imag > 0])}
    # The modal fit starts at every mode of Eq. 14's (M, K), as a stabilisation diagram
    # would find them: peak picking alone misses close modes (counted in n_peaks), and a
    # missed mode would get the seed's ξ = 0.01.
    r = bayesdsm.dsm(H, f)
    fn = np.sqrt(np.clip(sla.eigh(0.5 * (r.K + r.K.T), 0.5 * (r.M + r.M.T), eigvals_only=True), 0, None))
    fit = fit_modes(H, f, fn / (2 * np.pi))
    wr = 2 * np.pi * fit.natural_hz
    poles = -fit.zeta * wr + 1j * wr * np.sqrt(1 - fit.zeta**2)
    out["conv_modal_fit"] = conventional_from_frf(H, f, poles=poles)
    out["conv_frf"] = conventional_from_frf(H, f)
    return out, int(peaks(H, f).size)


def conventional_one(system_seed, sampler=None):
    """One random 4-dof chain: conventional estimates, DSM, posteriors (noise known, unknown).

    ``system_seed`` ``None`` is the proportionally damped control (the seed's 4-dof chain).
    """
    system = bayesdsm.seed_4dof() if system_seed is None else random_system(4, seed=system_seed)
    fn = system.natural_frequencies()
    f = np.linspace(0.5 * fn[0], 1.2 * fn[-1], 240)
    C = system.C
    H0 = system.frf(f)
    std = bayesdsm.noise_std(H0, CONV_LEVEL)
    seed = 0 if system_seed is None else system_seed
    H = noisy(H0, std, np.random.default_rng(seed))
    est, n_peaks = conventional_estimates(system, f, H)
    est["dsm"] = bayesdsm.dsm(H, f).C
    out = {"n_peaks": n_peaks, "natural_hz": fn.tolist()}
    for m, Cm in est.items():
        out[m] = float(np.linalg.norm(Cm - C) / np.linalg.norm(C))
        out[f"maxerr_{m}"] = float(np.max(np.abs(Cm - C)))
    for name, noise in (("post_frf", std), ("post_frf_unknown", None)):
        p = posterior(H, f, C, seed, sampler or {}, likelihood="frf", noise=noise)
        out[name], out[f"maxerr_{name}"] = p["err"], p["maxerr"]
        out[f"cover_{name}"], out[f"converged_{name}"] = p["cover"], p["converged"]
    return out


CONV_METHODS = ("conv_exact", "conv_modal_fit", "conv_frf", "dsm", "post_frf", "post_frf_unknown")


def conventional_summary(rows, control):
    """Error quantiles of every method over the random systems, and the control."""
    out = {
        "systems": "bayesdsm.systems.random_system(4, seed=s), s = 0..n-1: grounded chains, "
        "modal damping 1-5 % plus a non-proportional dashpot part of relative size 0.5",
        "lines": "240 lines, 0.5 f1 .. 1.2 f4",
        "noise": f"complex, std {100 * CONV_LEVEL:g} % of |H| per line; known to post_frf",
        "convention": "seed Sec. 3.2.2.3: M, K from Eq. 14 (symmetric parts), M_r and Omega_r "
        "from (M, K), xi_r = -Re(lambda_r)/|lambda_r| paired with the mode of (M, K) nearest in "
        "frequency, C from Eq. 13; a mode without a pole gets xi = 0.01 (the seed's choice for "
        "its rigid-body modes)",
        "n_systems": len(rows),
        "n_systems_modes_missed_by_peaks": int(sum(row["n_peaks"] < 4 for row in rows)),
        "methods": {},
        "proportional_control": {m: control[m] for m in ("conv_exact", "conv_frf", "dsm")},
    }
    for m in CONV_METHODS:
        e = np.array([row[m] for row in rows])
        me = np.array([row[f"maxerr_{m}"] for row in rows])
        out["methods"][m] = {
            "median": float(np.median(e)),
            "min": float(e.min()),
            "max": float(e.max()),
            "max_element_error_median": float(np.median(me)),
        }
    for m in ("post_frf", "post_frf_unknown"):
        out["methods"][m]["coverage"] = float(np.mean([row[f"cover_{m}"] for row in rows]))
        out["methods"][m]["all_converged"] = all(row[f"converged_{m}"] for row in rows)
    med = out["methods"]
    out["conv_exact_over_dsm_median"] = med["conv_exact"]["median"] / med["dsm"]["median"]
    out["conv_exact_over_post_frf_median"] = med["conv_exact"]["median"] / med["post_frf"]["median"]
    return out


def conventional_section(n_systems, sampler=None, client=None):
    """:func:`conventional_summary` over ``n_systems`` random chains and the control."""
    rows = parallel_map(conventional_one, [(s, sampler) for s in range(n_systems)], client)
    control = proportional_control()
    return conventional_summary(rows, control)


def proportional_control():
    """Errors of the conventional estimates and the DSM on the proportional control."""
    system = bayesdsm.seed_4dof()
    f = 0.5 * np.arange(1, 241)
    H0 = system.frf(f)
    est, _ = conventional_estimates(system, f, H0)
    est["dsm"] = bayesdsm.dsm(H0, f).C
    C = system.C
    return {m: float(np.linalg.norm(Cm - C) / np.linalg.norm(C)) for m, Cm in est.items()}


def main(argv: list[str] | None = None) -> None:
    args = study_args(__doc__, argv, parallel=True)
    with cluster(args.workers, args.scheduler) as client:
        run(args, client)


def run(args, client):
    """Every reading and level, the seeds of each on ``client`` (or serially); then the
    Table 2(c) summary and the conventional comparison."""
    out = args.out
    n_seeds = 1 if args.quick else 50
    n_systems = 2 if args.quick else 20
    sampler = dict(QUICK_SAMPLER) if args.quick else {}
    system = bayesdsm.seed_4dof()
    f = 0.5 * np.arange(1, 241)
    t0 = time.perf_counter()
    methods = ("dsm", "tsvd", "tikhonov", "post_dsm", "post_frf", "post_frf_unknown")
    report = {
        "system": "seed 4-dof chain, Table 1 (k = 1e5 N/m, m = 1 kg, 2 % modal damping)",
        "lines": "240 lines, 0.5..120 Hz, df = 0.5 Hz",
        "noise_convention": "complex noise of std sigma (real and imaginary parts each "
        "sigma/sqrt 2); sigma = r*|H_ij(w)| ('line'), r*max_w|H_ij| "
        "('range'), r*max|H| ('global'); post_frf and post_dsm know sigma, "
        "post_frf_unknown is identify(noise=None)",
        "regularised_estimates": "C symmetrised (the dsm row is the seed's unsymmetrised Eq. 4)",
        "regularisation": "best in hindsight per dataset: TSVD relative threshold grid "
        f"{TSVD_GRID[0]:.0e}..{TSVD_GRID[-1]:.1e}, Tikhonov lambda/sigma_1 grid "
        f"{TIKH_GRID[0]:.0e}..{TIKH_GRID[-1]:.0e}",
        "error": "relative Frobenius error of C; max_element_error: max|C_hat - C| (N s/m)",
        "n_seeds": n_seeds,
        "sampler": sampler or "identify's defaults",
        "readings": {},
    }
    table2c_rows = []
    for reading in READINGS:
        report["readings"][reading] = {}
        # every level and seed of one reading at once (one task each on a cluster)
        tasks = [(system, f, r, reading, s, sampler) for r in LEVELS for s in range(n_seeds)]
        rows_all = parallel_map(one, tasks, client)
        for i, r in enumerate(LEVELS):
            rows = rows_all[i * n_seeds : (i + 1) * n_seeds]
            if reading == "range" and r == 1e-2:
                table2c_rows = rows
            lvl = summarise(rows, methods)
            report["readings"][reading][f"{100 * r:g}%"] = lvl
            print(
                f"{reading:>6} noise {100 * r:g} %: "
                + ", ".join(f"{m} {lvl[m]['median']:.2e}" for m in methods)
                + f"; DSM/FRF-posterior {lvl['dsm_over_post_frf_median']:.0f}x"
                + f"; unknown/known noise {lvl['unknown_over_known_median']:.1f}x"
                + f" [{time.perf_counter() - t0:.0f} s]",
                flush=True,
            )
            report["seconds"] = time.perf_counter() - t0
            write_json(out / "bayes_vs_dsm.json", report)  # after every reading: partial runs
    t2 = report["table2c_unknown_noise"] = table2c_summary(table2c_rows)
    print(
        f"Table 2(c), noise unknown: largest element error {t2['max_element_error_unknown_median']:.2f}"
        f" N s/m against {t2['max_element_error_known_median']:.2f} known "
        f"({t2['unknown_over_known']:.1f}x; target {TABLE2C_TARGET}x)",
        flush=True,
    )
    cv = report["conventional"] = conventional_section(n_systems, sampler, client)
    print(
        f"conventional (Eq. 13), {n_systems} random 4-dof chains: "
        + ", ".join(
            f"{m} {v['median']:.2e} [{v['min']:.2e}, {v['max']:.2e}]" for m, v in cv["methods"].items()
        ),
        flush=True,
    )
    report["seconds"] = time.perf_counter() - t0
    write_json(out / "bayes_vs_dsm.json", report)
    plot(report, out / "bayes_vs_dsm.png")


def summarise(rows, methods):
    """Median / mean / max error per method, interval widths, coverage, convergence."""
    lvl = {}
    for m in methods:
        e = np.array([row[m] for row in rows])
        lvl[m] = {"median": float(np.median(e)), "mean": float(e.mean()), "max": float(e.max())}
    for lik in ("frf", "dsm", "frf_unknown"):
        lvl[f"interval_width_{lik}"] = float(np.mean([row[f"width_{lik}"] for row in rows]))
        lvl[f"coverage_{lik}"] = float(np.mean([row[f"cover_{lik}"] for row in rows]))
        lvl[f"all_converged_{lik}"] = all(row[f"converged_{lik}"] for row in rows)
        lvl[f"adequate_fraction_{lik}"] = float(np.mean([row[f"adequate_{lik}"] for row in rows]))
    lvl["max_element_error_median"] = {
        m: float(np.median([row[f"maxerr_{m}"] for row in rows]))
        for m in ("dsm", "post_dsm", "post_frf", "post_frf_unknown")
    }
    lvl["noise_models_frf_unknown"] = sorted({row["noise_model_frf_unknown"] for row in rows})
    lvl["dsm_over_post_frf_median"] = lvl["dsm"]["median"] / lvl["post_frf"]["median"]
    lvl["unknown_over_known_median"] = lvl["post_frf_unknown"]["median"] / lvl["post_frf"]["median"]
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
        "post_frf_unknown": "posterior mean, FRF likelihood, noise=None",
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
            ax.bar(x + (i - 2.5) * 0.14, med, width=0.14, label=lab)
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
