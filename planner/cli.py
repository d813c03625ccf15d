"""Command line entry point: ``planner <subcommand> ...`` (also ``python -m planner``).

Each subcommand lives in its own module under :mod:`planner.commands` and provides
``add_arguments(parser)`` and ``run(args) -> int``. Errors derived from
:class:`planner.errors.PlannerError` (and ``OSError`` on files) are printed as one line on
stderr with exit code 2, without a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from planner.errors import PlannerError

#: subcommand name -> (module under planner.commands, one-line help)
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "urdf": ("urdf", "generate a URDF from a DH table (TOML)"),
    "plan": ("plan", "plan a time-optimal 3-5-3 trajectory for a robot"),
    "animate": ("animate", "export a planned trajectory as a self-contained Meshcat HTML file"),
    "simulate": ("simulate", "simulate a trajectory CSV under computed-torque control"),
    "batch": ("batch", "plan many task files (locally or on a Dask cluster), one summary"),
}


class _Parser(argparse.ArgumentParser):
    """argparse parser whose usage errors are one line and exit 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    """Build the top-level parser with every available subcommand."""
    parser = _Parser(prog="planner", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for name, (module, help_text) in SUBCOMMANDS.items():
        try:
            mod = importlib.import_module(f"planner.commands.{module}")
        except ModuleNotFoundError as exc:
            if exc.name == f"planner.commands.{module}":
                continue  # subcommand not implemented in this build
            raise
        p = sub.add_parser(name, help=help_text, description=help_text)
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return the exit code."""
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
    except KeyboardInterrupt:
        print("planner: interrupted", file=sys.stderr)
        return 130
    try:
        return int(args._run(args) or 0)
    except PlannerError as exc:
        print(f"planner {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except (OSError, ValueError) as exc:
        print(f"planner {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except (RecursionError, MemoryError) as exc:  # last resort: absurd input, still one line
        print(
            f"planner {args.command}: error: input too large or too deeply nested "
            f"({type(exc).__name__})",
            file=sys.stderr,
        )
        return 2
    except KeyboardInterrupt:
        print(f"planner {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
