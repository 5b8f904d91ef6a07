"""Simulation-based calibration of ``identify(FRFEstimate, prior=...)`` on simulated tests.

SBC (Talts et al. 2018): draw the truth from the prior, simulate data from it, identify
with the same prior, and rank the truth among the posterior draws. If the posterior is
right, every element's rank is uniform. A posterior that is too narrow gives U-shaped
ranks (the truth often beyond every draw); a biased one gives ranks piled on one side.

* **Prior** (``bayesdsm.Prior``): Wishart with ``ν = DOF`` (30) degrees of freedom on
  ``M``, ``K`` and ``C``, centred on a reference grounded 3-dof chain
  (``random_system(3, REFERENCE_SEED)``); a diagonal element varies by ``√(2/ν)`` = 26 %,
  so the natural frequencies vary by about ±15 % and the modal damping by a factor of
  two between draws. ``log s ~ N(0, 2²)`` for the scale of the estimate's covariance.
  ``ν = 30`` and not the default ``n + 3``: a draw must stay a structure that the fixed
  band measures (``n + 3`` moves modes by factors of several, out of the band).
* **Data**: ``bayesdsm.testsim.acquire`` of the drawn system: a MIMO random test
  (Hann, 50 % overlap, H1), 512 Hz analysis rate simulated 8× faster and decimated by a
  zero-phase FIR on force and response, accelerations with white sensor noise. The
  averages (8, 16 or 31) and the sensor noise (log-uniform 3e-4 to 3e-3 of the RMS
  response) are drawn per dataset independently of the truth. Lines: a fixed band
  (``BAND``, about 0.4× the reference's first mode to 1.6× its last), every
  ``LINE_STEP``-th line of the estimate's 0.25 Hz grid: fixed, so the band tells the
  posterior nothing about the truth.
* **Identification**: ``identify(estimate, prior=prior)``: the estimate's H1 row
  covariance with a sampled scale ``s`` and the Hann window's bias model.
* **Ranks**: of the true ``C_ij`` (upper triangle, 6 elements) among ``N_RANK`` (99)
  draws equally spaced in the pooled chains: ranks 0–99.

The noise scale is not ranked: its truth is not drawn from the prior (the data's
errors are those of the H1 estimator, ``s ≈ 1``, whatever the prior says). It is well
determined by the data (thousands of lines and elements), so the posterior of C is
effectively conditional on it.

**Measured** (``--n 200``, 2026-12-21, one core under a load of 5–7, median 7.8 s per
dataset; all 200 converged and adequate): ranks U-shaped, not shifted. Pooled over the
6 elements: 166 and 173 of 1200 ranks in the two outer bins against 120 expected (share
0.283 ± 0.015 per dataset, against 0.20), chi-square p 6e-10; mean rank/99 0.498.
Per element chi-square p 0.00092 (C[00]) to 0.4. 90 % coverage 0.841; sd of (posterior
mean − truth)/posterior sd 1.16: the intervals are about 15–20 % too narrow. By
averages: 8 → coverage 0.833, z sd 1.21; 16 → 0.842, 1.13; 31 → 0.850, 1.11. Not
related to the sensor noise level, the smallest damping ratio or the highest mode
(Spearman p > 0.1 for each, against the per-dataset mean z²). Those numbers are with
the likelihood whitening each output row independently.

**Measured again** (``--n 100``, 2026-12-21, after ``identify(estimate)`` whitens each
line by its full error covariance, rows correlated through ``G_vv``; median 4.4 s per
dataset, all converged and adequate): pooled chi-square p 0.026, per element 0.059 to
0.88; outer-bin share 0.248 ± 0.021; 90 % coverage 0.852; z sd 1.18. By averages:
8 → coverage 0.758, outer share 0.369, z sd 1.40; 16 → 0.887, 0.190, 1.10; 31 → 0.950,
0.133, 0.86: too narrow with few averages (the H1 errors' heavy tails, which the
Gaussian ignores), slightly too wide with many.

    python studies/sbc_realistic.py --out DIR [--quick] [--n 100] [--workers N]

``--quick``: 3 datasets. Each dataset takes ~15 s on one idle core.
"""

from __future__ import annotations

import json
import time
import warnings
from pathlib import Path

import numpy as np
from _common import cluster, parallel_map, study_args, write_json
from scipy import stats

import bayesdsm as bd
from bayesdsm.systems import random_system
from bayesdsm.testsim import acquire

N_DOF = 3
REFERENCE_SEED = 2028
DOF = 30.0
NOISE_LOG_SD = 2.0
N_RANK = 99  # draws among which the truth is ranked: ranks 0..N_RANK
N_BINS = 10
FS, OVERSAMPLE, NPERSEG = 512.0, 8, 2048
LINE_STEP = 4
SAMPLER = {"max_steps": 2000, "min_ess": 100}
N_DATASETS = 100


def reference() -> bd.System:
    """The prior's centre: a random grounded 3-dof chain (fixed seed)."""
    return random_system(N_DOF, REFERENCE_SEED)


def prior() -> bd.Prior:
    """The prior of the truths and of the identification (module docstring)."""
    s = reference()
    return bd.Prior(M=s.M, K=s.K, C=s.C, dof=DOF, noise_median=1.0, noise_log_sd=NOISE_LOG_SD)


def band() -> tuple[float, float]:
    """The fixed analysis band (Hz): 0.4 × the reference's first mode to 1.6 × its last."""
    fn = reference().natural_frequencies()
    return float(0.4 * fn[0]), float(min(1.6 * fn[-1], 0.4 * FS))


def draw(i: int) -> tuple[bd.System, dict]:
    """Dataset ``i``'s truth (from the prior) and test settings (seeded by ``i``)."""
    rng = np.random.default_rng([2029, i])
    theta = prior().sample(rng)
    system = bd.System(theta["M"], theta["K"], theta["C"], name=f"prior draw {i}")
    cfg = {
        "index": i,
        "n_averages": int(rng.choice([8, 16, 31])),
        "output_noise": float(np.exp(rng.uniform(np.log(3e-4), np.log(3e-3)))),
        "seed": int(rng.integers(2**31)),
    }
    return system, cfg


def run_dataset(i: int, sampler: dict | None = None) -> dict:
    """Dataset ``i``: truth, simulated test, identification, ranks of C's upper triangle."""
    sampler = SAMPLER if sampler is None else sampler
    system, cfg = draw(i)
    t0 = time.perf_counter()
    est = acquire(
        system,
        test="random",
        fs=FS,
        nperseg=NPERSEG,
        oversample=OVERSAMPLE,
        n_averages=cfg["n_averages"],
        output_noise=cfg["output_noise"],
        seed=cfg["seed"],
    )
    lo, hi = band()
    sel = np.flatnonzero((est.freqs >= lo) & (est.freqs <= hi))[::LINE_STEP]
    t_sim = time.perf_counter() - t0
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = bd.identify(
            est.select(sel), prior=prior(), seed=np.random.default_rng([2030, i]), **sampler
        )
    draws = res.draws("C")
    thin = draws[np.linspace(0, draws.shape[0] - 1, N_RANK).astype(int)]
    iu = np.triu_indices(N_DOF)
    C = system.C
    q05, q95 = np.quantile(draws, [0.05, 0.95], axis=0)
    fn = system.natural_frequencies()
    return {
        "config": cfg,
        "natural_frequencies_hz": [float(x) for x in fn],
        "damping_ratios": [float(x) for x in system.modes()[1]],
        "n_lines": int(sel.size),
        "ranks": np.sum(thin < C, axis=0)[iu].astype(int).tolist(),
        "hits": ((q05 <= C) & (C <= q95))[iu].astype(int).tolist(),
        "z": ((draws.mean(axis=0) - C) / draws.std(axis=0))[iu].tolist(),
        "noise_scale": float(np.median(res.draws("noise_scale"))),
        "converged": bool(res.converged),
        "adequate": bool(res.adequate),
        "warnings": sorted({type(w.message).__name__ for w in caught}),
        "seconds_simulation": t_sim,
        "seconds": time.perf_counter() - t0,
    }


def rank_statistics(ranks: np.ndarray, n_rank: int = N_RANK, n_bins: int = N_BINS) -> dict:
    """Uniformity of ranks ``(n_datasets, n_elements)`` in ``0..n_rank``, per element and pooled.

    Per column and for all columns pooled: the counts in ``n_bins`` equal bins, the
    chi-square and KS p-values against uniform (KS on ``(rank + ½)/(n_rank + 1)``), the
    mean of ``u = rank/n_rank`` (0.5 if unbiased; above: the truth above the draws, the
    posterior biased low) and the share in the two outer bins (``2/n_bins`` if calibrated;
    more: too narrow). The pooled test treats the elements of one dataset as independent,
    which they are not; it is a summary, the per-element tests are the claims.
    """
    ranks = np.asarray(ranks, dtype=int)
    cols = [ranks[:, j] for j in range(ranks.shape[1])] + [ranks.ravel()]
    names = [f"C[{a}{b}]" for a, b in zip(*np.triu_indices(N_DOF), strict=True)][: ranks.shape[1]]
    out = {}
    for name, r in zip([*names, "pooled"], cols, strict=True):
        counts = np.bincount(r * n_bins // (n_rank + 1), minlength=n_bins)
        u = (r + 0.5) / (n_rank + 1)
        out[name] = {
            "counts": counts.tolist(),
            "chi2_p": float(stats.chisquare(counts).pvalue),
            "ks_p": float(stats.kstest(u, "uniform").pvalue),
            "mean_u": float(np.mean(r / n_rank)),
            "outer_share": float((counts[0] + counts[-1]) / r.size),
        }
    return out


def summarise(rows: list[dict]) -> dict:
    ranks = np.array([r["ranks"] for r in rows])
    hits = np.array([r["hits"] for r in rows])
    z = np.array([r["z"] for r in rows])
    avg = np.array([r["config"]["n_averages"] for r in rows])
    return {
        "n_datasets": len(rows),
        "ranks": rank_statistics(ranks),
        "coverage_90_pooled": float(hits.mean()),
        "by_averages": {
            int(a): {
                "n_datasets": int(np.sum(avg == a)),
                "coverage_90": float(hits[avg == a].mean()),
                "outer_share": float(
                    np.mean((ranks[avg == a] * N_BINS // (N_RANK + 1)) % (N_BINS - 1) == 0)
                ),
                "z_sd": float(z[avg == a].std()),
            }
            for a in np.unique(avg)
        },
        "z_sd_pooled": float(z.std()),
        "converged": int(sum(r["converged"] for r in rows)),
        "adequate": int(sum(r["adequate"] for r in rows)),
        "noise_scale_median": float(np.median([r["noise_scale"] for r in rows])),
        "seconds_median": float(np.median([r["seconds"] for r in rows])),
    }


def report(summary: dict) -> str:
    lines = [
        f"SBC of identify(FRFEstimate, prior) on {summary['n_datasets']} datasets "
        f"(ranks 0..{N_RANK}, {N_BINS} bins)",
        f"{'element':8s} {'counts per bin':44s} {'chi2 p':>8s} {'KS p':>8s} "
        f"{'mean u':>7s} {'outer':>6s}",
    ]
    for name, s in summary["ranks"].items():
        lines.append(
            f"{name:8s} {' '.join(f'{c:3d}' for c in s['counts']):44s} {s['chi2_p']:8.2g} "
            f"{s['ks_p']:8.2g} {s['mean_u']:7.3f} {s['outer_share']:6.3f}"
        )
    for a, g in summary["by_averages"].items():
        lines.append(
            f"{a:3d} averages ({g['n_datasets']} datasets): 90 % coverage {g['coverage_90']:.3f}, "
            f"outer-bin share {g['outer_share']:.3f}, sd of z {g['z_sd']:.2f}"
        )
    lines.append(
        f"90 % coverage pooled {summary['coverage_90_pooled']:.3f}; sd of (mean - truth)/sd "
        f"{summary['z_sd_pooled']:.2f}; converged {summary['converged']}, adequate "
        f"{summary['adequate']} of {summary['n_datasets']}; median noise scale "
        f"{summary['noise_scale_median']:.3f}; median {summary['seconds_median']:.1f} s per dataset"
    )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> dict:
    import argparse
    import sys

    pre = argparse.ArgumentParser(add_help=False)
    pre.add_argument("--n", type=int, default=N_DATASETS, help="number of datasets")
    known, rest = pre.parse_known_args(sys.argv[1:] if argv is None else argv)
    ap_args = study_args(__doc__, rest, parallel=True, quick_help="3 datasets")
    n = 3 if ap_args.quick else known.n
    out: Path = ap_args.out
    log = out / "sbc_rows.jsonl"
    done = {}
    if log.exists():  # resume: rows already written are kept
        for line in log.read_text().splitlines():
            row = json.loads(line)
            done[row["config"]["index"]] = row
    todo = [i for i in range(n) if i not in done]
    with cluster(ap_args.workers, ap_args.scheduler) as client:
        if client is None:  # serial: write each row as it comes, so a partial run counts
            for i in todo:
                row = parallel_map(run_dataset, [(i,)])[0]
                done[i] = row
                with log.open("a") as fh:
                    fh.write(json.dumps(row) + "\n")
        else:
            for row in parallel_map(run_dataset, [(i,) for i in todo], client):
                done[row["config"]["index"]] = row
                with log.open("a") as fh:
                    fh.write(json.dumps(row) + "\n")
    rows = [done[i] for i in sorted(done) if i < n]
    summary = summarise(rows)
    write_json(out / "sbc_realistic.json", {"summary": summary, "rows": rows})
    print(report(summary))
    return summary


if __name__ == "__main__":
    main()
