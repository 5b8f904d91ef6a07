"""Markdown report of a :class:`~bayesdsm.criticism.Critique`."""

from __future__ import annotations

import numpy as np

from .compare import ELPD_FLOOR, N_SE


def _fmt(x: float) -> str:
    return f"{x:.4g}"


def markdown(c) -> str:
    """The report: cause, findings table, posterior predictive checks, limits."""
    lines = ["# Model criticism", ""]
    if c.cause == "none":
        lines.append("**Cause: none.** No extended model beats the viscous base model by "
                     f"ΔELPD > max({N_SE:g} SE, {ELPD_FLOOR:g}).")
    else:
        top = next(f for f in c.findings if f.effect == c.cause)
        loc = f" at {top.location}" if top.location else ""
        lines.append(f"**Cause: {c.cause}{loc}** (ΔELPD = {top.delta_elpd:.1f} ± "
                     f"{top.delta_elpd_se:.1f}).")
        if c.tied:
            lines.append(f"Not clearly separated from: {', '.join(c.tied)}.")
    if c.settings:
        lines += ["", "Known settings: " + ", ".join(f"{k} = {v:g}" for k, v in c.settings.items())]
    lines += ["", "## Findings (best first)", "",
              "| effect | location | estimate [90 % interval] | ΔELPD ± SE | residual ratio | "
              "ΔC rel. | ΔL rel. | max Pareto k |", "|---|---|---|---|---|---|---|---|"]
    for f in c.findings:
        est = "; ".join(f"{k} = {_fmt(val)} [{_fmt(f.interval[k][0])}, {_fmt(f.interval[k][1])}]"
                        for k, val in f.estimate.items()) or "—"
        g = f.gain
        lines.append(f"| {f.effect} | {f.location or '—'} | {est} | {f.delta_elpd:.1f} ± "
                     f"{f.delta_elpd_se:.1f} | {g['residual_ratio']:.3f} | {g['C_change']:.3f} | "
                     f"{g['L_change']:.3f} | {f.pareto_k_max:.2f} |")
    ch = c.checks
    lines += ["", "## Posterior predictive checks of the base model", "",
              f"- fitted relative noise level: {ch['noise']:.3g}",
              "- residual per channel (≈1 if right): "
              + ", ".join(f"{x:.2f}" for x in ch["row_residual"]),
              "- residual per exciter (≈1 if right): "
              + ", ".join(f"{x:.2f}" for x in ch["col_residual"]),
              "- reciprocity per channel (≈1 if reciprocal): "
              + ", ".join(f"{x:.2f}" for x in ch["reciprocity"]),
              f"- lag-1 correlation of residuals over frequency (≈0 if white): "
              f"{ch['residual_lag1']:.2f}",
              f"- DSM fit of L(ω): constant part {ch['L_terms']['constant']:.3f}, quadratic "
              f"part {ch['L_terms']['quadratic']:.3f} (relative to the viscous part)",
              f"- lines with a negative diagonal of L(ω): {100 * ch['negative_L_diag']:.0f} %",
              f"- residual time profile: peak {ch['truncation']['ratio']:.1f}× its median at "
              f"t = {ch['truncation']['t_s']:.4g} s (a few if white; large for a truncated "
              "record)",
              *(f"- model not fitted: {t}" for t in ch.get("failed_models", [])),
              "", "## What H alone cannot tell apart", ""]
    lines += [f"- {t}" for t in c.limits]
    lines.append("")
    _ = np
    return "\n".join(lines)
