"""identify under a known exponential window: an impact test's estimate, windowed accelerance.

A record windowed by ``e^{−t/τ}`` from rest is the structure's transform at
``s = 1/τ + jω``: its viscous damping looks larger by ``2M/τ`` (every pole moved by
``−1/τ``), and its accelerance is ``s² H(s)``, not ``(jω)² H(s)``.
"""

import warnings

import numpy as np
import pytest

import bayesdsm as bd
from bayesdsm.testsim import acquire

FAST = {"max_steps": 300, "min_ess": 10, "n_ensembles": 2}


def _chain():
    M, K = bd.chain([1.0, 1.0, 1.0], [1e5, 1e5, 1e5])
    return bd.System(M, K, bd.modal_damping(M, K, 0.02))


@pytest.fixture(scope="module")
def impact():
    system = _chain()
    return system, acquire(system, test="impact", n_averages=5, seed=1)


def test_impact_estimate_is_identified_through_its_exponential_window(impact):
    # time-domain roving-hammer test (acquire: simulated 8x faster, decimated, H1), the
    # estimate records ("exponential", 0.8 s) on the response: identify(estimate) must
    # return the structure's C, not the windowed C + 2M/τ (2.5 N s/m on the diagonal)
    system, est = impact
    tau = est.window_parameters["response"]
    assert est.window_response[0] == "exponential" and est.exponential_tau == tau
    bias = np.max(np.abs(2 * system.M / tau))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bd.ConvergenceWarning)
        r = bd.identify(est, band=(5.0, 100.0), seed=0, **FAST)
    assert r.idata.attrs["exponential_window_tau_s"] == pytest.approx(tau)
    # 10 % of the window's damping: ignoring the window would leave all of it
    assert np.max(np.abs(r.mean("C") - system.C)) < 0.1 * bias


@pytest.mark.parametrize("kind", ["mobility", "accelerance"])
def test_windowed_mobility_and_accelerance_are_converted_by_s(kind):
    # the windowed FRF of a response measured as velocity or acceleration is s^p H(s)
    # (exact here, no noise beyond 1e-6 relative): dividing by (jω)^p instead leaves a
    # misfit of (s/jω)^p, 4 % in modulus at 5 Hz for τ = 0.8 s
    system, tau, p = _chain(), 0.8, {"mobility": 1, "accelerance": 2}[kind]
    f = np.linspace(5.0, 100.0, 200)
    s = 1.0 / tau + 2j * np.pi * f
    Hs = np.linalg.inv(s[:, None, None] ** 2 * system.M + s[:, None, None] * system.C + system.K)
    H = s[:, None, None] ** p * Hs
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bd.ConvergenceWarning)
        r = bd.identify(
            H, f, kind=kind, noise=1e-6, settings={"exponential_window_tau_s": tau}, seed=0, **FAST
        )
    # exact data, 1e-6 noise: C to 1e-4 of its largest element (the (jω)^p conversion
    # misses by the window's 2M/τ order near 5 Hz)
    assert np.max(np.abs(r.mean("C") - system.C)) < 1e-4 * np.max(np.abs(system.C))


def test_a_windowed_estimate_needs_the_viscous_frf_model(impact):
    # the window is read from the estimate, so the refusal must say where it came from,
    # before any work
    _, est = impact
    with pytest.raises(ValueError, match="exponential response window.*model='structural'"):
        bd.identify(est, model="structural", seed=0)
    with pytest.raises(TypeError, match="settings must be a dict"):
        bd.identify(est, settings=[("exponential_window_tau_s", 0.8)], seed=0)
