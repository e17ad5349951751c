"""The `cosim` command line: one sub-command per job, user mistakes reported in one line."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from cosim import __version__
from cosim.errors import UserError

DEFAULT_MODELICA = Path("modelica")
DEFAULT_FMUS = Path("fmus")


def _build(args: argparse.Namespace) -> int:
    from cosim.toolchain.builder import build_all

    results = build_all(args.modelica, args.out, fmi_version=args.fmi_version, force=args.force, only=args.models or None)
    for result in results:
        state = "built" if result.rebuilt else "up to date"
        print(f"{result.fmu}  ({state}, FMI {args.fmi_version}.0 Co-Simulation)")
    return 0


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="cosim", description=__doc__)
    parser.add_argument("--version", action="version", version=f"cosim {__version__}")
    parser.add_argument("--debug", action="store_true", help="show the Python traceback of an error")
    commands = parser.add_subparsers(dest="command", required=True)

    build = commands.add_parser("build", help="compile the Modelica models into FMI Co-Simulation FMUs")
    build.add_argument("models", nargs="*", help="model names to build (default: every model in --modelica)")
    build.add_argument("--modelica", type=Path, default=DEFAULT_MODELICA, help="folder of .mo files (default: modelica)")
    build.add_argument("--out", type=Path, default=DEFAULT_FMUS, help="folder for the .fmu files (default: fmus)")
    build.add_argument("--fmi-version", type=int, choices=(2, 3), default=2, help="FMI version (default: 2)")
    build.add_argument("--force", action="store_true", help="rebuild even when nothing changed")
    build.set_defaults(handler=_build)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    try:
        return args.handler(args)
    except UserError as error:
        if args.debug:
            raise
        print(f"cosim {args.command}: error: {error}", file=sys.stderr)
        return error.exit_code
    except KeyboardInterrupt:
        if args.debug:
            raise
        print(f"cosim {args.command}: interrupted", file=sys.stderr)
        return 130
