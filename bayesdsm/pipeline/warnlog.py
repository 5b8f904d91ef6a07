"""Warnings collected once per distinct message, with their counts (the command line's notes)."""

from __future__ import annotations

import warnings
from collections import Counter
from collections.abc import Iterator, Sequence
from contextlib import contextmanager

__all__ = ["counted", "recorded"]


def counted(messages: Sequence[str | tuple[str, str]]) -> list[str]:
    """Each distinct message once, in first-seen order, with ``(×n)`` when repeated.

    Parameters
    ----------
    messages : sequence of str or (str, str)
        Messages, or ``(source, message)`` pairs (e.g. the step of a chain that raised
        it): a message raised by several sources is listed once, prefixed by all of them
        (``"dsm, identify: <message> (×2)"``).

    Returns
    -------
    list of str
    """
    pairs = [(None, m) if isinstance(m, str) else (str(m[0]), str(m[1])) for m in messages]
    counts = Counter(m for _, m in pairs)
    sources: dict[str, list[str]] = {}
    for src, m in pairs:
        seen = sources.setdefault(m, [])
        if src is not None and src not in seen:
            seen.append(src)
    out = []
    for m, srcs in sources.items():
        text = f"{', '.join(srcs)}: {m}" if srcs else m
        out.append(text if counts[m] == 1 else f"{text} (×{counts[m]})")
    return out


@contextmanager
def recorded() -> Iterator[list[str]]:
    """Record every warning raised inside the block; yield the list of their messages.

    The list is filled when the block exits (also when it raises).
    """
    messages: list[str] = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            yield messages
        finally:
            messages += [str(w.message) for w in caught]
