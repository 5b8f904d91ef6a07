"""The one measurement-preparation step, and that every entry point goes through it."""

import numpy as np
import pytest

import bayesdsm as bd
from bayesdsm._prepare import damping_count, min_lines, prepare

F = np.linspace(2.0, 60.0, 8)
SYS = bd.seed_4dof()
H = SYS.frf(F)

_NAN = H.copy()
_NAN[3, 1, 2] = np.nan
_SING = H.copy()
_SING[5, :, 1] = _SING[5, :, 0]  # two equal columns: singular at line 5


# (args, kwargs, exception, message start): one bad input each
BAD = [
    ((H[0], F), {}, ValueError, "H must have shape (n_freq, n_out, n_in); received ndim=2"),
    ((H[:, :3, :], F), {}, ValueError, "H must be square in its last two axes"),
    ((_NAN, F), {}, ValueError, "H must be finite; received a non-finite value at index (3, 1, 2)"),
    ((H.real, F), {}, TypeError, "H must be complex"),
    ((H, F[::-1]), {}, ValueError, "freqs must be strictly increasing"),
    ((H, np.r_[F[:3], F[2], F[4:]]), {}, ValueError, "freqs must be strictly increasing"),
    ((H, np.where(F > 30, np.nan, F)), {}, ValueError, "freqs must be finite"),
    ((H, F[:-1]), {}, ValueError, "freqs must have one value per frequency line of H"),
    ((H, F), {"kind": "velocity"}, ValueError, "kind must be one of"),
    ((H, F), {"kind": None}, ValueError, "kind must be one of"),
    ((H, F), {"noise": {"r": 0.01}}, TypeError, "noise must be a real array"),
    ((H, F), {"noise": 1e-3j}, TypeError, "noise must be None, a float or an array"),
    ((H, F), {"noise": True}, TypeError, "noise must be None, a float or an array"),
    ((H, F), {"noise": "1%"}, TypeError, "noise must be None, a float or an array"),
    ((H, F), {"noise": -1e-3}, ValueError, "noise as a relative level must be finite and > 0"),
    ((H, F), {"noise": np.ones(3)}, ValueError, "noise must broadcast to H's shape"),
    ((H[:2], F[:2]), {}, ValueError, "freqs has 2 line(s): too few"),
    ((_SING, F), {}, ValueError, "H is singular (reciprocal condition"),
]


@pytest.mark.parametrize(("args", "kwargs", "exc", "start"), BAD)
def test_prepare_rejects_each_bad_input_naming_the_argument(args, kwargs, exc, start):
    with pytest.raises(exc) as info:
        prepare(*args, **kwargs)
    assert str(info.value).startswith(start), str(info.value)


def test_the_lines_rule_is_the_damping_coefficients_plus_two():
    assert [damping_count(m, o) for m, o in [("viscous", None), ("structural", None)]] == [1, 1]
    assert damping_count("viscous+structural", None) == 2 and damping_count("poly", 3) == 4
    for n_damping in (1, 2, 4):
        need = min_lines(n_damping)
        assert need == n_damping + 2
        prepare(H[:need], F[:need], n_damping=n_damping)  # enough
        with pytest.raises(ValueError, match=f"needs at least {need}"):
            prepare(H[: need - 1], F[: need - 1], n_damping=n_damping)
    prepare(H[:1], F[:1], n_damping=None, nonsingular=False)  # no model: no line count


def test_what_the_options_allow():
    m = prepare(H[:, :3, :], F, square=False, nonsingular=False)
    assert m.shape == (F.size, 3, 4)
    m = prepare(_SING, F, nonsingular=False)
    assert np.array_equal(m.receptance, _SING)


@pytest.mark.parametrize("kind", ["receptance", "mobility", "accelerance"])
def test_conversion_to_receptance_is_exact(kind):
    p = {"receptance": 0, "mobility": 1, "accelerance": 2}[kind]
    jw = 1j * 2 * np.pi * F
    Hk = H * (jw**p)[:, None, None]
    sd = np.random.default_rng(1).uniform(0.5, 2.0, Hk.shape) * np.abs(Hk) * 1e-3
    m = prepare(Hk, F, kind=kind, noise=sd)
    assert m.kind == kind and m.power == p
    np.testing.assert_array_equal(m.H, Hk)
    np.testing.assert_array_equal(m.receptance, Hk / (jw**p)[:, None, None])
    np.testing.assert_allclose(m.receptance, H, rtol=1e-14)  # back to the system's receptance
    np.testing.assert_array_equal(m.omega, 2 * np.pi * F)
    # |(jω)^p| = ω^p: absolute sds are divided by it, a relative level stays relative
    np.testing.assert_array_equal(m.noise_std, sd / ((2 * np.pi * F) ** p)[:, None, None])
    assert m.noise_level is None
    r = prepare(Hk, F, kind=kind, noise=1e-3)
    assert r.noise_level == 1e-3
    np.testing.assert_allclose(r.noise_std, 1e-3 * np.abs(H), rtol=1e-14)
    u = prepare(Hk, F, kind=kind)
    assert u.noise_std is None and u.noise_level is None
    np.testing.assert_array_equal(u.noise_template(), np.abs(u.receptance))


def test_unknown_noise_on_exact_zeros_is_refused():
    Z = H.copy()
    Z[:, 0, 3] = 0
    with pytest.raises(ValueError, match="exactly zero elements"):
        prepare(Z, F).noise_template()
    assert prepare(Z, F, noise=1e-3 * np.ones(Z.shape)).noise_template().shape == Z.shape


# --- every entry point: the same bad input, the same message --------------------------------

#: Damping coefficients per element of the richest model each entry point fits, and
#: whether it needs an invertible H on every line.
ENTRY = {
    "dsm": (bd.dsm, 1, True),
    "identify": (bd.identify, 1, True),
    "criticize": (bd.criticize, 3, True),  # frequency_dependent_damping: ωC + A₀ + ω²A₂
    "diagnose": (bd.diagnose, 1, False),
    "advise_dofs": (bd.advise_dofs, 1, False),
}
SAME = [case for case in BAD if not case[3].startswith("H is singular")] + [
    ((H[:1], F[:1]), {}, ValueError, "freqs has 1 line(s)"),
]


#: (entry point, case): dsm takes no noise.
PAIRS = [(name, case) for case in SAME for name in ENTRY if not (name == "dsm" and "noise" in case[1])]


@pytest.mark.parametrize(("name", "case"), PAIRS, ids=[f"{n}-{i}" for i, (n, _) in enumerate(PAIRS)])
def test_every_entry_point_rejects_like_prepare(name, case):
    args, kwargs, exc, _ = case
    fn, n_damping, nonsingular = ENTRY[name]
    with pytest.raises(exc) as expected:
        prepare(*args, n_damping=n_damping, nonsingular=nonsingular, **kwargs)
    with pytest.raises(exc) as info:
        fn(*args, **kwargs)
    assert str(info.value) == str(expected.value)


@pytest.mark.parametrize("name", ["dsm", "identify", "criticize"])
def test_entry_points_that_invert_reject_a_singular_line(name):
    with pytest.raises(ValueError) as info:
        ENTRY[name][0](_SING, F)
    assert str(info.value).startswith("H is singular") and "at line 5" in str(info.value)


def test_diagnose_and_advise_report_a_singular_line_instead():
    Hs = bd.seed_4dof().frf(np.linspace(2.0, 60.0, 40))
    Hs[5, :, 1] = Hs[5, :, 0]
    f = np.linspace(2.0, 60.0, 40)
    d = bd.diagnose(Hs, f, noise=1e-4)
    assert np.all(np.isinf(d.dsm_singular_values[5])) and np.isinf(d.condition[5])
    adv = bd.advise_dofs(Hs, f, noise=1e-4, sizes=[4])
    assert adv.best(4).predicted_error == np.inf
