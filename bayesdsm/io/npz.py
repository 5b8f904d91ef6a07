"""A bare FRF matrix in a NumPy ``.npz`` file: arrays ``H``, ``freqs`` and optional ``kind``.

The simplest exchange format, for matrices computed in Python (no point ids, no
acquisition metadata): ``numpy.savez(path, H=H, freqs=freqs, kind="mobility")``. Files
with point ids and metadata use the package's netCDF (:func:`read_netcdf`).
"""

from __future__ import annotations

import os
import zipfile
from pathlib import Path

import numpy as np

from .. import _validate as v

__all__ = ["read_npz"]


def read_npz(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray, str]:
    """Read ``H``, ``freqs`` and ``kind`` from an ``.npz`` file.

    Parameters
    ----------
    path : str or os.PathLike
        An ``.npz`` written by :func:`numpy.savez` with arrays ``H`` (complex,
        (n_freq, n_out, n_in)), ``freqs`` (Hz, (n_freq,)) and optionally ``kind`` (a
        string: receptance, mobility or accelerance).

    Returns
    -------
    H : ndarray, shape (n_freq, n_out, n_in)
    freqs : ndarray, shape (n_freq,)
    kind : str
        ``"receptance"`` when the file has no ``kind``.

    Raises
    ------
    ValueError
        If the file does not exist, is not a readable ``.npz`` (pickled objects are
        refused), or lacks ``H`` or ``freqs``. The arrays themselves are checked by the
        functions they are given to.
    """
    p = Path(v.path(path))
    if not p.is_file():
        raise ValueError(f"path: no such file {str(p)!r}")
    try:
        # opened here, so that the file is closed when np.load fails on it
        with open(p, "rb") as fh:
            data = np.load(fh, allow_pickle=False)
            if not isinstance(data, np.lib.npyio.NpzFile):
                raise ValueError("it holds one array (.npy), not named arrays")
            with data:
                files = list(data.files)
                arrays = {k: np.asarray(data[k]) for k in ("H", "freqs", "kind") if k in files}
    except (OSError, EOFError, ValueError, zipfile.BadZipFile) as exc:
        raise ValueError(f"path {p.name!r} is not a readable .npz file: {exc}") from exc
    missing = [k for k in ("H", "freqs") if k not in arrays]
    if missing:
        raise ValueError(f"path {p.name!r} has no array(s) {missing}; found {files}")
    kind = str(arrays["kind"]) if "kind" in arrays else "receptance"
    return arrays["H"], arrays["freqs"], kind
