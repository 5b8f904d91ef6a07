"""Scale-invariant numerics, the sign and unit test (ConventionWarning) and FRFData inputs.

Truths: DSM results transform exactly under ``H → aH`` (``S, K, M, C, D → S/a, …``) and
``f → bf`` (``C → C/b``, ``M → M/b²``, ``K`` and ``D`` unchanged); singular values of
``aH`` are ``|a|`` times those of ``H``. The sign test is checked on the seed's 4-dof
chain, its conjugate and its mobility / accelerance declared as receptance.
"""

import warnings

import numpy as np
import pytest

import bayesdsm as bd
from bayesdsm import io as bio

SYS = bd.seed_4dof()
F = np.linspace(2.0, 120.0, 300)
W = 2 * np.pi * F[:, None, None]
H = SYS.frf(F)
#: the same chain with structural damping too, so that D is not rounding noise
SYS_D = bd.System(SYS.M, SYS.K, SYS.C, 0.01 * SYS.K)
H_D = SYS_D.frf(F)


def rel(a, b):
    return np.max(np.abs(a - b)) / np.max(np.abs(b))


@pytest.mark.parametrize("damping,order", [("viscous", None), ("viscous+structural", None), ("poly", 2)])
@pytest.mark.parametrize("a", [1e100, 1e-100, 3e50])
def test_dsm_is_scale_invariant_in_H(damping, order, a):
    r0 = bd.dsm(H_D, F, damping=damping, order=order)
    r = bd.dsm(H_D * a, F, damping=damping, order=order)
    for name in ("K", "M", "C", "D", "coef"):
        x0, x = getattr(r0, name), getattr(r, name)
        if x0 is not None:
            assert rel(x * a, x0) < 1e-10, name


@pytest.mark.parametrize("b", [1e100, 1e-100])
def test_dsm_is_scale_invariant_in_freqs(b):
    # H(ω) fixed, lines relabelled b·f: L = ωC -> C/b, Real S = K − ω²M -> K, M/b²
    r0 = bd.dsm(H_D, F, damping="viscous+structural")
    r = bd.dsm(H_D, F * b, damping="viscous+structural")
    assert rel(r.C * b, r0.C) < 1e-10
    assert rel(r.M * b**2, r0.M) < 1e-10
    assert rel(r.K, r0.K) < 1e-10 and rel(r.D, r0.D) < 1e-10


def test_dsm_scale_of_accelerance_and_diagnose_singular_values():
    A = SYS.frf(F, "accelerance")
    r0 = bd.dsm(A, F, kind="accelerance")
    r = bd.dsm(A * 1e-100, F, kind="accelerance")
    assert rel(r.C * 1e-100, r0.C) < 1e-10
    d0 = bd.diagnose(H, F, noise=1e-3)
    for a in (2.0**300, 1e100, 1e-100):
        d = bd.diagnose(H * a, F, noise=1e-3)
        assert rel(d.singular_values / a, d0.singular_values) < 1e-12
        assert rel(d.dsm_singular_values * a, d0.dsm_singular_values) < 1e-12
        assert rel(d.noise_floor / a, d0.noise_floor) < 1e-12
        assert d.kinds() == d0.kinds()
    d = bd.diagnose(H * 2.0**300, F, noise=1e-3)
    assert np.array_equal(d.singular_values, d0.singular_values * 2.0**300)  # exact


@pytest.mark.parametrize(
    "call",
    [
        lambda: bd.dsm(H, F * 1e300),
        lambda: bd.dsm(H, F * 1e-300),
        lambda: bd.diagnose(H, F * 1e300),
        lambda: bd.identify(H, F * 1e-300),
    ],
)
def test_unrepresentable_frequency_scale_is_refused(call):
    with pytest.raises(ValueError, match="freqs"):
        call()


@pytest.mark.parametrize("a", [1e-306, 1e306])
def test_unrepresentable_H_scale_is_refused(a):
    with pytest.raises(ValueError, match="H"):
        bd.dsm(H * a, F)


def test_zero_d_noise_is_a_relative_level():
    d1 = bd.diagnose(H, F, noise=0.01)
    d2 = bd.diagnose(H, F, noise=np.array(0.01))
    np.testing.assert_array_equal(d1.noise_std, d2.noise_std)
    assert d2.noise_level == 0.01


# ----------------------------------------------------------------------------- conventions


def _noisy(X, r, seed=0):
    rng = np.random.default_rng(seed)
    return (
        X + r * np.abs(X) * (rng.standard_normal(X.shape) + 1j * rng.standard_normal(X.shape)) / 2**0.5
    )


def _warned(fn):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fn()
    return [w for w in caught if issubclass(w.category, bd.ConventionWarning)]


CASES = {
    "receptance": (H, False),
    "1% noise": (_noisy(H, 0.01), False),
    "conjugated": (H.conj(), True),
    "conjugated, 1% noise": (_noisy(H, 0.01).conj(), True),
    "mobility as receptance": (SYS.frf(F, "mobility"), True),
    "accelerance as receptance": (SYS.frf(F, "accelerance"), True),
    "accelerance as receptance, 1% noise": (_noisy(SYS.frf(F, "accelerance"), 0.01), True),
}


@pytest.mark.parametrize("name", list(CASES))
def test_convention_warning_on_dsm_and_diagnose(name):
    X, bad = CASES[name]
    for fn in (lambda: bd.dsm(X, F), lambda: bd.diagnose(X, F)):
        got = _warned(fn)
        assert bool(got) == bad, [str(w.message) for w in got]
        if bad:
            assert "receptance" in str(got[0].message)


def _noisy_low(conj: bool):
    """Accelerance with absolute-like noise 30x |A| below 10 Hz, 0.5 % above (the UFSC case)."""
    A = SYS.frf(F, "accelerance")
    rng = np.random.default_rng(3)
    sd = np.where(F[:, None, None] < 10.0, 30.0, 0.005) * np.abs(A)
    A = A + sd * (rng.standard_normal(A.shape) + 1j * rng.standard_normal(A.shape)) / 2**0.5
    return (A.conj() if conj else A), sd


@pytest.mark.parametrize("conj", [False, True])
@pytest.mark.parametrize("given", [False, True])
def test_noisy_low_lines_do_not_outvote_the_band(conj, given):
    A, sd = _noisy_low(conj)
    noise = sd if given else None
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        d = bd.diagnose(A, F, kind="accelerance", noise=noise)
    conv = [w for w in caught if issubclass(w.category, bd.ConventionWarning)]
    flags = [fl for fl in d.flags if fl.kind == "conjugated"]
    assert bool(conv) == conj and bool(flags) == conj
    if conj:
        assert flags[0].dofs == (0, 1, 2, 3)


def test_identify_and_criticize_warn_through_prepare():
    # prepare runs the test before any sampling: the warning comes out, then identify may refuse
    with pytest.warns(bd.ConventionWarning), pytest.raises(ValueError, match="negative damping"):
        bd.identify(H.conj(), F, noise=0.01)


# ----------------------------------------------------------------------------- FRFData


def _data(rows, cols, kind="accelerance"):
    f = F
    X = SYS.frf(f, kind)
    dofs = [f"{i + 1}:+Z" for i in range(4)]
    ri = [dofs.index(r) for r in rows]
    ci = [dofs.index(c) for c in cols]
    return bio.FRFData(X[:, ri][:, :, ci], f, kind, rows, cols, np.zeros((len(ri), len(ci)), bool), {})


def test_frfdata_is_accepted_with_its_kind_and_freqs():
    pts = ["1:+Z", "2:+Z", "3:+Z", "4:+Z"]
    data = _data(pts, pts)
    r = bd.dsm(data)
    np.testing.assert_allclose(r.C, SYS.C, rtol=1e-8, atol=1e-8 * np.abs(SYS.C).max())
    d = bd.diagnose(data)
    assert d.singular_values.shape == (F.size, 4)
    adv = bd.advise_dofs(data, noise=1e-3, sizes=[2])
    assert adv is not None
    with pytest.raises(ValueError, match="disagrees with FRFData.kind"):
        bd.dsm(data, kind="mobility")


@pytest.mark.parametrize(
    "rows,cols,word", [(["1:+Z"], ["1:+Z", "2:+Z"], "a row"), (["1:+Z", "2:+Z"], ["3:+Z"], "a column")]
)
def test_frfdata_row_or_column_is_named(rows, cols, word):
    with pytest.raises(ValueError, match=word):
        bd.dsm(_data(rows, cols))
    with pytest.raises(ValueError, match="square"):
        bd.diagnose(_data(rows, cols))


def test_freqs_required_without_frfdata():
    with pytest.raises(TypeError, match="freqs"):
        bd.dsm(H)


UFSC = __import__("pathlib").Path("/work/shared/data/ufsc-beam")


@pytest.mark.skipif(not (UFSC / "hammer").is_dir(), reason="UFSC beam data not available")
def test_ufsc_driving_points_vote_with_the_bulk_of_the_band():
    # hammer 3-3 is passive on 86 % of its lines (its lowest lines are far noisier);
    # shaker 2-2 on 5 % (the reader notes it too): only the second is a convention problem
    ham = bio.assemble(bio.read(UFSC / "hammer" / "FRF 3-3.txt"), [3], [3])
    assert _warned(lambda: bd.dsm(ham)) == []
    shk = bio.assemble(bio.read(UFSC / "shaker" / "FRF 2-2.txt"), [2], [2], band=(1, 800))
    (w,) = _warned(lambda: bd.dsm(shk))
    assert "conjugated" in str(w.message)


def test_prepare_takes_freqs_kind_and_point_ids_from_frfdata():
    from bayesdsm._prepare import prepare

    pts = ["1:+Z", "2:+Z", "3:+Z", "4:+Z"]
    m = prepare(_data(pts, pts))
    assert m.kind == "accelerance" and [str(d) for d in m.dofs] == pts
    np.testing.assert_allclose(m.receptance, H, rtol=1e-12)
    with pytest.raises(ValueError, match="freqs must be None"):
        prepare(_data(pts, pts), F * 2)


def test_heavily_damped_passive_structure_is_not_flagged():
    # C = 0.01 K: damping ratios 0.06-3 across 1-90 Hz, Imag H⁻¹ dominates, yet passive
    M, K = np.diag([1.0, 2.0]), np.array([[3e5, -2e5], [-2e5, 2e5]])
    f = np.linspace(1, 90, 50)
    assert _warned(lambda: bd.dsm(bd.System(M, K, 0.01 * K).frf(f), f)) == []
