"""What the identify chain writes besides JSON: its plots and its markdown report."""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["plots", "markdown", "format_matrix"]


def format_matrix(A: np.ndarray, fmt: str = "{:8.3f}") -> list[str]:
    """The rows of a matrix as text lines, each element formatted by ``fmt``."""
    return ["  ".join(fmt.format(x) for x in row) for row in A]


def plots(out: Path, f: np.ndarray, data, r) -> list[str]:
    """Write ``identify_frf.png``, ``identify_L.png`` and ``identify_damping.png``.

    Parameters
    ----------
    out : Path
        Output directory.
    f : ndarray, shape (n_freq,)
        Lines in Hz.
    data : bayesdsm.io.FRFData
        The assembled matrix.
    r : DSMResult
        The deterministic DSM of ``data``.

    Returns
    -------
    list of str
        The file names, in that order.
    """
    from matplotlib.figure import Figure

    from ..plotting import matrix_plot, spatial_plot

    names = ["identify_frf.png", "identify_L.png", "identify_damping.png"]
    fig = Figure(figsize=(8, 6), layout="constrained")
    spatial_plot(f, data.H, fig=fig, title=f"|H| ({data.kind}) as assembled")
    fig.savefig(out / names[0], dpi=110)
    fig = Figure(figsize=(8, 6), layout="constrained")
    spatial_plot(
        f,
        r.L,
        part="real",
        ref=r.L_fit(),
        fig=fig,
        labels=("Imag H⁻¹", "fitted model"),
        title=f"L(ω) = Imag H⁻¹ (N/m) and the {r.damping} fit",
    )
    fig.savefig(out / names[1], dpi=110)
    A = r.C if r.C is not None else r.D
    fig = Figure(figsize=(5.5, 4.4), layout="constrained")
    ax = matrix_plot(A, ax=fig.subplots())
    ax.set_title(("C (N s/m)" if r.C is not None else "D (N/m)") + ", deterministic DSM", fontsize=9)
    fig.savefig(out / names[2], dpi=110)
    return names


def markdown(s: dict) -> str:
    """The markdown report ``identify.md`` of a summary from :func:`.identify_run.run`."""
    L = [
        "# bayesdsm identify",
        "",
        f"Files: {', '.join(f'`{x}`' for x in s['files'])} ({s['n_records']} FRF records).",
        "",
        f"Matrix: dofs {', '.join(s['dofs'])}, {s['lines']} lines "
        f"{s['band_hz'][0]:g}-{s['band_hz'][1]:g} Hz, {s['kind']}. Convention exp(+jωt).",
        "",
    ]
    L += ["## What was applied", ""] + [f"- {a}" for a in s["applied"]]
    if s["reciprocity_filled"]:
        filled = ", ".join(s["reciprocity_filled"])
        L.append(f"- filled by reciprocity (assumed, not measured): {filled}")
    if s["assembly_notes"] or s["notes"]:
        L += ["", "## Notes", ""] + [f"- {n}" for n in s["assembly_notes"] + s["notes"]]
    L += ["", "## Steps", "", "Ran: " + ", ".join(s["ran"]) + "."]
    if s["not_requested"]:
        L.append("Not run (--skip): " + ", ".join(s["not_requested"]) + ".")
    L += [f"Failed: {k}: {v}" for k, v in s["failed"].items()]
    d = s["dsm"]
    name, A = ("C (N s/m)", d["C"]) if d["C"] is not None else ("D (N/m)", d["D"])
    L += ["", f"## Deterministic DSM ({d['damping']})", "", f"{name}:", "", "```"]
    L += format_matrix(np.array(A), "{:11.4g}") + [
        "```",
        "",
        f"Lines where L(ω) is not positive semidefinite: {d['fraction_lines_L_not_psd']:.0%} "
        "(a passive structure has none; many suggest a sign, conjugation or mixing problem).",
    ]
    if "diagnose" in s:
        dg = s["diagnose"]
        L += [
            "",
            "## Diagnosis",
            "",
            f"ill-conditioned: {dg['ill_conditioned']}; limiting frequency: {dg['limiting_frequency']}",
        ]
        L += [f"- {x['kind']}: {x['message']}" for x in dg["flags"]]
    if "identify" in s:
        idn = s["identify"]
        L += ["", "## Posterior of the damping matrix (mean, 90 % equal-tailed interval)", "", "```"]
        for key in ("mean", "lo90", "hi90"):
            L += [f"{key:>5} {row}" for row in format_matrix(np.array(idn[key]), "{:11.4g}")] + [""]
        L += ["```", f"converged: {idn['converged']}"]
    if "criticize" in s:
        L += ["", "## Criticism", "", s["criticize"]["report"]]
    L += ["", "## Files", ""] + [f"- `{p}`" for p in [*s["plots"], "frf.nc", "identify.json"]]
    return "\n".join(L) + "\n"
