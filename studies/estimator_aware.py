"""identify(FRFEstimate) on simulated MIMO random tests: accuracy against the oracle, coverage.

Data the package did not make: the seed 4-dof chain, four uncorrelated band-limited random
forces, simulated at ``Q·FS`` and decimated by SciPy's zero-phase FIR on force and
response alike (a DAQ's anti-alias filter), white output noise added after decimation,
accelerations measured, Hann, H1 (``estimate_frf``). Per seed:

- ``dsm``: the DSM regression (Eq. 4) on the lines ``identify(est)`` uses;
- ``est``: ``identify(est)`` (row covariance, thinned lines, Hann bias kernel, sampled
  scale);
- ``nobias``: the same without the bias kernel;
- ``oracle``: the same likelihood given the expected noise spectrum of the test (the mean
  of ``G_yy(1 − γ²)`` over 16 independent repetitions, :func:`ensemble_noise`) with the
  realised ``G_xx``: the textbook conditional covariance ``G_vv conj(Ĝ_xx⁻¹)/n_d``
  (shown to describe the errors away from the resonances in
  ``tests/test_testsim_estimate_stats.py``) with nothing estimated from the test itself.
  The added output noise alone is not the error: at 1 % noise the random test's leakage
  noise is ~10x larger in σ near the resonances (an oracle of the added noise only
  found a sampled scale of 11.5).

Reported: the largest element error ``max|Ĉ − C|``, the coverage of the 90 % intervals of
C's upper triangle, and the correlation of neighbouring lines' H1 errors (far from the
resonances, where the window bias is negligible). Run ``python studies/estimator_aware.py
--out DIR [--quick]``.
"""

from __future__ import annotations

import dataclasses
import functools
import time

import numpy as np
import scipy.signal as ss
from _common import study_args, write_json

import bayesdsm as bd
from bayesdsm.posterior import estimate_likelihood as el
from bayesdsm.testsim import discrete_frf, random, simulate

FS, Q = 512.0, 8


def random_test(
    seed: int, *, K: int = 31, overlap: float = 0.5, noise: float = 0.01, nperseg: int = 2048
):
    """``(est, noise_only)``: the H1 estimate and the estimate of the added noise alone."""
    system = bd.seed_4dof()
    rng = np.random.default_rng(seed)
    n = int(nperseg * (1 + (K - 1) * (1 - overlap)))
    u = random(n * Q, FS * Q, n_in=4, band=(1.0, 200.0), seed=rng)
    a = simulate(system, u, FS * Q, output="acceleration")
    ud = ss.decimate(u, Q, ftype="fir", zero_phase=True, axis=1)
    ad = ss.decimate(a, Q, ftype="fir", zero_phase=True, axis=1)
    v = noise * ad.std(axis=1, keepdims=True) * rng.standard_normal(ad.shape)
    kw = {"nperseg": nperseg, "overlap": overlap, "kind": "accelerance"}
    return bd.estimate_frf(ud, ad + v, FS, **kw), bd.estimate_frf(ud, v, FS, **kw)


def band(est, lo: float = 2.0, hi: float = 120.0):
    """The estimate restricted to ``lo < f < hi`` Hz."""
    sel = (est.freqs > lo) & (est.freqs < hi)
    kw = {f.name: getattr(est, f.name) for f in dataclasses.fields(est)}
    for name in ("freqs", "H", "coherence", "Gxx", "Gyx", "Gyy"):
        kw[name] = kw[name][sel]
    return bd.FRFEstimate(**kw)


@functools.lru_cache(maxsize=4)
def ensemble_noise(K: int, noise: float, nperseg: int, n_repeats: int = 16) -> np.ndarray:
    """The expected H1 noise spectrum ``E[Ĝ_vv,o]`` (n_freq, n_out) of the test, on the band.

    The mean over ``n_repeats`` independent repetitions (seeds 1000, 1001, …) of
    ``G_yy,oo (1 − γ²_o)``: it holds the output noise and the random test's leakage
    noise (the transient of each segment), which the added noise alone does not.
    """
    acc = 0.0
    for s in range(1000, 1000 + n_repeats):
        est = band(random_test(s, K=K, noise=noise, nperseg=nperseg)[0])
        acc = acc + np.einsum("koo->ko", est.Gyy).real * (1.0 - est.coherence)
    return acc / n_repeats


def oracle(est, gvv):
    """``est`` with its coherence set so that ``row_covariance()`` uses ``gvv`` (n_freq, n_out).

    ``γ² = 1 − G_vv/G_yy``: the row covariance is then ``gvv conj(Ĝ_xx⁻¹)/(n_eff − n_in)``,
    the textbook conditional covariance with the expected noise spectrum in place of
    this test's estimate of it.
    """
    gyy = np.einsum("koo->ko", est.Gyy).real
    return dataclasses.replace(est, coherence=np.clip(1.0 - gvv / gyy, 0.0, 1.0))


def neighbour_correlation(est, system, lags=(1, 2, 3)) -> dict[int, float]:
    """Correlation of the H1 errors ``e_k = δH_k/σ_k`` of lines ``lag`` apart.

    Lines more than 8ζf_r from every resonance (window bias negligible), pooled over
    elements: ``Re Σ e_k conj(e_{k+lag}) / Σ|e_k|²``.
    """
    f = est.freqs
    fn = np.sqrt(np.linalg.eigvals(np.linalg.solve(system.M, system.K)).real) / (2 * np.pi)
    far = np.min(np.abs(f[:, None] - fn) / (0.02 * fn), axis=1) > 8
    e = (est.H - discrete_frf(system, f, FS * Q, output="acceleration")) / est.std()
    out = {}
    for lag in lags:
        both = far[:-lag] & far[lag:]
        num = np.sum(e[:-lag][both] * np.conj(e[lag:][both]))
        out[lag] = float(num.real / np.sum(np.abs(e[:-lag][both]) ** 2))
    return out


def _c_upper(res_or_c):
    iu = np.triu_indices(4)
    return res_or_c[..., iu[0], iu[1]]


def _summary(res, C):
    lo, hi = res.interval("C", 0.9)
    mean = res.mean("C")
    return {
        "err": float(np.abs(mean - C).max()),
        "covered": int(np.sum((_c_upper(lo) <= _c_upper(C)) & (_c_upper(C) <= _c_upper(hi)))),
        "scale": float(np.mean(res.draws("noise_scale"))) if "noise_scale" in res.var_names else 1.0,
    }


def run_seed(
    seed: int,
    *,
    nperseg: int = 2048,
    K: int = 31,
    noise: float = 0.01,
    variants=("est", "nobias", "oracle"),
) -> dict:
    """All methods on one simulated test (see the module docstring)."""
    system = bd.seed_4dof()
    est_full, _ = random_test(seed, K=K, noise=noise, nperseg=nperseg)
    est = band(est_full)
    step = el.line_step(est)
    out = {
        "seed": seed,
        "nperseg": nperseg,
        "K": K,
        "noise": noise,
        "n_lines": int(est.freqs[::step].size),
    }
    dsm = bd.dsm(est.H[::step], est.freqs[::step], kind="accelerance")
    out["dsm"] = {"err": float(np.abs(dsm.C - system.C).max())}
    for name in variants:
        t = time.perf_counter()
        data = oracle(est, ensemble_noise(K, noise, nperseg)) if name == "oracle" else est
        keep = el.bias_kernel
        if name == "nobias":
            el.bias_kernel = lambda e: None
        try:
            res = bd.identify(data, None, seed=seed)
        finally:
            el.bias_kernel = keep
        out[name] = {**_summary(res, system.C), "seconds": time.perf_counter() - t}
    out["rho"] = neighbour_correlation(est, system)
    return out


def main(argv=None) -> dict:
    args = study_args(__doc__, argv, quick_help="2 seeds")
    seeds = range(2) if args.quick else range(10)
    rows = [run_seed(s) for s in seeds]
    short = [run_seed(s, nperseg=512, K=255, noise=0.001, variants=("est", "nobias")) for s in seeds[:5]]
    res = {"main": rows, "short": short}
    for key, rs in res.items():
        for m in ("dsm", "est", "nobias", "oracle"):
            if m in rs[0]:
                errs = [r[m]["err"] for r in rs]
                cov = [r[m].get("covered") for r in rs]
                print(f"{key:5s} {m:7s} median max|dC| {np.median(errs):.4g}", "covered", cov)
    write_json(args.out / "estimator_aware.json", res)
    return res


if __name__ == "__main__":
    main()
