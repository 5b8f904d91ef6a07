"""Sampler failures: one clear error (``SamplerError``), never emcee's; the CLI exits 3.

The improper case of issue 14: the 2×2 block of points 1–2 of a 3-dof chain (unit
masses, 1e5 N/m springs, 2 % modal damping), 0.1 % complex noise, lines 5–60 Hz. With
point 3 held, the reduced dynamic stiffness of points 1–2 has a pole at
√(k/m)/2π = 50.3 Hz inside the band, and the FRF likelihood with flat priors on K, M
and C does not bound every direction: the walkers ran off geometrically (whitened
max |z| 20 → 8e10 in 765 steps, the log-posterior still rising) until emcee raised "At
least one parameter value was infinite", after ~120 s. Now the run stops at the
first chunk that finds a walker beyond ``Z_RUNAWAY`` Laplace standard deviations.
"""

import json

import emcee
import numpy as np
import pytest
from test_io_testlab import F_ALL, G, make_export, write

import bayesdsm as bd
from bayesdsm import cli
from bayesdsm.pipeline import identify_run
from bayesdsm.posterior import sampler

TWO_ENSEMBLES = {"n_ensembles": 2}


def _chain3(seed=0):
    M, K = bd.chain([1.0, 1.0, 1.0], [1e5, 1e5, 1e5])
    system = bd.System(M, K, bd.modal_damping(M, K, 0.02))
    f = F_ALL[1:]
    H = system.frf(f)
    e = np.random.default_rng(seed).standard_normal((2, *H.shape))
    return f, H + 1e-3 * np.abs(H) / np.sqrt(2) * (e[0] + 1j * e[1])


def test_improper_posterior_raises_one_clear_error():
    # 2 of a 3-dof chain's dofs: under the relative error model the posterior is improper
    f, H = _chain3()
    band = (f >= 5) & (f <= 60)
    with pytest.raises(bd.SamplerError, match="improper") as exc:
        bd.identify(H[band][:, :2, :2], f[band], noise="relative", seed=0, **TWO_ENSEMBLES)
    assert isinstance(exc.value, RuntimeError)
    msg = str(exc.value)
    assert "limiting frequency" in msg and "measure more dofs" in msg  # what to do


def test_a_truncated_dof_set_is_not_a_credible_answer_under_the_chosen_error_model():
    # the same data with noise=None: the choice takes an error model (leakage, rows
    # correlated by the FRF's slope) under which the posterior is proper, so the sampler
    # runs; the model check must then refuse the answer and say what to do
    f, H = _chain3()
    band = (f >= 5) & (f <= 60)
    with pytest.warns(bd.ModelInadequacyWarning, match="measure more dofs"):
        r = bd.identify(H[band][:, :2, :2], f[band], seed=0, **TWO_ENSEMBLES)
    assert not r.adequate and "INADEQUATE" in r.verdict


def test_an_emcee_error_becomes_a_sampler_error(monkeypatch):
    M, K = bd.chain([1.0, 1.0], [1e5, 1e5])
    f = np.arange(1.0, 101.0)
    H = bd.System(M, K, bd.modal_damping(M, K, 0.02)).frf(f)

    def broken(self, *args, **kwargs):
        raise ValueError("At least one parameter value was infinite")

    monkeypatch.setattr(emcee.EnsembleSampler, "run_mcmc", broken)
    with pytest.raises(bd.SamplerError, match="parameter value was infinite") as exc:
        bd.identify(H, f, noise=1e-3, seed=0, **TWO_ENSEMBLES)
    assert isinstance(exc.value.__cause__, ValueError)
    assert "measure more dofs" in str(exc.value)


def _gauss(theta):
    return -0.5 * np.sum(theta**2, axis=-1)


@pytest.mark.parametrize("bad", ["theta_hat", "root"])
def test_a_non_finite_start_is_refused(bad):
    theta, root = np.zeros(2), np.eye(2)
    if bad == "theta_hat":
        theta = np.array([0.0, np.nan])
    else:
        root = np.array([[1.0, 0.0], [np.inf, 1.0]])
    opts = sampler.sampler_options({}, 2)
    with pytest.raises(bd.SamplerError, match="not finite"):
        sampler.run_ensembles(_gauss, theta, root, np.random.SeedSequence(0), opts)


def test_a_nan_log_posterior_counts_as_outside_the_support():
    # a standard normal truncated to x0 < 1 by NaN (emcee would raise "The log
    # probability function returned NaN"): the run completes and no draw has x0 >= 1
    def logp(theta):
        return np.where(theta[:, 0] < 1.0, _gauss(theta), np.nan)

    opts = sampler.sampler_options({"max_steps": 400, "min_ess": 50}, 2)
    run = sampler.run_ensembles(logp, np.zeros(2), np.eye(2), np.random.SeedSequence(1), opts)
    assert np.all(run.theta[..., 0] < 1.0)
    assert np.all(np.isfinite(run.lp))


def test_walkers_cannot_overflow_beyond_the_support_bound():
    # a flat log-posterior in every direction: without the Z_MAX bound the ensembles'
    # spread grows geometrically; with it the run stops with the improper-posterior error
    opts = sampler.sampler_options({"max_steps": 20000}, 2)
    with pytest.raises(bd.SamplerError, match="improper"):
        sampler.run_ensembles(
            lambda th: np.zeros(th.shape[0]), np.zeros(2), np.eye(2), np.random.SeedSequence(2), opts
        )


@pytest.fixture
def chain3_exports(tmp_path):
    f, H = _chain3()
    A = np.concatenate([np.zeros((1, 3, 3)), -((2 * np.pi * f) ** 2)[:, None, None] * H / G])
    for i in (1, 2):
        for j in (1, 2):
            write(
                tmp_path / f"FRF {i}-{j}.txt",
                make_export(F_ALL, A[:, i - 1, j - 1], resp=(i, "+Z"), ref=(j, "+Z")),
            )
    return tmp_path


def test_cli_reports_the_sampler_error_in_one_line_and_exits_3(chain3_exports, monkeypatch, capsys):
    pytest.importorskip("matplotlib")

    # the CLI's handling of a sampler failure, not the failure itself: that the real run on
    # this set stops with the improper-posterior error is test_improper_posterior_...; here
    # identify fails as it does there (≈ 40 s of sampling saved), after the DSM has run
    def improper(*a, **k):
        raise bd.SamplerError("the posterior is improper: the walkers have run off; " + sampler._HOW_TO)

    monkeypatch.setattr(identify_run, "identify", improper)
    out = chain3_exports / "out"
    files = [str(p) for p in sorted(chain3_exports.glob("*.txt"))]
    argv = ["identify", *files, "--points", "1", "2", "--band", "5", "60", "--out", str(out)]
    code = cli.main([*argv, "--quiet", "--skip", "diagnose", "criticize"])
    cap = capsys.readouterr()
    assert code == 3, cap.err
    (line,) = [ln for ln in cap.err.splitlines() if "error:" in ln]
    assert "SamplerError" in line and "improper" in line
    assert "Traceback" not in cap.err + cap.out
    s = json.loads((out / "identify.json").read_text())  # the rest is written
    assert s["exit_code"] == 3 and s["verdict"]["adequate"] is None
    assert "dsm" in s["ran"] and "identify" in s["failed"]
    assert (out / "identify.md").read_text().startswith("# bayesdsm identify\n\n## Verdict: no result")
