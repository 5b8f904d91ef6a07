"""The damping models as one registry: blocks, regression basis, ``L(ω)``, factors φ(ω).

A model's damping is a list of *blocks*, each a stack of ``count`` real symmetric
``n × n`` matrices that enter the dynamic stiffness linearly,

    S(s) = K + s²M + Σ_blocks Σ_p φ_block,p(s, ω) · X_block,p,   s = σ + jω,

with ``φ = 1`` (K), ``s²`` (M), ``s`` (C), ``j`` (D) and ``jω^p`` (``L_coef[p]``). With
``σ = 0`` (no exponential window) ``φ_M = −ω²`` and ``φ_C = jω``, and
``L(ω) = Imag S(ω)`` is ``ωC``, ``D``, ``ωC + D`` or ``Σ_p L_coef[p] ω^p``: the DSM
regression basis of each model is ``Imag φ`` of its blocks.

Convention: ``exp(+jωt)``, receptance ``H = S⁻¹``, ω in rad/s; ``L`` PSD when passive.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["DampingModel", "MODELS", "get", "of_blocks", "phi", "project", "psd_project", "N_PSD_LINES"]

#: Lines on which the poly model's ``L(ω)`` must be PSD (the linear models: the band ends).
N_PSD_LINES = 16

#: Field of :class:`bayesdsm.types.DSMResult` holding each block.
_FIELD = {"K": "K", "M": "M", "C": "C", "D": "D", "L_coef": "coef"}


def phi(name: str, count: int, s: np.ndarray, w: np.ndarray) -> list[np.ndarray]:
    """Factors ``∂S/∂X`` of a block's matrices, one complex ``(n_freq,)`` array each.

    Parameters
    ----------
    name : {"K", "M", "C", "D", "L_coef"}
        Block name.
    count : int
        Matrices in the block (``order + 1`` for ``L_coef``).
    s : ndarray, shape (n_freq,), complex
        Laplace variable ``σ + jω`` of each line.
    w : ndarray, shape (n_freq,)
        Circular frequencies (rad/s).
    """
    if name == "K":
        return [np.ones_like(w, dtype=complex)]
    if name == "M":
        return [s**2]
    if name == "C":
        return [s]
    if name == "D":
        return [1j * np.ones_like(w)]
    return [1j * w**p for p in range(count)]


def _sym(a: np.ndarray) -> np.ndarray:
    return 0.5 * (a + np.swapaxes(a, -1, -2))


def psd_project(a: np.ndarray) -> np.ndarray:
    """``a`` if it is positive definite, else its projection onto the PSD cone.

    A matrix that is already positive definite is returned unchanged, however badly
    conditioned (two close points give a mass or damping matrix of condition number
    1e5 and more; clipping its small eigenvalues to a relative floor would replace a
    start by a different system). Only eigenvalues below ``1e-9 × max|λ|`` are raised
    to that floor (positive, so a projected M stays definite).
    """
    a = _sym(a)
    lam, U = np.linalg.eigh(a)
    floor = 1e-9 * max(float(np.abs(lam).max()), 1e-300)
    if lam[0] >= floor:
        return a
    return (U * np.clip(lam, floor, None)) @ U.T


@dataclass(frozen=True)
class DampingModel:
    """One damping model of :data:`MODELS`.

    Attributes
    ----------
    name : str
        ``"viscous"``, ``"structural"``, ``"viscous+structural"`` or ``"poly"``.
    names : tuple of str
        Its block names, in parameter order.
    """

    name: str
    names: tuple[str, ...]

    @property
    def poly(self) -> bool:
        """Whether the model has a polynomial order (``L_coef``)."""
        return self.names == ("L_coef",)

    def blocks(self, order: int | None) -> list[tuple[str, int]]:
        """Damping blocks as ``(name, count)``: count matrices per block."""
        return [(b, int(order) + 1 if b == "L_coef" else 1) for b in self.names]

    def basis(self, w: np.ndarray, order: int | None) -> np.ndarray:
        """DSM regression basis of ``L(ω)``, shape ``(n_freq, P)``.

        Columns: viscous ``[ω]``; structural ``[1]``; viscous+structural ``[ω, 1]``;
        poly ``[1, ω, …, ω^order]``.
        """
        if self.poly:
            return w[:, None] ** np.arange(int(order) + 1)[None, :]
        cols = []
        for b, _ in self.blocks(order):
            cols.append(w if b == "C" else np.ones_like(w))
        return np.stack(cols, axis=1)

    def L(self, mats: dict[str, np.ndarray], w: np.ndarray) -> np.ndarray:
        """``L(ω)`` of a batch of parameter sets, shape ``(W, n_freq, n, n)``.

        ``mats``: ``C``, ``D`` of shape ``(W, n, n)``, ``L_coef`` ``(W, P, n, n)``.
        """
        if self.poly:
            powers = w[:, None] ** np.arange(mats["L_coef"].shape[1])[None, :]
            return np.einsum("kp,wpij->wkij", powers, mats["L_coef"])
        ref = mats[self.names[0]]
        L = np.zeros((ref.shape[0], w.size, *ref.shape[1:]))
        if "C" in self.names:
            L = L + w[None, :, None, None] * mats["C"][:, None]
        if "D" in self.names:
            L = L + mats["D"][:, None]
        return L

    def net(self, mats: dict[str, np.ndarray], w: np.ndarray) -> float:
        """Mean over the band of the trace of ``L(ω)`` of ONE parameter set (N/m)."""
        total = 0.0
        if "C" in mats:
            total += float(np.trace(mats["C"])) * float(np.mean(w))
        if "D" in mats:
            total += float(np.trace(mats["D"]))
        if "L_coef" in mats:
            powers = np.mean(w[:, None] ** np.arange(mats["L_coef"].shape[0]), axis=0)
            total += float(np.einsum("p,pii->", powers, mats["L_coef"]))
        return total

    def psd_lines(self, w: np.ndarray) -> np.ndarray:
        """Circular frequencies on which ``L(ω)`` must be PSD (prior support)."""
        return np.linspace(w[0], w[-1], N_PSD_LINES) if self.poly else w[[0, -1]]

    def fields(self, result: object) -> dict[str, np.ndarray]:
        """The damping blocks' matrices of a DSM result (``DSMResult`` or its dict)."""
        get = result.get if isinstance(result, dict) else lambda k: getattr(result, k)
        return {b: get(_FIELD[b]) for b in self.names}

    def from_coefficients(self, B: np.ndarray) -> dict[str, np.ndarray]:
        """DSM fields (``C``, ``D``, ``coef``) of regression coefficients ``(..., P, n, n)``."""
        if self.poly:
            return {"coef": B}
        return {_FIELD[b]: B[..., i, :, :] for i, b in enumerate(self.names)}

    def stacked(self, fields: dict[str, np.ndarray]) -> np.ndarray:
        """Inverse of :meth:`from_coefficients`: coefficients ``(P, n, n)``."""
        if self.poly:
            return fields["coef"]
        return np.stack([fields[_FIELD[b]] for b in self.names])


#: The damping models by name.
MODELS = {
    "viscous": DampingModel("viscous", ("C",)),
    "structural": DampingModel("structural", ("D",)),
    "viscous+structural": DampingModel("viscous+structural", ("C", "D")),
    "poly": DampingModel("poly", ("L_coef",)),
}


def get(name: str) -> DampingModel:
    """The registered model ``name`` (``ValueError`` naming the choices otherwise)."""
    if name not in MODELS:
        raise ValueError(f"damping model must be one of {tuple(MODELS)}; received {name!r}")
    return MODELS[name]


def of_blocks(blocks) -> DampingModel:
    """The model whose damping blocks are among ``blocks`` (``(name, count)`` pairs)."""
    names = tuple(b for b, _ in blocks if b not in ("K", "M"))
    return next(m for m in MODELS.values() if m.names == names)


def project(mats: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Project symmetric matrices into the prior's support (M PD; C, D, L_coef[0] PSD)."""
    out = {name: _sym(np.asarray(a, dtype=float)) for name, a in mats.items()}
    for name in ("M", "C", "D"):
        if name in out:
            out[name] = psd_project(out[name])
    if "L_coef" in out:
        out["L_coef"][0] = psd_project(out["L_coef"][0])
    return out
