"""FRFEstimate.select / .band: every per-line field sliced alike, the rest kept."""

import numpy as np
import pytest

import bayesdsm as bd


@pytest.fixture
def est(rng):
    """A 2-input, 3-output H1 estimate of random data (Hann, 50 % overlap, 11 averages)."""
    fs, n = 64.0, 768
    x = rng.standard_normal((1, n, 2))
    mix = np.array([[1.0, 0.3, -0.2], [0.1, -0.5, 0.8]])
    y = x @ mix + 0.3 * rng.standard_normal((1, n, 3))
    return bd.estimate_frf(x, y, fs, nperseg=128, overlap=0.5)


PER_LINE = ("freqs", "H", "coherence", "Gxx", "Gyx", "Gyy")
KEPT = ("method", "n_averages", "fs", "nperseg", "overlap", "window_force", "window_response")


@pytest.mark.parametrize(
    "lines",
    [slice(3, 40, 3), np.array([0, 5, 6, 63]), "mask", slice(None, None, -2)],
    ids=["slice", "indices", "mask", "reversed-slice"],
)
def test_select_slices_every_per_line_field_consistently(est, lines):
    n = est.freqs.size
    if isinstance(lines, str):
        lines = (est.freqs > 5.0) & (est.freqs < 17.0)
    idx = np.sort(np.arange(n)[lines])
    sub = est.select(lines)
    for name in PER_LINE:
        np.testing.assert_array_equal(getattr(sub, name), getattr(est, name)[idx])
    for name in (*KEPT, "n_effective", "kind", "cyclic"):
        assert getattr(sub, name) == getattr(est, name)
    # The error statistics are per line: those of the kept lines, unchanged.
    np.testing.assert_allclose(sub.row_covariance(), est.row_covariance()[idx], rtol=1e-13)
    np.testing.assert_allclose(sub.std(corrected=False), est.std(corrected=False)[idx], rtol=1e-13)
    assert sub is not est and est.freqs.size == n  # a new estimate; the original is untouched


def test_band_keeps_the_closed_interval(est):
    f = est.freqs
    sub = est.band(f[4], f[10])
    np.testing.assert_array_equal(sub.freqs, f[4:11])
    np.testing.assert_array_equal(sub.Gxx, est.Gxx[4:11])


def test_select_and_band_refuse_bad_lines(est):
    n = est.freqs.size
    with pytest.raises(ValueError, match="lines"):
        est.select(np.zeros(n - 1, dtype=bool))
    with pytest.raises(ValueError, match="lines"):
        est.select(np.zeros(n, dtype=bool))
    with pytest.raises(ValueError, match="lines"):
        est.select(np.array([3, 3, 4]))
    with pytest.raises(ValueError, match="lines"):
        est.select(np.array([0, n]))
    with pytest.raises(ValueError, match="lines"):
        est.select(np.array([0.5, 1.0]))
    with pytest.raises(ValueError, match="band"):
        est.band(10.0, 5.0)
    with pytest.raises(ValueError, match="band"):
        est.band(1000.0, 2000.0)
