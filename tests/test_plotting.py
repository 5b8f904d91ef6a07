"""Plots: grid shapes, drawn data equal the input, bad input rejected, lazy import."""

import subprocess
import sys

import numpy as np
import pytest

import bayesdsm as bd
from bayesdsm import plotting

matplotlib = pytest.importorskip("matplotlib")
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

F = np.linspace(1.0, 100.0, 40)
SYS = bd.seed_4dof()
H = SYS.frf(F)
L = SYS.L(F)


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def test_import_does_not_import_matplotlib():
    code = "import sys, bayesdsm, bayesdsm.plotting; print('matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


@pytest.mark.parametrize(("part", "fn"), [("abs", np.abs), ("real", np.real), ("imag", np.imag)])
def test_spatial_plot_grid_and_lines(part, fn):
    ref = 2.0 * H
    fig = plotting.spatial_plot(F, H, part=part, ref=ref, title="t")
    assert len(fig.axes) == 16
    for k, ax in enumerate(fig.axes):
        i, j = divmod(k, 4)
        lines = ax.get_lines()
        assert len(lines) == 2
        np.testing.assert_array_equal(lines[0].get_xdata(), F)
        np.testing.assert_array_equal(lines[0].get_ydata(), fn(H[:, i, j]))
        np.testing.assert_array_equal(lines[1].get_ydata(), fn(ref[:, i, j]))
        assert ax.get_yscale() == ("log" if part == "abs" else "linear")
        assert ax.get_title() == f"[{i}, {j}]"


def test_spatial_plot_rectangular_and_band():
    Y = L[:, :2, :3]
    lo, hi = Y - 1.0, Y + 1.0
    fig = plotting.spatial_plot(F, Y, part="real", band=(lo, hi))
    assert len(fig.axes) == 6
    ax = fig.axes[5]  # element [1, 2]
    np.testing.assert_array_equal(ax.get_lines()[0].get_ydata(), Y[:, 1, 2])
    # the shaded band spans exactly lo..hi of that element
    (poly,) = ax.collections
    ys = poly.get_paths()[0].vertices[:, 1]
    assert ys.min() == pytest.approx((Y[:, 1, 2] - 1.0).min())
    assert ys.max() == pytest.approx((Y[:, 1, 2] + 1.0).max())


def test_spatial_plot_into_given_figure():
    from matplotlib.figure import Figure

    fig = Figure()
    assert plotting.spatial_plot(F, H, fig=fig) is fig
    with pytest.raises(ValueError, match="fig must be an empty Figure"):
        plotting.spatial_plot(F, H, fig=fig)


@pytest.mark.parametrize(
    ("kwargs", "exc", "match"),
    [
        ({"Y": H[0]}, ValueError, "Y must be 3-D"),
        ({"Y": H[:-1]}, ValueError, "Y must have one row per frequency"),
        ({"Y": np.where(np.arange(40)[:, None, None] == 2, np.nan, H)}, ValueError, "Y must be finite"),
        ({"Y": H.astype(object)}, TypeError, "Y must be a numeric array"),
        ({"part": "phase"}, ValueError, "part must be one of"),
        ({"Y": L, "part": "imag"}, ValueError, "part='imag' needs a complex Y"),
        ({"ref": H[:, :2]}, ValueError, "ref must have shape"),
        ({"band": (H, H)}, TypeError, r"band\[0\] must be real"),
        ({"band": L}, ValueError, "band must be a"),
        ({"Y": L, "band": (L + 1, L)}, ValueError, "lo <= hi"),
        ({"freqs": F[::-1]}, ValueError, "freqs must be strictly increasing"),
    ],
)
def test_spatial_plot_rejects(kwargs, exc, match):
    args = {"freqs": F, "Y": H} | kwargs
    with pytest.raises(exc, match=match):
        plotting.spatial_plot(args.pop("freqs"), args.pop("Y"), **args)


def test_singular_value_plot_lines():
    sv = np.linalg.svd(H, compute_uv=False)
    floor = 1e-3 * sv[:, 0]
    ax = plotting.singular_value_plot(F, sv, noise_floor=floor, labels=list("abcd"))
    lines = ax.get_lines()
    assert len(lines) == 5
    for i in range(4):
        np.testing.assert_array_equal(lines[i].get_ydata(), sv[:, i])
        assert lines[i].get_label() == "abcd"[i]
    np.testing.assert_array_equal(lines[4].get_ydata(), floor)
    assert ax.get_yscale() == "log"
    ax2 = plotting.singular_value_plot(F, sv, noise_floor=1e-9)
    np.testing.assert_array_equal(ax2.get_lines()[4].get_ydata(), np.full(F.size, 1e-9))


@pytest.mark.parametrize(
    ("sv", "kwargs", "match"),
    [
        ("asc", {}, "descending"),
        ("neg", {}, ">= 0"),
        ("1d", {}, "sv must be 2-D"),
        ("ok", {"labels": ["a"]}, "labels must have 4"),
        ("ok", {"noise_floor": np.ones(3)}, "noise_floor must be a float or have shape"),
        ("short", {}, "sv must have shape"),
    ],
)
def test_singular_value_plot_rejects(sv, kwargs, match):
    s = np.linalg.svd(H, compute_uv=False)
    arr = {"asc": s[:, ::-1], "neg": -s, "1d": s[:, 0], "ok": s, "short": s[1:]}[sv]
    with pytest.raises(ValueError, match=match):
        plotting.singular_value_plot(F, arr, **kwargs)


def test_matrix_plot_values_and_texts():
    C = SYS.C
    ref = np.round(C, 1)
    ax = plotting.matrix_plot(C, ref=ref)
    np.testing.assert_array_equal(ax.images[0].get_array(), C)
    texts = [t.get_text() for t in ax.texts]
    assert len(texts) == 16
    assert texts[1] == f"{C[0, 1]:.3g}\n({ref[0, 1]:.3g})"
    ax2 = plotting.matrix_plot(C)
    assert [t.get_text() for t in ax2.texts][5] == f"{C[1, 1]:.3g}"


@pytest.mark.parametrize(
    ("C", "ref", "exc", "match"),
    [
        (np.ones(3), None, ValueError, "C must be 2-D"),
        (np.ones((2, 2)) * 1j, None, TypeError, "C must be real"),
        (np.ones((2, 2)), np.ones((3, 3)), ValueError, "ref must have shape"),
        (np.full((2, 2), np.inf), None, ValueError, "C must be finite"),
    ],
)
def test_matrix_plot_rejects(C, ref, exc, match):
    with pytest.raises(exc, match=match):
        plotting.matrix_plot(C, ref=ref)
