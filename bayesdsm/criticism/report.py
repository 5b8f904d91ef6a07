"""Markdown report of a :class:`~bayesdsm.criticism.Critique`."""

from __future__ import annotations

import numpy as np

from .compare import ELPD_FLOOR, N_SE


def _fmt(x: float) -> str:
    return f"{x:.4g}"


def _fmt_k(k: float) -> str:
    """A Pareto k, or a dash where none was computed (K-fold without PSIS)."""
    return f"{k:.2f}" if np.isfinite(k) else "—"


def _model_check(c) -> list[str]:
    """The base model's check first; then which effect makes the model adequate."""
    a = c.adequacy
    if a is None:
        return []
    if a.adequate:
        return [
            "**Model check: the viscous base model explains these data** (the check of `identify`).",
            "",
        ]
    out = [
        "**Model check: the viscous base model does not explain these data**, so its "
        "estimates are not credible:"
    ]
    out += [f"- {r}" for r in a.reasons]
    fixes = [f.effect for f in c.findings if f.adequate and f.effect != "exponential_window"]
    if fixes:
        out.append(f"Effects whose model passes the same check: {', '.join(fixes)}.")
    else:
        out.append("None of the effects considered makes the model adequate.")
    return [*out, ""]


def markdown(c) -> str:
    """The report: model check, cause, findings table, predictive checks, limits."""
    if c.checks.get("model") == "modal":  # compare_tests, or criticize of a row or column
        from .modal_report import markdown as modal_markdown

        return modal_markdown(c)
    lines = ["# Model criticism", "", *_model_check(c)]
    if c.cause == "none":
        lines.append(
            "**Cause: none.** No extended model beats the viscous base model by "
            f"ΔELPD > max({N_SE:g} SE, {ELPD_FLOOR:g}) in a reliable comparison"
            + (
                f", and none that gains ΔELPD > {ELPD_FLOOR:g} makes the failing base model adequate."
                if c.adequacy is not None and c.adequacy.adequate is False
                else "."
            )
        )
    else:
        top = next(f for f in c.findings if f.effect == c.cause)
        loc = f" at {top.location}" if top.location else ""
        lines.append(
            f"**Cause: {c.cause}{loc}** (ΔELPD = {top.delta_elpd:.1f} ± {top.delta_elpd_se:.1f}, "
            f"{top.comparison})"
            + (
                f": the base model fails the model check and this effect's model passes it "
                f"(ΔELPD > {ELPD_FLOOR:g}; the SE over blocks is set by the few blocks that "
                "carry the evidence)."
                if c.checks.get("naming_rule") == "adequacy"
                else "."
            )
        )
        if top.adequate is False:
            lines.append(
                "Its model still fails the model check: it improves the fit but does not "
                "explain the data."
            )
        if c.tied:
            lines.append(f"Not clearly separated from: {', '.join(c.tied)}.")
    bad = [f for f in c.findings if not f.reliable]
    if bad:
        lines += ["", "Comparisons not made (never ranked or named):"]
        lines += [f"- {f.effect}: {f.note}" for f in bad]
    kf = [f for f in c.findings if f.comparison == "k-fold" and f.reliable]
    if kf:
        lines += [
            "",
            f"Recomputed by exact K-fold (PSIS Pareto k > 0.7): {', '.join(f.effect for f in kf)}; "
            f"the refits took {c.checks.get('kfold_seconds', float('nan')):.1f} s of "
            f"{c.checks.get('comparison_seconds', float('nan')):.1f} s.",
        ]
    if c.settings:
        lines += ["", "Known settings: " + ", ".join(f"{k} = {v:g}" for k, v in c.settings.items())]
    lines += [
        "",
        "## Findings (best first)",
        "",
        "ΔELPD over blocks of adjacent lines (a window correlates neighbouring lines).",
        "",
        "| effect | location | estimate [90 % interval] | ΔELPD ± SE | comparison | max Pareto k | "
        "adequate | residual ratio | ΔC rel. | ΔL rel. |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for f in c.findings:
        est = (
            "; ".join(
                f"{k} = {_fmt(val)} [{_fmt(f.interval[k][0])}, {_fmt(f.interval[k][1])}]"
                for k, val in f.estimate.items()
            )
            or "—"
        )
        g = f.gain
        de = f"{f.delta_elpd:.1f} ± {f.delta_elpd_se:.1f}" if f.reliable else "— (failed)"
        ok = {True: "yes", False: "no", None: "—"}[f.adequate]
        lines.append(
            f"| {f.effect} | {f.location or '—'} | {est} | {de} | {f.comparison} | "
            f"{_fmt_k(f.pareto_k_max)} | {ok} | {g['residual_ratio']:.3f} | {g['C_change']:.3f} | "
            f"{g['L_change']:.3f} |"
        )
    ch = c.checks
    lines += [
        "",
        "## Posterior predictive checks of the base model",
        "",
        f"- error model: {ch.get('noise_model', 'relative')} (its level estimated in every "
        "model where the noise is not given)",
        f"- fitted noise level (scale of the error model): {ch['noise']:.3g}",
        "- residual per channel (≈1 if right): " + ", ".join(f"{x:.2f}" for x in ch["row_residual"]),
        "- residual per exciter (≈1 if right): " + ", ".join(f"{x:.2f}" for x in ch["col_residual"]),
        "- reciprocity per channel (≈1 if reciprocal): "
        + ", ".join(f"{x:.2f}" for x in ch["reciprocity"]),
        f"- lag-1 correlation of residuals over frequency (≈0 if white): {ch['residual_lag1']:.2f}",
        f"- DSM fit of L(ω): constant part {ch['L_terms']['constant']:.3f}, quadratic "
        f"part {ch['L_terms']['quadratic']:.3f} (relative to the viscous part)",
        f"- lines with a negative diagonal of L(ω): {100 * ch['negative_L_diag']:.0f} %",
        f"- residual time profile: peak {ch['truncation']['ratio']:.1f}× its median at "
        f"t = {ch['truncation']['t_s']:.4g} s (a few if white; large for a truncated "
        "record)",
        *(f"- model not fitted: {t}" for t in ch.get("failed_models", [])),
        "",
        "## What H alone cannot tell apart",
        "",
    ]
    lines += [f"- {t}" for t in c.limits]
    lines.append("")
    return "\n".join(lines)


def plot_elpd_gain(c, ax=None, top: int = 3):
    """Per-line ELPD gain over the base model of the ``top`` best findings; returns the Axes."""
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(7, 3.5))
    f = c.curves["freqs"]
    for fd in [f for f in c.findings if f.reliable and f.effect in c.curves["elpd_gain"]][:top]:
        ax.plot(
            f,
            c.curves["elpd_gain"][fd.effect],
            lw=1,
            label=f"{fd.effect} (ΔELPD {fd.delta_elpd:.0f} ± {fd.delta_elpd_se:.0f})",
        )
    ax.axhline(0, color="k", lw=0.6)
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("ELPD gain per line")
    ax.set_yscale("symlog", linthresh=1.0)
    ax.legend(fontsize=7)
    ax.set_title(f"Where each extended model gains (cause: {c.cause})", fontsize=9)
    return ax


def plot_L_diagonal(c, ax=None):
    """Diagonal of ``L(ω)``: data (DSM), base fit and extended fit; returns the Axes."""
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(7, 3.5))
    f = c.curves["freqs"]
    n = c.curves["L_data"].shape[1]
    for i in range(n):
        col = f"C{i}"
        ax.plot(f, c.curves["L_data"][:, i], ".", ms=2, color=col, alpha=0.5)
        ax.plot(f, c.curves["L_base"][:, i], "--", lw=1, color=col)
        ax.plot(f, c.curves["L_extended"][:, i], "-", lw=1, color=col, label=f"L[{i},{i}]")
    # Near-singular lines of the data scatter far: show the central 96 % and the fits.
    vals = np.concatenate(
        [
            np.percentile(c.curves["L_data"], [2, 98]),
            c.curves["L_base"].ravel(),
            c.curves["L_extended"].ravel(),
        ]
    )
    pad = 0.1 * (vals.max() - vals.min())
    ax.set_ylim(vals.min() - pad, vals.max() + pad)
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("L_ii (N/m)")
    ax.set_title("L(ω) = Imag H⁻¹: data (dots), base (dashed), extended (solid)", fontsize=9)
    ax.legend(fontsize=7)
    return ax


def save(c, directory) -> list:
    """Write ``criticism.md`` with two PNG plots into ``directory``; return the paths."""
    from pathlib import Path

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    out = []
    for name, fn in (("criticism_elpd.png", plot_elpd_gain), ("criticism_L.png", plot_L_diagonal)):
        fig, ax = plt.subplots(figsize=(7, 3.5))
        fn(c, ax=ax)
        fig.tight_layout()
        fig.savefig(d / name, dpi=110)
        plt.close(fig)
        out.append(d / name)
    md = markdown(c) + "\n## Plots\n\n![ELPD gain](criticism_elpd.png)\n\n![L(ω)](criticism_L.png)\n"
    (d / "criticism.md").write_text(md)
    return [d / "criticism.md", *out]
