"""3D↔2D point location and data transfer between a surface and its unfold."""

import os as _os

#: threads for the exact evaluations of the point locators (numpy and numba release the GIL):
#: one number for :mod:`.locate`, :mod:`.planar` and :mod:`._bvh`
THREADS = min(4, _os.cpu_count() or 1)
