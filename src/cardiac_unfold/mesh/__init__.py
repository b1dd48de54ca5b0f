"""The mesh type, reading/writing, checks and repairs, topology."""

from cardiac_unfold.mesh.core import Mesh
from cardiac_unfold.mesh.io import CardiacUnfoldWarning, read_mesh, write_atomic, write_mesh

__all__ = ["Mesh", "read_mesh", "write_mesh", "write_atomic", "CardiacUnfoldWarning"]
