"""FRF units: parsing unit labels to SI factors, and accelerance ↔ mobility ↔ receptance.

Convention ``exp(+jωt)``: ``H_mobility = jω H_receptance`` and
``H_accelerance = (jω)² H_receptance = −ω² H_receptance``.
"""

from __future__ import annotations

import re

import numpy as np

from .. import _validate as v

__all__ = ["G", "convert_kind", "frf_unit"]

#: Standard gravity (m/s²), by definition (CGPM 1901).
G = 9.80665
LBF = 4.4482216152605  # N, exact from the pound-mass and G

# numerator unit -> (factor to SI, kind)
_NUMERATOR = {
    "g": (G, "accelerance"),
    "m/s^2": (1.0, "accelerance"),
    "mm/s^2": (1e-3, "accelerance"),
    "in/s^2": (0.0254, "accelerance"),
    "m/s": (1.0, "mobility"),
    "mm/s": (1e-3, "mobility"),
    "in/s": (0.0254, "mobility"),
    "m": (1.0, "receptance"),
    "mm": (1e-3, "receptance"),
    "um": (1e-6, "receptance"),
    "in": (0.0254, "receptance"),
}
_DENOMINATOR = {"n": 1.0, "kn": 1e3, "lbf": LBF}
#: Testlab "Y axis quantity" -> kind.
QUANTITY_KIND = {
    "accelerationoverforce": "accelerance",
    "velocityoverforce": "mobility",
    "displacementoverforce": "receptance",
}


def frf_unit(label: str) -> tuple[float, str]:
    """Parse an FRF unit label such as ``"g/N"`` or ``"(m/s²)/N"``.

    Returns
    -------
    factor : float
        Multiply values in ``label`` by this to get SI ((m/s²)/N, (m/s)/N or m/N).
    kind : str
        ``"accelerance"``, ``"mobility"`` or ``"receptance"``.

    Raises
    ------
    ValueError
        If the label is not one of the supported response/force unit pairs.
    """
    text = str(label).strip().replace(" ", "").replace("²", "^2").replace("µ", "u").replace("μ", "u")
    text = re.sub(r"s2\b", "s^2", text).replace("(", "").replace(")", "")
    num, sep, den = text.rpartition("/")
    if not sep or num.lower() not in {k.lower() for k in _NUMERATOR} or den.lower() not in _DENOMINATOR:
        raise ValueError(
            f"FRF unit must be a response unit over a force unit, one of "
            f"{sorted(_NUMERATOR)} over {sorted(_DENOMINATOR)}; received {label!r}"
        )
    factor, kind = next(val for k, val in _NUMERATOR.items() if k.lower() == num.lower())
    return factor / _DENOMINATOR[den.lower()], kind


def convert_kind(H: object, freqs: object, from_kind: str, to_kind: str) -> np.ndarray:
    """Convert an FRF between receptance, mobility and accelerance.

    Parameters
    ----------
    H : array_like, complex, shape (n_freq, ...)
        FRF values, frequency on the first axis, in SI units of ``from_kind``.
    freqs : array_like, shape (n_freq,)
        Hz, > 0.
    from_kind : {"receptance", "mobility", "accelerance"}
        Kind of ``H``.
    to_kind : {"receptance", "mobility", "accelerance"}
        Kind wanted.

    Returns
    -------
    ndarray, complex, shape of ``H``
        ``H · (jω)^(p_to − p_from)`` with p = 0, 1, 2 for receptance, mobility,
        accelerance and ω = 2πf.
    """
    v.choice("from_kind", from_kind, v.KINDS)
    v.choice("to_kind", to_kind, v.KINDS)
    arr = np.asarray(H)
    if not np.iscomplexobj(arr):
        raise TypeError(f"H must be complex; received dtype {arr.dtype}")
    if arr.ndim < 1:
        raise ValueError(f"H must have frequency on its first axis; received shape {arr.shape}")
    f = v.freqs(freqs, arr.shape[0])
    p = v.KIND_POWER[to_kind] - v.KIND_POWER[from_kind]
    factor = (1j * v.omega(f)) ** p
    return arr * factor.reshape((-1,) + (1,) * (arr.ndim - 1))
