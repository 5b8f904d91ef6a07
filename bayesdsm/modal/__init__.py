"""Modal models: the pole–residue decomposition and the seed's conventional damping."""

from .conventional import conventional_damping, conventional_from_frf
from .decomposition import PoleResidue, pole_residue

__all__ = ["PoleResidue", "conventional_damping", "conventional_from_frf", "pole_residue"]
