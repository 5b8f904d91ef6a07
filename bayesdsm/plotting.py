"""Plots of FRF and dynamic-stiffness matrices: spatial plots, singular values, matrices.

matplotlib is imported inside the functions only, so ``import bayesdsm`` never imports
it. Each function validates its input first, draws into the figure or axes it is given
(or a new pyplot one) and returns it; nothing is shown or saved here.

Element labels ``[i, j]`` are 0-based, like the array indices (the seed numbers dofs
from 1).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from . import _validate as v

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from .advisor import Advice
    from .diagnostics import Diagnosis

__all__ = [
    "spatial_plot",
    "singular_value_plot",
    "matrix_plot",
    "forest_plot",
    "plot_diagnosis",
    "plot_advice",
]

#: Quantities ``spatial_plot`` can draw from each element, and their y-axis labels.
PARTS = {"abs": "magnitude", "real": "real part", "imag": "imaginary part"}


def _part(Y: np.ndarray, part: str, name: str) -> np.ndarray:
    if part == "abs":
        return np.abs(Y)
    if part == "real":
        return Y.real
    if not np.iscomplexobj(Y):
        raise ValueError(f"part='imag' needs a complex {name}; received a real array")
    return Y.imag


def spatial_plot(
    freqs: np.ndarray,
    Y: np.ndarray,
    *,
    part: str = "abs",
    ref: np.ndarray | None = None,
    band: tuple[np.ndarray, np.ndarray] | None = None,
    fig: Figure | None = None,
    title: str | None = None,
    labels: tuple[str, str] = ("data", "reference"),
    dofs: Sequence[str] | None = None,
) -> Figure:
    """The seed's "spatial plot": a grid of one quantity per element against frequency.

    Parameters
    ----------
    freqs : ndarray, shape (n_freq,)
        Frequencies in Hz, strictly increasing, > 0.
    Y : ndarray, shape (n_freq, n_out, n_in)
        Real or complex: an FRF matrix ``H``, a dynamic stiffness ``S = H⁻¹``, or
        ``L(ω) = Imag S``. Panel ``(i, j)`` shows ``Y[:, i, j]``.
    part : {"abs", "real", "imag"}
        What is drawn of each element: ``|Y|`` on a log y axis, ``Real Y`` or ``Imag Y``
        (``"imag"`` needs a complex ``Y``; for a real ``L(ω)`` use ``"real"``).
    ref : ndarray, shape like ``Y``, optional
        A reference (e.g. the noise-free truth), drawn as a black dashed line after
        taking the same ``part``.
    band : (ndarray, ndarray), optional
        ``(lo, hi)``, real, shaped like ``Y``, already in the units of the plotted part
        (e.g. the 5 % and 95 % Monte Carlo quantiles of ``L(ω)``); shaded. ``lo <= hi``.
    fig : matplotlib Figure, optional
        An empty figure to draw into; a new pyplot figure is made if omitted.
    title : str, optional
        Figure title.
    labels : (str, str)
        Legend labels of ``Y`` and ``ref``.
    dofs : sequence of str, optional
        Point ids of the rows (= columns): panel titles ``"response / force"`` instead
        of ``[i, j]``.

    Returns
    -------
    matplotlib.figure.Figure
        With ``n_out × n_in`` axes in row-major order; in each, line 0 is ``Y`` and line 1
        (if given) is ``ref``.
    """
    f = v.freqs(freqs)
    Yv = v.numeric_array(Y, "Y", ndim=3)
    if Yv.shape[0] != f.size:
        raise ValueError(
            f"Y must have one row per frequency line; received shape {Yv.shape} for {f.size} frequencies"
        )
    v.choice("part", part, PARTS)
    y = _part(Yv, part, "Y")
    r = None if ref is None else _part(v.numeric_array(ref, "ref", shape=Yv.shape), part, "ref")
    if band is not None:
        if not isinstance(band, (tuple, list)) or len(band) != 2:
            raise ValueError(f"band must be a (lo, hi) pair of arrays; received {type(band).__name__}")
        lo = v.numeric_array(band[0], "band[0]", shape=Yv.shape, real=True)
        hi = v.numeric_array(band[1], "band[1]", shape=Yv.shape, real=True)
        if np.any(lo > hi):
            raise ValueError("band must satisfy lo <= hi everywhere; received lo > hi somewhere")
    if not (isinstance(labels, (tuple, list)) and len(labels) == 2):
        raise ValueError(f"labels must be a pair of strings; received {labels!r}")

    from matplotlib.ticker import NullLocator

    n_out, n_in = Yv.shape[1:]
    if fig is None:
        import matplotlib.pyplot as plt

        fig = plt.figure(figsize=(2.4 * n_in + 0.8, 1.9 * n_out + 0.8), layout="constrained")
    elif fig.axes:
        raise ValueError(f"fig must be an empty Figure; received one with {len(fig.axes)} axes")
    axes = fig.subplots(n_out, n_in, sharex=True, squeeze=False)
    for i in range(n_out):
        for j in range(n_in):
            ax = axes[i, j]
            if band is not None:
                ax.fill_between(f, lo[:, i, j], hi[:, i, j], color="C0", alpha=0.25, lw=0, label="band")
            ax.plot(f, y[:, i, j], color="C0", lw=0.9, label=labels[0])
            if r is not None:
                ax.plot(f, r[:, i, j], color="k", lw=0.9, ls="--", label=labels[1])
            if part == "abs":
                ax.set_yscale("log")
                # unlabelled log minor ticks in panels this small: clutter, and half the
                # cost of drawing the figure
                ax.yaxis.set_minor_locator(NullLocator())
            ax.set_title(f"[{i}, {j}]" if dofs is None else f"{dofs[i]} / {dofs[j]}", fontsize=8, pad=2)
            ax.tick_params(labelsize=7)
            if i == n_out - 1:
                ax.set_xlabel("frequency (Hz)", fontsize=8)
    axes[0, 0].legend(fontsize=7, loc="best")
    fig.supylabel(PARTS[part] if np.iscomplexobj(Yv) else "value", fontsize=9)
    if title is not None:
        fig.suptitle(title, fontsize=10)
    return fig


def singular_value_plot(
    freqs: np.ndarray,
    sv: np.ndarray,
    *,
    ax: Axes | None = None,
    labels: list[str] | None = None,
    noise_floor: np.ndarray | float | None = None,
) -> Axes:
    """Singular values of a matrix against frequency, one line each, on a log y axis.

    Parameters
    ----------
    freqs : ndarray, shape (n_freq,)
        Frequencies in Hz.
    sv : ndarray, shape (n_freq, n)
        Singular values per line in descending order (as ``numpy.linalg.svd`` returns
        them), ``>= 0``.
    ax : matplotlib Axes, optional
        Axes to draw into; a new pyplot figure is made if omitted.
    labels : list of str, length n, optional
        Line labels; default ``σ1 … σn``.
    noise_floor : float or ndarray, shape (n_freq,), optional
        Drawn as a grey dotted line (after the ``n`` singular-value lines).

    Returns
    -------
    matplotlib.axes.Axes
        Lines ``0 … n−1`` are the singular values, largest first.
    """
    f = v.freqs(freqs)
    s = v.numeric_array(sv, "sv", ndim=2, real=True)
    if s.shape[0] != f.size:
        raise ValueError(f"sv must have shape (n_freq, n) with n_freq = {f.size}; received {s.shape}")
    if np.any(s < 0):
        raise ValueError("sv must be >= 0 (singular values); received negative values")
    if np.any(np.diff(s, axis=1) > 1e-12 * s[:, :1]):
        raise ValueError("sv must be in descending order along axis 1 (largest first)")
    n = s.shape[1]
    if labels is None:
        labels = [f"σ{i + 1}" for i in range(n)]
    elif len(labels) != n:
        raise ValueError(f"labels must have {n} entries, one per singular value; received {len(labels)}")
    floor = None
    if noise_floor is not None:
        floor = v.numeric_array(noise_floor, "noise_floor", real=True)
        if floor.ndim == 0:
            floor = np.full(f.shape, float(floor))
        elif floor.shape != f.shape:
            raise ValueError(
                f"noise_floor must be a float or have shape {f.shape}; received {floor.shape}"
            )
    if ax is None:
        import matplotlib.pyplot as plt

        _, ax = plt.subplots(figsize=(6.0, 3.8), layout="constrained")
    for i in range(n):
        ax.plot(f, s[:, i], lw=1.0, label=labels[i])
    if floor is not None:
        ax.plot(f, floor, color="0.5", ls=":", lw=1.2, label="noise floor")
    ax.set_yscale("log")
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("singular value")
    ax.legend(fontsize=8)
    return ax


def matrix_plot(
    C: np.ndarray,
    *,
    ref: np.ndarray | None = None,
    ax: Axes | None = None,
    dofs: Sequence[str] | None = None,
) -> Axes:
    """Heat map of a real matrix with its values written in the cells.

    Parameters
    ----------
    C : ndarray, shape (n, m), real
        The matrix (e.g. an identified damping matrix in N s/m).
    ref : ndarray, shape (n, m), real, optional
        A reference (e.g. the truth), written in parentheses under each value.
    ax : matplotlib Axes, optional
        Axes to draw into; a new pyplot figure is made if omitted.
    dofs : sequence of str, optional
        Point ids of the rows and columns, as tick labels.

    Returns
    -------
    matplotlib.axes.Axes
        Its image holds ``C``; one text per cell, row-major, ``"value"`` or
        ``"value"`` over ``"(ref)"`` (two lines), formatted with 3 significant digits.
    """
    A = v.numeric_array(C, "C", ndim=2, real=True)
    R = None if ref is None else v.numeric_array(ref, "ref", shape=A.shape, real=True)
    if ax is None:
        import matplotlib.pyplot as plt

        _, ax = plt.subplots(
            figsize=(1.0 * A.shape[1] + 1.6, 0.9 * A.shape[0] + 0.8), layout="constrained"
        )
    vmax = max(np.abs(A).max(), 0.0 if R is None else np.abs(R).max())
    vmax = vmax if vmax > 0 else 1.0
    im = ax.imshow(A, cmap="RdBu_r", vmin=-vmax, vmax=vmax)
    ax.figure.colorbar(im, ax=ax, shrink=0.8)
    for i in range(A.shape[0]):
        for j in range(A.shape[1]):
            text = f"{A[i, j]:.3g}" if R is None else f"{A[i, j]:.3g}\n({R[i, j]:.3g})"
            color = "w" if abs(A[i, j]) > 0.6 * vmax else "k"
            ax.text(j, i, text, ha="center", va="center", fontsize=8, color=color)
    ax.set_xticks(range(A.shape[1]), None if dofs is None else list(dofs)[: A.shape[1]])
    ax.set_yticks(range(A.shape[0]), None if dofs is None else list(dofs)[: A.shape[0]])
    ax.set_xlabel("column" if dofs is None else "force dof")
    ax.set_ylabel("row" if dofs is None else "response dof")
    if R is not None:
        ax.set_title("value (reference)", fontsize=9)
    return ax


def forest_plot(
    mean: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    *,
    truth: np.ndarray | None = None,
    other: np.ndarray | None = None,
    other_label: str = "DSM regression",
    normalize: bool = True,
    ax: Axes | None = None,
    dofs: Sequence[str] | None = None,
    unit: str | None = None,
) -> Axes:
    """Forest plot of the upper triangle of a matrix: posterior means with intervals.

    Parameters
    ----------
    mean, lo, hi : ndarray, shape (n, n), real
        Posterior mean and interval bounds of a symmetric matrix (e.g. C in N s/m).
    truth : ndarray, shape (n, n), optional
        True matrix, drawn as crosses.
    other : ndarray, shape (n, n), optional
        Another estimate (e.g. the DSM regression), drawn as open circles.
    other_label : str
        Legend label of ``other``.
    normalize : bool
        Plot every element relative to ``truth`` (or ``mean``) divided by the largest
        diagonal element, so that elements of different size share one axis.
    ax : matplotlib Axes, optional
        Axes to draw into; a new pyplot figure is made if omitted.
    dofs : sequence of str, optional
        Point ids of the rows (= columns), used as element labels ``"3:+Z / 4:+Z"``.
    unit : str, optional
        Unit of the values, for the axis label when not normalised.

    Returns
    -------
    matplotlib.axes.Axes
        One row per element ``(i, j)``, ``i <= j``, top to bottom in row-major order.
    """
    m = v.numeric_array(mean, "mean", ndim=2, real=True)
    a = v.numeric_array(lo, "lo", shape=m.shape, real=True)
    b = v.numeric_array(hi, "hi", shape=m.shape, real=True)
    t = None if truth is None else v.numeric_array(truth, "truth", shape=m.shape, real=True)
    o = None if other is None else v.numeric_array(other, "other", shape=m.shape, real=True)
    iu = np.triu_indices(m.shape[0])
    centre = (t if t is not None else m)[iu] if normalize else np.zeros(iu[0].size)
    scale = np.abs(np.diag(t if t is not None else m)).max() if normalize else 1.0
    y = np.arange(iu[0].size)[::-1]
    if ax is None:
        import matplotlib.pyplot as plt

        _, ax = plt.subplots(figsize=(5.5, 0.28 * y.size + 1.2), layout="constrained")
    f = lambda X: (X[iu] - centre) / scale  # noqa: E731
    ax.errorbar(
        f(m),
        y,
        xerr=[f(m) - f(a), f(b) - f(m)],
        fmt="o",
        ms=3,
        capsize=2,
        label="posterior mean, interval",
    )
    if t is not None:
        ax.plot(f(t), y, "kx", label="truth")
    if o is not None:
        ax.plot(f(o), y, "o", mfc="none", color="C3", ms=5, label=other_label)
    names = [
        f"[{i}, {j}]" if dofs is None else f"{dofs[i]} / {dofs[j]}" for i, j in zip(*iu, strict=True)
    ]
    ax.set_yticks(y, names)
    value = "value" if unit is None else f"value ({unit})"
    ax.set_xlabel("(estimate − truth) / max |diag|" if normalize and t is not None else value)
    ax.axvline(0.0, color="0.6", lw=0.8)
    ax.legend(fontsize=7, loc="best")
    return ax


def plot_diagnosis(diagnosis: Diagnosis, ax: Axes | None = None) -> Axes:
    """Plot the singular values of H, the noise floor and the flagged bands.

    Parameters
    ----------
    diagnosis : Diagnosis
        Result of :func:`diagnose`.
    ax : matplotlib Axes, optional
        Where to draw; a new figure is made when omitted.

    Returns
    -------
    matplotlib.axes.Axes
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(7, 4))
    f = diagnosis.freqs
    sv = diagnosis.singular_values
    for i in range(sv.shape[1]):
        ax.semilogy(f, sv[:, i], lw=1.2, label=f"σ{i + 1}")
    if diagnosis.noise_floor is not None:
        ax.semilogy(f, diagnosis.noise_floor, "k--", lw=1, label="noise floor")
    colours = {
        "below_noise_floor": "tab:red",
        "negative_damping": "tab:purple",
        "incompleteness": "tab:orange",
        "weak_mode": "tab:green",
    }
    seen = set()
    for fl in diagnosis.flags:
        if fl.band is None or fl.kind not in colours:
            continue
        label = None if fl.kind in seen else fl.kind
        seen.add(fl.kind)
        ax.axvspan(*fl.band, color=colours[fl.kind], alpha=0.15, label=label)
    if diagnosis.limiting_frequency is not None:
        ax.axvline(diagnosis.limiting_frequency, color="tab:orange", ls=":")
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("singular values of H (m/N)")
    ax.legend(fontsize=7, ncol=2)
    return ax


def plot_advice(advice: Advice, ax: Axes | None = None) -> Axes:
    """Plot the trade-off: predicted error of every ranked candidate against its size.

    Parameters
    ----------
    advice : Advice
        Result of :func:`advise_dofs`.
    ax : matplotlib Axes, optional
        Where to draw; a new figure is made when omitted.

    Returns
    -------
    matplotlib.axes.Axes
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(6, 4))
    for s, cands in advice.by_size.items():
        err = [c.predicted_error for c in cands]
        col = ["tab:blue" if c.complete_in_band else "tab:gray" for c in cands]
        ax.scatter([s] * len(err), err, c=col, s=14, alpha=0.6)
    sizes, best = advice.tradeoff()
    ax.semilogy(sizes, best, "k-o", ms=4, label="best of each size")
    ax.set_xlabel("number of dofs kept")
    ax.set_ylabel("predicted relative error of C")
    ax.set_title(
        f"band {advice.band[0]:.3g}-{advice.band[1]:.3g} Hz (grey: incomplete in band)", fontsize=9
    )
    ax.legend(fontsize=8)
    return ax
