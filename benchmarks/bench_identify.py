"""Benchmark of bayesdsm.identify (FRF-domain likelihood): wall time and throughput.

Prints (1) the likelihood throughput (parameter sets evaluated per second) of the
batched modal synthesis against a plain per-walker loop and against one
``numpy.linalg.inv`` call per parameter set, (2) the cost of the least-squares start of
the FRF fit: from the DSM estimate alone against from the DSM estimate and the modal
start (what ``identify`` does), and (3) the wall time of a converged FRF-domain
posterior for the seed's 4-dof chain and a 12-dof random chain, 240 lines (issue 12
item 7's sizes), with the noise known and with ``noise=None`` (the noise model sampled,
as a user calls it), against issue 12's targets (4-dof <= 5 s, 12-dof <= 60 s) and
against the DSM regression on the same data (the plain baseline).

    python benchmarks/bench_identify.py [--quick]

Timings are from a shared machine: the ratios are the meaningful part. The posterior
lines give wall and CPU time (``time.process_time``) and the 1-min load average: on a
loaded machine the CPU time is the closer measure of the cost; run with
``OPENBLAS_NUM_THREADS=1`` (with default threads under load one BLAS call was seen to
run 36x slower).
"""

import argparse
import os
import time

import numpy as np

import bayesdsm
from bayesdsm.model.damping import MODELS
from bayesdsm.model.layout import Layout
from bayesdsm.posterior.identify import _start_matrices
from bayesdsm.posterior.likelihood import FRFLikelihood
from bayesdsm.posterior.noise_choice import frf_fit
from bayesdsm.posterior.start import modal_start
from bayesdsm.systems import random_system, seed_4dof


def noisy(H, r, rng):
    e = rng.standard_normal(H.shape) + 1j * rng.standard_normal(H.shape)
    return H + r * np.abs(H) / np.sqrt(2) * e


def best_of(fn, repeat=5):
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def throughput(system, f, n_walkers, rng):
    H = noisy(system.frf(f), 1e-3, rng)
    n = system.n
    lay = Layout(n, (("K", 1), ("M", 1), ("C", 1)), False)
    lik = FRFLikelihood(H, 2 * np.pi * f, 1e-3 * np.abs(H), lay, 2 * np.pi * f[[0, -1]])
    theta0 = lay.pack({"K": system.K, "M": system.M, "C": system.C})
    theta = theta0[None] * (1 + 1e-4 * rng.standard_normal((n_walkers, theta0.size)))
    w = 2 * np.pi * f
    prec = 1.0 / (1e-3 * np.abs(H)) ** 2
    mats = lay.unpack(theta)

    def batched():
        lik(theta)

    def per_walker():
        for i in range(n_walkers):
            lik(theta[i : i + 1])

    def inv_per_set():
        for i in range(n_walkers):
            S = (
                mats["K"][i]
                - (w**2)[:, None, None] * mats["M"][i]
                + 1j * w[:, None, None] * mats["C"][i]
            )
            e = np.linalg.inv(S) - H
            np.sum((e.real**2 + e.imag**2) * prec)

    t_b, t_w, t_i = best_of(batched), best_of(per_walker, 2), best_of(inv_per_set, 2)
    print(f"  {n}-dof, {f.size} lines, {n_walkers} parameter sets:")
    print(f"    batched modal synthesis : {n_walkers / t_b:10.0f} evaluations/s")
    print(
        f"    per-walker loop         : {n_walkers / t_w:10.0f} evaluations/s  "
        f"(batched is {t_w / t_b:.1f}x faster)"
    )
    print(
        f"    np.linalg.inv per set   : {n_walkers / t_i:10.0f} evaluations/s  "
        f"(batched is {t_i / t_b:.1f}x faster)"
    )
    return {"batched": n_walkers / t_b, "per_walker": n_walkers / t_w, "inv_per_set": n_walkers / t_i}


def fit_start(system, f, rng):
    """Least-squares FRF fit: DSM start only, against DSM and modal starts (best kept)."""
    H = noisy(system.frf(f), 1e-3, rng)
    w = 2 * np.pi * f
    blocks = (("K", 1), ("M", 1), ("C", 1))
    layout = Layout(system.n, blocks, False)
    lik = FRFLikelihood(H, w, 1e-3 * np.abs(H), layout, w[[0, -1]])
    dsm_start = _start_matrices(bayesdsm.dsm(H, f), MODELS["viscous"])
    t_d = best_of(lambda: frf_fit(lik, layout, MODELS["viscous"], w, [dsm_start]), repeat=3)
    t_b = best_of(
        lambda: frf_fit(lik, layout, MODELS["viscous"], w, [dsm_start, modal_start(H, w, blocks[2:])]),
        repeat=3,
    )
    used = modal_start(H, w, blocks[2:]) is not None
    print(
        f"  {system.n}-dof: DSM start {t_d:7.3f} s; DSM + modal starts {t_b:7.3f} s "
        f"({t_b / t_d:.2f}x; modal start {'built' if used else 'declined: too few peaks'})"
    )


def posterior(system, f, target, seed=0, noise=1e-3):
    H = noisy(system.frf(f), 1e-3, np.random.default_rng(seed))
    t_dsm = best_of(lambda: bayesdsm.dsm(H, f), repeat=3)
    t, c = time.perf_counter(), time.process_time()
    res = bayesdsm.identify(H, f, noise=noise, seed=seed)
    dt, dc = time.perf_counter() - t, time.process_time() - c
    a = res.idata.attrs
    what = "noise=None" if noise is None else f"noise={noise:g}"
    print(
        f"  {system.n}-dof, {f.size} lines, {what}: {dt:6.1f} s wall, {dc:6.1f} s CPU, load "
        f"{os.getloadavg()[0]:.1f} (target {target:.0f} s; "
        f"{dt / t_dsm:.0f}x the DSM regression's {1e3 * t_dsm:.1f} ms), "
        f"converged={res.converged}, R-hat max {res.rhat_max:.4f}, ESS min {res.ess_min:.0f}, "
        f"{a['n_steps']} steps x {a['n_walkers']} walkers x {a['n_ensembles']} ensembles, "
        f"tau {a['tau']:.1f}"
    )
    err = np.linalg.norm(res.mean("C") - system.C) / np.linalg.norm(system.C)
    print(f"    relative error of the posterior-mean C: {err:.2e}")
    return dt


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="skip the 12-dof posterior")
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    s4 = seed_4dof()
    f4 = np.linspace(5.0, 120.0, 240)
    s12 = random_system(12, seed=12)
    fn = s12.natural_frequencies()
    f12 = np.linspace(0.5 * fn[0], 1.2 * fn[-1], 240)
    print("likelihood throughput (measured under load; compare the ratios)")
    throughput(s4, f4, 64, rng)
    throughput(s12, f12, 470, rng)
    print("least-squares start of the FRF fit (noise 0.1 %)")
    fit_start(s4, f4, rng)
    fit_start(s12, f12, rng)
    print("converged FRF-domain posterior (noise 0.1 % of |H|, known or noise=None)")
    import arviz  # noqa: F401  - import once, outside the timings
    import emcee  # noqa: F401

    for noise in (1e-3, None):
        posterior(s4, f4, 5, noise=noise)
    if not args.quick:
        for noise in (1e-3, None):
            posterior(s12, f12, 60, noise=noise)


if __name__ == "__main__":
    main()
