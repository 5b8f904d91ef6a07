"""Calibration and accuracy of identify on realistic data (studies/realistic_suite.py).

Each dataset is a test simulated in the time domain by ``testsim.acquire`` (MIMO random
Hann H1, burst random, roving-hammer impact with force and exponential windows; fixed
and free–free 3-dof chains; varied averages and sensor noise; accelerations) and
identified by the DSM regression, ``identify(H, f, noise=None)``, ``identify(estimate)``
(where ``identify`` takes one) and the oracle (``identify`` given the true error std:
the RMS error of H over repetitions of the same test). See the study's docstring.

The CI subset is three datasets (one per test type). The slow set is the study's full
120 datasets (``pytest -m slow tests/test_realistic_suite.py --workers 2``: about 40 min).

Coverage margins (slow set): 120 datasets × 6 upper-triangle elements = 720 indicators;
the binomial sd of the pooled coverage is √(0.09/720) = 1.1 % for independent elements
and at most √(0.09/120) = 2.7 % if the 6 elements of a dataset were fully correlated.
The band 0.85–0.95 leaves ±5 %: 4.5 sd (independent) to 1.8 sd (fully correlated).
"""

import numpy as np
import pytest
from realistic_suite import METHODS, N_RANK, run_dataset, summarise
from scipy import stats

CI_SAMPLER = {"max_steps": 1500, "min_ess": 100}
#: Where the slow set's numbers come from (the xfail reasons below).
MEASURED = (
    "measured on the first 33 of the 120 datasets to finish (the full run did not finish "
    "on the loaded machine)"
)


@pytest.fixture(scope="module")
def ci_rows(pmap):
    return pmap(run_dataset, [(i, 60, 8, CI_SAMPLER) for i in range(3)])


def test_ci_subset_runs_every_test_type(ci_rows):
    assert [r["config"]["test"] for r in ci_rows] == ["random", "burst", "impact"]
    for r in ci_rows:
        assert set(METHODS) <= set(r)
        for m in ("none", "oracle"):
            assert len(r[m]["hits"]) == 6 and r[m]["converged"]
            assert all(0 <= k <= N_RANK for k in r[m]["ranks"])
    s = summarise(ci_rows)
    assert s["all"]["n_datasets"] == 3 and 0.0 <= s["all"]["oracle"]["coverage_90"] <= 1.0


def test_oracle_beats_the_dsm_regression(ci_rows):
    # The oracle weights every line and element by its true error std: the efficient
    # estimator, while Eq. 4 weights the lines of L = Imag H⁻¹ equally. On these three
    # datasets (CI settings: ~60 lines, σ from 8 repetitions) its largest element error
    # was 0.33×, 0.22× and 0.51× the DSM's (0.15×, 0.10×, 0.46× with the study's 120
    # lines and 12 repetitions); a ratio < 1 on each is asserted.
    for r in ci_rows:
        assert r["oracle"]["max_abs"] < r["dsm"]["max_abs"], r["config"]


@pytest.mark.xfail(
    strict=True,
    reason="issue 12 item 4: identify(H, noise=None) was 4.4x (random), 3.0x (burst) and 2.4x "
    "(impact) the oracle's largest C error on the CI datasets; relative-only error model",
)
def test_noise_none_within_1_5x_of_the_oracle_ci(ci_rows):
    for r in ci_rows:
        assert r["none"]["max_abs"] <= 1.5 * r["oracle"]["max_abs"], r["config"]


# --- the slow set: 120 datasets --------------------------------------------------------
@pytest.fixture(scope="module")
def suite_rows(pmap):
    return pmap(run_dataset, [(i,) for i in range(120)])


def _coverage(rows, method):
    return np.mean(np.concatenate([r[method]["hits"] for r in rows]))


@pytest.mark.slow
@pytest.mark.xfail(
    strict=True,
    reason="issue 12: the oracle's diagonal std ignores H1's correlations (along a row "
    "through G_xx^-1, between lines through the windows); " + MEASURED + ": pooled "
    "coverage 0.72",
)
def test_oracle_coverage_pooled(suite_rows):
    cover = _coverage(suite_rows, "oracle")
    assert 0.85 <= cover <= 0.95, cover


@pytest.mark.slow
@pytest.mark.xfail(
    strict=True,
    reason="issue 12 item 3, relative-only error model; " + MEASURED + ": noise=None "
    "pooled coverage 0.55",
)
def test_noise_none_coverage_pooled(suite_rows):
    cover = _coverage(suite_rows, "none")
    assert 0.85 <= cover <= 0.95, cover


@pytest.mark.slow
@pytest.mark.xfail(
    strict=True,
    reason="issue 12 item 4; " + MEASURED + ": noise=None median 6.6x the oracle's "
    "largest C error, worse than the DSM regression on 20 of 33 datasets",
)
def test_noise_none_accuracy_against_oracle_and_dsm(suite_rows):
    ratio = [r["none"]["max_abs"] / r["oracle"]["max_abs"] for r in suite_rows]
    assert np.median(ratio) <= 1.5, np.median(ratio)
    worse = [r["config"]["index"] for r in suite_rows if r["none"]["max_abs"] > r["dsm"]["max_abs"]]
    assert not worse, worse


@pytest.mark.slow
@pytest.mark.xfail(
    strict=True, reason="issue 12 item 2: identify does not take an FRFEstimate on this branch"
)
def test_estimate_accuracy_within_1_2x_of_the_oracle(suite_rows):
    assert all(r["estimate"]["available"] for r in suite_rows)
    ratio = [r["estimate"]["max_abs"] / r["oracle"]["max_abs"] for r in suite_rows]
    assert np.median(ratio) <= 1.2, np.median(ratio)
    assert 0.85 <= _coverage(suite_rows, "estimate") <= 0.95


@pytest.mark.slow
@pytest.mark.parametrize(
    "method",
    [
        pytest.param(
            "oracle",
            marks=pytest.mark.xfail(
                strict=True,
                reason="oracle ranks not uniform (diagonal std, correlated H1 errors); "
                + MEASURED
                + ": min p 2e-05",
            ),
        ),
        pytest.param(
            "none",
            marks=pytest.mark.xfail(
                strict=True, reason="noise=None ranks; " + MEASURED + ": min p 2e-14"
            ),
        ),
    ],
)
def test_simulation_based_calibration_ranks(suite_rows, method):
    """Ranks of the true upper-triangle C among 99 posterior draws, per element position.

    ``identify``'s prior is flat (improper), so truths cannot be drawn from it; they are
    drawn from the physical distribution of the suite's generator instead. With a flat
    prior and a near-Gaussian likelihood the posterior quantiles are calibrated for every
    fixed truth, so the ranks are uniform if the likelihood is right (as in
    tests/test_posterior_calibration.py); a wrong error model shows as non-uniform
    ranks. Missing for a proper SBC: a proper, weakly informative prior in ``identify``.
    Chi-square on 10 bins per element position (120 ranks each), Bonferroni over 6 at 1 %.
    """
    ranks = np.array([r[method]["ranks"] for r in suite_rows])  # (120, 6), 0..99
    counts = np.stack([np.bincount(k * 10 // (N_RANK + 1), minlength=10) for k in ranks.T])
    p = stats.chisquare(counts, axis=1).pvalue
    assert p.min() > 0.01 / ranks.shape[1], p
