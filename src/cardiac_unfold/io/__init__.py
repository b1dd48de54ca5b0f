"""Vendor formats of electroanatomical mapping systems: CARTO 3 (:mod:`.carto`) and EnSite /
Precision DIF (:mod:`.ensite`). Readers only: each returns :class:`~cardiac_unfold.mesh.Mesh`
objects with named point arrays in documented units and plain tables, and raises
:class:`~cardiac_unfold.errors.InputFileError` naming the file and line of anything it cannot read.
"""

from pathlib import Path as _Path

from cardiac_unfold.errors import InputFileError as _InputFileError


def read_input_bytes(path, what: str) -> bytes:
    """The bytes of an input file, or an :class:`InputFileError` saying it is missing or a folder
    (``what`` names the expected kind, e.g. "a CARTO text file")."""
    path = _Path(path)
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise _InputFileError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise _InputFileError(f"{path} is a folder; expected {what}") from None
