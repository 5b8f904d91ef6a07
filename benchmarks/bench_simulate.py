"""Speed of testsim.simulate (exact modal FOH recursion) against scipy.signal.lsim.

Both compute the same exact response (linear interpolation of the force, exact
integration); lsim works on the full 2n-state system with a matrix exponential per call.
Prints the ratio of wall times, measured in the same process.
"""

import time

import numpy as np
import scipy.signal as ss

import bayesdsm as bd
from bayesdsm import testsim


def main() -> None:
    s = bd.seed_6dof()
    n = s.n
    fs, N = 1024.0, 100_000
    u = np.random.default_rng(0).standard_normal((N, n))
    Mi = np.linalg.inv(s.M)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Mi @ s.K, -Mi @ s.C]])
    B = np.vstack([np.zeros((n, n)), Mi])
    C = np.hstack([np.eye(n), np.zeros((n, n))])
    t = np.arange(N) / fs
    t0 = time.perf_counter()
    _, y_ref, _ = ss.lsim((A, B, C, np.zeros((n, n))), u, t)
    t_lsim = time.perf_counter() - t0
    t0 = time.perf_counter()
    y = testsim.simulate(s, u, fs)
    t_sim = time.perf_counter() - t0
    err = np.abs(y - y_ref).max() / np.abs(y_ref).max()
    print(
        f"6-dof, 6 inputs, {N} samples: lsim {t_lsim:.3f} s, simulate {t_sim:.3f} s, "
        f"speed ratio lsim/simulate = {t_lsim / t_sim:.1f}, max rel difference {err:.1e}"
    )


if __name__ == "__main__":
    main()
