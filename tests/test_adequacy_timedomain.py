"""Null test of the model check on data the package did not make: a decimated H1 random test.

Data: the seed 4-dof chain (every dof measured: the model is correct), four uncorrelated
band-limited random forces, simulated at 8 × 512 Hz and decimated by SciPy's zero-phase
FIR on force and response alike (a DAQ's anti-alias filter), 1 % white output noise,
H1 with a Hann window, 16 averages of 2048 samples (0.25 Hz lines), accelerance; the
pattern of ``tests/test_testsim_estimate_stats.py``. Lines 2–120 Hz farther than
5ζf_r from every natural frequency (nearer, the Hann kernel's bias is not small
against σ: that is the window-bias model's job, not the check's), every other one
(140 lines; neighbouring Hann lines have correlated errors).

Claim: with the noise known (``FRFEstimate.std()``, absolute) the check passes on at
least 90 % of the datasets: its false-alarm rate is designed to be ≤ 1 % (Bonferroni)
when the noise model is right. Measured: adequate on 10 of 10 seeds, largest
band-element misfit 1.51–1.95 against the threshold 4.

The sampler is short (2 ensembles, 300 steps): the misfit rule is judged at the FRF
likelihood's mode, not on the chain, and the noise-level and passivity rules need the
posterior only to a few per cent.
"""

import warnings

import numpy as np
import pytest
import scipy.signal as ss

import bayesdsm as bd
from bayesdsm.testsim import random, simulate

FS, Q, NPERSEG, K = 512.0, 8, 2048, 16
SAMPLER = {"n_ensembles": 2, "max_steps": 300}

#: What the check did before ``noise=None`` chose among error models (kept as the record).
_RELATIVE = (
    "the relative error model (noise estimated) misfits an absolute H1 error: on 10 seeds "
    "the estimated level was 0.18-0.45 (> 0.1, rule (a)), adequate on 0 of 10, largest "
    "misfit ratio 14-61; H1 errors of a flat-spectrum random test are absolute (the "
    "relative level is set by the anti-resonance lines). Awaits the absolute / mixture "
    "error models (issue 12 item 1)"
)


def _dataset(seed: int, noise: float = 0.01):
    """H1 estimate of the decimated random test; its lines far from the resonances."""
    system = bd.seed_4dof()
    rng = np.random.default_rng(seed)
    n = NPERSEG * K
    u = random(n * Q, FS * Q, n_in=4, band=(1.0, 200.0), seed=rng)
    a = simulate(system, u, FS * Q, output="acceleration")
    ud = ss.decimate(u, Q, ftype="fir", zero_phase=True, axis=1)
    ad = ss.decimate(a, Q, ftype="fir", zero_phase=True, axis=1)
    yd = ad + noise * ad.std(axis=1, keepdims=True) * rng.standard_normal(ad.shape)
    est = bd.estimate_frf(ud, yd, FS, nperseg=NPERSEG, kind="accelerance")
    fn = np.sqrt(np.linalg.eigvals(np.linalg.solve(system.M, system.K)).real) / (2 * np.pi)
    f = est.freqs
    far = np.min(np.abs(f[:, None] - fn) / (0.02 * fn), axis=1) > 5
    sel = np.flatnonzero((f > 2) & (f < 120) & far)[::2]
    return est.H[sel], f[sel], est.std()[sel]


def _adequacy(seed: int, known: bool):
    H, f, sd = _dataset(seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bd.BayesDSMWarning)  # short chain: ConvergenceWarning
        idn = bd.identify(H, f, kind="accelerance", noise=sd if known else None, seed=seed, **SAMPLER)
    return idn.adequacy


@pytest.mark.parametrize("seed", [0, 1])
def test_correct_model_passes_with_the_noise_known(seed):
    a = _adequacy(seed, known=True)
    assert a.adequate, a.reasons
    assert np.max(a.misfit) < a.threshold


def test_correct_model_passes_with_the_noise_estimated():
    # noise=None now chooses among the error models of issue 12 (before them: see _RELATIVE)
    a = _adequacy(0, known=False)
    assert a.adequate, a.reasons


@pytest.mark.slow
def test_correct_model_passes_on_90_percent_with_the_noise_known():
    ok = [_adequacy(seed, known=True).adequate for seed in range(10)]
    assert sum(ok) >= 9, ok


@pytest.mark.slow
def test_correct_model_passes_on_90_percent_with_the_noise_estimated():
    # with the error models of issue 12 (noise=None chooses one); before them, _RELATIVE
    ok = [_adequacy(seed, known=False).adequate for seed in range(10)]
    assert sum(ok) >= 9, ok
