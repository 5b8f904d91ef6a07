"""``read``: one entry point for every supported file format."""

from __future__ import annotations

import os
import re
from collections.abc import Iterable
from pathlib import Path

from .. import _validate as v
from .netcdf import is_netcdf, read_netcdf
from .records import FRFRecord
from .testlab import DIRECTIONS, is_testlab, read_testlab
from .uff import is_uff, read_uff

__all__ = ["read"]

_UFF_EXT = (".uff", ".unv", ".uf")
_NC_EXT = (".nc", ".nc4", ".h5")
_TXT_EXT = (".txt", ".asc", ".tsv", ".dat")


def _natural(path: Path) -> list:
    """Sort key: ``FRF 3-10`` after ``FRF 3-9``."""
    return [int(t) if t.isdigit() else t.lower() for t in re.split(r"(\d+)", path.name)]


def _format(path: Path) -> str:
    ext = path.suffix.lower()
    if is_netcdf(path):
        return "netcdf"
    if ext in _UFF_EXT or is_uff(path):
        return "uff"
    if is_testlab(path):
        return "testlab"
    if ext in _NC_EXT:
        return "netcdf"
    raise ValueError(
        f"path: cannot tell the format of {str(path)!r} (extension {ext or 'none'!r}); supported: "
        f"Testlab ASCII ({', '.join(_TXT_EXT)}), UFF 58 ({', '.join(_UFF_EXT)}), bayesdsm netCDF "
        f"({', '.join(_NC_EXT)})"
    )


def read(
    paths: str | os.PathLike | Iterable[str | os.PathLike],
    *,
    kind: str | None = None,
    directions: str = "global",
) -> list[FRFRecord]:
    """Read FRF records from files of any supported format, by extension and content.

    Parameters
    ----------
    paths : path, or iterable of paths
        Files, or directories (their supported files are read, in natural name order).
        Formats: Simcenter Testlab ASCII export, UFF dataset 58, the package's netCDF.
    kind : {"receptance", "mobility", "accelerance"}, optional
        Convert every record to this kind; default: each file's own.
    directions : {"global", "as_measured"}
        For Testlab files: apply the header's direction signs (default) or not (see
        :func:`read_testlab`). UFF and netCDF values are taken as stored.

    Returns
    -------
    list of FRFRecord
        In the order given (a netCDF matrix contributes one record per measured element).

    Raises
    ------
    ValueError
        For a missing path, an empty directory or an unrecognised format.
    """
    if kind is not None:
        v.choice("kind", kind, v.KINDS)
    v.choice("directions", directions, DIRECTIONS)
    if isinstance(paths, (str, os.PathLike)):
        items = [paths]
    elif isinstance(paths, Iterable):
        items = list(paths)
    else:
        raise TypeError(f"paths must be a path or an iterable of paths; received {paths!r:.80}")
    if not items:
        raise ValueError("paths must name at least one file")
    files: list[Path] = []
    for item in items:
        p = Path(v.path(item, "paths"))
        if p.is_dir():
            found = sorted(
                (
                    q
                    for q in p.iterdir()
                    if q.is_file() and q.suffix.lower() in _UFF_EXT + _NC_EXT + _TXT_EXT
                ),
                key=_natural,
            )
            if not found:
                raise ValueError(f"paths: directory {str(p)!r} holds no supported file")
            files += found
        elif p.is_file():
            files.append(p)
        else:
            raise ValueError(f"paths: no such file or directory {str(p)!r}")
    out: list[FRFRecord] = []
    for p in files:
        fmt = _format(p)
        if fmt == "testlab":
            out.append(read_testlab(p, kind=kind, directions=directions))
            continue
        recs = read_uff(p) if fmt == "uff" else read_netcdf(p).records()
        out += [r.to(kind) for r in recs] if kind is not None else recs
    return out
