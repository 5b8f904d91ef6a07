"""Every rejected input raises ValueError/TypeError naming the argument."""

import numpy as np
import pytest

import bayesdsm as bd

F = np.linspace(1.0, 100.0, 50)
H = bd.seed_4dof().frf(F)


@pytest.mark.parametrize(
    ("args", "exc", "match"),
    [
        ((H[:, :3, :], F), ValueError, "H must be square"),
        ((H[0], F), ValueError, "H must have shape"),
        ((np.where(np.arange(50)[:, None, None] == 3, np.nan, H), F), ValueError, "H must be finite"),
        ((np.where(np.arange(50)[:, None, None] == 3, np.inf, H), F), ValueError, "H must be finite"),
        ((H, F[:-1]), ValueError, "freqs must have one value per"),
        ((H, F[::-1]), ValueError, "freqs must be strictly increasing"),
        ((H, np.r_[0.0, F[1:]]), ValueError, "freqs must be > 0"),
        ((H, -F), ValueError, "freqs must be > 0"),
        ((H.real, F), TypeError, "H must be complex"),
        ((H.astype(object), F), TypeError, "H must be a complex array"),
        ((H, F.reshape(5, 10)), ValueError, "freqs must be 1-D"),
    ],
)
def test_dsm_rejects(args, exc, match):
    with pytest.raises(exc, match=match):
        bd.dsm(*args)


def test_singular_line_rejected():
    Hs = H.copy()
    Hs[7, :, 1] = Hs[7, :, 0]  # two equal columns at one line
    with pytest.raises(ValueError, match=r"H is singular .* line 7"):
        bd.dsm(Hs, F)


def test_unknown_options_rejected():
    with pytest.raises(ValueError, match="kind must be one of"):
        bd.dsm(H, F, kind="displacement")
    with pytest.raises(ValueError, match="damping must be one of"):
        bd.dsm(H, F, damping="coulomb")
    with pytest.raises(ValueError, match="order must be a non-negative int"):
        bd.dsm(H, F, damping="poly")
    with pytest.raises(ValueError, match="order is only used"):
        bd.dsm(H, F, order=2)


def test_too_few_lines():
    with pytest.raises(ValueError, match="needs at least"):
        bd.dsm(H[:1], F[:1])
