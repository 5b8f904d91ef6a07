"""Realistic calibration and accuracy suite: damping identified from simulated tests.

Every dataset is a vibration test simulated in the time domain by
``bayesdsm.testsim.acquire`` (512 Hz × 8, decimated by the zero-phase FIR anti-alias
filter on force and response alike, white sensor noise on the accelerations, H1): MIMO
random (Hann, 50 % overlap), burst random (rect) or roving-hammer impact (force window,
exponential window on both channels). Systems: random 3-dof chains, fixed
(``random_system``) or free–free (random masses and springs, modal damping plus
dashpots between the masses; the rigid-body mode undamped). The number of averages and
the noise level vary per dataset; the noise level is unknown to the methods under
test. Lines: ``0.5 f₁`` (free–free: ``0.5`` × first elastic mode) to
``min(1.3 f_n, 180 Hz)``, thinned to about ``N_LINES`` lines, resonances included.

Per dataset, the error of C (largest element error ``max|Ĉ − C|`` and relative
Frobenius error) of:

* ``dsm``: the DSM regression (``bayesdsm.dsm``, Eq. 4) on the same lines;
* ``none``: ``identify(H, f, noise=None)`` on H alone, as a user calls it;
* ``estimate``: ``identify(FRFEstimate)`` (for impact tests it reads the exponential
  response window from the estimate and returns the structure's C);
* ``oracle``: the same posterior given the true error statistics. Random and burst:
  ``identify`` of the estimate whose spectra are their expectations, the means of
  ``G_xx``, ``G_yx`` and of the residual cross-spectrum ``Ĝ_vv`` over ``N_REPEAT`` (12)
  repetitions of the same test with other seeds (new forces and noise, so leakage is
  included), so that its error covariance ``conj(G_xx⁻¹) ⊗ G_vv / d``
  (``estimate_likelihood.error_covariance``: correlated along a row *and* between
  rows) is the expected one; the data ``H`` are the dataset's. Impact: the same, over
  ``N_REPEAT`` further noise realisations of the dataset's own test (its hits; the
  errors are the sensor noise's), so that the likelihood is the estimate's (the
  exponential window and the lines' correlation it causes,
  ``estimate_likelihood.LineCorrelation``). ``oracle_kind`` says which.
  The oracle's covariance is taken as known (the Gaussian likelihood, which
  ``identify`` uses for an estimate today; were the matrix-t of an estimated noise
  spectrum enabled, the oracle would need it off).

For impact tests the data are the exponentially windowed FRF (every pole moved by
``−1/τ``); the known window is removed as a user would: receptance
``H_acc/(jω + 1/τ)²`` and ``C = C_w − 2M/τ`` on every draw (and on the DSM fit),
except for ``estimate`` and ``oracle``, whose posteriors are of the structure's C
already.

``laplace=True`` (``--laplace``) replaces the sampler by the Laplace approximation at
each method's mode, ``identify(..., method="laplace")`` (the mode and covariance root
``identify`` starts its walkers from; 4 × 1000 Gaussian draws inside the prior's
support), for runs on a loaded machine: the posterior's accuracy is then that of its
mode. The truncation to the support matters on the free–free chains, whose undamped
rigid-body mode puts C's mode at the edge of the PSD cone: on the six free–free datasets
among the first 12, untruncated draws (this study before 2026-12-21's public
``method="laplace"``) gave posterior sds 1.3–2.1× the sampler's on 2–3 of them and
covered 29, 26 and 35 of 36 elements (none, estimate, oracle) against the sampler's 26,
20 and 30; the truncated draws cover 24, 21 and 27 with sds within 0.96–1.52× (median
per dataset). The fixed chains' results are bit-identical either way. Over all 120
datasets the free–free coverage (none, estimate, oracle) went from 0.74, 0.77, 0.77
untruncated to 0.66, 0.67, 0.70, and the pooled from 0.72, 0.76, 0.79 to 0.68, 0.72,
0.76 (``estimate`` over the oracle 1.202 → 1.201).

Coverage: of the 90 % equal-tailed intervals of C's upper triangle, pooled.

Output in ``--out``: ``realistic_suite.json`` (settings, summary per test type and
pooled, every dataset), ``realistic_suite.md`` (:func:`markdown`: per test type, every
method's median error and coverage, ratios and counts) and the rows as they finish
(``realistic_suite_rows.jsonl``).

    python studies/realistic_suite.py --out DIR [--quick] [--laplace] [--datasets N]
        [--workers N | --scheduler ADDRESS]

``--quick``: 3 datasets (one per test type, < 3 min on 2 cores). Full run: 120 datasets,
about 22 min on 2 workers (sampler ``max_steps=2000``, ``min_ess=100``); ``--datasets N``
the first N (every test type and system kind alternate, so any N ≥ 6 spans them).
"""

from __future__ import annotations

import dataclasses
import json
import time
import warnings
from pathlib import Path

import numpy as np
from _common import _one_blas_thread, cluster, parallel_map, study_args, write_json

import bayesdsm as bd
from bayesdsm.systems import chain, modal_damping, random_system
from bayesdsm.testsim import acquire, true_frf
from bayesdsm.testsim.estimate import FRFEstimate

N_DOF = 3
N_LINES = 120
N_REPEAT = 12
N_RANK = 99  # draws, equally spaced, among which the truth is ranked (SBC)
FS, OVERSAMPLE, NPERSEG = 512.0, 8, 2048
TESTS = ("random", "burst", "impact")
SAMPLER = {"max_steps": 2000, "min_ess": 100}
METHODS = ("dsm", "none", "estimate", "oracle")


def free_free(rng: np.random.Generator, n: int = N_DOF) -> bd.System:
    """A random free–free chain: masses 0.5–2 kg, springs 0.5–2·10⁵ N/m (log-uniform),
    modal damping 1–5 % plus dashpots between the masses (rigid-body mode undamped)."""
    masses = np.exp(rng.uniform(np.log(0.5), np.log(2.0), n))
    springs = 1e5 * np.exp(rng.uniform(np.log(0.5), np.log(2.0), n - 1))
    M, K = chain(masses, springs, grounded=(False, False))
    C0 = modal_damping(M, K, rng.uniform(0.01, 0.05, n))
    _, Cd = chain(np.ones(n), rng.uniform(0.0, 1.0, n - 1), grounded=(False, False))
    # modal_damping leaves ~1e-9 of C on the rigid-body mode (the eigensolver's round-off
    # in the zero eigenvalue); remove it exactly: the rigid-body mode is the uniform vector
    one = np.ones(n)
    P = np.eye(n) - np.outer(one, one @ M) / (one @ M @ one)
    C0 = P.T @ C0 @ P
    C = C0 + 0.5 * np.trace(C0) / np.trace(Cd) * Cd
    return bd.System(M, K, 0.5 * (C + C.T), name=f"random free-free {n}-dof chain")


def config(i: int) -> dict:
    """Test settings of dataset ``i``: test type, system, averages, noise (seeded by i)."""
    rng = np.random.default_rng([2027, i])
    test = TESTS[i % 3]
    free = (i // 3) % 2 == 1
    averages = {"random": (8, 16, 31), "burst": (8, 16), "impact": (3, 5, 8)}[test]
    return {
        "index": i,
        "test": test,
        "free_free": free,
        "n_averages": int(rng.choice(averages)),
        "output_noise": float(np.exp(rng.uniform(np.log(3e-4), np.log(3e-3)))),
        "system_seed": int(rng.integers(2**31)),
        "seed": int(rng.integers(2**31)),
    }


def system_of(cfg: dict) -> bd.System:
    rng = np.random.default_rng(cfg["system_seed"])
    return free_free(rng) if cfg["free_free"] else random_system(N_DOF, rng)


def lines(system: bd.System, freqs: np.ndarray, n_lines: int) -> np.ndarray:
    """Indices of the analysis lines (module docstring)."""
    fn = system.natural_frequencies()
    fn = fn[fn > 1e-6 * fn.max()]
    sel = np.flatnonzero((freqs >= 0.5 * fn[0]) & (freqs <= min(1.3 * fn[-1], 180.0)))
    return sel[:: max(1, sel.size // n_lines)]


def _acquire(system: bd.System, cfg: dict, seed: int, realisations: int | None = None):
    return acquire(
        system,
        test=cfg["test"],
        fs=FS,
        nperseg=NPERSEG,
        oversample=OVERSAMPLE,
        n_averages=cfg["n_averages"],
        output_noise=cfg["output_noise"],
        burst=0.4,
        realisations=realisations,
        seed=seed,
    )


def expected_estimate(est: FRFEstimate, reps: list[FRFEstimate]) -> FRFEstimate:
    """``est`` with its spectra replaced by their means over the repetitions ``reps``.

    ``H`` stays the dataset's. ``G_xx`` and ``G_yx`` are the means; ``G_yy`` is set so
    that the residual cross-spectrum ``G_yy − G_yx G_xx⁻¹ G_yxᴴ`` is the mean of the
    repetitions' own ``Ĝ_vv`` (whose expectation carries the ``1 − n_in/n_d`` of an
    estimated noise spectrum that ``row_covariance``'s ``d = n_d − n_in`` undoes), and
    the coherence is ``1 − G_vv,oo/G_yy,oo``.
    """

    def gvv(e: FRFEstimate) -> np.ndarray:
        return e.Gyy - e.Gyx @ np.linalg.solve(e.Gxx, np.conj(np.swapaxes(e.Gyx, -1, -2)))

    Gxx = np.mean([r.Gxx for r in reps], axis=0)
    Gyx = np.mean([r.Gyx for r in reps], axis=0)
    Gvv = np.mean([gvv(r) for r in reps], axis=0)
    Gyy = Gvv + Gyx @ np.linalg.solve(Gxx, np.conj(np.swapaxes(Gyx, -1, -2)))
    Gyy = 0.5 * (Gyy + np.conj(np.swapaxes(Gyy, -1, -2)))
    dv, dy = np.einsum("koo->ko", Gvv).real, np.einsum("koo->ko", Gyy).real
    coh = np.clip(1.0 - dv / dy, 0.0, 1.0)
    return dataclasses.replace(est, Gxx=Gxx, Gyx=Gyx, Gyy=Gyy, coherence=coh)


def run_dataset(
    i: int, n_lines: int = N_LINES, n_repeat: int = N_REPEAT, sampler=None, laplace: bool = False
) -> dict:
    """All methods on dataset ``i``: errors of C, coverage indicators, diagnostics.

    ``laplace``: the Laplace approximation at each method's mode instead of the sampler
    (``identify(..., method="laplace")``).
    """
    cfg = config(i)
    sampler = SAMPLER if sampler is None else sampler
    system = system_of(cfg)
    t0 = time.perf_counter()
    est = _acquire(system, cfg, cfg["seed"])
    sel = lines(system, est.freqs, n_lines)
    f = est.freqs[sel]
    tau = est.window_parameters["response"] if cfg["test"] == "impact" else None
    a = 0.0 if tau is None else 1.0 / tau
    to_rec = 1.0 / (2j * np.pi * f + a)[:, None, None] ** 2  # accelerance -> receptance
    H = est.H[sel] * to_rec
    H_true = true_frf(system, est)[sel] * to_rec
    if cfg["test"] == "impact":  # the dataset's own hits, other noise (the first is est)
        reps = _acquire(system, cfg, cfg["seed"], realisations=n_repeat + 1)[1:]
    else:
        reps = [_acquire(system, cfg, cfg["seed"] + 1 + r) for r in range(n_repeat)]
    t_sim = time.perf_counter() - t0
    C_true = system.C
    iu = np.triu_indices(system.n)
    out = {"config": cfg, "n_lines": int(sel.size), "band_hz": [float(f[0]), float(f[-1])]}
    out["H_error_median_rel"] = float(np.median(np.abs(H - H_true) / np.abs(H_true)))
    d = bd.dsm(H, f)
    out["dsm"] = _errors(d.C - 2 * a * d.M, C_true)
    seed = np.random.SeedSequence([2027, i, 1])
    seeds = [np.random.default_rng(s) for s in seed.spawn(3)]
    impact = cfg["test"] == "impact"
    out["oracle_kind"] = "expected error covariance" + (" (noise realisations)" if impact else "")

    def fit(data, freqs=None, noise=None, g=None):
        opts = {"method": "laplace"} if laplace else sampler
        res = bd.identify(data, freqs, noise=noise, seed=g, **opts)
        return {
            "C": res.draws("C"),
            "M": res.draws("M"),
            "converged": bool(res.converged),
            "adequate": bool(getattr(res, "adequate", True)),
            "noise_model": str(getattr(res, "noise_model", "relative")),
            # the fraction of the Laplace Gaussian's draws inside the prior's support
            "laplace_inside": float(res.idata.attrs["laplace_inside"]) if laplace else None,
        }

    # identify(estimate) reads an impact test's exponential window from the estimate
    expected = expected_estimate(est, reps).select(sel)
    calls = [
        ("none", lambda g: fit(H, f, None, g)),
        ("oracle", lambda g: fit(expected, g=g)),
        ("estimate", lambda g: fit(est.select(sel), g=g)),
    ]
    for name, call in calls:
        g = seeds[METHODS.index(name) - 1]
        t1 = time.perf_counter()
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            res = call(g)
        draws = res["C"]
        if a and name == "none":  # the windowed structure's C, the window removed here
            draws = draws - 2 * a * res["M"]
        lo, hi = np.quantile(draws, [0.05, 0.95], axis=0)
        thin = draws[np.linspace(0, draws.shape[0] - 1, N_RANK).astype(int)]
        out[name] = _errors(draws.mean(axis=0), C_true) | {
            "available": True,
            "hits": ((lo <= C_true) & (C_true <= hi))[iu].astype(int).tolist(),
            "ranks": np.sum(thin < C_true, axis=0)[iu].astype(int).tolist(),
            "converged": res.get("converged", True),
            "adequate": res.get("adequate", True),
            "noise_model": res["noise_model"] if "noise_model" in res else "laplace",
            "laplace_inside": res.get("laplace_inside"),
            "sd": draws.std(axis=0)[iu].tolist(),
            "warnings": sorted({type(w.message).__name__ for w in caught}),
            "seconds": time.perf_counter() - t1,
        }
    out["seconds_simulation"] = t_sim
    return out


def _errors(C: np.ndarray, C_true: np.ndarray) -> dict:
    return {
        "max_abs": float(np.abs(C - C_true).max()),
        "rel_frobenius": float(np.linalg.norm(C - C_true) / np.linalg.norm(C_true)),
    }


def _ratio(rows: list[dict], m: str, ref: str) -> float:
    """Median of ``max_abs`` of ``m`` over ``ref`` where ``m`` is available (NaN if nowhere)."""
    x = [r[m]["max_abs"] / r[ref]["max_abs"] for r in rows if r[m].get("available", True)]
    return float(np.median(x)) if x else float("nan")


def summarise(rows: list[dict]) -> dict:
    """Per test type, pooled, and per system kind: median errors, coverage, ratios."""
    groups = {t: [r for r in rows if r["config"]["test"] == t] for t in TESTS}
    groups["all"] = rows
    groups["fixed"] = [r for r in rows if not r["config"]["free_free"]]
    groups["free-free"] = [r for r in rows if r["config"]["free_free"]]
    out = {}
    for name, rs in groups.items():
        if not rs:
            continue
        g = {"n_datasets": len(rs)}
        for m in METHODS:
            ok = [r[m] for r in rs if r[m].get("available", True)]
            if not ok:
                g[m] = {"available": False, "reason": rs[0][m].get("reason")}
                continue
            g[m] = {
                "median_max_abs": float(np.median([o["max_abs"] for o in ok])),
                "median_rel_frobenius": float(np.median([o["rel_frobenius"] for o in ok])),
            }
            if m != "dsm":
                hits = np.concatenate([o["hits"] for o in ok])
                g[m] |= {
                    "coverage_90": float(hits.mean()),
                    "n_indicators": int(hits.size),
                    "converged": int(sum(o["converged"] for o in ok)),
                    "adequate": int(sum(o["adequate"] for o in ok)),
                }
                inside = [o["laplace_inside"] for o in ok if o.get("laplace_inside") is not None]
                if inside:
                    g[m]["laplace_inside_median"] = float(np.median(inside))
                    g[m]["laplace_inside_min"] = float(np.min(inside))
        for m, ref in (("none", "oracle"), ("estimate", "oracle"), ("oracle", "dsm")):
            g[f"{m}_over_{ref}_median"] = _ratio(rs, m, ref)
        for m in ("none", "estimate"):
            g[f"{m}_over_dsm_median"] = _ratio(rs, m, "dsm")
            g[f"{m}_worse_than_dsm"] = int(
                sum(r[m]["max_abs"] > r["dsm"]["max_abs"] for r in rs if r[m].get("available", True))
            )
        out[name] = g
    return out


_LABELS = {"dsm": "DSM", "none": "noise=None", "estimate": "estimate", "oracle": "oracle"}


def markdown(summary: dict, path: str) -> str:
    """Per test type (random, burst, impact), pooled and per system kind (fixed,
    free–free): every method's error and coverage.

    ``path``: how the posteriors were made (the sampler's settings or ``"laplace"``),
    written in the heading. Two tables: the median of ``max|Ĉ − C|`` (N s/m) with the
    pooled 90 % coverage of C's upper triangle; the median ratios, the datasets worse
    than the DSM, and the counts adequate and converged (for the Laplace path also the
    median fraction of Gaussian draws inside the prior's support).
    """
    groups = [k for k in (*TESTS, "all", "fixed", "free-free") if k in summary]
    head = "| test (datasets) | " + " | ".join(_LABELS[m] for m in METHODS) + " |"
    out = [
        f"# Realistic suite ({path})",
        "",
        "Median max|C_hat - C| (N s/m), and coverage of the 90 % intervals of C's upper triangle.",
        "",
        head,
        "|" + "---|" * (len(METHODS) + 1),
    ]
    for k in groups:
        g = summary[k]
        cells = []
        for m in METHODS:
            s = g[m]
            if not s.get("available", True):
                cells.append("n/a")
                continue
            cov = f", {s['coverage_90']:.2f}" if "coverage_90" in s else ""
            cells.append(f"{s['median_max_abs']:.3g}{cov}")
        out.append(f"| {k} ({g['n_datasets']}) | " + " | ".join(cells) + " |")
    out += [
        "",
        "| test | none/oracle | estimate/oracle | oracle/DSM | none > DSM | estimate > DSM | "
        "adequate (none, est., oracle) | converged (none, est., oracle) |",
        "|" + "---|" * 8,
    ]
    for k in groups:
        g = summary[k]

        def count(key: str, g: dict = g) -> str:
            return ", ".join(str(g[m].get(key, "n/a")) for m in ("none", "estimate", "oracle"))

        out.append(
            f"| {k} | {g['none_over_oracle_median']:.3g} | {g['estimate_over_oracle_median']:.3g} | "
            f"{g['oracle_over_dsm_median']:.3g} | {g['none_worse_than_dsm']} | "
            f"{g['estimate_worse_than_dsm']} | {count('adequate')} | {count('converged')} |"
        )
    if any("laplace_inside_median" in summary[k].get(m, {}) for k in groups for m in METHODS):
        out += [
            "",
            "Laplace draws inside the prior's support (median, min over datasets):",
            "",
            "| test | " + " | ".join(_LABELS[m] for m in METHODS[1:]) + " |",
            "|" + "---|" * len(METHODS),
        ]
        for k in groups:
            g = summary[k]
            cells = [
                f"{g[m]['laplace_inside_median']:.2f} ({g[m]['laplace_inside_min']:.2f})"
                if "laplace_inside_median" in g[m]
                else "n/a"
                for m in METHODS[1:]
            ]
            out.append(f"| {k} | " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"


def _rows(n: int, client: object, partial: Path, laplace: bool = False) -> list[dict]:
    """Every dataset, on ``client`` if given; each row appended to ``partial`` when done."""
    args = (N_LINES, N_REPEAT, None, laplace)
    if client is None:
        done = (parallel_map(run_dataset, [(i, *args)])[0] for i in range(n))
    else:
        from distributed import as_completed

        futures = [client.submit(_one_blas_thread, run_dataset, i, *args, pure=False) for i in range(n)]
        done = (f.result() for f in as_completed(futures))
    rows = []
    with partial.open("w") as fh:
        for row in done:
            rows.append(row)
            fh.write(json.dumps(row) + "\n")
            fh.flush()
    return sorted(rows, key=lambda r: r["config"]["index"])


def main(argv: list[str] | None = None) -> None:
    import argparse

    extra = argparse.ArgumentParser(add_help=False)
    extra.add_argument("--laplace", action="store_true")
    extra.add_argument("--datasets", type=int, default=120)
    own, rest = extra.parse_known_args(argv)
    args = study_args(__doc__, rest, parallel=True, quick_help="3 datasets (< 3 min)")
    n = 3 if args.quick else min(max(own.datasets, 1), 120)
    t0 = time.perf_counter()
    with cluster(args.workers, args.scheduler) as client:
        rows = _rows(n, client, args.out / "realistic_suite_rows.jsonl", own.laplace)
    summary = summarise(rows)
    report = {
        "description": __doc__.split("\n\n")[0],
        "settings": {
            "n_dof": N_DOF,
            "fs_hz": FS,
            "oversample": OVERSAMPLE,
            "nperseg": NPERSEG,
            "n_lines": N_LINES,
            "n_repeat_oracle": N_REPEAT,
            "sampler": "laplace" if own.laplace else SAMPLER,
            "n_datasets": n,
        },
        "summary": summary,
        "datasets": rows,
        "seconds": time.perf_counter() - t0,
    }
    write_json(args.out / "realistic_suite.json", report)
    path = "laplace" if own.laplace else "sampler " + json.dumps(SAMPLER)
    (args.out / "realistic_suite.md").write_text(markdown(summary, path))
    for name, g in summary.items():
        cols = []
        for m in METHODS:
            s = g[m]
            if not s.get("available", True):
                cols.append(f"{m} n/a")
                continue
            cov = f", cover {s['coverage_90']:.2f}" if "coverage_90" in s else ""
            cols.append(f"{m} {s['median_max_abs']:.3g}{cov}")
        print(f"{name:>7} ({g['n_datasets']}): " + "; ".join(cols))


if __name__ == "__main__":
    main()
