"""Small I/O helpers: robot data paths, safe output folders and files, capped reads.

- :func:`robots_dir` / :func:`robot_data_file`: the robot data (DH tables, URDFs, case and
  example files). In a checkout it is the top-level ``robots/`` folder; after ``pip install``
  it ships inside the package (``planner/robots``) and is found through
  :mod:`importlib.resources`; ``PLANNER_ROBOTS_DIR`` overrides both.
- :func:`prepare_output_dir` / :func:`prepare_output_file`: the checks every command runs on its
  output path BEFORE any work (a folder is replaced whole, so only a new or empty folder or an
  earlier planner output, recognised by its :data:`MARKER_NAME` file, may be replaced;
  ``force`` overrides that one rule and nothing else).
- :func:`atomic_dir`, :func:`atomic_path`, :func:`write_text_atomic`: atomic writes; every
  folder made by :func:`atomic_dir` carries the marker.
- :func:`open_capped`, :func:`read_bytes_capped`, :func:`read_text_capped`: reads that count
  the bytes actually read (pipes, devices and growing files included) and stop at a cap.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import shlex
import shutil
import stat
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

#: The folder that holds the ``planner`` package: the repository root in a checkout (with
#: ``robots/``, ``pyproject.toml``), ``site-packages`` after an install.
REPO_ROOT = Path(__file__).resolve().parent.parent
#: The ``planner`` package folder.
PACKAGE_DIR = Path(__file__).resolve().parent

#: File written into every output folder the planner makes (:func:`atomic_dir`).
MARKER_NAME = ".planner-output"
_MARKER_KEY = 'tool = "planner"'
_MARKER_MAX_BYTES = 64 * 1024


def _installed_robots_dir() -> Path | None:
    """``planner/robots`` of an installed package (via importlib.resources), if it exists."""
    from importlib.resources import files

    try:
        res = files("planner") / "robots"
    except (ModuleNotFoundError, TypeError):  # pragma: no cover - planner always importable
        return None
    # A package installed from a wheel lives on the file system: files() gives a real path.
    if isinstance(res, Path) and res.is_dir():
        return res
    return None


def is_checkout() -> bool:
    """True when the package runs from a source checkout (``pyproject.toml`` beside it)."""
    return (REPO_ROOT / "pyproject.toml").is_file() and (REPO_ROOT / "robots").is_dir()


def robots_dir() -> Path:
    """Folder with the robot data files.

    In order: ``PLANNER_ROBOTS_DIR`` (if set); the data installed with the package
    (``planner/robots``, found through :mod:`importlib.resources`); the top-level ``robots/``
    folder of a source checkout. The folder may not exist (a broken install):
    :func:`robot_data_file` then raises a clear error.
    """
    env = os.environ.get("PLANNER_ROBOTS_DIR")
    if env:
        return Path(env)
    installed = _installed_robots_dir()
    if installed is not None:
        return installed
    return REPO_ROOT / "robots"


def robot_data_file(relative: str) -> Path:
    """The robot data file ``relative`` (e.g. ``"irb2600/paper_case.toml"``) in :func:`robots_dir`.

    Raises:
        DataFileNotFoundError: the file is not there (names the folder and the override).
    """
    from planner.errors import DataFileNotFoundError

    root = robots_dir()
    p = root / relative
    if not p.is_file():
        where = (
            "PLANNER_ROBOTS_DIR" if os.environ.get("PLANNER_ROBOTS_DIR") else "the planner's data"
        )
        raise DataFileNotFoundError(
            f"robot data file {relative} not found in {root} ({where}); reinstall the planner "
            "or set PLANNER_ROBOTS_DIR to a folder that holds it"
        )
    return p


def data_path(arg: str | os.PathLike[str]) -> Path:
    """A path given on the command line; a relative ``robots/...`` path that does not exist in
    the current folder is taken from the planner's robot data (:func:`robots_dir`), so that the
    documented commands (``--waypoints robots/examples/ur5_waypoints.toml``) work from any folder
    after an install. Any other path is returned as given."""
    p = Path(arg)
    if p.is_absolute() or p.exists() or len(p.parts) < 2 or p.parts[0] != "robots":
        return p
    alt = robots_dir().joinpath(*p.parts[1:])
    return alt if alt.exists() else p


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


# --------------------------------------------------------------------------------------------
# Output paths: checked before any work
# --------------------------------------------------------------------------------------------

#: Output folders that :func:`prepare_output_dir` approved with ``force=True`` (resolved paths);
#: :func:`atomic_dir` replaces an unmarked folder only if it is here.
_FORCED: set[Path] = set()


def command_line() -> str:
    """The command being run, for reports and markers (``python -m planner`` as ``planner``)."""
    argv = list(sys.argv) if sys.argv else []
    name = Path(argv[0]).name if argv and argv[0] else "planner"
    if name in ("__main__.py", "planner", "-c", ""):
        return shlex.join(["planner", *argv[1:]])
    if name.endswith(".py"):
        return shlex.join(["python", f"scripts/{name}", *argv[1:]])
    return shlex.join([name, *argv[1:]])


def marker_text(command: str | None = None) -> str:
    """Content of the :data:`MARKER_NAME` file (TOML): tool, version, command."""
    from planner import __version__

    cmd = command_line() if command is None else command
    cmd = cmd.encode("utf-8", "backslashreplace").decode("utf-8")  # undecodable argv bytes
    # a TOML basic string: JSON's escapes are TOML's (DEL is the one JSON leaves raw)
    quoted = json.dumps(cmd, ensure_ascii=False).replace("\x7f", "\\u007f")
    return (
        "# Written by the planner into every output folder it makes. A later planner run may\n"
        "# replace this folder whole: files added here by hand are deleted then.\n"
        f"{_MARKER_KEY}\n"
        f'version = "{__version__}"\n'
        f"command = {quoted}\n"
    )


def is_planner_output(folder: str | os.PathLike[str]) -> bool:
    """True if ``folder`` holds the marker file of a planner output (:data:`MARKER_NAME`)."""
    m = Path(folder) / MARKER_NAME
    try:
        st = m.lstat()
    except OSError:
        return False
    if not stat.S_ISREG(st.st_mode) or st.st_size > _MARKER_MAX_BYTES:
        return False
    try:
        text = m.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        return False
    return _MARKER_KEY in text.splitlines()


def _protected(real: Path) -> str | None:
    """Why ``real`` (a resolved path) may never be replaced, or None."""
    try:
        cwd = Path.cwd().resolve()
    except OSError:  # the working folder was removed
        cwd = None
    if real == Path(real.anchor):
        return "is the file system root"
    if cwd is not None and real == cwd:
        return "is the current folder"
    if cwd is not None and real in cwd.parents:
        return "contains the current folder"
    with contextlib.suppress(RuntimeError, KeyError, OSError):
        home = Path.home().resolve()
        if real == home:
            return "is the home folder"
        if real in home.parents:
            return "contains the home folder"
    if is_checkout() and real == REPO_ROOT:
        return "is the planner's repository"
    if real == PACKAGE_DIR or real in PACKAGE_DIR.parents:
        return "holds the installed planner package"
    if PACKAGE_DIR in real.parents:
        return "is inside the installed planner package"
    if (real / ".git").exists():
        return "is a git repository"
    return None


def _check_parent_writable(real: Path, shown: Path) -> None:
    """Raise InputError unless the folder that will hold ``real`` exists or can be created."""
    from planner.errors import InputError

    anc = real.parent
    while not anc.exists() and anc != anc.parent:
        anc = anc.parent
    if not anc.is_dir():
        raise InputError(f"cannot write {shown}: {anc} is a file, not a folder")
    try:  # a real probe: permissions, read-only file systems, root squash...
        probe = tempfile.mkdtemp(prefix=f".{real.name}.", suffix=".probe", dir=anc)
    except OSError as exc:
        raise InputError(
            f"cannot write {shown}: cannot create anything in {anc} ({exc.strerror})"
        ) from None
    with contextlib.suppress(OSError):
        os.rmdir(probe)


def prepare_output_dir(path: str | os.PathLike[str], force: bool = False) -> Path:
    """Check an output folder BEFORE any work; return it (as given).

    The folder is later replaced whole by :func:`atomic_dir`. Accepted: a path that does not
    exist yet (its parent must be writable), an empty folder, a folder holding an earlier planner
    output (the :data:`MARKER_NAME` file). Refused with a one-line :class:`InputError` (exit 2 on
    the command line): a non-empty folder without the marker (unless ``force``), a file, a
    symbolic link, the current folder or one that contains it, the home folder, the file system
    root, a git repository, the planner's own repository or package folder (``force`` does not
    override these), an unwritable parent.
    """
    from planner.errors import InputError

    p = Path(path)
    if str(path) == "":
        raise InputError("output folder is an empty string; expected a folder name")
    if p.is_symlink():
        raise InputError(
            f"output folder {p} is a symbolic link; give the folder it points to "
            f"({os.path.realpath(p)}) or a new name"
        )
    real = p.resolve()
    why = _protected(real)
    if why is not None:
        hint = (
            "a folder outside it"
            if "package" in why
            else f"a new folder inside it, e.g. {Path(p, 'out')}"
        )
        raise InputError(
            f"output folder {p} {why}; it would be replaced whole: choose {hint} (--force "
            "does not override this)"
        )
    if p.exists():
        if not p.is_dir():
            raise InputError(
                f"output folder {p} is a file, not a folder; choose a new folder name "
                "(the file is left alone)"
            )
        try:
            has_entries = any(os.scandir(p))
        except OSError as exc:
            raise InputError(f"cannot read output folder {p}: {exc.strerror}") from None
        if has_entries and not is_planner_output(p):
            if not force:
                raise InputError(
                    f"output folder {p} is not empty and is not a planner output (no "
                    f"{MARKER_NAME} file); it would be replaced whole: choose a new or empty "
                    "folder, or add --force to replace it"
                )
            _FORCED.add(real)
    _check_parent_writable(real, p)
    return p


def prepare_output_file(
    path: str | os.PathLike[str],
    force: bool = False,
    suffixes: tuple[str, ...] = (),
    what: str = "output file",
) -> Path:
    """Check an output file BEFORE any work; return it (as given).

    Refused with a one-line :class:`InputError`: an existing folder, a device, pipe or other
    non-regular file, a symbolic link, an unwritable parent; an existing regular file whose
    suffix is not one of ``suffixes`` (lower case, e.g. ``(".html",)``) unless ``force`` (so
    ``-o thesis.tex`` does not overwrite a document by a typo). A new file may have any name.
    """
    from planner.errors import InputError

    p = Path(path)
    if str(path) == "":
        raise InputError(f"{what} is an empty string; expected a file name")
    if p.is_symlink():
        raise InputError(
            f"{what} {p} is a symbolic link; give the file it points to or a new name"
        )
    if p.exists():
        st = p.stat()
        if stat.S_ISDIR(st.st_mode):
            raise InputError(f"{what} {p} is a folder; expected a file name inside it")
        if not stat.S_ISREG(st.st_mode):
            raise InputError(
                f"{what} {p} is not a regular file (a device, pipe or socket); expected a file "
                "name"
            )
        if suffixes and p.suffix.lower() not in suffixes and not force:
            raise InputError(
                f"{what} {p} exists and is not a {'/'.join(suffixes)} file; it would be "
                "overwritten: choose another name, or add --force to overwrite it"
            )
    _check_parent_writable(p.resolve(), p)
    return p


# --------------------------------------------------------------------------------------------
# Atomic writes
# --------------------------------------------------------------------------------------------


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` only on success.

    Nothing is left behind when the body raises (including ``KeyboardInterrupt``). An existing
    ``path`` that is a folder, a device, a pipe or a socket is refused up front
    (:class:`InputError`): renaming onto it would replace it.
    """
    from planner.errors import InputError

    target = Path(path)
    with contextlib.suppress(FileNotFoundError):
        mode = target.lstat().st_mode
        if stat.S_ISDIR(mode):
            raise InputError(f"{target} is a folder; expected a file name")
        if not (stat.S_ISREG(mode) or stat.S_ISLNK(mode)):
            raise InputError(f"{target} is not a regular file (a device, pipe or socket)")
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        os.chmod(tmp_path, 0o666 & ~_umask())  # mkstemp makes 0600; give the usual permissions
        yield tmp_path
        os.replace(tmp_path, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp_path.unlink()
        raise


def write_text_atomic(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; return the path."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def write_bytes_atomic(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; return the path."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


@contextlib.contextmanager
def atomic_dir(path: str | os.PathLike[str], command: str | None = None) -> Iterator[Path]:
    """Yield a fresh temporary folder beside ``path``; on success it replaces ``path`` whole.

    The same checks as :func:`prepare_output_dir` run first (a non-empty folder without the
    marker is replaced only if :func:`prepare_output_dir` approved it with ``force=True``).
    On success the marker file (:data:`MARKER_NAME`, with ``command``, default the running
    command line) is added and the folder renamed onto ``path``; an existing ``path`` is
    replaced cleanly. On failure, Ctrl-C or SIGTERM (see :func:`planner.cli.main`) the old
    folder stays as it was and the temporary one is removed.
    """
    target = Path(path)
    prepare_output_dir(target, force=target.resolve() in _FORCED)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent))
    try:
        os.chmod(tmp, 0o777 & ~_umask())  # mkdtemp makes 0700
        yield tmp
        (tmp / MARKER_NAME).write_text(marker_text(command), encoding="utf-8")
        os.chmod(tmp / MARKER_NAME, 0o666 & ~_umask())
        if target.exists():
            old = Path(
                tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".old", dir=target.parent)
            )
            try:
                os.replace(target, old / "x")
                try:
                    os.replace(tmp, target)
                except BaseException:
                    os.replace(old / "x", target)  # put the earlier output back
                    raise
            finally:
                shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, target)
        _FORCED.discard(target.resolve())
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


# --------------------------------------------------------------------------------------------
# Capped reads: count the bytes actually read, never trust the size from stat
# --------------------------------------------------------------------------------------------


def named_os_error(exc: OSError, path: str | os.PathLike[str], what: str) -> OSError:
    """``exc`` with the file's name: an error raised while reading an open file (``EIO``)
    carries none, so its message would not say which file failed. Returns ``exc`` itself when it
    already names a file (or has no errno), else a copy of the same class naming ``path`` and
    ``what`` (e.g. "waypoint file")."""
    if exc.filename is not None or exc.errno is None:
        return exc
    return type(exc)(exc.errno, f"{exc.strerror} while reading the {what}", str(path))


class _CappedRaw(io.RawIOBase):
    """A binary stream over ``raw`` that raises FileFormatError once more than ``cap`` bytes
    have been read through it (the counting works on pipes and devices such as /dev/zero)."""

    def __init__(self, raw: IO[bytes], cap: int, name: str, what: str) -> None:
        super().__init__()
        self._raw = raw
        self._cap = cap
        self._name = name
        self._what = what
        self.count = 0

    def readable(self) -> bool:
        return True

    def readinto(self, b: Any) -> int:
        # never ask for more than one byte past the cap
        view = memoryview(b)
        room = self._cap + 1 - self.count
        if room <= 0:
            self._refuse()
        try:
            n = self._raw.readinto(view[: min(len(view), room)])  # type: ignore[attr-defined]
        except OSError as exc:  # EIO and the like carry no file name: add it (and the kind)
            raise named_os_error(exc, self._name, self._what) from None
        if n is None:  # pragma: no cover - non-blocking streams are never opened here
            return 0
        self.count += n
        if self.count > self._cap:
            self._refuse()
        return n

    def _refuse(self) -> None:
        from planner.errors import FileFormatError

        raise FileFormatError(
            f"{self._name}: {self._what} is over {self._cap} bytes, larger than allowed "
            "(counted while reading)"
        )

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self._raw.close()
        super().close()


@contextlib.contextmanager
def open_capped(
    path: str | os.PathLike[str],
    max_bytes: int,
    what: str,
    text: bool = False,
    encoding: str = "utf-8",
    newline: str | None = None,
) -> Iterator[IO[Any]]:
    """Open ``path`` for reading through a byte counter capped at ``max_bytes``.

    A regular file whose size is known to be larger is refused before reading; anything else
    (pipes, devices, growing files) is refused as soon as more than ``max_bytes`` bytes have
    actually been read. ``text``: a text stream (``encoding``, ``newline`` as for ``open``).

    Raises:
        FileFormatError: over the cap (one line naming the file and the cap).
        OSError: the file cannot be opened (missing, a folder, no permission).
    """
    from planner.errors import FileFormatError

    p = Path(path)
    raw = open(p, "rb", buffering=0)  # noqa: SIM115 - closed by the wrapper below
    try:
        st = os.fstat(raw.fileno())
        if stat.S_ISDIR(st.st_mode):  # pragma: no cover - open() already refuses folders
            raise IsADirectoryError(21, "Is a directory", str(p))
        if stat.S_ISREG(st.st_mode) and st.st_size > max_bytes:
            raise FileFormatError(
                f"{p}: {what} is {st.st_size} bytes, more than {max_bytes} (the file is larger "
                "than allowed)"
            )
    except BaseException:
        raw.close()
        raise
    capped = _CappedRaw(raw, max_bytes, str(p), what)
    buffered = io.BufferedReader(capped, buffer_size=64 * 1024)
    stream: IO[Any] = (
        io.TextIOWrapper(buffered, encoding=encoding, newline=newline) if text else buffered
    )
    try:
        yield stream
    finally:
        stream.close()


def read_bytes_capped(path: str | os.PathLike[str], max_bytes: int, what: str) -> bytes:
    """All bytes of ``path``, at most ``max_bytes`` (see :func:`open_capped`)."""
    with open_capped(path, max_bytes, what) as fh:
        chunks = []
        while True:
            chunk = fh.read(1 << 20)
            if not chunk:
                break
            chunks.append(chunk)
    return b"".join(chunks)


def read_text_capped(path: str | os.PathLike[str], max_bytes: int, what: str, expected: str) -> str:
    """Read a UTF-8 text file of at most ``max_bytes`` bytes (counted while reading).

    ``what`` names the file kind in messages ("DH file"), ``expected`` the format ("TOML").

    Raises:
        FileFormatError: too large (before or while reading), or not UTF-8 text.
        OSError: the file cannot be read (missing, a folder, no permission).
    """
    from planner.errors import FileFormatError

    raw = read_bytes_capped(path, max_bytes, what)
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise FileFormatError(
            f"{path}: {what} is not UTF-8 text (byte {exc.start}: {exc.reason}); expected "
            f"{expected}"
        ) from None


#: Largest TOML file the planner reads (bytes): task files, DH tables and the paper case are a
#: few kB.
MAX_TOML_BYTES = 1_000_000


def read_toml(path: str | os.PathLike[str], what: str, max_bytes: int = MAX_TOML_BYTES) -> dict:
    """Read a TOML file through :func:`read_text_capped` and parse it.

    Raises :class:`planner.errors.FileFormatError` (one line naming the file) when it is
    missing, a folder, too large, not UTF-8 or not valid TOML.
    """
    from planner.errors import FileFormatError

    p = Path(path)
    try:
        text = read_text_capped(p, max_bytes, what, "TOML")
    except FileNotFoundError as exc:
        raise FileFormatError(f"{p}: {what} not found") from exc
    except IsADirectoryError as exc:
        raise FileFormatError(f"{p}: is a folder, expected a {what} (TOML)") from exc
    return parse_toml_text(text, str(p), what)


def parse_toml_text(text: str, source: str, what: str) -> dict:
    """Parse TOML text read from ``source`` (a name for messages; a UTF-8 byte-order mark is
    dropped). Raises :class:`planner.errors.FileFormatError` naming ``source`` when it is not
    valid TOML."""
    from planner.errors import FileFormatError

    try:
        import tomllib
    except ModuleNotFoundError:  # pragma: no cover - Python 3.10
        import tomli as tomllib  # type: ignore[no-redef]

    if text.startswith("\ufeff"):
        text = text[1:]  # a UTF-8 byte-order mark (Windows editors) is not TOML
    try:
        return tomllib.loads(text)
    except (tomllib.TOMLDecodeError, ValueError, RecursionError) as exc:
        raise FileFormatError(f"{source}: {what} is not valid TOML: {str(exc)[:200]}") from exc
