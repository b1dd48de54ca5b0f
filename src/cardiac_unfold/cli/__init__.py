"""Command-line interface: thin. Parses arguments, calls the library, and turns library errors into
one ``error: ...`` line with exit code 2. Each command lives in its own module with
``add_parser(subparsers)`` and ``run(args) -> int``.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import warnings

from cardiac_unfold import __version__
from cardiac_unfold.errors import CardiacUnfoldError

#: command modules, in the order they appear in ``--help``
COMMANDS = (
    "info", "phantom", "prepare", "la", "lv", "locate", "metrics", "validate_shapes",
    "project_image", "gaps", "import_carto", "catheter", "import_ensite", "serve", "replay",
    "batch", "group",
)

EPILOG = """\
examples:
  cardiac-unfold phantom la_open -o la.vtp          # an LA phantom opened at the MV and veins
  cardiac-unfold info la.vtp                        # counts, area, boundary loops, arrays
  cardiac-unfold la la.vtp -o la_unfold.vtp         # flatten onto a square (uv in mm)
  cardiac-unfold locate la_unfold.vtp --xyz tips.csv -o tips_uv.csv
  cardiac-unfold metrics la_unfold.vtp -o la_metrics/      # distortion, regions, rings: JSON/PNG/HTML
  cardiac-unfold lv lv.vtp --rv rv.vtp -o lv_bullseye.vtp --png bullseye.png
  cardiac-unfold project-image la.vtp lge.nii.gz -o la_de.vtp --json la_de.json   # DE-MRI scar
  cardiac-unfold gaps la_unfold.vtp --json gaps.json --png gaps.png   # gaps in the PV rings
  cardiac-unfold import-carto Export_Study-1/ -o carto/   # CARTO 3 maps -> .vtp, points/traces -> CSV
  cardiac-unfold catheter la_unfold.vtp --positions carto/positions.csv -o tips.csv --png tips.png
  cardiac-unfold batch manifest.csv -o cohort/ --jobs 2   # many cases: local processes or Dask
  cardiac-unfold group cohort/ --array scar -o cohort_maps/   # cohort mean / SD / frequency maps

All 3D coordinates are millimetres. Run 'cardiac-unfold CMD --help' for each command.
"""


class _Parser(argparse.ArgumentParser):
    """argparse whose errors follow the contract: one 'error:' line, exit 2."""

    def error(self, message):  # noqa: D401
        self.exit(2, f"error: {message} (see '{self.prog} --help')\n")


def build_parser(only: tuple[str, ...] | None = None) -> argparse.ArgumentParser:
    """The full parser, or with ``only`` the parser of just those command modules.

    Each command module imports the library it drives, so building every subparser costs the
    imports of every command (phantoms, figures, the live server...). ``main`` builds only the
    command that was asked for; ``--help`` without a command builds them all."""
    p = _Parser(
        prog="cardiac-unfold",
        description="Flatten cardiac chambers into 2D maps: LA unfold onto a square or disc "
        "(Karim et al. 2014) and the LV AHA bull's-eye (Ma et al. 2012).",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--version", action="version", version=f"cardiac-unfold {__version__}")
    sub = p.add_subparsers(dest="command", metavar="CMD", parser_class=_Parser)
    for name in COMMANDS if only is None else [c for c in COMMANDS if c in only]:
        mod = importlib.import_module(f"cardiac_unfold.cli.{name}")
        sp = mod.add_parser(sub)
        sp.set_defaults(_run=mod.run)
    return p


def _requested_command(argv: list[str]) -> str | None:
    """The command module named by the first word of ``argv`` that is not an option, if any."""
    for word in argv:
        if word.startswith("-"):
            if word in ("-h", "--help", "--version"):
                return None
            continue
        name = word.replace("-", "_")
        return name if name in COMMANDS else None
    return None


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    command = _requested_command(argv)
    parser = build_parser(only=(command,) if command else None)
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        parser.print_help()
        return 0
    # Warnings are held back and printed as 'warning: ...' lines once the command has succeeded,
    # so that a failing run prints exactly one line: its 'error: ...'.
    held: list[str] = []
    old = warnings.showwarning

    def hold(message, category, filename, lineno, file=None, line=None):
        held.append(" ".join(str(message).split()))

    warnings.showwarning = hold
    try:
        rc = int(args._run(args) or 0)
    except CardiacUnfoldError as exc:
        print(f"error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    except OSError as exc:  # the file system refused (permissions, a folder, a full disk)
        where = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
        print(f"error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130
    finally:
        warnings.showwarning = old
    for msg in held:
        print(f"warning: {msg}", file=sys.stderr)
    return rc
