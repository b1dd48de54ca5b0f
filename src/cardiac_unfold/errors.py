"""One exception hierarchy for everything a user can cause.

The CLI turns any :class:`CardiacUnfoldError` into a single ``error: ...`` line on stderr and exit
code 2. Anything else is a bug and keeps its traceback.
"""

from __future__ import annotations


class CardiacUnfoldError(Exception):
    """Base class: bad input, bad option or unsupported topology (CLI exit code 2)."""


class InputFileError(CardiacUnfoldError):
    """A file could not be read: missing, truncated, not a mesh, unsupported suffix."""


class MeshError(CardiacUnfoldError):
    """Mesh arrays are malformed: shapes, dtypes, NaN/inf, out-of-range indices, empty."""


class TopologyError(CardiacUnfoldError):
    """The mesh is well formed but its topology is unsupported (non-manifold, no boundary...)."""


class OptionError(CardiacUnfoldError):
    """An option value is out of range or inconsistent with the input."""


class LandmarkError(CardiacUnfoldError):
    """A landmark (valve, vein, RV insertion) could not be found or is inconsistent."""


class MissingDependencyError(CardiacUnfoldError):
    """An optional dependency is needed; the message names the extra to install."""


def require(module: str, extra: str, purpose: str):
    """Import an optional dependency or raise a :class:`MissingDependencyError` naming the extra.

    Parameters
    ----------
    module : str
        Importable module name, e.g. ``"matplotlib.pyplot"``.
    extra : str
        The package extra that provides it, e.g. ``"render"``.
    purpose : str
        What it is needed for, used in the message.
    """
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError as exc:  # pragma: no cover - exercised with monkeypatch in tests
        raise MissingDependencyError(
            f"{purpose} needs the optional package '{module.split('.')[0]}': "
            f"pip install 'cardiac-unfold[{extra}]'"
        ) from exc
