"""Functions and methods of the planner package over a line budget, and files over a size budget.

Prints one line per function (``lines  path:line  name``, longest first) and per file; counts
the whole definition (decorators excluded, docstring included). Issue 20's budgets: no function
over 120 lines, no file over about 600.

    python scripts/long_functions.py                 # functions > 120 lines, files > 600
    python scripts/long_functions.py --lines 100 --file-lines 500
"""

from __future__ import annotations

import argparse
import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _walk(node: ast.AST, prefix: str, rel: str, budget: int, out: list) -> None:
    for child in ast.iter_child_nodes(node):
        if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
            n = child.end_lineno - child.lineno + 1
            name = prefix + child.name
            if n > budget:
                out.append((n, f"{rel}:{child.lineno}", name))
            _walk(child, name + ".", rel, budget, out)
        elif isinstance(child, ast.ClassDef):
            _walk(child, prefix + child.name + ".", rel, budget, out)


def long_functions(package: Path, budget: int) -> list[tuple[int, str, str]]:
    """``(lines, "path:line", qualified name)`` of every function longer than ``budget``."""
    out: list[tuple[int, str, str]] = []
    for path in sorted(package.rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        _walk(tree, "", path.relative_to(ROOT).as_posix(), budget, out)
    return sorted(out, key=lambda r: (-r[0], r[1]))


def long_files(package: Path, budget: int) -> list[tuple[int, str]]:
    """``(lines, path)`` of every module longer than ``budget`` lines."""
    rows = []
    for path in sorted(package.rglob("*.py")):
        n = len(path.read_text(encoding="utf-8").splitlines())
        if n > budget:
            rows.append((n, path.relative_to(ROOT).as_posix()))
    return sorted(rows, reverse=True)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__.splitlines()[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    ap.add_argument("--lines", type=int, default=120, help="function budget (lines)")
    ap.add_argument("--file-lines", type=int, default=600, help="file budget (lines)")
    args = ap.parse_args(argv)
    package = ROOT / "planner"
    funcs = long_functions(package, args.lines)
    print(f"{len(funcs)} function(s) over {args.lines} lines:")
    for n, where, name in funcs:
        print(f"  {n:4d}  {where}  {name}")
    files = long_files(package, args.file_lines)
    print(f"{len(files)} file(s) over {args.file_lines} lines:")
    for n, path in files:
        print(f"  {n:5d}  {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
