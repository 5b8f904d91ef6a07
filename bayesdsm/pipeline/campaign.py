"""A test campaign in one call: the identify chain on every file group × point set.

What ``bayesdsm identify`` does with several ``--group`` or ``--points``, callable from
Python. :func:`plan` makes one :class:`~.identify_run.IdentifyOptions` per job (its own
output folder ``<out>/<label>`` and seed), :func:`run` runs them with
:func:`bayesdsm._executor.run_tasks`, serially or on any executor (a Dask client
included), and writes ``summary.md`` and ``summary.json`` next to the job folders;
:func:`connect` opens the executor of ``--workers N`` or ``--scheduler ADDRESS``.
Nothing here prints.

Seeds: job ``k`` (group-major order) is seeded by child ``k`` of
``numpy.random.SeedSequence(seed)``, reduced to one integer (:func:`job_seed`) that the
summary records: ``bayesdsm identify <group> --points <points> --seed <that integer>``
repeats the job alone, bit for bit. Each job runs with one BLAS thread, so its bits
depend on neither the executor nor the number of workers.
"""

from __future__ import annotations

import dataclasses
import json
import re
import time
import traceback
from collections.abc import Sequence
from contextlib import AbstractContextManager, contextmanager, nullcontext
from pathlib import Path

import numpy as np

from .._executor import as_executor, local_cluster, run_tasks
from . import identify_run
from .identify_run import IdentifyOptions

__all__ = ["plan", "run", "connect", "job_seed", "labels", "INSTALL_HINT"]

#: How to get the optional Dask dependency.
INSTALL_HINT = "pip install 'bayesdsm[distributed]'"


def job_seed(seed: int, k: int) -> int:
    """The integer seed of job ``k``: 64 bits drawn from child ``k`` of ``SeedSequence(seed)``.

    Child ``k`` does not depend on how many jobs there are, so adding a point set or a
    group leaves the seeds of the jobs before it unchanged.
    """
    child = np.random.SeedSequence(seed, spawn_key=(k,))  # == SeedSequence(seed).spawn(n)[k]
    return int(child.generate_state(1, np.uint64)[0])


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9.+-]+", "_", text).strip("._") or "x"


def _group_name(group: Sequence[str | Path]) -> str:
    first = Path(group[0]).resolve()
    return first.name if first.is_dir() else first.parent.name


def labels(groups: Sequence[Sequence[str | Path]], point_sets: Sequence[Sequence[object]]) -> list[str]:
    """Folder names of the jobs, group-major: ``<group folder name>__<points joined by '-'>``.

    The group folder is the group's first entry when that is a folder, else the folder
    holding it. Characters other than letters, digits, ``.``, ``+`` and ``-`` become
    ``_``; a name met again gets ``__2``, ``__3``, ...
    """
    out: list[str] = []
    for g in groups:
        for p in point_sets:
            base = f"{_slug(_group_name(g))}__{_slug('-'.join(str(x) for x in p))}"
            label, n = base, 1
            while label in out:
                n += 1
                label = f"{base}__{n}"
            out.append(label)
    return out


def plan(
    options: object,
    groups: Sequence[Sequence[str | Path]],
    point_sets: Sequence[Sequence[int | str]],
) -> list[IdentifyOptions]:
    """One :class:`IdentifyOptions` per job: every group × point set, group-major.

    Parameters
    ----------
    options : IdentifyOptions or object
        Shared options, or any object with their attributes (e.g. parsed arguments);
        its ``files`` and ``points`` are not used, its ``out`` is the campaign folder
        and its ``seed`` the root of the jobs' seeds.
    groups : sequence of sequence of path
        File groups (files or folders), each read as the ``files`` of one run.
    point_sets : sequence of sequence of int or str
        Point ids or dofs of each square matrix.

    Returns
    -------
    list of IdentifyOptions
        Job ``k`` writes to ``<out>/<labels()[k]>`` with seed ``job_seed(seed, k)``;
        its files and folder as absolute paths (the workers' working directory may
        differ).

    Raises
    ------
    ValueError, TypeError
        For no groups or point sets, an empty one, or bad shared options.
    """
    for name, seqs in (("groups", groups), ("point_sets", point_sets)):
        if (
            isinstance(seqs, (str, Path))
            or not seqs
            or any(isinstance(s, (str, Path)) or len(s) == 0 for s in seqs)
        ):
            raise ValueError(f"{name} must be a non-empty list of non-empty lists; received {seqs!r}")
    base = identify_run.IdentifyOptions(
        **{fd.name: getattr(options, fd.name) for fd in dataclasses.fields(IdentifyOptions)}
    )
    base = identify_run._options(base)  # noqa: SLF001 - the chain's own checks, before any work
    out = Path(base.out).resolve()
    jobs = []
    for k, label in enumerate(labels(groups, point_sets)):
        g, p = groups[k // len(point_sets)], point_sets[k % len(point_sets)]
        jobs.append(
            dataclasses.replace(
                base,
                files=[Path(f).resolve() for f in g],
                points=list(p),
                out=out / label,
                seed=job_seed(base.seed, k),
            )
        )
    return jobs


def connect(workers: int | None = None, scheduler: str | None = None) -> AbstractContextManager:
    """The executor of ``--workers N`` / ``--scheduler ADDRESS``, as a context manager.

    Neither: ``None`` (serial). ``workers``: a ``dask.distributed.Client`` of a new local
    cluster of single-threaded worker processes (:func:`bayesdsm._executor.local_cluster`),
    closed on exit. ``scheduler``: a client of the running cluster at that address (the
    cluster is left running).

    Raises
    ------
    ValueError
        For both, or ``workers`` < 1.
    ImportError
        If ``dask.distributed`` is not installed (the message says how to install it),
        before anything starts.
    """
    if workers is not None and scheduler is not None:
        raise ValueError("give workers or scheduler, not both")
    if workers is None and scheduler is None:
        return nullcontext(None)
    if workers is not None and (
        isinstance(workers, bool) or not isinstance(workers, int) or workers < 1
    ):
        raise ValueError(f"workers must be an int >= 1; received {workers!r}")
    try:
        import distributed  # noqa: F401
    except ImportError as exc:
        raise ImportError(f"Dask is needed for a cluster: {INSTALL_HINT}") from exc
    return local_cluster(workers) if workers is not None else _client(scheduler)


@contextmanager
def _client(address: str):
    from distributed import Client

    with Client(address) as client:
        yield client


def run(
    jobs: Sequence[IdentifyOptions],
    out: str | Path,
    *,
    executor: object = None,
    progress: bool = False,
) -> dict:
    """Run every job; write its folder, then ``summary.md`` and ``summary.json`` in ``out``.

    Parameters
    ----------
    jobs : sequence of IdentifyOptions
        From :func:`plan`.
    out : path
        Campaign folder (made if missing).
    executor : None, concurrent.futures.Executor or dask.distributed.Client
        ``None`` runs the jobs one after the other in this process. A process pool or a
        cluster needs the files and ``out`` at the same paths on the workers. Thread
        pools give the same bits, but the chain's warning capture is not thread-safe:
        use single-threaded workers.
    progress : bool
        Show a progress bar of completed jobs.

    Returns
    -------
    dict
        What ``summary.json`` holds: ``jobs``, one row per job in job order (``index``,
        ``label``, ``files``, ``points``, ``seed``, ``status`` (``"ok"``, the exception's
        type name, or ``"failed step"`` when an analysis step asked for failed),
        ``lines``, ``converged``, ``rhat_max``, ``ess_min`` (``None`` where the posterior
        did not run), ``adequate`` (the job's verdict, ``None`` without a result),
        ``failed_steps``, ``seconds``), and ``failures``: ``index``,
        ``label``, ``status``, ``message`` (and ``traceback`` for an exception) of each
        job not ``"ok"``.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    tasks = [(o,) for o in jobs]

    def lost(i: int, exc: BaseException) -> dict:  # the task or its transport raised
        return _error_row(jobs[i], exc, None)

    rows = run_tasks(
        _job, tasks, as_executor(executor), progress=progress, desc="bayesdsm identify", on_error=lost
    )
    rows = [{"index": k, **r} for k, r in enumerate(rows)]
    failures = [
        {k: r[k] for k in ("index", "label", "status", "message", "traceback") if k in r}
        for r in rows
        if r["status"] != "ok"
    ]
    summary = {"jobs": rows, "failures": failures}
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    (out / "summary.md").write_text(_markdown(summary))
    return summary


def _job(o: IdentifyOptions) -> dict:
    """One job: the chain into its folder; its summary row (never raises)."""
    t0 = time.perf_counter()
    try:
        s = identify_run.run(o)
        row = _row(o, s)
    except Exception as exc:  # noqa: BLE001 - a failed job must not abort the campaign
        return _error_row(o, exc, time.perf_counter() - t0)
    row["seconds"] = time.perf_counter() - t0
    return row


def _head(o: IdentifyOptions) -> dict:
    return {
        "label": Path(o.out).name,
        "files": [str(f) for f in o.files],
        "points": [str(p) for p in o.points],
        "seed": o.seed,
    }


def _row(o: IdentifyOptions, s: dict) -> dict:
    from ..posterior import load

    post = {"converged": None, "rhat_max": None, "ess_min": None}
    if "identify" in s:
        idn = load(Path(o.out) / "identification.nc")
        post = {"converged": idn.converged, "rhat_max": idn.rhat_max, "ess_min": idn.ess_min}
    failed = dict(s["failed"])
    row = {**_head(o), "status": "failed step" if failed else "ok", "lines": s["lines"], **post}
    row["adequate"] = s["verdict"]["adequate"]
    row["failed_steps"] = failed
    if failed:
        row["message"] = "; ".join(f"{k}: {m}" for k, m in failed.items())
    return row


def _error_row(o: IdentifyOptions, exc: BaseException, seconds: float | None) -> dict:
    return {
        **_head(o),
        "status": type(exc).__name__,
        "lines": None,
        "converged": None,
        "rhat_max": None,
        "ess_min": None,
        "adequate": None,
        "failed_steps": {},
        "seconds": seconds,
        "message": str(exc),
        "traceback": "".join(traceback.format_exception(exc)),
    }


def _cell(x: object, fmt: str) -> str:
    return "–" if x is None else fmt.format(x)


def _markdown(s: dict) -> str:
    L = [
        "# bayesdsm identify: campaign",
        "",
        f"{len(s['jobs'])} jobs, {len(s['jobs']) - len(s['failures'])} ok. Each folder holds "
        "the files of one `bayesdsm identify` run; `--seed <seed>` with its group and points "
        "repeats it alone.",
        "",
        "| job | points | lines | status | credible | converged | R-hat max | ESS min | seconds "
        "| seed |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in s["jobs"]:
        L.append(
            f"| `{r['label']}` | {' '.join(r['points'])} | {_cell(r['lines'], '{}')} | "
            f"{r['status']} | {_cell(r.get('adequate'), '{}')} | {_cell(r['converged'], '{}')} | "
            f"{_cell(r['rhat_max'], '{:.4f}')} | "
            f"{_cell(r['ess_min'], '{:.0f}')} | {_cell(r['seconds'], '{:.1f}')} | {r['seed']} |"
        )
    if s["failures"]:
        L += ["", "## Failures", ""]
        L += [f"- `{f['label']}`: {f['status']}: {f['message']}" for f in s["failures"]]
    return "\n".join(L) + "\n"
