"""criticism's error shape of an FRFEstimate (bayesdsm.criticism.error_shape), on testsim data."""

import numpy as np

import bayesdsm as bd
from bayesdsm.criticism.error_shape import estimate_shape
from bayesdsm.testsim import acquire


def _chain():
    M = np.diag([1.0, 1.3, 0.8])
    K = np.array([[2e4, -2e4, 0.0], [-2e4, 6e4, -4e4], [0.0, -4e4, 4e4]])
    C = np.array([[2.0, -2.0, 0.0], [-2.0, 5.0, -3.0], [0.0, -3.0, 3.0]])
    return bd.System(M, K, C)  # free-free: a rigid-body mode, deep anti-resonances


def test_one_hit_per_point_gives_the_range_shape_of_the_noise():
    # A roving hammer with one hit per point: G_vv cannot be estimated, so the shape is
    # white sensor noise of one level per channel (acquire's noise: a fraction of each
    # channel's RMS over the test). Its shape is checked against the spread of 24
    # realisations of the same test: the ratio spread/shape is one constant up to the
    # sampling error of 24 draws (sd of a std ≈ 15 %, median over lines far tighter);
    # bound: every element's median ratio within 25 % of the overall median. The
    # relative shape |H| misweights the elements: its ratios spread at least twice as
    # far (max/min) as the range shape's.
    ests = acquire(
        _chain(), test="impact", fs=256.0, n_averages=1, nperseg=1024, window="rect",
        output_noise=2e-3, realisations=24, seed=3,
    )  # fmt: skip
    shape, name = estimate_shape(ests[0])
    assert name == "range" and shape.shape == ests[0].H.shape
    keep = (ests[0].freqs > 4.0) & (ests[0].freqs < 90.0)
    spread = np.std([e.H for e in ests], axis=0, ddof=1)[keep]
    ratio = np.median(spread / shape[keep], axis=0)
    assert np.all(np.abs(ratio / np.median(ratio) - 1.0) < 0.25), ratio
    rel = np.median(spread / np.abs(ests[0].H[keep]), axis=0)
    assert rel.max() / rel.min() > 2.0 * ratio.max() / ratio.min(), (rel, ratio)


def test_more_averages_than_inputs_give_the_h1_error_std():
    est = acquire(_chain(), test="burst", fs=256.0, n_averages=8, nperseg=512, seed=4)
    shape, name = estimate_shape(est)
    assert name == "estimate" and np.array_equal(shape, est.std())
    from bayesdsm.criticism.leakage import pulse_variance

    assert pulse_variance(est) is None  # a burst force is no pulse: no hit spread read


def test_truncated_record_of_a_sampled_hammer_test_follows_the_leakage_model():
    # Noise-free roving-hammer records of 1 s cut the free-free chain's response (the
    # testsim time-domain simulator, not the model's formula). The leakage model with
    # the sampled tail and the pulse's spread (read from the force spectrum) follows
    # them; the continuous form with an impulse does not. Bounds: 1e-2 of |H| (median;
    # what is left is the pulse expansion's fourth order, (ωσ_u)^4 = 0.03 at 90 Hz times
    # the tail, which near the resonances is of the order of H, and the FIR's stop
    # band), and the old form at least 3x worse (on the TD set it left 9.1x the noise
    # at 81-90 Hz, the new 3.0x).
    from bayesdsm.criticism.leakage import pulse_variance, truncated

    fs, nseg, dur = 256.0, 256, 0.004
    sys_ = _chain()
    est = acquire(
        sys_, test="impact", fs=fs, n_averages=1, nperseg=nseg, window="rect",
        duration=dur, output_noise=0.0, seed=1,
    )  # fmt: skip
    keep = (est.freqs > 4.0) & (est.freqs < 90.0)
    f = est.freqs[keep]
    s = 2j * np.pi * f
    T = np.array([nseg / fs - 16 / fs - dur / 2])  # from the hit's centre to the cut
    M, K, C = (a[None] for a in (sys_.M, sys_.K, sys_.C))
    var = pulse_variance(est.select(keep))
    assert var is not None and np.all(np.abs(np.sqrt(var) / (0.181 * dur) - 1) < 0.3)
    new = truncated(M, K, C, s, T, 2, 1 / fs, var)[0] * (s**2)[:, None, None]
    old = truncated(M, K, C, s, T, 2)[0] * (s**2)[:, None, None]
    H = est.H[keep]
    e_new = np.median(np.abs(new - H) / np.abs(H))
    e_old = np.median(np.abs(old - H) / np.abs(H))
    assert e_new < 1e-2 and e_old > 3 * e_new, (e_new, e_old)
