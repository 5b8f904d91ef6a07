"""Monte Carlo of the DSM pipeline: 10,000 realisations of the seed 4-dof system, 240 lines.

Prints wall and CPU times and ratios against baselines run in the same process:

- a plain per-realisation Python loop (``add_noise`` + ``bayesdsm.dsm``), timed on a
  subset and extrapolated linearly to 10,000 realisations;
- ``numpy.linalg.inv`` of the same stack of 2.4 M 4×4 complex matrices (the floor of
  the inversion step, one LAPACK call per matrix);
- ``Generator.standard_normal`` of the 76.8 M normals the noise needs.

Usage: ``python benchmarks/bench_montecarlo.py [--n-real 10000] [--loop 300] [--sweep]``.
The machine may be shared: ratios are more meaningful than seconds.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

import bayesdsm as bd
from bayesdsm import noise as noise_mod


def timed(fn, repeat=2):
    """Best wall time and the CPU time (all threads) of that run."""
    best = (np.inf, np.inf)
    for _ in range(repeat):
        w0, c0 = time.perf_counter(), time.process_time()
        fn()
        w, c = time.perf_counter() - w0, time.process_time() - c0
        if w < best[0]:
            best = (w, c)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n-real", type=int, default=10_000)
    ap.add_argument("--loop", type=int, default=300, help="realisations of the plain loop")
    ap.add_argument("--sweep", action="store_true", help="also sweep the chunk size")
    args = ap.parse_args()
    n = args.n_real

    system = bd.seed_4dof()
    f = np.linspace(0.5, 120.0, 240)
    H = system.frf(f)
    level = 1e-3
    print(
        f"seed 4-dof, {f.size} lines {f[0]}-{f[-1]} Hz, {n} realisations, level {level} "
        f"(reading 'line'); load average before: {os.getloadavg()}"
    )
    bd.monte_carlo(H, f, level=level, n_real=64, seed=0)  # warm up

    rows = {}
    for w in (1, 2):
        rows[f"monte_carlo, workers={w}"] = timed(
            lambda w=w: bd.monte_carlo(H, f, level=level, n_real=n, seed=1, workers=w)
        )

    sd = bd.noise_std(H, level)

    def loop():
        gen = np.random.default_rng(1)
        for _ in range(args.loop):
            bd.dsm(bd.add_noise(H, sd, seed=gen), f)

    wl, cl = timed(loop, repeat=1)
    rows[f"plain loop (x{n / args.loop:.1f} extrapolated from {args.loop})"] = (
        wl * n / args.loop,
        cl * n / args.loop,
    )

    stack = bd.add_noise(H, sd, seed=2, size=n)
    rows["np.linalg.inv of the same stack"] = timed(lambda: np.linalg.inv(stack))
    buf = np.empty((n, *H.shape, 2))
    gen = np.random.default_rng(3)
    rows["standard_normal(out=) of the 2 x 38.4 M normals"] = timed(lambda: gen.standard_normal(out=buf))

    ref, ref_cpu = rows["monte_carlo, workers=2"]
    print(f"{'step':58s} {'wall s':>8s} {'cpu s':>8s} {'wall/MC(2)':>11s} {'cpu/MC(2)':>10s}")
    for name, (w, c) in rows.items():
        print(f"{name:58s} {w:8.3f} {c:8.3f} {w / ref:11.2f} {c / ref_cpu:10.2f}")
    loop_w, loop_c = rows[next(k for k in rows if k.startswith("plain loop"))]
    inv_w, inv_c = rows["np.linalg.inv of the same stack"]
    print(
        f"speed-up over the plain loop: {loop_w / ref:.1f}x wall, {loop_c / ref_cpu:.1f}x cpu; "
        f"MC / bare inverse: {ref / inv_w:.2f} wall, {ref_cpu / inv_c:.2f} cpu; "
        f"target 2 s: {'met' if ref <= 2.0 else 'NOT met'} ({ref:.2f} s wall)"
    )

    if args.sweep:
        default = noise_mod._CHUNK_ELEMENTS
        for ce in (2**16, 2**17, 2**18, 2**19, 2**20, 2**21):
            noise_mod._CHUNK_ELEMENTS = ce
            w, c = timed(lambda: bd.monte_carlo(H, f, level=level, n_real=n, seed=1, workers=1))
            print(f"chunk {ce:>8d} elements, workers=1: wall {w:.3f} s, cpu {c:.3f} s")
        noise_mod._CHUNK_ELEMENTS = default
    print(f"load average after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
