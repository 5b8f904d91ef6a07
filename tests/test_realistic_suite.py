"""Calibration and accuracy of identify on realistic data (studies/realistic_suite.py).

Each dataset is a test simulated in the time domain by ``testsim.acquire`` (MIMO random
Hann H1, burst random, roving-hammer impact with force and exponential windows; fixed
and free–free 3-dof chains; varied averages and sensor noise; accelerations) and
identified by the DSM regression, ``identify(H, f, noise=None)``, ``identify(estimate)``
(for impact tests through the exponential window the estimate records) and
the oracle (the same posterior given the true error statistics: the estimate's error
covariance from its expected spectra, correlated along and between rows; for impact
tests from further noise realisations of the dataset's own hits, with the lines'
correlation of the exponential window). See the study's docstring.

The CI subset is three datasets (one per test type). The slow set is the study's full
120 datasets (``pytest -m slow tests/test_realistic_suite.py --workers 2``: about 22 min).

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
#: Where today's slow-set numbers come from (the xfail reasons below).
TODAY = (
    "measured 2026-12-21 (second session) on all 120 datasets with the sampler "
    "(studies/realistic_suite.py, max_steps 2000, min_ess 100; 22 min on 2 workers)"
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
    # The oracle weights every line and element by its true error statistics: the
    # efficient estimator, while Eq. 4 weights the lines of L = Imag H⁻¹ equally. On these
    # three datasets (CI settings: ~60 lines, statistics from 8 repetitions; random and
    # burst: the expected error covariance, impact: the same from noise realisations) its
    # largest element error was 0.11×, 0.20× and 0.47× the DSM's (measured 2026-12-21); a
    # ratio < 1 on each is asserted.
    for r in ci_rows:
        assert r["oracle"]["max_abs"] < r["dsm"]["max_abs"], r["config"]


@pytest.mark.xfail(
    strict=True,
    reason="issue 12 item 4; measured 2026-12-21 (after the leakage error model) with the "
    "sampler on the CI datasets: identify(H, noise=None) 2.42x (random: 0.068 against 0.028 "
    "N s/m, leakage chosen; the DSM 0.268), 1.29x (burst) and 1.02x (impact) the oracle's "
    "largest C error",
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
    reason="issue 12; " + TODAY + ": oracle pooled coverage 0.84 (random 0.92, burst 0.80, "
    "impact 0.80; free-free 0.80). Impact: the H1 has a systematic peak error of 1e-4 from "
    "aliasing through the simulator's decimation FIR (a Kaiser filter drops it to 3e-7), "
    "which no likelihood of the estimate can model; burst: the rectangular window's "
    "leakage is not modelled",
)
def test_oracle_coverage_pooled(suite_rows):
    cover = _coverage(suite_rows, "oracle")
    assert 0.85 <= cover <= 0.95, cover


@pytest.mark.slow
@pytest.mark.xfail(
    strict=True,
    reason="issue 12 item 3; " + TODAY + ": noise=None pooled coverage 0.725 (random 0.83 "
    "with the leakage model; burst 0.80; impact 0.54: H alone knows neither the "
    "exponential window's line correlation nor the aliasing error, see the oracle)",
)
def test_noise_none_coverage_pooled(suite_rows):
    cover = _coverage(suite_rows, "none")
    assert 0.85 <= cover <= 0.95, cover


@pytest.mark.slow
@pytest.mark.xfail(
    strict=True,
    reason="issue 12 item 4; " + TODAY + ": noise=None median 1.14x the oracle's largest "
    "C error (random 1.66x, burst 1.09x, impact 1.09x) and worse than the DSM regression on "
    "1 of 120 datasets (was 17 before the leakage error model): dataset 35, an impact "
    "test, 1.19x the DSM, which the model check reports as inadequate",
)
def test_noise_none_accuracy_against_oracle_and_dsm(suite_rows):
    ratio = [r["none"]["max_abs"] / r["oracle"]["max_abs"] for r in suite_rows]
    assert np.median(ratio) <= 1.5, np.median(ratio)
    worse = [r["config"]["index"] for r in suite_rows if r["none"]["max_abs"] > r["dsm"]["max_abs"]]
    assert not worse, worse


def _with_estimate(rows):
    """The rows where identify(estimate) ran: every test type (an impact test's estimate
    records its exponential window, which identify reads)."""
    out = [r for r in rows if r["estimate"]["available"]]
    assert {r["config"]["test"] for r in out} == {"random", "burst", "impact"}
    return out


@pytest.mark.slow
def test_estimate_accuracy_within_1_2x_of_the_oracle(suite_rows):
    # identify(estimate) whitens each line by its full error covariance (rows correlated
    # through G_vv); the oracle is the same posterior given the expected covariance.
    # Passes with the sampler: 1.07 (2026-12-21, second session: random 0.96, burst 1.12,
    # impact 1.05 with the impact lines' correlation modelled; 1.33 for impact before).
    rows = _with_estimate(suite_rows)
    ratio = [r["estimate"]["max_abs"] / r["oracle"]["max_abs"] for r in rows]
    assert np.median(ratio) <= 1.2, np.median(ratio)


@pytest.mark.slow
@pytest.mark.xfail(
    strict=True,
    reason="issue 12; " + TODAY + ": identify(estimate) pooled coverage 0.76 of 720 (random "
    "0.82, burst 0.68, impact 0.78; oracle 0.84; the Laplace run of the first session gave, "
    "on random and burst, 8 averages 0.70, 16: 0.86, 31: 0.96). With 8 averages "
    "the noise spectrum is estimated with n_eff - n_in = 4.6 complex dof and the Gaussian "
    "is heavy-tail blind; the matrix-t that marginalises it (estimate_likelihood, "
    "matrix_t=True) gains accuracy but its EM-curvature Laplace intervals covered 0.775",
)
def test_estimate_coverage_pooled(suite_rows):
    cover = _coverage(_with_estimate(suite_rows), "estimate")
    assert 0.85 <= cover <= 0.95, cover


@pytest.mark.slow
@pytest.mark.parametrize(
    "method",
    [
        pytest.param(
            "oracle",
            marks=pytest.mark.xfail(
                strict=True,
                reason="oracle ranks; " + TODAY + ": min p 2.0e-4 against the bound "
                "0.0017; the oracle's pooled coverage is 0.84",
            ),
        ),
        pytest.param(
            "none",
            marks=pytest.mark.xfail(
                strict=True, reason="noise=None ranks; " + TODAY + ": min p 9.5e-21"
            ),
        ),
    ],
)
def test_fixed_truth_ranks_are_uniform(suite_rows, method):
    """Ranks of the true upper-triangle C among 99 posterior draws, per element position.

    ``identify``'s prior is flat (improper), so truths cannot be drawn from it; they are
    drawn from the physical distribution of the suite's generator instead. With a flat
    prior and a near-Gaussian likelihood the posterior quantiles are calibrated for every
    fixed truth, so the ranks are uniform if the likelihood is right (as in
    tests/test_posterior_calibration.py); a wrong error model shows as non-uniform
    ranks. Not an SBC: that is tests/test_sbc_realistic.py, with ``identify``'s proper
    prior (``bayesdsm.Prior``) and truths drawn from it.
    Chi-square on 10 bins per element position (120 ranks each), Bonferroni over 6 at 1 %.
    """
    ranks = np.array([r[method]["ranks"] for r in suite_rows])  # (120, 6), 0..99
    counts = np.stack([np.bincount(k * 10 // (N_RANK + 1), minlength=10) for k in ranks.T])
    p = stats.chisquare(counts, axis=1).pvalue
    assert p.min() > 0.01 / ranks.shape[1], p
