"""Smoke run of studies/ufsc_beam.py on the UFSC beam files (skipped when they are absent).

Checks invariants, not printed values: a sign flip complements the passive fraction; a
reduced matrix of a passive modal model has L(ω) = Imag H⁻¹ PSD on every line; leakage
only broadens a peak and vanishes for a heavily damped mode; the leave-one-element-out
ELPD against closed forms (synthetic Gaussian residuals) and against a recomputation from
the misfit (real data).
"""

import json
import runpy
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

pytest.importorskip("matplotlib")

ROOT = Path(__file__).resolve().parents[1]
STUDY = ROOT / "studies" / "ufsc_beam.py"
DATA = [
    p
    for p in (ROOT.parent / "shared/data/ufsc-beam", ROOT.parents[1] / "shared/data/ufsc-beam")
    if (p / "hammer").is_dir()
]


@pytest.fixture(scope="module")
def study():
    return runpy.run_path(str(STUDY), run_name="study")


def test_hanning_leakage_only_broadens(study):
    sig, app = study["hanning_table"](1.0)
    # leakage convolves the FRF with a positive kernel: a peak can only get wider
    assert np.all(app >= sig * (1 - 1e-3))
    assert np.all(np.diff(app) > 0)
    # a mode whose half-power bandwidth (sigma/pi = 64 Hz) dwarfs the 1 Hz kernel is unbiased
    # to within the kernel's second moment relative to the bandwidth (< 1 %)
    assert app[sig > 200][0] == pytest.approx(sig[sig > 200][0], rel=0.01)


@pytest.fixture(scope="module")
def quick(study, tmp_path_factory):
    """One --quick run of the study on the real data: (output folder, its JSON)."""
    if not DATA:
        pytest.skip("UFSC beam data not present")
    out = tmp_path_factory.mktemp("ufsc")
    study["main"](["--out", str(out), "--quick", "--data", str(DATA[0])])
    return out, json.loads((out / "ufsc_beam.json").read_text())


def test_study_quick(quick):
    tmp_path, res = quick
    assert (tmp_path / "ufsc_beam.md").read_text().startswith("# UFSC beam")
    for png in (tmp_path / "ufsc_beam").glob("*.png"):
        assert png.read_bytes()[:4] == b"\x89PNG"
        assert png.stat().st_size < 300_000
    p = res["signs"]["driving_point_passive_fraction"]
    # applying the -1 label negates Imag on every line (no line is exactly 0)
    assert p["shaker_H22_as_exported"] + p["shaker_H22_labels_applied"] == pytest.approx(1.0, abs=1e-12)
    # a reduced receptance of a passive modal model (sigma_r > 0) has L = -H^-1 Imag(H) H^-H PSD
    model = res["dsm_2x2"]["hammer modal model (consistent, passive by construction)"]
    assert model["1-800 Hz"]["fraction_lines_L_not_psd"] == 0.0
    assert all(s > 0 for s in res["fits"]["hammer"]["sigma_per_s"])
    # the window shift of the hammer test: tau from the header (100 % of a 1 s record)
    assert res["cross_prediction"]["window"]["tau_s"] == pytest.approx(1.0)


def _two_modes(f, fr=(40.0, 90.0), zeta=(0.01, 0.004), psi=((1.0, -0.5, 2.0), (0.3, 0.8, -1.0))):
    """Noise-free accelerance of 2 real modes on 3 elements (exactly the study's model)."""
    w = 2 * np.pi * f
    wr = 2 * np.pi * np.array(fr)
    D = 1 / (wr[None] ** 2 - w[:, None] ** 2 + 2j * np.array(zeta)[None] * wr[None] * w[:, None])
    return -(w**2)[:, None] * (D @ np.array(psi))


def test_fit_modes_exact_on_its_own_model(study):
    f = np.arange(1.0, 200.0)
    A = _two_modes(f)
    fit = study["fit_modes"](f, A, np.array([41.0, 89.0]), 100)
    # noise-free data of the model class: the least-squares optimum is the truth
    np.testing.assert_allclose(fit["f"], [40.0, 90.0], rtol=1e-7)
    np.testing.assert_allclose(fit["zeta"], [0.01, 0.004], rtol=1e-5)
    np.testing.assert_allclose(fit["psi"], [[1.0, -0.5, 2.0], [0.3, 0.8, -1.0]], rtol=1e-5, atol=1e-9)
    assert fit["rel_residual"] < 1e-7


def test_local_poles_exact_for_one_mode(study):
    # the Levy equation A (W² + 2jσω) + ω²ψ = A ω² holds exactly for one mode without residuals
    f = np.arange(30.0, 50.0, 0.5)
    A = _two_modes(f, fr=(40.0,), zeta=(0.01,), psi=((1.0, -2.0),))
    np.testing.assert_allclose(study["local_poles"](f, A, 40.0), 40.0, rtol=1e-10)


def test_predict_column_first_order_shift(study):
    # one mode, phi = 1 at the drive: a stiffness k moves W² by k phi², exactly (one mode)
    f = np.arange(1.0, 100.0)
    model = {
        "phi": np.array([[1.0, 0.5]]),
        "f": np.array([40.0]),
        "zeta": np.array([0.01]),
        "sigma": np.array([2 * np.pi * 40.0 * 0.01]),
    }
    k = 2e3
    got = study["predict_column"](model, f, [2, 3], drive=2, fixed=3, k_drive=k)
    W2 = (2 * np.pi * 40.0) ** 2 + k
    w = 2 * np.pi * f
    D = 1 / (W2 - w**2 + 2j * model["sigma"][0] * w)
    want = -(w**2)[:, None] * D[:, None] * np.array([1.0, 0.5])[None]
    np.testing.assert_allclose(got, want, rtol=1e-12)


def test_predict_column_jac_matches_loop_and_finite_differences(study):
    rng = np.random.default_rng(3)
    f = np.arange(5.0, 300.0)
    fr, zeta = np.array([40.0, 120.0, 250.0]), np.array([0.01, 0.004, 0.003])
    model = {"phi": rng.normal(size=(3, 4)), "f": fr, "zeta": zeta, "sigma": 2 * np.pi * fr * zeta}
    nodes = [1, 2, 3, 4]
    p = np.array([0.01, 2e4, 3.0, 0.002, 0.9, 0.4])
    keys = ("m_drive", "k_drive", "c_drive", "m_sensor", "gain", "shift")

    def loop(q, h):
        kw = dict(zip(keys, q, strict=True))
        return study["predict_column"](model, f, nodes, drive=2, fixed=3, hanning=h, **kw)

    for h in (None, study["hanning_table"](1.0)):
        P, J = study["predict_column_jac"](model, f, nodes, p, drive=2, fixed=3, hanning=h)
        # the same sum of modal terms, vectorised instead of looped: equal to rounding
        np.testing.assert_allclose(P, loop(p, h), rtol=1e-12, atol=1e-12 * np.abs(P).max())
        for i in range(6):
            # central differences, relative step 1e-6: truncation ~ 1e-12, rounding ~ 1e-10
            # of the column's scale; 1e-6 leaves room for the curvature of sharp peaks
            e = np.zeros(6)
            e[i] = 1e-6 * abs(p[i])
            fd = (loop(p + e, h) - loop(p - e, h)) / (2 * e[i])
            np.testing.assert_allclose(J[i], fd, rtol=0, atol=1e-6 * np.abs(fd).max())


def _loeo_by_hand(R):
    """Per-element LOEO ELPD written out fold by fold (complex Gaussian, ML scale per fold)."""
    n_fold, n_line, n_el = R.shape
    out = np.empty(n_el)
    for k in range(n_el):
        Rk = R[k if n_fold > 1 else 0]
        s2 = np.mean(np.abs(np.delete(Rk, k, axis=1)) ** 2)
        out[k] = np.sum(-np.log(np.pi * s2) - np.abs(Rk[:, k]) ** 2 / s2)
    return out


def _cgauss(rng, shape):
    """Standard complex Gaussian, E|z|² = 1."""
    return (rng.normal(size=shape) + 1j * rng.normal(size=shape)) / np.sqrt(2)


def test_loeo_elpd_against_hand_computation(study):
    rng = np.random.default_rng(5)
    R = _cgauss(rng, (7, 11, 7)) * rng.uniform(0.5, 2.0, size=(7, 1, 7))  # fold-dependent residuals
    np.testing.assert_allclose(study["loeo_elpd"](R), _loeo_by_hand(R), rtol=1e-12)
    np.testing.assert_allclose(study["loeo_elpd"](R[:1]), _loeo_by_hand(R[:1]), rtol=1e-12)


def test_loeo_delta_for_known_variances(study):
    rng = np.random.default_rng(11)
    n_el, n_line = 30, 200
    N = n_el * n_line
    sa2, sb2 = 1.0, 1.5
    z = _cgauss(rng, (1, n_line, n_el))
    # the same draws scaled: every fold's scale and every |r|²/s² scale together, so
    # ΔELPD = N log(sb²/sa²) exactly, and each element's difference is n_line log(sb²/sa²)
    d, se = study["delta_elpd"](
        study["loeo_elpd"](np.sqrt(sa2) * z), study["loeo_elpd"](np.sqrt(sb2) * z)
    )
    assert d == pytest.approx(N * np.log(sb2 / sa2), rel=1e-10)
    assert se < 1e-6 * d
    # independent draws: ΔELPD − N log(sb²/sa²) ≈ N (ε_b − ε_a), ε the relative error of each
    # model's ML scale (|z|² ~ Exp(1): var ε = 1/N), so its sd is √(2N) ≈ 110 (the O(1) LOO
    # penalty is the same for both models); 5 sd. The SE estimates the same √(2N): elements
    # differ by n_line log(ratio) plus Gamma(n_line) fluctuations of variance 2 n_line each;
    # a 30-sample sd is within ±40 % (3 × its relative sd 1/√58) of the truth.
    ea = study["loeo_elpd"](np.sqrt(sa2) * _cgauss(rng, (1, n_line, n_el)))
    eb = study["loeo_elpd"](np.sqrt(sb2) * _cgauss(rng, (1, n_line, n_el)))
    d, se = study["delta_elpd"](ea, eb)
    assert abs(d - N * np.log(sb2 / sa2)) < 5 * np.sqrt(2 * N)
    assert 0.6 * np.sqrt(2 * N) < se < 1.4 * np.sqrt(2 * N)


def test_study_loeo(quick):
    _, res = quick
    cp = res["cross_prediction"]
    lo = cp["loeo"]
    steps = lo["steps"]
    # every step of the misfit table is scored, and the two window-reading-B variants
    assert set(cp["steps"]) <= set(steps)
    assert {k.split(" ")[0] for k in steps} == {"0", "1", "2", "3", "4", "5", "6", "4B", "5B"}
    n_el, n_line = lo["n_elements"], lo["n_lines"]
    assert n_el == 30
    for v in steps.values():
        assert len(v["elpd_per_element"]) == n_el
        assert v["elpd"] == pytest.approx(sum(v["elpd_per_element"]), rel=1e-12)
    ses = [v[k] for v in steps.values() for k in ("se_previous", "se_vs_step1") if k in v]
    ses += [v["se"] for v in lo["window_readings"].values() if isinstance(v, dict) and "se" in v]
    assert len(ses) == 8 + 7 + 6
    assert all(np.isfinite(x) and x > 0 for x in ses)
    # the sign fix gains clearly: > 4 SE
    s1 = steps["1 + shaker reference sign -Z"]
    assert s1["previous"].startswith("0 ")
    assert s1["delta_previous"] > 4 * s1["se_previous"] > 0
    # steps 0 and 1 fit nothing but the scale: recompute their LOEO ELPD from the misfit
    norm2 = lo["weighted_data_norm2"]
    for name in list(cp["steps"])[:2]:
        sse = np.array(steps[name]["sse_per_element"])
        # the per-element sums of |r|² add up to the misfit table's value
        assert np.sqrt(sse.sum() / norm2) == pytest.approx(cp["steps"][name], rel=1e-10)
        s2 = (sse.sum() - sse) / (n_line * (n_el - 1))  # ML scale without element j
        want = -n_line * np.log(np.pi * s2) - sse / s2
        np.testing.assert_allclose(steps[name]["elpd_per_element"], want, rtol=1e-10)
    # the free window shift is scored against both readings, with its fitted value
    wr = lo["window_readings"]
    assert np.isfinite(wr["step6_shift_full_data_per_s"])
    assert wr["step6_shift_folds_per_s"][0] <= wr["step6_shift_folds_per_s"][1]


def test_eig_halves_splits_each_walker_in_time(study):
    # Draws are pooled walker-major (draw = walker * n_steps + step). A largest
    # eigenvalue growing with the step (1 + t) and a constant smallest one (0.5) must give
    # medians of 1 + 2 and 1 + 7 for steps 0-4 and 5-9; a split by the pooled draw index
    # would mix walkers and give 5.5 for both halves.
    E, W, T = 2, 4, 10
    t = np.tile(np.arange(T), (E, W)).reshape(E, W * T).astype(float)
    a = np.zeros((E, W * T, 2, 2))
    a[..., 0, 0], a[..., 1, 1] = 0.5, 1.0 + t

    class Tree(dict):  # what _eig_halves reads of a DataTree: tree["posterior"][name].values, attrs
        attrs = {"n_walkers": W}

    idn = SimpleNamespace(idata=Tree(posterior={"C": SimpleNamespace(values=a)}))
    h = study["_eig_halves"](idn, "C")
    assert h["first"]["largest"][0] == pytest.approx(3.0)
    assert h["second"]["largest"][0] == pytest.approx(8.0)
    assert h["first"]["smallest"][0] == h["second"]["smallest"][0] == pytest.approx(0.5)
    line = study["_eig_line"]("s", "identify frf viscous", {"eig_halves": h})
    assert "smallest" in line and "(stable)" in line and "moves by x2.7" in line
