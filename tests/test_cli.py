"""The command-line interface, called through ``main([...])``."""

import json
import warnings

import numpy as np
import pytest

import bayesdsm as bd
from bayesdsm import cli
from bayesdsm.pipeline import acquired_data, demo_data

pytest.importorskip("matplotlib")


def test_demo_iid_writes_outputs_and_prints_truth(tmp_path, capsys):
    out = tmp_path / "demo"
    assert cli.main(["demo", "--out", str(out), "--seed", "3", "--iid"]) == 0
    text = capsys.readouterr().out
    for name in (
        "demo_frf.png",
        "demo_L.png",
        "demo_C.png",
        "demo_forest.png",
        "demo_singular_values.png",
        "demo.json",
        "demo_posterior.nc",
    ):
        assert (out / name).stat().st_size > 0
    with (out / "demo_C.png").open("rb") as fh:
        assert fh.read(8) == b"\x89PNG\r\n\x1a\n"
    summary = json.loads((out / "demo.json").read_text())
    C_true = bd.seed_4dof().C
    np.testing.assert_array_equal(summary["C_true"], C_true)
    assert summary["noise"]["r"] == 1e-3 and summary["noise"]["seed"] == 3
    # the printed truth column holds the true matrix, to 3 decimals
    assert f"{C_true[0, 0]:8.3f}" in text and f"{C_true[3, 2]:8.3f}" in text
    C = np.array(summary["C_dsm"])
    rel = np.linalg.norm(C - C_true) / np.linalg.norm(C_true)
    assert summary["relative_error_C"]["dsm"] == pytest.approx(rel, rel=1e-12)
    # the posterior written to disk is the one summarised, and it converged
    post = bd.load(out / "demo_posterior.nc")
    np.testing.assert_allclose(post.mean("C"), summary["C_posterior_mean"], rtol=1e-12)
    assert summary["converged"] and post.converged
    # at 0.1 % noise the FRF-domain posterior beats the DSM regression (issue 3 expects
    # >= 10x at 0.1 %; a single seed is asserted at 5x to leave room for its scatter)
    assert summary["relative_error_C"]["posterior_mean"] * 5 < summary["relative_error_C"]["dsm"]
    assert summary["path"] == "iid" and "r|H|" in summary["noise"]["reading"]


@pytest.fixture(scope="module")
def realistic_demo(tmp_path_factory):
    """``bayesdsm demo`` on its default, realistic path: (summary, printed text)."""
    out = tmp_path_factory.mktemp("demo")
    with pytest.MonkeyPatch.context() as mp, warnings.catch_warnings():
        # today's posterior on this path raises ModelInadequacyWarning (it says so)
        warnings.simplefilter("ignore", bd.BayesDSMWarning)
        lines = []
        mp.setattr("builtins.print", lambda *a, **k: lines.append(" ".join(map(str, a))))
        assert cli.main(["demo", "--out", str(out)]) == 0
    return json.loads((out / "demo.json").read_text()), "\n".join(lines), out


def test_demo_simulates_a_test_and_prints_dsm_posterior_and_truth(realistic_demo):
    summary, text, out = realistic_demo
    assert summary["path"] == "test" and "time domain" in summary["data"]
    assert summary["freqs_hz"] == [2.0, 120.0, 237]
    assert summary["noise"] == {
        "reading": "white sensor noise on each acceleration channel, std r x its RMS",
        "r": 1e-3,
        "seed": 0,
        "treated_as": "unknown",
    }
    C_true = bd.seed_4dof().C
    np.testing.assert_array_equal(summary["C_true"], C_true)
    assert f"{C_true[0, 0]:8.3f}" in text and "DSM regression" in text and "Model check" in text
    for method in ("dsm", "posterior_mean"):
        C = np.array(summary["C_dsm" if method == "dsm" else "C_posterior_mean"])
        assert summary["max_abs_error_C"][method] == pytest.approx(np.abs(C - C_true).max())
    # the DSM regression on H1 of a 31-average random test: the leakage and 0.1 % noise
    # leave C within 5 % (measured 1.7 % relative Frobenius error, seed 0)
    assert summary["relative_error_C"]["dsm"] < 0.05
    post = bd.load(out / "demo_posterior.nc")
    np.testing.assert_allclose(post.mean("C"), summary["C_posterior_mean"], rtol=1e-12)
    assert summary["adequate"] == post.adequate


def test_demo_posterior_is_not_worse_than_dsm_on_the_realistic_path(realistic_demo):
    # identify(FRFEstimate) whitens each line by the full error covariance (the outputs'
    # errors correlate through the leaked transient). Measured, seed 0: largest element
    # error 0.0208 against the DSM regression's 0.27 N s/m, 8 of 10 covered (row-by-row
    # whitening before: 0.139, 6 of 10). At the mode over seeds 0-23 the 90 % intervals
    # cover 0.93 of 240 (P(covered <= 6 of 10) ~ 0.03 at 0.93).
    summary = realistic_demo[0]
    assert summary["max_abs_error_C"]["posterior_mean"] <= summary["max_abs_error_C"]["dsm"]
    assert summary["covered_90"][0] >= 7


def _demo_error(noise, seed):
    d = demo_data(noise, seed)
    C_true = d["system"].C
    return np.linalg.norm(d["result"].C - C_true) / np.linalg.norm(C_true)


def test_demo_identification_is_exact_without_noise_and_linear_in_noise():
    # For small noise the pipeline error is first order in the perturbation, so the same
    # normalised noise draw (same seed) scaled by 10 scales the error by 10; second-order
    # terms are O(r) relative, i.e. ~1e-5 here, so 1e-3 is a wide margin.
    e6, e7 = _demo_error(1e-6, 5), _demo_error(1e-7, 5)
    assert e6 / e7 == pytest.approx(10.0, rel=1e-3)
    # round-off-level noise: the exact-recovery threshold of the deterministic pipeline
    assert _demo_error(1e-14, 5) < 1e-8


def test_demo_seeded_bit_identical():
    a, b, c = demo_data(1e-4, 7), demo_data(1e-4, 7), demo_data(1e-4, 8)
    np.testing.assert_array_equal(a["H"], b["H"])
    assert not np.array_equal(a["H"], c["H"])
    a, b, c = acquired_data(1e-3, 7), acquired_data(1e-3, 7), acquired_data(1e-3, 8)
    np.testing.assert_array_equal(a["H"], b["H"])
    np.testing.assert_array_equal(a["estimate"].Gxx, b["estimate"].Gxx)
    assert not np.array_equal(a["H"], c["H"])


@pytest.mark.parametrize(
    "argv",
    [
        [],
        ["demo"],
        ["demo", "--out", "x", "--noise", "-1"],
        ["demo", "--out", "x", "--noise", "abc"],
        ["demo", "--out", "x", "--seed", "-2"],
        ["nope"],
    ],
)
def test_bad_arguments_exit_with_usage_error(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(argv)
    assert exc.value.code == 2
    assert "usage: bayesdsm" in capsys.readouterr().err
