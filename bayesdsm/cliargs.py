"""Argument types of the command line, with every bad value reported at once.

argparse stops at the first value its ``type=`` function refuses. The types here do not
raise: a bad value becomes a :class:`Bad` holding the reason, :func:`collect_errors`
gathers all of them after parsing, and :func:`bayesdsm.cli.main` reports them in one
error line (``argument --band: …; argument --seed: …``), exit status 2.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

__all__ = [
    "EXIT_CODES",
    "one_line",
    "Bad",
    "lenient",
    "collect_errors",
    "positive_float",
    "nonnegative_int",
    "frequency",
    "point",
]


#: Exit status of ``bayesdsm`` (see :mod:`bayesdsm.cli`).
EXIT_CODES = {
    0: "the main result exists (identify: and its model check passed)",
    1: "identify: input could not be read, assembled or fitted (nothing written)",
    2: "usage error, or a bad input file of diagnose / advise / criticize",
    3: "identify: a requested analysis step failed (the rest is written)",
    4: "identify: the result is not credible, its model check failed (all is written; "
    "the report says why and what to do)",
}


def one_line(exc: BaseException) -> str:
    """An exception's message on one line."""
    return " ".join(str(exc).split()) or type(exc).__name__


@dataclass(frozen=True)
class Bad:
    """A refused command-line value and why."""

    text: str
    reason: str


def lenient(fn: Callable[[str], object]) -> Callable[[str], object]:
    """``fn`` with its ``ArgumentTypeError`` turned into a :class:`Bad` value."""

    def wrapped(text: str) -> object:
        try:
            return fn(text)
        except argparse.ArgumentTypeError as exc:
            return Bad(text, str(exc))

    wrapped.__name__ = getattr(fn, "__name__", "value")
    return wrapped


def collect_errors(args: argparse.Namespace) -> list[str]:
    """One message per option holding a :class:`Bad` value, in the namespace's order."""
    out = []
    for dest, val in vars(args).items():
        for item in _flat(val):
            if isinstance(item, Bad):
                flag = dest if dest in ("files", "file") else "--" + dest.replace("_", "-")
                out.append(f"argument {flag}: {item.reason}")
    return out


def _flat(val: object) -> list:
    """The values of an option: nested lists (an ``append`` of ``nargs``) flattened."""
    if isinstance(val, (list, tuple)):
        return [item for v in val for item in _flat(v)]
    return [val]


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected a number; received {text!r}") from exc


@lenient
def positive_float(text: str) -> float:
    """A finite number > 0."""
    val = _number(text)
    if not np.isfinite(val) or val <= 0:
        raise argparse.ArgumentTypeError(f"expected a finite number > 0; received {text!r}")
    return val


@lenient
def nonnegative_int(text: str) -> int:
    """An integer >= 0."""
    try:
        val = int(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected an integer; received {text!r}") from exc
    if val < 0:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0; received {text!r}")
    return val


@lenient
def frequency(text: str) -> float:
    """A finite frequency >= 0 Hz."""
    try:
        val = float(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected a frequency in Hz; received {text!r}") from exc
    if not np.isfinite(val) or val < 0:
        raise argparse.ArgumentTypeError(f"expected a finite frequency >= 0; received {text!r}")
    return val


@lenient
def point(text: str) -> int | str:
    """A point id ``3``, a reversed point ``-3``, or a dof ``3:+Z`` / ``3:-Z``."""
    from .io.records import dof

    body = text[1:] if text.startswith("-") else text
    if body.isdigit():
        return int(text)
    try:
        dof(text, "--points")
    except (TypeError, ValueError) as exc:
        raise argparse.ArgumentTypeError(
            f"expected a point id (3), a reversed point (-3) or a dof (3:+Z, 3:-Z); received {text!r}"
        ) from exc
    return text
