"""The model check under the ``"local"`` error model (rule d), on a time-domain H1 test.

``local``'s σ² is the local mean of the model's own squared residuals, so it follows any
residual: a 5 % calibration error on one response channel raised C's largest error from
0.10 to 0.79 N s/m (seed 0) and passed rule (b) at a misfit ratio of 1.66. What still
shows is the residuals' correlation along frequency (rule d).

``noise="local"`` is named: with the ``"leakage"`` model in the choice, ``noise=None``
chooses leakage on this test (C's largest error 0.029 clean, 0.045 with the 5 % gain);
the gain is then caught by rule (e), a row's residual proportional to its model
(tests/test_adequacy_leakage.py).
"""

import warnings

import numpy as np
import pytest

import bayesdsm as bd
from bayesdsm.testsim import acquire

CHEAP = {"max_steps": 300, "min_ess": 10, "n_ensembles": 2}


@pytest.fixture(scope="module")
def h1():
    # the demo's test: MIMO random, 8x oversampled and decimated, 0.1 % sensor noise,
    # Hann H1, 31 averages; accelerance on every second line of 2-120 Hz
    S = bd.seed_4dof()
    est = acquire(S, test="random", n_averages=31, output_noise=1e-3, seed=0)
    f = est.freqs
    sub = est.select(np.flatnonzero((f >= 2) & (f <= 120))[::2])
    return S, sub


def _identify(H, sub):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bd.ConvergenceWarning)
        warnings.simplefilter("ignore", bd.ModelInadequacyWarning)
        return bd.identify(H, sub.freqs, kind=sub.kind, noise="local", seed=0, **CHEAP)


def test_local_fit_of_correct_data_is_adequate_and_a_channel_gain_is_not(h1):
    S, sub = h1
    ok = _identify(sub.H, sub)
    assert ok.noise_model == "local" and ok.adequate, ok.adequacy.reasons
    H = sub.H.copy()
    H[:, 0, :] *= 1.05  # response channel 0 mis-calibrated by 5 %
    bad = _identify(H, sub)
    assert bad.noise_model == "local" and not bad.adequate
    assert any("correlated along frequency" in r for r in bad.adequacy.reasons)
