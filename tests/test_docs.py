"""Every command in the docs runs as written.

Convention for ``README.md`` and ``docs/*.md`` (see docs/index.md, "Writing docs"):

* A fenced block labelled ``python`` is executed: each block in a fresh namespace, in this
  process, with the repository root as working directory and matplotlib's Agg backend.
* A fenced block labelled ``bash`` is run with ``bash -e`` in a fresh temporary folder in which
  the repository's top-level folders (``robots``, ``scripts``, ``docs``, ``tests``, ...) are
  linked, so that relative paths resolve and outputs (``out/...``) land in the temporary folder.
* An HTML comment on the line before the fence changes that:
  ``<!-- skip-test -->`` (not run: a signature, a sketch with placeholders), or
  ``<!-- covered-by: tests/test_xxx.py -->`` (too long to run here: the named test file, or
  ``tests/test_xxx.py::test_name``, covers it; several targets are separated by commas). The
  test checks that each target exists AND runs the block's commands: for every ``planner SUB``,
  ``python scripts/X.py`` or ``pip ...`` command of the block, one of the targets names the
  subcommand (quoted, ``"SUB"``), the script (``X.py``) or ``"pip"`` and its subcommand, and
  every long option the command uses (``--out``...).
* Blocks in any other language (``toml``, ``text``, none) are not run, but a block without a
  language whose lines look like shell commands (``planner ...``, ``python ...``) is an error:
  label it ``bash`` (and mark it if it must not run) or ``text``.
"""

from __future__ import annotations

import linecache
import os
import re
import shlex
import signal
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from planner._io import REPO_ROOT

DOC_FILES = sorted((REPO_ROOT / "docs").glob("*.md")) + [REPO_ROOT / "README.md"]

_FENCE = re.compile(r"^(?P<indent>\s*)(?P<ticks>`{3,}|~{3,})\s*(?P<lang>[\w+-]*)[^`]*$")
_SKIP = re.compile(r"<!--\s*skip-test\s*-->")
_COVERED = re.compile(r"<!--\s*covered-by:\s*(?P<target>[^>]+?)\s*-->")
_COMMAND_WORDS = ("planner ", "python ", "python3 ", "pip ", "pytest", "bash ", "./scripts/")
#: per block (s); the whole file stays well under 90 s
_BLOCK_TIMEOUT = 60
#: commands never run from the docs, even unmarked: they change the environment or re-enter the
#: test suite. A block holding one must carry a skip-test or covered-by marker.
_NEVER_RUN = re.compile(
    r"\bpip3?\s+install\b|\bpython3?\s+-m\s+pip\b|\bpytest\b|\bsudo\b|\bapt(-get)?\b"
)


@dataclass(frozen=True)
class Block:
    """One fenced code block of a Markdown file."""

    path: Path
    line: int  # 1-based line of the opening fence
    lang: str
    code: str
    marker: str | None  # None, "skip" or "covered"
    target: str | None  # the covered-by target

    @property
    def id(self) -> str:
        try:
            where = self.path.relative_to(REPO_ROOT)
        except ValueError:  # a sample file outside the repository (the parser's own tests)
            where = self.path
        return f"{where}:{self.line}"

    @property
    def targets(self) -> list[str]:
        """The covered-by targets (comma separated)."""
        return [t.strip() for t in (self.target or "").split(",") if t.strip()]


def parse_blocks(path: Path) -> list[Block]:
    """All fenced blocks of ``path`` with the marker comment that precedes each (if any)."""
    lines = path.read_text(encoding="utf-8").splitlines()
    blocks: list[Block] = []
    i = 0
    while i < len(lines):
        m = _FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        ticks, lang = m.group("ticks"), m.group("lang").lower()
        start = i
        body: list[str] = []
        i += 1
        while i < len(lines) and not re.match(rf"^\s*{re.escape(ticks)}\s*$", lines[i]):
            body.append(lines[i])
            i += 1
        i += 1  # past the closing fence
        indent = len(m.group("indent"))
        code = "\n".join(ln[indent:] if ln[:indent].strip() == "" else ln for ln in body)
        # the marker: the nearest non-blank line above the fence
        k = start - 1
        while k >= 0 and not lines[k].strip():
            k -= 1
        above = lines[k] if k >= 0 else ""
        marker = target = None
        if _SKIP.search(above):
            marker = "skip"
        elif mc := _COVERED.search(above):
            marker, target = "covered", mc.group("target")
        blocks.append(Block(path, start + 1, lang, code + "\n", marker, target))
    return blocks


ALL_BLOCKS = [b for f in DOC_FILES if f.exists() for b in parse_blocks(f)]
PY_BLOCKS = [b for b in ALL_BLOCKS if b.lang in ("python", "py")]
SH_BLOCKS = [b for b in ALL_BLOCKS if b.lang in ("bash", "sh", "shell")]


def _ids(blocks: list[Block]) -> list[str]:
    return [b.id for b in blocks]


def _handle_marker(block: Block) -> None:
    if block.marker == "skip":
        pytest.skip("marked <!-- skip-test -->")
    if block.marker == "covered":
        _check_covered_target(block)
        pytest.skip(f"covered by {block.target}")


def shell_commands(code: str) -> list[list[str]]:
    """The commands of a shell block as token lists: continuation lines joined, comments
    dropped, split at ``&&``, ``||``, ``;`` and ``|``."""
    cmds: list[list[str]] = []
    for line in code.replace("\\\n", " ").splitlines():
        try:
            tokens = shlex.split(line, comments=True)
        except ValueError:  # unbalanced quotes: not a command line
            continue
        cur: list[str] = []
        for tok in [*tokens, ";"]:
            if tok in ("&&", "||", ";", "|"):
                if cur:
                    cmds.append(cur)
                cur = []
            else:
                cur.append(tok)
    return cmds


def command_needles(cmd: list[str]) -> list[str]:
    """Regular expressions a test that runs ``cmd`` must contain (empty: not checked).

    ``planner SUB`` / ``python -m planner SUB``: ``"SUB"`` quoted; ``python scripts/X.py``:
    ``X.py``; ``pip SUB``: ``"pip"`` and ``"SUB"``; plus every long option used.
    """
    words = list(cmd)
    if words[:1] in (["python"], ["python3"]) and words[1:3] == ["-m", "planner"]:
        words = ["planner", *words[3:]]
    if words[:1] in (["python"], ["python3"]) and words[1:3] == ["-m", "pip"]:
        words = ["pip", *words[3:]]
    needles: list[str] = []
    if words[0] == "planner" and len(words) > 1:
        needles.append(rf"[\"']{re.escape(words[1])}[\"']")
        rest = words[2:]
    elif words[0] in ("python", "python3") and len(words) > 1 and words[1].endswith(".py"):
        needles.append(re.escape(Path(words[1]).name))
        rest = words[2:]
    elif words[0] in ("pip", "pip3") and len(words) > 1:
        needles += [r"[\"']pip[\"']", rf"[\"']{re.escape(words[1])}[\"']"]
        rest = words[2:]
    else:
        return []
    for tok in rest:
        if re.match(r"^--[A-Za-z][\w-]*", tok):
            opt = tok.split("=", 1)[0]
            needles.append(rf"{re.escape(opt)}(?![\w-])")
    return needles


def _check_covered_target(block: Block) -> None:
    assert block.targets, f"{block.id}: covered-by without a target"
    texts = []
    for target in block.targets:
        file_part, _, name = target.partition("::")
        p = REPO_ROOT / file_part
        assert p.is_file(), f"{block.id}: covered-by target {file_part} does not exist"
        text = p.read_text(encoding="utf-8")
        if name:
            assert re.search(rf"^\s*def {re.escape(name)}\(", text, re.M), (
                f"{block.id}: {file_part} has no test named {name}"
            )
        texts.append(text)
    if block.lang not in ("bash", "sh", "shell"):
        return
    for cmd in shell_commands(block.code):
        for needle in command_needles(cmd):
            assert any(re.search(needle, t) for t in texts), (
                f"{block.id}: no covered-by target ({', '.join(block.targets)}) runs "
                f"`{shlex.join(cmd)}`: none contains {needle!r}"
            )


# ---------------------------------------------------------------------------------- python
@pytest.mark.parametrize("block", PY_BLOCKS, ids=_ids(PY_BLOCKS))
def test_python_block_runs(block: Block, monkeypatch):
    _handle_marker(block)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    monkeypatch.chdir(REPO_ROOT)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    namespace = {"__name__": "__doc_example__"}
    # register the block's text so that a failing example's traceback shows its lines
    linecache.cache[block.id] = (len(block.code), None, block.code.splitlines(True), block.id)
    code = compile(block.code, block.id, "exec")
    try:
        exec(code, namespace)  # noqa: S102 - the documented example is the test
    finally:
        plt.close("all")


# ---------------------------------------------------------------------------------- bash
_LINKED = ("robots", "scripts", "docs", "tests", "planner", "pyproject.toml", "README.md")


@pytest.fixture
def sandbox(tmp_path: Path) -> Path:
    """A temporary working folder that looks like the repository root (links, no copies)."""
    for name in _LINKED:
        src = REPO_ROOT / name
        if src.exists():
            (tmp_path / name).symlink_to(src, target_is_directory=src.is_dir())
    return tmp_path


@pytest.mark.parametrize("block", SH_BLOCKS, ids=_ids(SH_BLOCKS))
def test_bash_block_runs(block: Block, sandbox: Path):
    _handle_marker(block)
    if m := _NEVER_RUN.search(block.code):
        pytest.fail(
            f"{block.id}: {m.group(0)!r} is never run from the docs; put "
            "<!-- covered-by: tests/test_xxx.py --> or <!-- skip-test --> before the block"
        )
    env = dict(os.environ, MPLBACKEND="Agg", PYTHONDONTWRITEBYTECODE="1")
    # `python` and `planner` resolve to this interpreter's environment, and import the checkout
    # under test (the `planner` console script would otherwise import the installed copy)
    env["PATH"] = os.pathsep.join([str(Path(sys.executable).parent), env.get("PATH", "")])
    env["PYTHONPATH"] = os.pathsep.join(
        [str(REPO_ROOT), *([env["PYTHONPATH"]] if env.get("PYTHONPATH") else [])]
    )
    proc = subprocess.Popen(
        ["bash", "-e", "-o", "pipefail", "-c", block.code],
        cwd=sandbox,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # its own process group: a timeout ends every child too
    )
    try:
        out, err = proc.communicate(timeout=_BLOCK_TIMEOUT)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        pytest.fail(
            f"{block.id}: still running after {_BLOCK_TIMEOUT} s; too long for the docs test: "
            "mark it <!-- covered-by: tests/test_xxx.py -->"
        )
    r = subprocess.CompletedProcess(proc.args, proc.returncode, out, err)
    assert r.returncode == 0, (
        f"{block.id}: exit {r.returncode}\n--- command\n{block.code}--- stdout\n"
        f"{r.stdout[-2000:]}\n--- stderr\n{r.stderr[-4000:]}"
    )


# ---------------------------------------------------------------------------------- markers
def test_covered_by_targets_exist():
    covered = [b for b in ALL_BLOCKS if b.marker == "covered"]
    for b in covered:
        _check_covered_target(b)


def test_command_blocks_are_labelled():
    """A block that holds commands must say so (``bash``), so that it is run or marked."""
    offenders = []
    for b in ALL_BLOCKS:
        if b.lang:
            continue
        lines = [ln.strip() for ln in b.code.splitlines() if ln.strip()]
        if lines and any(ln.startswith(_COMMAND_WORDS) for ln in lines):
            offenders.append(f"{b.id}: {lines[0][:60]}")
    assert not offenders, (
        "unlabelled blocks with commands (label them ```bash, and add <!-- skip-test --> or "
        "<!-- covered-by: tests/... --> if they must not run here, or ```text):\n"
        + "\n".join(offenders)
    )


def test_markers_only_before_runnable_blocks():
    """A marker in front of a block that would not run anyway is a mistake (wrong language)."""
    bad = [b.id for b in ALL_BLOCKS if b.marker and b.lang not in ("python", "py", "bash", "sh")]
    assert not bad, f"markers before non-runnable blocks: {bad}"


_LINK = re.compile(r"\[[^\]]*\]\((?P<target>[^)\s]+)\)")


def _slug(heading: str) -> str:
    """GitHub's anchor of a Markdown heading."""
    h = re.sub(r"[`*_]", lambda m: "_" if m.group(0) == "_" else "", heading.strip().lower())
    h = re.sub(r"[^\w\- ]", "", h)
    return h.replace(" ", "-")


def _anchors(path: Path) -> set[str]:
    text = re.sub(r"```.*?```", "", path.read_text(encoding="utf-8"), flags=re.S)
    return {_slug(m.group(1)) for m in re.finditer(r"^#+\s+(.*)$", text, re.M)}


def test_relative_links_resolve():
    """Every relative link of the docs points to a file that exists (and to a heading)."""
    broken = []
    for f in DOC_FILES:
        if not f.exists():
            continue
        text = re.sub(r"```.*?```", "", f.read_text(encoding="utf-8"), flags=re.S)
        for m in _LINK.finditer(text):
            target = m.group("target")
            if re.match(r"^[a-z]+:", target):  # http:, https:, mailto:
                continue
            file_part, _, anchor = target.partition("#")
            dest = (f.parent / file_part).resolve() if file_part else f
            if not dest.exists():
                broken.append(f"{f.relative_to(REPO_ROOT)}: {target} (no such file)")
            elif anchor and dest.suffix == ".md" and anchor not in _anchors(dest):
                broken.append(f"{f.relative_to(REPO_ROOT)}: {target} (no such heading)")
    assert not broken, "broken links:\n" + "\n".join(broken)


def test_index_links_every_page_and_readme_links_the_docs():
    index = REPO_ROOT / "docs" / "index.md"
    text = index.read_text(encoding="utf-8")
    pages = sorted(p.name for p in (REPO_ROOT / "docs").glob("*.md") if p.name != "index.md")
    missing = [p for p in pages if f"]({p})" not in text]
    assert not missing, f"docs/index.md does not link {missing}"
    for required in (
        "kinematics",
        "method",
        "optimizers",
        "visualization",
        "reproduction",
        "api",
        "performance",
        "limitations",
        "architecture",
    ):
        assert (REPO_ROOT / "docs" / f"{required}.md").exists(), f"docs/{required}.md is missing"
    assert "](pipeline.png)" in text and (REPO_ROOT / "docs" / "pipeline.png").exists()
    readme = (REPO_ROOT / "README.md").read_text(encoding="utf-8")
    assert "docs/index.md" in readme, "README.md must link the docs (docs/index.md)"


def test_parser_on_a_sample(tmp_path: Path):
    """The block parser itself: languages, markers, indentation, tildes."""
    md = tmp_path / "sample.md"
    md.write_text(
        "text\n\n```python\nx = 1\n```\n\n<!-- skip-test -->\n```bash\nexit 1\n```\n"
        "<!-- covered-by: tests/test_docs.py::test_parser_on_a_sample -->\n\n```bash\nsleep 99\n"
        "```\n\n1. item\n\n   ```python\n   y = 2\n   ```\n~~~\nplanner plan\n~~~\n",
        encoding="utf-8",
    )
    bl = parse_blocks(md)
    assert [(b.lang, b.marker) for b in bl] == [
        ("python", None),
        ("bash", "skip"),
        ("bash", "covered"),
        ("python", None),
        ("", None),
    ]
    assert bl[2].target == "tests/test_docs.py::test_parser_on_a_sample"
    assert bl[3].code == "y = 2\n" and bl[0].line == 3
    _check_covered_target(bl[2])


def test_inventory(capsys):
    """Print which blocks run, which are skipped or covered (shown with ``pytest -s``)."""
    rows = [
        f"{b.id:32s} {b.lang or '-':7s} "
        f"{'run' if b.marker is None else b.marker + (' ' + b.target if b.target else '')}"
        for b in ALL_BLOCKS
        if b.lang in ("python", "py", "bash", "sh", "shell")
    ]
    with capsys.disabled():
        print("\ndoc blocks:\n  " + "\n  ".join(rows))
    assert any(b.marker is None for b in PY_BLOCKS), "no python example runs at all"


def test_covered_by_checks_that_the_target_runs_the_command(tmp_path: Path):
    """A covered-by target must run the block's commands (subcommand or script, long options)."""
    md = tmp_path / "sample.md"
    md.write_text(
        "<!-- covered-by: tests/test_outputs.py -->\n```bash\n"
        "planner plan --out out/x \\\n    --force   # a comment\n```\n\n"
        "<!-- covered-by: tests/test_outputs.py, tests/test_export.py -->\n```bash\n"
        "planner export --trajectory t.csv --robot ur5 -o t.yaml && ls\n```\n\n"
        "<!-- covered-by: tests/test_outputs.py -->\n```bash\nplanner frobnicate --zzz\n```\n\n"
        "<!-- covered-by: tests/test_export.py -->\n```bash\nplanner plan --no-such-option\n```\n",
        encoding="utf-8",
    )
    ok1, ok2, bad_sub, bad_opt = parse_blocks(md)
    assert ok2.targets == ["tests/test_outputs.py", "tests/test_export.py"]
    assert shell_commands(ok1.code) == [["planner", "plan", "--out", "out/x", "--force"]]
    _check_covered_target(ok1)
    _check_covered_target(ok2)
    with pytest.raises(AssertionError, match="frobnicate"):
        _check_covered_target(bad_sub)
    with pytest.raises(AssertionError, match="no-such-option"):
        _check_covered_target(bad_opt)
