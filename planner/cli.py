"""Command line entry point: ``planner <subcommand> ...`` (also ``python -m planner``).

Each subcommand lives in its own module under :mod:`planner.commands` and provides
``add_arguments(parser)`` and ``run(args) -> int``. Errors derived from
:class:`planner.errors.PlannerError` (and ``OSError`` on files) are printed as one line on
stderr with exit code 2, without a traceback. SIGTERM takes the same clean path as Ctrl-C
(temporary outputs removed, earlier outputs left as they were), exit code 143.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import signal
import sys
from collections.abc import Iterator, Sequence

from planner.errors import PlannerError

#: subcommand name -> (module under planner.commands, one-line help)
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "urdf": ("urdf", "generate a URDF from a DH table (TOML)"),
    "plan": ("plan", "plan a time-optimal, smooth trajectory through N waypoints"),
    "animate": ("animate", "export a planned trajectory as a self-contained Meshcat HTML file"),
    "simulate": ("simulate", "simulate a trajectory CSV under computed-torque control"),
    "export": ("export", "convert a trajectory CSV to a ROS 2 JointTrajectory (YAML or JSON)"),
    "pareto": ("pareto", "plan the Pareto front of time, energy and smoothness, and its knee"),
    "batch": ("batch", "plan many task files (locally or on a Dask cluster), one summary"),
}


def package_version() -> str:
    """The installed distribution's version (importlib.metadata), else ``planner.__version__``
    (a checkout on ``PYTHONPATH``)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("planner")
    except PackageNotFoundError:
        from planner import __version__

        return __version__


class Terminated(KeyboardInterrupt):
    """Raised in the main thread on SIGTERM, so that it unwinds like Ctrl-C (``finally`` and
    ``except BaseException`` clean-ups run: no temporary output is left behind)."""


#: The process that installed the handler (forked workers inherit it and must not raise).
_HANDLER_PID: int | None = None


def _raise_terminated(signum: int, frame: object) -> None:
    if os.getpid() != _HANDLER_PID:
        # a forked worker (multiprocessing pool): die of SIGTERM as it would without us
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        os.kill(os.getpid(), signal.SIGTERM)
        return
    # further SIGTERMs while cleaning up are ignored: the clean-up must finish
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    raise Terminated()


@contextlib.contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """Within the block, SIGTERM raises :class:`Terminated` (a ``KeyboardInterrupt``).

    Used by :func:`main` and the scripts; a no-op outside the main thread.
    """
    global _HANDLER_PID
    _HANDLER_PID = os.getpid()
    try:
        previous = signal.signal(signal.SIGTERM, _raise_terminated)
    except (ValueError, OSError):  # not the main thread (or no signals): leave things alone
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


class _Parser(argparse.ArgumentParser):
    """argparse parser whose usage errors are one line and exit 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    """Build the top-level parser with every available subcommand."""
    parser = _Parser(
        prog="planner",
        description="Time-optimal, smooth joint trajectories for industrial robots "
        "(also python -m planner).",
    )
    parser.add_argument(
        "--version", action="version", version=f"planner {package_version()}",
        help="print the package version and exit",
    )  # fmt: skip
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
    from planner._machine import keep_freed_memory

    keep_freed_memory()  # every command plans or checks with many array temporaries
    try:
        with sigterm_as_interrupt():
            return int(args._run(args) or 0)
    except Terminated:
        print(f"planner {args.command}: terminated", file=sys.stderr)
        return 143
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
