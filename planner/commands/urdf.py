"""``planner urdf DH.toml -o OUT.urdf``: generate a URDF from a DH table (TOML)."""

from __future__ import annotations

import argparse
import sys

from planner._io import data_path, prepare_output_file, write_text_atomic

#: Suffixes of an existing file that ``--file`` may overwrite without ``--force``.
URDF_SUFFIXES = (".urdf", ".xml")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``planner urdf``."""
    parser.add_argument(
        "dh",
        type=data_path,
        help="DH table file (TOML, see docs/kinematics.md; robots/... paths also resolve to the "
        "installed data)",
    )
    from planner.commands._common import add_out_file

    add_out_file(parser, "URDF file", "default: print to stdout")
    parser.add_argument(
        "--force",
        action="store_true",
        help="overwrite --file even if it is an existing file that is not .urdf/.xml",
    )


def run(args: argparse.Namespace) -> int:
    """Read the DH table, write the URDF; return 0."""
    if args.output is not None:
        prepare_output_file(args.output, force=args.force, suffixes=URDF_SUFFIXES, what="--file")
    # imported here: yourdfpy (trimesh) takes ~2 s to import, which every other subcommand skips
    from planner.kinematics.dh import load_dh
    from planner.kinematics.urdfgen import dh_to_urdf

    table = load_dh(args.dh)
    text = dh_to_urdf(table)
    if args.output is None:
        sys.stdout.write(text)
    else:
        write_text_atomic(args.output, text)
        print(f"wrote {args.output} ({table.name}: {table.n} joints, {table.convention} DH)")
    return 0
