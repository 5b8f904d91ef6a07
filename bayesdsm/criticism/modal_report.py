"""Markdown report of a criticism on a modal model (``compare_tests``; ``criticize`` of a row/column)."""

from __future__ import annotations

import numpy as np

from .compare import ELPD_FLOOR, N_SE

#: Pareto k above which a PSIS estimate over the blocks would be unreliable.
K_UNRELIABLE = 0.7


def _fmt(x: float) -> str:
    return f"{x:.4g}"


def _loc(loc: tuple) -> str:
    return ", ".join(str(p) for p in loc) or "—"


def markdown(c) -> str:
    """The report: causes in order, findings table, base fit, what one test cannot separate."""
    ch = c.checks
    title = "Comparison of two tests" if ch.get("test") == "compare_tests" else "Model criticism"
    lines = [f"# {title} (modal model)", ""]
    if not ch.get("causes"):
        lines.append(
            "**Cause: none.** No effect beats the base model by "
            f"ΔELPD > max({N_SE:g} SE, {ELPD_FLOOR:g}) (K-fold over blocks of lines)."
        )
    else:
        lines.append("**Causes, in the order accepted:**")
        lines.append("")
        rules = ch.get("named_by") or ["4 SE"] * ch["n_accepted"]
        for i, (fd, rule) in enumerate(zip(c.findings[: ch["n_accepted"]], rules, strict=True), 1):
            est = ", ".join(f"{k} = {_fmt(v)}" for k, v in fd.estimate.items())
            by = "" if rule == "4 SE" else f"; named by the per-record rule: {rule}"
            lines.append(
                f"{i}. {fd.effect} at {_loc(fd.location)}: {est} "
                f"(ΔELPD = {fd.delta_elpd:.1f} ± {fd.delta_elpd_se:.1f} over the model before it{by})"
            )
    lines += [
        "",
        f"Weighted relative misfit: base {ch['misfit_base']:.3f}, with the causes "
        f"{ch['misfit_final']:.3f}.",
        "",
        "## Findings",
        "",
        "Accepted causes first (ΔELPD over the model before each), then every other "
        "candidate of the last round (ΔELPD over the final model). ΔELPD: exact K-fold "
        "over blocks of neighbouring lines, SE over block × element cells. Pareto k: "
        "PSIS over the same cells with draws from the jackknife normal, for comparison "
        f"only; above {K_UNRELIABLE:g} a PSIS estimate would be unreliable, which is why "
        "the K-fold is computed exactly.",
        "",
        "| effect | location | estimate [90 % interval] | ΔELPD ± SE | residual ratio | max Pareto k |",
        "|---|---|---|---|---|---|",
    ]
    for fd in c.findings:
        est = "; ".join(
            f"{k} = {_fmt(v)} [{_fmt(fd.interval[k][0])}, {_fmt(fd.interval[k][1])}]"
            for k, v in fd.estimate.items()
        )
        k = fd.pareto_k_max
        kt = (
            "—"
            if not np.isfinite(k)
            else f"{k:.2f}" + (" (PSIS unreliable)" if k > K_UNRELIABLE else "")
        )
        if np.isfinite(fd.delta_elpd) and np.isfinite(fd.delta_elpd_se):
            d = f"{fd.delta_elpd:.1f} ± {fd.delta_elpd_se:.1f}"
        else:
            d = "not computed: the fit failed"
        lines.append(
            f"| {fd.effect} | {_loc(fd.location)} | {est} | {d} | "
            f"{fd.gain['residual_ratio']:.3f} | {kt} |"
        )
    lines += ["", "## Base model", ""]
    lines += [f"- {t}" for t in ch.get("notes", [])]
    lines += [f"- model not fitted: {t}" for t in ch.get("failed_models", [])]
    lines += [
        "",
        f"Naming rules: ΔELPD > max({N_SE:g} SE, {ELPD_FLOOR:g}) with the SE over block × "
        "element cells; or, for an effect of every element, its ΔELPD per element (each a "
        "record of the roving test) with a t statistic above the Student-t quantile of the "
        f"same one-sided tail as {N_SE:g} SE (an effect repeated in every record but "
        "concentrated in a few resonance blocks).",
    ]
    lines += ["", "## What one test cannot separate (and what a second test adds)", ""]
    lines += [f"- {t}" for t in c.limits]
    lines.append("")
    return "\n".join(lines)


def save(c, directory) -> list:
    """Write ``criticism.md`` and ``criticism_misfit.png`` into ``directory``; return the paths.

    The plot: RMS over the elements of the weighted residual ``w_ℓ |Y − P|`` of the
    base model and of the model with every accepted cause, against frequency (Hz);
    the weight ``w_ℓ`` is ``1 / RMS over points of |Y|``, so 1 is a 100 % misfit.
    """
    from pathlib import Path

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    cv = c.curves
    fig, ax = plt.subplots(figsize=(7, 3.5))
    if "misfit_base" in cv:
        ax.semilogy(cv["freqs"], cv["misfit_base"], lw=0.8, label="base model")
        ax.semilogy(cv["freqs"], cv["misfit_final"], lw=0.8, label="with the causes")
        ax.legend(fontsize=8)
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("weighted residual (RMS over elements)")
    fig.tight_layout()
    png = d / "criticism_misfit.png"
    fig.savefig(png, dpi=110)
    plt.close(fig)
    md = markdown(c) + "\n## Plots\n\n![misfit](criticism_misfit.png)\n"
    (d / "criticism.md").write_text(md)
    return [d / "criticism.md", png]
