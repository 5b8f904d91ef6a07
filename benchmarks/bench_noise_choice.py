"""Benchmark of the error-model choice of ``identify(noise=None)``: CPU time by stage.

Times, on bench_identify's data (seed 4-dof chain, 240 lines 5-120 Hz, 0.1 % relative
noise; ``--dof 12``: its 12-dof chain), the stages of
:func:`bayesdsm.posterior.noise_choice` for one call: the relative model's fit (both
starts), each candidate's alternated fit, the Laplace draws' block log-likelihoods and
the PSIS-LOO comparison, against the known-noise fit that ``noise=<std>`` does instead.
CPU time (``time.process_time``), so that a loaded machine inflates it less than wall
time; run with ``OPENBLAS_NUM_THREADS=1``.

    python benchmarks/bench_noise_choice.py [--dof 4|12] [--repeat 3]
"""

import argparse
import collections
import importlib
import time

import numpy as np

import bayesdsm
from bayesdsm._linalg import inv
from bayesdsm.dsm import fit_stiffness
from bayesdsm.model import damping
from bayesdsm.model.layout import Layout
from bayesdsm.posterior import noise_choice as nc
from bayesdsm.systems import random_system

ident = importlib.import_module("bayesdsm.posterior.identify")  # the module, not the function


def data(dof: int):
    if dof == 4:
        system, f = bayesdsm.seed_4dof(), np.linspace(5.0, 120.0, 240)
    else:
        system = random_system(12, seed=12)
        fn = system.natural_frequencies()
        f = np.linspace(0.5 * fn[0], 1.2 * fn[-1], 240)
    H = system.frf(f)
    rng = np.random.default_rng(0)
    e = rng.standard_normal(H.shape) + 1j * rng.standard_normal(H.shape)
    return H + 1e-3 * np.abs(H) / np.sqrt(2) * e, f


def timed(acc: dict, label: str, fn):
    def wrapper(*a, **k):
        t = time.process_time()
        try:
            return fn(*a, **k)
        finally:
            acc[label] += time.process_time() - t

    return wrapper


def one(H, f, known: bool):
    dm = damping.get("viscous")
    blocks = [("K", 1), ("M", 1), *dm.blocks(None)]
    layout = Layout(H.shape[-1], tuple(blocks), not known)
    start = fit_stiffness(inv(H), f, "viscous", None)
    sigma = 1e-3 * np.abs(H)
    args = (H, f, 2 * np.pi * f, sigma, layout, dm, start, blocks, known, None, 0.0)
    return ident._frf_candidate(*args, np.random.SeedSequence(3))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--dof", type=int, default=4, choices=(4, 12))
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    H, f = data(args.dof)
    acc = collections.defaultdict(float)
    saved = {n: getattr(ident, n) for n in ("error_mode", "local_mode", "select")}
    saved_nc = {n: getattr(nc, n) for n in ("block_loglik", "_block_loo")}
    ident.error_mode = lambda *a, **k: timed(acc, f"fit {a[5]}", saved["error_mode"])(*a, **k)
    ident.local_mode = timed(acc, "fit local", saved["local_mode"])
    ident.select = timed(acc, "select (draws + PSIS)", saved["select"])
    nc.block_loglik = timed(acc, "  Laplace draws' block log-likelihood", saved_nc["block_loglik"])
    nc._block_loo = timed(acc, "  PSIS-LOO", saved_nc["_block_loo"])
    one(H, f, False)  # warm up (imports, caches)
    acc.clear()
    t_none, t_known = [], []
    for _ in range(args.repeat):
        t = time.process_time()
        cand, _ = one(H, f, False)
        t_none.append(time.process_time() - t)
        t = time.process_time()
        one(H, f, True)
        t_known.append(time.process_time() - t)
    r = args.repeat
    print(f"{args.dof}-dof, {f.size} lines, 0.1 % relative noise: chosen {cand.name!r}")
    print(f"  noise=None candidate step: {np.median(t_none):7.3f} s CPU (median of {r})")
    print(f"  known-noise fit          : {np.median(t_known):7.3f} s CPU")
    stages = sum(v for k, v in acc.items() if not k.startswith("  "))
    print(f"  relative fit (2 starts)  : {np.median(t_none) - stages / r:7.3f} s CPU")
    for k, v in acc.items():
        print(f"  {k:25s}: {v / r:7.3f} s CPU")


if __name__ == "__main__":
    main()
