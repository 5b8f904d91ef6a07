"""testsim.acquire: a test simulated fast, decimated as a DAQ does, estimated by H1."""

import numpy as np
import pytest

import bayesdsm as bd
from bayesdsm.systems import chain, modal_damping
from bayesdsm.testsim import acquire, discrete_frf, true_frf

SYS = bd.seed_4dof()


def _free_free():
    M, K = chain([1.0, 1.5, 0.8], [1e5, 1.5e5], grounded=(False, False))
    return bd.System(M, K, modal_damping(M, K, 0.02))


def _rel(est, H_true, lo=2.0, hi=120.0):
    """|Ĥ − H| per line, relative to each element's largest |H| on 2–120 Hz."""
    k = (est.freqs > lo) & (est.freqs < hi)
    return np.abs(est.H[k] - H_true[k]) / np.abs(H_true[k]).max(axis=0)


def test_hold_error_is_compensated():
    # simulate's first-order hold makes the sampled FRF differ from System.frf by
    # O((ωh)²): 1.2 % median at 1024 Hz (issue 12), 7.9e-4 at 512 × 8 Hz, 2.0e-4 at
    # 512 × 16 Hz (4× per doubling of the rate, as (ωh)² predicts). acquire compensates
    # it: a long noise-free hammer record (rect window, 16 s: no leakage) then follows
    # System.frf to 3.2e-5 (median, 2–150 Hz; 1.2e-3 without the compensation).
    f = np.arange(2.0, 120.0, 0.25)
    A = SYS.frf(f, "accelerance")
    med = [
        np.median(np.abs(discrete_frf(SYS, f, fs, output="acceleration") - A) / np.abs(A))
        for fs in (4096.0, 8192.0)
    ]
    assert 5e-4 < med[0] < 1.2e-3 and 1.2e-4 < med[1] < 3e-4
    assert med[0] / med[1] == pytest.approx(4.0, rel=0.05)
    est = acquire(SYS, test="impact", nperseg=8192, n_averages=1, window="rect", output_noise=0.0)
    k = (est.freqs > 2) & (est.freqs < 150)
    A = SYS.frf(est.freqs[k], "accelerance")
    assert np.median(np.abs(est.H[k] - A) / np.abs(A)) < 1e-4
    np.testing.assert_array_equal(true_frf(SYS, est)[k], A)


@pytest.mark.parametrize("system", [SYS, _free_free()], ids=["fixed", "free-free"])
def test_noise_free_burst_and_impact_match_the_truth(system):
    # Burst (rect, 0.4 of a 4 s record; 2.4 s to decay, e^{-ζω·2.4} ≈ 5e-3 at the
    # slowest mode) and impact (exponential window on both channels, exact in theory)
    # measure true_frf up to the truncation of the burst's decay and the filter's stop
    # band. Measured: seed 4-dof median 2.1e-5, max 4.8e-3 (burst), median 4.0e-6, max
    # 7.5e-5 (impact); the free-free 3-dof 4.2e-7, 2.8e-5 and 3.3e-6, 5.8e-5. Bounds
    # are 4-8× the largest.
    burst = acquire(system, test="burst", n_averages=6, burst=0.4, output_noise=0.0, seed=1)
    r = _rel(burst, true_frf(system, burst))
    assert np.median(r) < 1e-4 and r.max() < 2e-2
    hit = acquire(system, test="impact", n_averages=1, output_noise=0.0, seed=1)
    assert hit.n_averages == system.n and hit.window_parameters["response"] == 0.8
    r = _rel(hit, true_frf(system, hit))
    assert np.median(r) < 3e-5 and r.max() < 5e-4


def test_noise_free_random_h1_is_close_to_the_truth_away_from_resonances():
    # Noise-free random Hann H1: the error is the leakage of a random (non-periodic)
    # force through the Hann kernel, largest at the peaks. 0.25 Hz lines against the
    # seed's half-power bandwidths of 0.7–3.8 Hz: more than 5ζf_r from every mode the
    # measured median is 2.8e-4 of each element's max (bound 1e-3, on 16 averages), and
    # the largest 1.7e-2 (bound 5e-2).
    est = acquire(SYS, test="random", n_averages=16, output_noise=0.0, seed=3)
    fn = SYS.natural_frequencies()
    k = (est.freqs > 2) & (est.freqs < 120)
    far = np.min(np.abs(est.freqs[k][:, None] - fn) / (0.02 * fn), axis=1) > 5
    r = _rel(est, true_frf(SYS, est))[far]
    assert np.median(r) < 1e-3 and r.max() < 5e-2


def test_h1_of_a_noisy_random_test_is_reciprocal_within_its_std():
    # H1 estimates each element separately: reciprocity (H_ij = H_ji) is not imposed,
    # so Ĥ − Ĥᵀ is the difference of two errors, std √(σ_ij² + σ_ji²) by FRFEstimate.std
    # (shown to hold away from resonances, tests/test_testsim_estimate_stats.py). Its
    # median |·|/std over the off-diagonal elements far from resonances must be the
    # Rayleigh median √ln2 = 0.83 for a correct std (0.84 with σ estimated from
    # n_eff − n_in = 25 dof); leakage at the peaks is excluded. Measured 0.77 (seed 4):
    # σ is a few % high at 50 % overlap, as the notes of issue 12 report. Bound ±20 %:
    # 1674 values, ~560 independent (Hann neighbours), SE of a median ≈ 2.5 %.
    est = acquire(SYS, test="random", n_averages=31, output_noise=3e-3, seed=4)
    fn = SYS.natural_frequencies()
    k = (est.freqs > 2) & (est.freqs < 120)
    k &= np.min(np.abs(est.freqs[:, None] - fn) / (0.02 * fn), axis=1) > 5
    s = est.std()[k]
    iu = np.triu_indices(4, 1)
    d = (est.H[k] - np.swapaxes(est.H[k], 1, 2))[:, iu[0], iu[1]]
    z = np.abs(d) / np.hypot(s[:, iu[0], iu[1]], s[:, iu[1], iu[0]])
    assert 0.83 * 0.8 < np.median(z) < 0.83 * 1.2


def test_seeded_same_bits_and_realisations():
    a = acquire(SYS, test="burst", n_averages=4, nperseg=512, seed=7)
    b = acquire(SYS, test="burst", n_averages=4, nperseg=512, seed=7)
    assert np.array_equal(a.H, b.H) and np.array_equal(a.Gyy, b.Gyy)
    reps = acquire(SYS, test="burst", n_averages=4, nperseg=512, seed=7, realisations=3)
    assert np.array_equal(reps[0].H, a.H)
    assert not np.array_equal(reps[1].H, a.H)
    np.testing.assert_array_equal(reps[1].Gxx, a.Gxx)  # same forces, other noise
    c = acquire(SYS, test="burst", n_averages=4, nperseg=512, seed=8)
    assert not np.array_equal(c.H, a.H)


def test_estimate_records_the_test():
    est = acquire(SYS, test="random", n_averages=5, nperseg=256, outputs=[0, 3], inputs=[1], seed=0)
    assert est.H.shape == (128, 2, 1) and est.kind == "accelerance"
    assert (est.fs, est.nperseg, est.overlap, est.n_averages) == (512.0, 256, 0.5, 5)
    assert est.window_force == est.window_response == "hann"
    v = acquire(SYS, test="burst", n_averages=4, nperseg=256, output="velocity", seed=0)
    assert v.kind == "mobility" and v.window_force == "rect" and v.overlap == 0.0
    H = true_frf(SYS, est, outputs=[0, 3], inputs=[1])
    assert H.shape == est.H.shape


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"test": "sine"}, "test"),
        ({"fs": -1.0}, "fs"),
        ({"n_averages": 0}, "n_averages"),
        ({"nperseg": 8}, "nperseg"),
        ({"overlap": 1.0}, "overlap"),
        ({"test": "burst", "overlap": 0.5}, "overlap"),
        ({"output": "strain"}, "output"),
        ({"output_noise": -0.1}, "output_noise"),
        ({"input_noise": float("nan")}, "input_noise"),
        ({"oversample": 0}, "oversample"),
        ({"burst": 1.0}, "burst"),
        ({"band": (100.0, 50.0)}, "band"),
        ({"band": (0.0, 1000.0)}, "band"),
        ({"tau": 0.0}, "tau"),
        ({"realisations": 0}, "realisations"),
        ({"inputs": [7]}, "inputs"),
        ({"window": "triangle"}, "window"),
    ],
)
def test_bad_input_names_the_argument(kwargs, name):
    with pytest.raises(ValueError, match=name):
        acquire(SYS, **kwargs)


def test_bad_types():
    with pytest.raises(TypeError, match="system"):
        acquire("seed_4dof")
    with pytest.raises(TypeError, match="seed"):
        acquire(SYS, seed="x")
    with pytest.raises(TypeError, match="estimate"):
        true_frf(SYS, np.zeros((3, 4, 4)))
