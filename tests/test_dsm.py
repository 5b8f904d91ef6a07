"""The deterministic pipeline: exact recovery from noise-free FRFs."""

import numpy as np
import pytest

import bayesdsm as bd
from bayesdsm.systems import random_system

F = np.linspace(0.5, 110.0, 240)
#: Noise-free recovery: the regressions are exact, so only round-off of an inversion
#: with condition number ~1e4 remains; the issue asks for <= 1e-8.
EXACT = 1e-8


def rel(a, b):
    return np.linalg.norm(a - b) / np.linalg.norm(b)


SYSTEMS = {
    "seed4": bd.seed_4dof(),
    "seed6": bd.seed_6dof(),
    "random5": random_system(5, seed=3),
}


@pytest.mark.parametrize("kind", ["receptance", "mobility", "accelerance"])
@pytest.mark.parametrize("name", SYSTEMS)
def test_viscous_exact_recovery(name, kind):
    s = SYSTEMS[name]
    r = bd.dsm(s.frf(F, kind), F, kind=kind)
    assert rel(r.C, s.C) < EXACT
    assert rel(r.K, s.K) < EXACT
    assert rel(r.M, s.M) < EXACT
    assert r.D is None and r.coef is None


def test_table1_reproduced():
    # Table 1 of the seed, to its printed one decimal.
    table1 = np.array(
        [
            [17.2, -4.9, -0.9, -0.4],
            [-4.9, 16.3, -5.4, -1.3],
            [-0.9, -5.4, 15.8, -6.3],
            [-0.4, -1.3, -6.3, 10.9],
        ]
    )
    np.testing.assert_allclose(bd.seed_4dof().C, table1, atol=0.05 + 1e-12)


@pytest.mark.parametrize("kind", ["receptance", "accelerance"])
def test_structural_and_combined_recovery(kind):
    s0 = random_system(4, seed=11)
    D = 0.02 * s0.K
    s = bd.System(s0.M, s0.K, s0.C, D)
    r = bd.dsm(s.frf(F, kind), F, kind=kind, damping="viscous+structural")
    assert rel(r.C, s.C) < EXACT and rel(r.D, D) < EXACT
    sd = bd.System(s0.M, s0.K, D=D)
    r = bd.dsm(sd.frf(F, kind), F, kind=kind, damping="structural")
    assert rel(r.D, D) < EXACT and rel(r.K, s.K) < EXACT


@pytest.mark.parametrize("order", [0, 1, 2, 3])
@pytest.mark.filterwarnings("ignore::bayesdsm.ConventionWarning")  # random, active L on purpose
def test_poly_recovery_and_covariance(order):
    s0 = random_system(3, seed=5)
    rng = np.random.default_rng(order)
    A = [0.5 * (a + a.T) for a in rng.standard_normal((order + 1, 3, 3))]
    A = np.array([a * 10.0 ** (2 - 2 * p) for p, a in enumerate(A)])
    extra = lambda w: np.einsum("kp,pij->kij", w[:, None] ** np.arange(order + 1), A)  # noqa: E731
    s = bd.System(s0.M, s0.K, L_extra=extra)
    r = bd.dsm(s.frf(F), F, damping="poly", order=order)
    assert rel(r.coef, A) < 1e-7
    assert r.coef_cov.shape == (3, 3, order + 1, order + 1)
    # noise-free: the residual scatter, hence the covariance, is ~0
    assert np.all(np.abs(r.coef_cov) <= 1e-12 * np.abs(A).max() ** 2 + 1e-300)
    np.testing.assert_allclose(r.L_fit(), r.L, atol=1e-7 * np.abs(r.L).max())


def test_coef_covariance_matches_scatter(rng):
    # With L = ωC + white noise of known σ on every line, the covariance of C_ij from the
    # regression is σ²/Σω². Checked through the public result on synthetic L data: build
    # H whose inverse has exactly that L.
    s = bd.seed_4dof()
    w = 2 * np.pi * F
    sigma = 5.0
    L = w[:, None, None] * s.C + sigma * rng.standard_normal((F.size, 4, 4))
    S = s.K - (w**2)[:, None, None] * s.M + 1j * L
    r = bd.dsm(np.linalg.inv(S), F)
    expected = sigma**2 / np.sum(w**2)
    # 16 elements, each variance estimate with 239 dof: relative sd sqrt(2/239)=9 %;
    # the mean over 16 elements has ~2.3 % sd, so a 10 % band is > 4 sd.
    np.testing.assert_allclose(r.coef_cov[..., 0, 0].mean(), expected, rtol=0.10)
