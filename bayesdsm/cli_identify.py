"""The ``bayesdsm identify`` subcommand: its arguments and what it prints.

Part of :mod:`bayesdsm.cli` (exit codes: :data:`bayesdsm.cli.EXIT_CODES`); the work is
done by :mod:`bayesdsm.pipeline.identify_run` (one job) and
:mod:`bayesdsm.pipeline.campaign` (several point sets or file groups).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from . import _validate as v
from . import cliargs
from .cliargs import EXIT_CODES
from .cliargs import one_line as _one_line
from .pipeline import identify_run

_positive_float = cliargs.positive_float
_nonnegative_int = cliargs.nonnegative_int


_band = cliargs.frequency


def _identify_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "identify",
        help="read measured FRF files, assemble the square FRF matrix of --points and identify C",
        description=(
            "Run the chain on measured files: read (Testlab ASCII, UFF 58, bayesdsm netCDF; "
            "units and direction signs applied explicitly), assemble the square matrix of "
            "--points (reciprocity only with --reciprocity), diagnose, identify the damping "
            "(deterministic DSM always; the Bayesian posterior and the criticism unless "
            "skipped), and write a markdown report, plots, JSON and netCDF to --out. "
            "Several --group and/or --points: one job per group x point set, each in "
            "--out/<group folder>__<points>/, with summary.md and summary.json in --out; "
            "job k seeded by child k of SeedSequence(--seed). The band fitted is --band, or "
            "by default the lines below the dof set's limiting frequency (diagnose), where "
            "constant K and M can represent the structure; the report opens with the "
            "verdict of the model check and what to do. Exit status: 0 when the result "
            "exists and its model check passed; 1 if reading, assembling or the DSM failed "
            "or, with several jobs, if any job failed or lost an analysis step it was asked "
            "for (after writing the other jobs and the summary, which lists it); 2 for a "
            "usage error, or Dask missing for --workers or --scheduler; 3 if a requested "
            "step failed (the rest is written); 4 if the result is not credible (its model "
            "check failed; everything is written, the report says why)."
        ),
        epilog="exit status: " + "; ".join(f"{k} {t}" for k, t in EXIT_CODES.items()),
    )
    p.add_argument("files", nargs="*", type=Path, help="FRF files or folders (or --group)")
    p.add_argument(
        "--points",
        nargs="+",
        action="append",
        type=cliargs.point,
        required=True,
        help="point ids (3) or dofs (3:+Z) of the square matrix, in order; repeat --points "
        "for several point sets. Reverse a sensor's direction with a minus: -3, or the "
        "opposite signed axis of the one measured (3:-Z when the files give 3:+Z); its row "
        "and column of H change sign and the dof is reported as 3:-Z",
    )
    p.add_argument("--out", required=True, type=Path, help="output directory")
    p.add_argument(
        "--reciprocity",
        action="store_true",
        help="fill unmeasured H(i,j) from H(j,i) (an assumption: off by default)",
    )
    p.add_argument(
        "--band",
        nargs=2,
        type=_band,
        metavar=("F_LO", "F_HI"),
        default=None,
        help="fit only the lines in [F_LO, F_HI] Hz (default: the lines below the dof set's "
        "limiting frequency, from diagnose; an explicit band is checked like any other)",
    )
    p.add_argument(
        "--duplicates",
        choices=("error", "first"),
        default="error",
        help="an element measured twice: stop (default) or use the first file",
    )
    p.add_argument(
        "--damping",
        choices=identify_run.DAMPING,
        default="viscous",
        help="damping model (default viscous)",
    )
    p.add_argument("--seed", type=_nonnegative_int, default=0, help="sampler seed (default 0)")
    p.add_argument(
        "--skip",
        nargs="+",
        choices=identify_run.OPTIONAL_STEPS,
        default=[],
        help="analysis steps not to run (e.g. the slow identify)",
    )
    p.add_argument(
        "--kind",
        choices=v.KINDS,
        default=None,
        help="convert H to this kind (default: the files' own kind)",
    )
    p.add_argument(
        "--window-tau",
        type=_positive_float,
        default=None,
        metavar="TAU_S",
        help="known exponential-window time constant of the test (s), for the criticism",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument(
        "--group",
        nargs="+",
        action="append",
        type=Path,
        metavar="FILE",
        help="a file group (files or folders) instead of FILES; repeat for several",
    )
    where = p.add_mutually_exclusive_group()
    where.add_argument(
        "--workers",
        type=_positive_int,
        metavar="N",
        help="run several jobs on a new local Dask cluster of N processes (needs bayesdsm[distributed])",
    )
    where.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run several jobs on the running Dask cluster at ADDRESS, e.g. tcp://host:8786",
    )
    p.set_defaults(func=cmd_identify)


def _positive_int(text: str) -> int:
    val = _nonnegative_int(text)
    if val < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1; received {text!r}")
    return val


def cmd_identify_many(args: argparse.Namespace, groups: list[list[Path]]) -> int:
    """Every group x point set, each into its own folder, and a summary; print the rows."""
    from .pipeline import campaign

    try:
        jobs = campaign.plan(args, groups, args.points)
        where = campaign.connect(args.workers, args.scheduler)
    except (ValueError, TypeError, ImportError) as exc:
        print(f"bayesdsm identify: error: {exc}", file=sys.stderr)
        return 2
    try:
        with where as executor:
            s = campaign.run(jobs, args.out, executor=executor, progress=not args.quiet)
    except OSError as exc:  # e.g. no scheduler at that address
        print(f"bayesdsm identify: error: {exc}", file=sys.stderr)
        return 1
    for r in s["jobs"]:
        what = f"{r['lines']} lines" if r["status"] == "ok" else f"{r['status']}: {r['message']}"
        print(f"bayesdsm identify: {r['label']}: {what}")
    n_bad = len(s["failures"])
    n_inadequate = sum(r.get("adequate") is False for r in s["jobs"])
    print(
        f"wrote {len(jobs)} job folders, summary.md and summary.json to {args.out}; "
        f"{n_bad} failed, {n_inadequate} not credible (model check failed)"
    )
    return 1 if n_bad else 4 if n_inadequate else 0


def cmd_identify(args: argparse.Namespace) -> int:
    """Run the identify chain with a progress bar; print where the outputs went."""
    from tqdm import tqdm

    if bool(args.files) == bool(args.group):
        print("bayesdsm identify: error: give FILES or --group, exactly one of them", file=sys.stderr)
        return 2
    groups = args.group or [args.files]
    if len(groups) * len(args.points) > 1:
        return cmd_identify_many(args, groups)
    args = argparse.Namespace(**{**vars(args), "files": groups[0], "points": args.points[0]})

    bar = tqdm(
        total=len(identify_run.STEPS),
        desc="bayesdsm identify",
        unit="step",
        file=sys.stderr,
        disable=args.quiet,
        leave=False,
    )
    seen: list[str] = []

    def progress(step: str) -> None:
        if seen:
            bar.update(1)
        seen.append(step)
        bar.set_postfix_str(step)

    try:
        summary = identify_run.run(args, progress)
    except (ValueError, TypeError, OSError) as exc:
        bar.close()
        print(f"bayesdsm identify: error: {_one_line(exc)}", file=sys.stderr)
        return 1
    bar.update(1)
    bar.close()
    n = len(summary["dofs"])
    vd, band = summary["verdict"], summary["band"]
    print(f"bayesdsm identify: {vd['text']}")
    for t in vd["todo"]:
        print(f"bayesdsm identify: to do: {t}")
    if summary["failed"]:
        failed = "; ".join(f"{step} failed: {why}" for step, why in summary["failed"].items())
        print(f"bayesdsm identify: error: {_one_line(failed)}", file=sys.stderr)
    print(
        f"bayesdsm identify: {n} x {n} matrix ({', '.join(summary['dofs'])}), "
        f"{summary['lines']} lines {band['hz'][0]:g}-{band['hz'][1]:g} Hz ({band['source']}); "
        f"ran {', '.join(summary['ran'])}"
    )
    print(f"wrote identify.md, identify.json, frf.nc and {len(summary['plots'])} plots to {args.out}")
    return int(summary["exit_code"])
