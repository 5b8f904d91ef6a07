"""Tests of the modal starting point of the FRF-domain fit (bayesdsm.posterior.start)."""

import numpy as np
import pytest

from bayesdsm.posterior.start import modal_start
from bayesdsm.systems import System, seed_4dof


def _modal_system(Phi, f_hz, sigma):
    Pi = np.linalg.inv(Phi)
    W = 2 * np.pi * np.asarray(f_hz)
    return System(M=Pi.T @ Pi, K=Pi.T @ np.diag(W**2) @ Pi, C=Pi.T @ np.diag(2 * np.asarray(sigma)) @ Pi)


def test_modal_start_recovers_a_lightly_damped_system_from_its_peaks():
    # Poles from peak lines and half-power widths on a 0.05 Hz grid: the frequencies are
    # within half a line (0.025 Hz of 17 and 69 Hz, so K within ~0.3 %); the residues
    # then follow from a linear fit, so M within a few per cent and C (from the
    # half-power widths, σ = 3 1/s against 0.3 rad/s lines) within 15 %.
    s = _modal_system(np.array([[1.0, 0.5], [0.8, -0.6]]), [17.0, 69.0], [3.0, 3.0])
    f = np.arange(1.0, 100.0, 0.05)
    out = modal_start(s.frf(f), 2 * np.pi * f, [("C", 1)])
    fn = np.sqrt(np.linalg.eigvals(np.linalg.solve(out["M"], out["K"])).real) / (2 * np.pi)
    assert np.allclose(np.sort(fn), [17.0, 69.0], atol=0.026)
    assert np.allclose(out["M"], s.M, rtol=0.05, atol=0.05 * np.abs(s.M).max())
    assert np.allclose(out["C"], s.C, rtol=0.15, atol=0.15 * np.abs(s.C).max())
    for name in ("M", "C"):
        assert np.all(np.linalg.eigvalsh(out[name]) > 0)  # passive by construction


@pytest.mark.parametrize(
    ("blocks", "keys"),
    [
        ([("D", 1)], {"K", "M", "D"}),
        ([("C", 1), ("D", 1)], {"K", "M", "C", "D"}),
        ([("L_coef", 3)], None),
    ],
)
def test_modal_start_fills_every_damping_model(blocks, keys):
    s = seed_4dof()
    f = np.linspace(1.0, 100.0, 800)
    out = modal_start(s.frf(f), 2 * np.pi * f, blocks)
    if keys is None:  # the polynomial model starts from its DSM fit only
        assert out is None
    else:
        assert set(out) == keys


def test_modal_start_declines_a_band_with_fewer_peaks_than_dofs():
    s = seed_4dof()
    f = np.linspace(1.0, 20.0, 100)  # below the second mode
    assert modal_start(s.frf(f), 2 * np.pi * f, [("C", 1)]) is None
