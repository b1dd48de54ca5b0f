"""cardiac-unfold: flatten cardiac chambers into 2D maps.

The package follows the path a case takes: ``mesh`` (type, I/O, checks, topology) →
``prepare`` → ``unfold`` (LA parameterization, LV bull's-eye) → ``mapping`` (3D↔2D location) →
``metrics`` → ``render``. All 3D coordinates are millimetres.
"""

from cardiac_unfold.errors import CardiacUnfoldError
from cardiac_unfold.mesh import Mesh, read_mesh, write_mesh

__version__ = "0.1.0"
__all__ = ["CardiacUnfoldError", "Mesh", "read_mesh", "write_mesh", "__version__"]
