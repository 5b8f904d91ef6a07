"""Study: does criticize name hidden effects? Rates over seeded hidden-effect cases.

python studies/criticism.py --out DIR [--quick]

Writes DIR/criticism.json (every case and the rates) and DIR/criticism.png (per-effect
rate of correct naming and of coverage of the truth by the 90 % interval).
Full run: 9 cases of each of the 7 effects (63) and 20 null cases, 200 lines, 3–4 dofs
(the issue asks for >= 60 and >= 20). --quick: 1 case each and 1 null case, 100 lines.
Convention: receptance, exp(+jωt); noise relative complex Gaussian, level unknown to
criticize.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

import bayesdsm as bd
from bayesdsm.criticism import SIMULATED_EFFECTS, case_list, hidden_case, score


def run(cases, n_freq, log=print):
    rows = []
    for effect, seed in cases:
        case = hidden_case(effect, seed, n_freq=n_freq)
        t = time.perf_counter()
        crit = bd.criticize(case.H, case.freqs, seed=seed)
        res = score(case, crit)
        res.update(
            seed=seed,
            n=int(case.H.shape[1]),
            noise=case.noise,
            seconds=time.perf_counter() - t,
            top=[(f.effect, f.delta_elpd, f.delta_elpd_se) for f in crit.findings[:3]],
        )
        # Gain in simulation: distance of the base and extended C to the true C.
        Ct = case.system.C
        res["C_error_base"] = float(np.linalg.norm(crit.base.mean("C") - Ct) / np.linalg.norm(Ct))
        res["C_error_extended"] = float(
            np.linalg.norm(crit.extended.mean("C") - Ct) / np.linalg.norm(Ct)
        )
        rows.append(res)
        log(
            f"{effect:28s} seed={seed:5d} -> {crit.cause:28s} correct={res['correct']} "
            f"covered={res['covered']} {res['seconds']:.1f}s"
        )
    return rows


def rates(rows):
    eff = [r for r in rows if r["effect"] != "none"]
    null = [r for r in rows if r["effect"] == "none"]
    cov = [r["covered"] for r in eff if r["covered"] is not None]
    out = {
        "n_effect_cases": len(eff),
        "n_null_cases": len(null),
        "named_right": float(np.mean([r["correct"] for r in eff])) if eff else None,
        "covered": float(np.mean(cov)) if cov else None,
        "n_covered_checked": len(cov),
        "null_none": float(np.mean([r["correct"] for r in null])) if null else None,
        "per_effect": {},
    }
    for e in SIMULATED_EFFECTS:
        sel = [r for r in rows if r["effect"] == e]
        if sel:
            c = [r["covered"] for r in sel if r["covered"] is not None]
            out["per_effect"][e] = {
                "n": len(sel),
                "named_right": float(np.mean([r["correct"] for r in sel])),
                "covered": float(np.mean(c)) if c else None,
                "wrong_causes": sorted({r["cause"] for r in sel if not r["correct"]}),
                "median_C_error_base": float(np.median([r["C_error_base"] for r in sel])),
                "median_C_error_extended": float(np.median([r["C_error_extended"] for r in sel])),
            }
    return out


def plot(summary, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    per = summary["per_effect"]
    names = list(per)
    x = np.arange(len(names))
    fig, ax = plt.subplots(figsize=(9, 4))
    ax.bar(x - 0.2, [per[k]["named_right"] for k in names], 0.4, label="cause named right")
    ax.bar(
        x + 0.2,
        [per[k]["covered"] if per[k]["covered"] is not None else 0 for k in names],
        0.4,
        label="truth inside 90 % interval",
    )
    ax.axhline(0.9, color="k", lw=0.8, ls="--")
    ax.axhline(0.8, color="grey", lw=0.8, ls=":")
    ax.set_xticks(x, [k.replace("_", "\n") for k in names], fontsize=8)
    for i, k in enumerate(names):
        if per[k]["covered"] is None:
            ax.text(x[i] + 0.2, 0.02, "no estimate", rotation=90, fontsize=7, ha="center")
    ax.set_ylim(0, 1.3)
    ax.set_ylabel("rate")
    ax.set_title(
        "criticize on hidden-effect cases (n per effect: "
        + ", ".join(str(per[k]["n"]) for k in names)
        + ")",
        fontsize=9,
    )
    ax.legend(fontsize=8, loc="upper center", ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", required=True, type=Path)
    p.add_argument("--quick", action="store_true")
    a = p.parse_args(argv)
    a.out.mkdir(parents=True, exist_ok=True)
    cases = case_list(1, 1) if a.quick else case_list(9, 20)
    t = time.perf_counter()
    rows = run(cases, 100 if a.quick else 200)
    summary = rates(rows)
    summary["seconds"] = time.perf_counter() - t
    summary["quick"] = a.quick
    summary["convention"] = (
        "receptance H = (K - w^2 M + jwC)^-1, exp(+jwt); noise complex "
        "Gaussian r|H|, r log-uniform in [0.2 %, 1 %], unknown to criticize"
    )
    summary["threshold"] = "named when dELPD > max(4 SE, 4) over the base model"
    (a.out / "criticism.json").write_text(json.dumps({"summary": summary, "cases": rows}, indent=1))
    plot(summary, a.out / "criticism.png")
    print(
        json.dumps(
            {
                k: summary[k]
                for k in ("named_right", "covered", "null_none", "n_effect_cases", "n_null_cases")
            }
        )
    )


if __name__ == "__main__":
    main()
