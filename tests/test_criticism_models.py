"""Forward models of the criticism effects against independent routes (analytic truth)."""

import numpy as np
import pytest

from bayesdsm.criticism import _model as m
from bayesdsm.criticism import critique as cr
from bayesdsm.criticism.leakage import Leakage
from bayesdsm.criticism.mass_loading import MassLoading
from bayesdsm.criticism.simulate import _truncated
from bayesdsm.criticism.unmeasured import UnmeasuredMode
from bayesdsm.systems import System, random_system

#: Noise-free identities evaluated in double precision on matrices with condition
#: numbers ~1e4: agreement to 1e-8 relative leaves four orders for round-off.
EXACT = 1e-8


def rel(a, b):
    return np.linalg.norm(a - b) / np.linalg.norm(b)


def setup(sys, f, settings=None):
    H = sys.frf(f)
    data, _ = cr._data(H, f, None, settings or {})
    return data, m.base_x(sys.M, sys.K, sys.C, data)


@pytest.fixture
def sys4():
    return random_system(4, seed=11)


@pytest.fixture
def band(sys4):
    fn = sys4.natural_frequencies()
    return np.linspace(0.6 * fn[0], 1.25 * fn[-1], 150)


def test_base_forward_is_the_system_frf(sys4, band):
    data, x = setup(sys4, band)
    assert rel(m.Effect(data).forward(x[None])[0], sys4.frf(band)) < EXACT


def test_mass_loading_matches_direct_inversion(sys4, band):
    # Sherman–Morrison column update vs. inverting S + (−ω² m_a) e_j e_jᵀ for each column.
    data, x = setup(sys4, band)
    ma = 0.07
    eff = MassLoading(data)
    H = eff.forward(np.concatenate([x, [ma / data.scales["M"]]])[None])[0]
    w = 2 * np.pi * band
    for j in range(4):
        S = sys4.S(band)
        S[:, j, j] -= w**2 * ma
        assert rel(H[:, :, j], np.linalg.inv(S)[:, :, j]) < EXACT


def test_leakage_matches_matrix_exponential_integral(sys4, band):
    # Modal closed form vs. Van Loan integral of e^{(A − jω)t} B over [0, T].
    data, x = setup(sys4, band)
    T = 0.3
    H = Leakage(data).forward(np.concatenate([x, [np.log(T)]])[None])[0]
    assert rel(H, _truncated(sys4, band, T)) < EXACT


def test_leakage_long_record_is_the_frf(sys4, band):
    # e^{−σ_min T} < 1e-12 for T = 30/σ_min: the truncation vanishes.
    data, x = setup(sys4, band)
    _, zeta = sys4.modes()
    fn, _ = sys4.modes()
    sig = np.min(2 * np.pi * fn * zeta)
    H = Leakage(data).forward(np.concatenate([x, [np.log(30 / sig)]])[None])[0]
    assert rel(H, sys4.frf(band)) < 1e-10


def test_unmeasured_mode_schur_complement_is_exact(band):
    full = random_system(5, seed=4)
    h = 2
    a = np.array([0, 1, 3, 4])
    sub = System(full.M[np.ix_(a, a)], full.K[np.ix_(a, a)], full.C[np.ix_(a, a)])
    data, x = setup(sub, band)
    Khh = full.K[h, h]
    b = full.K[a, h] / np.sqrt(Khh)
    d = full.C[a, h] / np.sqrt(Khh)
    Om = np.sqrt(Khh / full.M[h, h])
    zeta = full.C[h, h] / Khh * Om / 2
    sc = data.scales
    extra = np.concatenate(
        [b / np.sqrt(sc["K"]), d * np.sqrt(sc["K"]) / sc["C"], [np.log(Om), np.log(zeta)]]
    )
    H = UnmeasuredMode(data).forward(np.concatenate([x, extra])[None])[0]
    H_true = full.frf(band)[:, a][:, :, a]
    assert rel(H, H_true) < EXACT


def test_exponential_window_is_mass_proportional_damping(sys4, band):
    # The limit stated in the report: H(jω + σ) is the FRF of (M, C + 2σM, K + σC + σ²M).
    sig = 3.0
    s = sig + 2j * np.pi * band
    Hw = np.linalg.inv(sys4.K + s[:, None, None] ** 2 * sys4.M + s[:, None, None] * sys4.C)
    eq = System(sys4.M, sys4.K + sig * sys4.C + sig**2 * sys4.M, sys4.C + 2 * sig * sys4.M)
    assert rel(Hw, eq.frf(band)) < EXACT
    # And the model with the known window evaluates the unwindowed M, K, C at s = σ + jω.
    data, x = setup(eq, band, {"exponential_window_tau_s": 1 / sig})
    xt = m.base_x(sys4.M, sys4.K, sys4.C, data)
    assert rel(m.Effect(data).forward(xt[None])[0], Hw) < EXACT


def test_jacobian_matches_an_analytic_derivative(sys4, band):
    # dH/dK_01 = −H (E_01 + E_10) H for the base model (scaled parameter: times s_K).
    data, x = setup(sys4, band)
    J = m.Effect(data).jacobian_H(x)
    k01 = data.nt + 1  # upper-triangle index of (0, 1) in the K block
    H = sys4.frf(band)
    E = np.zeros((4, 4))
    E[0, 1] = E[1, 0] = 1.0
    dH = -(H @ E @ H) * data.scales["K"]
    # Analytic on both sides: round-off only.
    assert rel(J[..., k01], dH) < EXACT


def test_identification_L_matches_each_model(band):
    # Identification.L (posterior branch) must give the structure's L(ω) of each model.
    from bayesdsm.criticism import criticize, hidden_case

    case = hidden_case("frequency_dependent_damping", 2000, n=3, n_freq=100)
    r = criticize(
        case.H, case.freqs, seed=0, effects=["frequency_dependent_damping", "structural_damping"]
    )
    for fd in r.findings:
        assert fd.effect in ("frequency_dependent_damping", "structural_damping")
    ext = r.extended
    assert r.cause == "frequency_dependent_damping"
    L = ext.L().mean(axis=0)
    Lc = r.curves["L_extended"]
    assert rel(np.diagonal(L, axis1=1, axis2=2), Lc) < 1e-2  # posterior mean vs MAP


def test_freqdep_start_is_exact_on_noise_free_quadratic_damping(sys4, band):
    # L(ω) = ωC + A0 + ω²A2 exactly: the DSM start of the model must reproduce H.
    from bayesdsm.criticism.freqdep import FrequencyDependentDamping

    A0 = 0.3 * sys4.C * 2 * np.pi * band.mean()
    A2 = 0.2 * sys4.C / (2 * np.pi * band.mean())
    w = 2 * np.pi * band
    S = sys4.S(band) + 1j * (A0[None] + (w**2)[:, None, None] * A2[None])
    H = np.linalg.inv(S)
    data, _ = cr._data(H, band, None, {})
    eff = FrequencyDependentDamping(data)
    x = eff.initial(m.base_x(sys4.M, sys4.K, sys4.C, data))[1]
    assert rel(eff.forward(x[None])[0], H) < 1e-6
    L = eff.L(x[None])[0]
    assert rel(L, w[:, None, None] * sys4.C + A0 + (w**2)[:, None, None] * A2) < 1e-6
