"""Command line and JSON output shared by the studies (not part of the package).

Every study runs as ``python studies/<name>.py --out DIR [--quick]``; the script's folder is
then on ``sys.path``, so ``from _common import ...`` works (pytest adds it too, see
``pythonpath`` in pyproject.toml).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def study_args(
    doc: str | None,
    argv: list[str] | None,
    *,
    quick_help: str | None = None,
    seed: int | None = None,
) -> argparse.Namespace:
    """Parse ``--out DIR`` (created) and ``--quick`` (and ``--seed`` when ``seed`` is given)."""
    ap = argparse.ArgumentParser(description=(doc or "").strip().splitlines()[0] if doc else None)
    ap.add_argument("--out", type=Path, required=True, help="output folder (created)")
    ap.add_argument("--quick", action="store_true", help=quick_help or "a short run (<= 60 s)")
    if seed is not None:
        ap.add_argument("--seed", type=int, default=seed)
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    return args


def write_json(path: Path, data: object, *, indent: int = 2) -> Path:
    """Write ``data`` as JSON to ``path``; return the path."""
    path.write_text(json.dumps(data, indent=indent))
    return path
