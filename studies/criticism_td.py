"""Study: does criticize name effects hidden in time-domain tests? (issue 13 item 2)

python studies/criticism_td.py --out DIR [--quick]

Writes DIR/criticism_td.json (every case, its outcome, the findings and the rates) and
prints the rates: the cause named right (effect cases), "none" on the null cases, a
wrong cause named (all cases). The cases are ``_td_cases.CASES`` (testsim impact,
burst and random tests of fixed and free–free chains, acceleration measured, noise not
given), each simulated with ``--seeds`` seeds; --quick: the first two cases, one seed.
The FRFEstimate is passed to criticize (its freqs and kind; an exponential response
window it records is a known setting; its error shape and sampling interval enter the
models, ``bayesdsm.criticism.error_shape``) except for the case ``exponential_window``,
where only H is passed: the window is then unknown.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from _td_cases import CASES, outcome, rates, td_case

import bayesdsm as bd


def run_case(i: int, seed: int) -> tuple:
    """One case of CASES with one seed: (case, critique, row)."""
    effect, test, system, expected = CASES[i]
    case = td_case(effect, test, system, expected, seed=1000 * seed + i)
    est = case.estimate
    t, cpu = time.perf_counter(), time.process_time()
    if effect == "exponential_window":  # the window not told: H alone
        crit = bd.criticize(est.H, est.freqs, kind=est.kind, seed=seed)
    else:
        crit = bd.criticize(est, seed=seed)
    named = next((f for f in crit.findings if f.effect == crit.cause), None)
    if named is None:  # "none": the best reliable finding, for the table
        named = next((f for f in crit.findings if f.reliable), None)
    row = {
        "case": i,
        "seed": seed,
        "effect": effect,
        "test": test,
        "system": system,
        "expected": expected,
        "cause": crit.cause,
        "outcome": outcome(case, crit),
        "base_adequate": bool(crit.adequacy.adequate),
        "noise_model": crit.checks.get("noise_model"),
        "naming_rule": crit.checks.get("naming_rule"),
        "top_effect": None if named is None else named.effect,
        "top_delta_elpd": float("nan") if named is None else named.delta_elpd,
        "top_se": float("nan") if named is None else named.delta_elpd_se,
        "seconds": time.perf_counter() - t,
        "cpu_seconds": time.process_time() - cpu,
        "truth": case.truth,
        "findings": [
            {
                "effect": f.effect,
                "location": [int(x) for x in f.location],
                "delta_elpd": f.delta_elpd,
                "se": f.delta_elpd_se,
                "comparison": f.comparison,
                "pareto_k_max": f.pareto_k_max,
                "reliable": f.reliable,
                "adequate": f.adequate,
                "estimate": f.estimate,
            }
            for f in crit.findings
        ],
    }
    return case, crit, row


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--seeds", type=int, default=1)
    ap.add_argument("--cases", type=int, nargs="*", help="indices into CASES (default: all)")
    args = ap.parse_args(argv)
    idx = range(2) if args.quick else (args.cases or range(len(CASES)))
    seeds = range(1) if args.quick else range(args.seeds)
    results, rows = [], []
    args.out.mkdir(parents=True, exist_ok=True)
    for s in seeds:
        for i in idx:
            case, crit, row = run_case(i, s)
            results.append((case, crit))
            rows.append(row)
            print(
                f"{row['effect']:20s} {row['test']:7s} {row['system']:6s} -> {row['cause']:28s} "
                f"{row['outcome']:6s} [{row['top_effect']} {row['top_delta_elpd']:.4g} ± "
                f"{row['top_se']:.3g}; rule {row['naming_rule']}; noise {row['noise_model']}] "
                f"cpu {row['cpu_seconds']:.0f}s",
                flush=True,
            )
            out = {"rates": rates(results), "cases": rows}  # written after every case
            (args.out / "criticism_td.json").write_text(json.dumps(out, indent=1, default=float))
    print(json.dumps(out["rates"], indent=1))
    return out


if __name__ == "__main__":
    main()
