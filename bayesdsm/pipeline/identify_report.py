"""What the identify chain writes besides JSON: its plots and its markdown report."""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["plots", "markdown", "format_matrix", "verdict_lines"]


def format_matrix(A: np.ndarray, fmt: str = "{:8.3f}") -> list[str]:
    """The rows of a matrix as text lines, each element formatted by ``fmt``."""
    return ["  ".join(fmt.format(x) for x in row) for row in A]


def plots(out: Path, f: np.ndarray, data, r, idn=None) -> list[str]:
    """Write ``identify_frf.png``, ``identify_L.png`` and ``identify_damping.png``.

    Parameters
    ----------
    out : Path
        Output directory.
    f : ndarray, shape (n_freq,)
        Lines in Hz.
    data : bayesdsm.io.FRFData
        The assembled matrix (its point ids label every panel).
    r : DSMResult
        The deterministic DSM of ``data``.
    idn : Identification, optional
        The posterior: ``identify_damping.png`` then shows its 90 % interval and mean
        per element, with the DSM estimate; otherwise the DSM matrix alone.

    Returns
    -------
    list of str
        The file names, in that order.
    """
    from matplotlib.figure import Figure

    from ..plotting import forest_plot, matrix_plot, spatial_plot

    dofs = [str(d) for d in data.rows]
    unit = _KIND_UNIT[data.kind]
    names = ["identify_frf.png", "identify_L.png", "identify_damping.png"]
    fig = Figure(figsize=(8, 6), layout="constrained")
    spatial_plot(f, data.H, fig=fig, title=f"|H| ({data.kind}, {unit}) as assembled", dofs=dofs)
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
        dofs=dofs,
    )
    fig.savefig(out / names[1], dpi=110)
    name, A = ("C", r.C) if r.C is not None else ("D", r.D)
    unit_A = "N s/m" if name == "C" else "N/m"
    if idn is not None:
        lo, hi = (np.asarray(x) for x in idn.interval(name, 0.9))
        fig = Figure(figsize=(6.0, 0.3 * len(dofs) * (len(dofs) + 1) / 2 + 1.6), layout="constrained")
        ax = forest_plot(
            np.asarray(idn.mean(name)), lo, hi, other=A, normalize=False, ax=fig.subplots(),
            dofs=dofs, unit=unit_A,
        )  # fmt: skip
        ax.set_title(f"{name} ({unit_A}): posterior mean and 90 % interval; DSM", fontsize=9)
    else:
        fig = Figure(figsize=(5.5, 4.4), layout="constrained")
        ax = matrix_plot(A, ax=fig.subplots(), dofs=dofs)
        ax.set_title(f"{name} ({unit_A}), deterministic DSM (no posterior)", fontsize=9)
    fig.savefig(out / names[2], dpi=110)
    return names


#: Units of ``H`` of each kind.
_KIND_UNIT = {"receptance": "m/N", "mobility": "(m/s)/N", "accelerance": "(m/s²)/N"}


def verdict_lines(vd: dict) -> list[str]:
    """The report's opening section: the verdict of :func:`.verdict.verdict` and what to do."""
    head = {True: "credible", False: "NOT credible", None: "no result"}[vd["adequate"]]
    L = [f"## Verdict: {head}", "", vd["text"]]
    if vd["todo"]:
        L += ["", "What to do:", ""] + [f"- {t}" for t in vd["todo"]]
    return L


def markdown(s: dict) -> str:
    """The markdown report ``identify.md`` of a summary from :func:`.identify_run.run`."""
    dofs = ", ".join(s["dofs"])
    b, a = s["band"], s["assembled"]
    L = ["# bayesdsm identify", ""] + verdict_lines(s["verdict"]) + [""]
    L += [
        f"Files: {', '.join(f'`{x}`' for x in s['files'])} ({s['n_records']} FRF records).",
        "",
        f"Matrix: dofs {dofs}, {a['lines']} lines {a['band_hz'][0]:g}-{a['band_hz'][1]:g} Hz "
        f"assembled, {s['kind']}. Convention exp(+jωt).",
        "",
        f"Band fitted: {b['hz'][0]:g}-{b['hz'][1]:g} Hz, {b['lines']} lines: {b['reason']}.",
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
    L += ["", f"## Deterministic DSM ({d['damping']})", "", f"{name}, rows and columns {dofs}:"]
    L += (
        ["", "```"]
        + format_matrix(np.array(A), "{:11.4g}")
        + [
            "```",
            "",
            f"Lines where L(ω) is not positive semidefinite: {d['fraction_lines_L_not_psd']:.0%} "
            "(a passive structure has none; many suggest a sign, conjugation or mixing problem).",
        ]
    )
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
        unit = "N s/m" if s["dsm"]["C"] is not None else "N/m"
        L += ["", f"## Posterior of the damping matrix ({unit}; mean, 90 % equal-tailed interval)"]
        L += ["", f"Rows and columns: {dofs}.", "", "```"]
        for key in ("mean", "lo90", "hi90"):
            L += [f"{key:>5} {row}" for row in format_matrix(np.array(idn[key]), "{:11.4g}")] + [""]
        L += [
            "```",
            f"converged: {idn['converged']}; model check: "
            + ("adequate" if idn["adequate"] else "INADEQUATE (see the verdict)"),
        ]
        a = idn.get("adequacy")
        if a is not None:
            lim = a["limiting_frequency"]
            level = a["noise_level"]
            level = "given" if level is None else f"{level:.3g} (estimated)"
            L.append(
                f"noise level: {level}; "
                f"largest band-element misfit {a['worst_misfit_ratio']:.3g} times the noise "
                f"(threshold {a['threshold']:.3g}); limiting frequency: "
                + ("none" if lim is None else f"{lim:.4g} Hz")
            )
    if "criticize" in s:
        L += ["", "## Criticism", "", s["criticize"]["report"]]
    L += ["", "## Files", ""] + [f"- `{p}`" for p in [*s["plots"], "frf.nc", "identify.json"]]
    return "\n".join(L) + "\n"
