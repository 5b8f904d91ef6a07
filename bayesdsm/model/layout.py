"""Parameter layout: symmetric matrices packed as upper triangles into one vector.

A parameter vector ``θ`` of shape ``(..., n_par)`` holds, block after block, the upper
triangles (row-major, ``numpy.triu_indices``) of the sampled symmetric matrices, and
last, where the noise is unknown, ``log s`` (the log of the relative noise level). A
model that adds parameters (a criticism effect) appends them after ``n_par``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Layout", "sym", "tri"]


def sym(t: np.ndarray, n: int) -> np.ndarray:
    """Symmetric matrices ``(..., n, n)`` from upper triangles ``(..., n(n+1)/2)``."""
    iu = np.triu_indices(n)
    out = np.zeros(t.shape[:-1] + (n, n), dtype=t.dtype)
    out[..., iu[0], iu[1]] = t
    out[..., iu[1], iu[0]] = t
    return out


def tri(A: np.ndarray) -> np.ndarray:
    """Upper triangle ``(..., n(n+1)/2)`` of the symmetric part of ``A`` ``(..., n, n)``."""
    iu = np.triu_indices(A.shape[-1])
    return (0.5 * (A + np.swapaxes(A, -1, -2)))[..., iu[0], iu[1]]


@dataclass(frozen=True)
class Layout:
    """Where each symmetric matrix lives in the parameter vector.

    Parameters
    ----------
    n : int
        Matrix size (number of dofs).
    blocks : tuple of (str, int)
        Block names and how many ``n × n`` matrices each holds (``L_coef`` holds
        ``order + 1``; the others one).
    log_scale : bool
        Whether the last parameter is ``log s`` (unknown noise level).
    """

    n: int
    blocks: tuple[tuple[str, int], ...]
    log_scale: bool

    @property
    def n_tri(self) -> int:
        """Number of upper-triangle elements of one matrix."""
        return self.n * (self.n + 1) // 2

    @property
    def n_par(self) -> int:
        """Length of the parameter vector."""
        return self.n_tri * sum(c for _, c in self.blocks) + int(self.log_scale)

    def slices(self) -> dict[str, slice]:
        """Slice of each block in the parameter vector."""
        out, start = {}, 0
        for name, count in self.blocks:
            out[name] = slice(start, start + count * self.n_tri)
            start += count * self.n_tri
        return out

    def unpack(self, theta: np.ndarray) -> dict[str, np.ndarray]:
        """Symmetric matrices from ``θ`` of shape ``(..., n_par)``.

        Returns a dict of arrays ``(..., n, n)`` (``L_coef``: ``(..., order+1, n, n)``)
        and, where sampled, ``"log_scale"`` of shape ``(...)``.
        """
        iu = np.triu_indices(self.n)
        lead = theta.shape[:-1]
        out: dict[str, np.ndarray] = {}
        for (name, count), sl in zip(self.blocks, self.slices().values(), strict=True):
            tri = theta[..., sl].reshape(*lead, count, self.n_tri)
            mat = np.zeros((*lead, count, self.n, self.n))
            mat[..., iu[0], iu[1]] = tri
            mat[..., iu[1], iu[0]] = tri
            out[name] = mat if name == "L_coef" else mat[..., 0, :, :]
        if self.log_scale:
            out["log_scale"] = theta[..., -1]
        return out

    def pack(self, mats: dict[str, np.ndarray], log_scale: float | None = None) -> np.ndarray:
        """Inverse of :meth:`unpack` for one parameter set (matrices are symmetrised)."""
        iu = np.triu_indices(self.n)
        parts = []
        for name, count in self.blocks:
            m = np.asarray(mats[name], dtype=float).reshape(count, self.n, self.n)
            m = 0.5 * (m + np.swapaxes(m, -1, -2))
            parts.append(m[:, iu[0], iu[1]].ravel())
        if self.log_scale:
            parts.append(np.array([0.0 if log_scale is None else float(log_scale)]))
        return np.concatenate(parts)

    def per_block(self, values: dict[str, float]) -> np.ndarray:
        """A vector ``(n_par,)``: ``values[name]`` on each entry of a block, 1 for ``log s``."""
        parts = [np.full(c * self.n_tri, float(values[name])) for name, c in self.blocks]
        if self.log_scale:
            parts.append(np.ones(1))
        return np.concatenate(parts)

    def block_scale(self, theta: np.ndarray) -> np.ndarray:
        """A typical magnitude per parameter: the largest |diagonal| of its matrix.

        Used to put all parameters on comparable scales (unit for ``log s``).
        """
        mats = self.unpack(theta)
        parts = []
        for name, count in self.blocks:
            m = mats[name].reshape(count, self.n, self.n)
            d = np.abs(np.diagonal(m, axis1=-2, axis2=-1)).max(axis=-1)
            d = np.where(d > 0, d, 1.0)
            parts.append(np.repeat(d, self.n_tri))
        if self.log_scale:
            parts.append(np.ones(1))
        return np.concatenate(parts)
