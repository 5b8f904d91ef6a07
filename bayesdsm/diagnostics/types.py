"""Result types of :func:`bayesdsm.diagnose`: :class:`Flag` and :class:`Diagnosis`."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["FLAG_KINDS", "Flag", "Diagnosis", "describe_noise"]

#: Every flag kind :func:`diagnose` can raise.
FLAG_KINDS = (
    "below_noise_floor",
    "negative_damping",
    "non_reciprocal",
    "incompleteness",
    "weak_mode",
    "conjugated",
)


@dataclass(frozen=True)
class Flag:
    """One finding of :func:`diagnose`.

    Attributes
    ----------
    kind : str
        One of :data:`FLAG_KINDS`.
    message : str
        What it means, in one sentence, and what to do.
    band : tuple of float or None
        ``(f_lo, f_hi)`` in Hz where it applies, or ``None`` for the whole record.
    dofs : tuple of int
        Measured dofs (0-based indices of ``H``'s rows/columns) that carry it.
    """

    kind: str
    message: str
    band: tuple[float, float] | None
    dofs: tuple[int, ...]


@dataclass(frozen=True, eq=False)
class Diagnosis:
    """Singular-value diagnostics of an FRF matrix (see :func:`diagnose`).

    Attributes
    ----------
    freqs : ndarray, shape (n_freq,)
        Lines in Hz.
    singular_values : ndarray, shape (n_freq, n)
        Singular values of the receptance ``H`` (m/N), descending on every line.
    dsm_singular_values : ndarray, shape (n_freq, n)
        Singular values of the dynamic stiffness ``S = H⁻¹`` (N/m), descending
        (``1/σ`` of ``H`` in reverse order; ``inf`` on singular lines).
    condition : ndarray, shape (n_freq,)
        ``σ_max / σ_min`` of ``H`` (``inf`` on singular lines).
    noise_floor : ndarray, shape (n_freq,), or None
        Expected spectral norm of the noise matrix on each line (m/N): a singular value
        below it is noise. ``None`` when the noise could not be estimated.
    noise_std : ndarray, shape (n_freq, n, n), or None
        Absolute complex standard deviation of each element of the receptance used.
    noise_level : float or None
        Relative noise level ``r`` (given or estimated) when the relative model was used.
    noise_model : str
        ``"given"``, or the model estimated from the data: ``"relative"`` or
        ``"absolute"`` (see :func:`estimate_noise`).
    limiting_frequency : float or None
        Lowest anti-resonance of the smallest singular value (Hz): above it the measured
        dofs cannot represent the structure with constant M and K. ``None`` if none.
    ill_conditioned : bool
        The smallest singular value is below the noise floor somewhere.
    flags : list of Flag
        Findings, in the order of :data:`FLAG_KINDS`.
    """

    freqs: np.ndarray
    singular_values: np.ndarray
    dsm_singular_values: np.ndarray
    condition: np.ndarray
    noise_floor: np.ndarray | None
    noise_std: np.ndarray | None
    noise_level: float | None
    noise_model: str
    limiting_frequency: float | None
    ill_conditioned: bool
    flags: list[Flag]

    def kinds(self) -> tuple[str, ...]:
        """The distinct flag kinds raised, in the order of :data:`FLAG_KINDS`."""
        raised = {fl.kind for fl in self.flags}
        return tuple(k for k in FLAG_KINDS if k in raised)

    def report(self) -> str:
        """A short plain-text report for a test engineer."""
        n = self.singular_values.shape[1]
        lines = [
            f"{n} dofs, {self.freqs.size} lines, {self.freqs[0]:g}-{self.freqs[-1]:g} Hz",
            f"condition number: median {np.median(self.condition):.3g}, "
            f"max {np.max(self.condition):.3g}",
        ]
        lines.append(describe_noise(self.noise_model, self.noise_level, self.noise_std))
        if self.limiting_frequency is not None:
            lines.append(f"limiting frequency (incomplete model): {self.limiting_frequency:.4g} Hz")
        lines.append(f"ill-conditioned: {'yes' if self.ill_conditioned else 'no'}")
        if not self.flags:
            lines.append("no flags")
        for fl in self.flags:
            band = "" if fl.band is None else f" [{fl.band[0]:.4g}-{fl.band[1]:.4g} Hz]"
            dofs = f" dofs {list(fl.dofs)}" if fl.dofs else ""
            lines.append(f"- {fl.kind}{band}{dofs}: {fl.message}")
        return "\n".join(lines)


def describe_noise(model: str, level: float | None, std: np.ndarray | None) -> str:
    """One report line describing the noise used."""
    how = "given" if model == "given" else f"estimated from the data, {model} model"
    if level is not None:
        return f"noise ({how}): {100 * level:.3g} % of |H|"
    if std is None:
        return "noise: too few lines to estimate it"
    return f"noise ({how}): absolute, median sd {np.median(std):.3g} (receptance units)"
