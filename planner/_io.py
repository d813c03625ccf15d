"""Small I/O helpers: atomic writes and repository paths."""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

#: The repository root (the folder that holds ``planner/`` and ``robots/``).
REPO_ROOT = Path(__file__).resolve().parent.parent


def robots_dir() -> Path:
    """Folder with the robot data files (``robots/`` of the repository).

    ``PLANNER_ROBOTS_DIR`` overrides it.
    """
    env = os.environ.get("PLANNER_ROBOTS_DIR")
    return Path(env) if env else REPO_ROOT / "robots"


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` only on success.

    Nothing is left behind when the body raises (including ``KeyboardInterrupt``).
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    os.chmod(tmp_path, 0o666 & ~_umask())  # mkstemp makes 0600; give the usual permissions
    try:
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
def atomic_dir(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a fresh temporary folder beside ``path``; on success it replaces ``path`` whole.

    An existing ``path`` is replaced cleanly; on failure or Ctrl-C the old folder stays as it was
    and the temporary one is removed.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent))
    os.chmod(tmp, 0o777 & ~_umask())  # mkdtemp makes 0700
    try:
        yield tmp
        if target.exists():
            old = Path(
                tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".old", dir=target.parent)
            )
            os.replace(target, old / "x")
            os.replace(tmp, target)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, target)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def read_text_capped(path: str | os.PathLike[str], max_bytes: int, what: str, expected: str) -> str:
    """Read a UTF-8 text file of at most ``max_bytes`` bytes, refusing larger ones unread.

    The size is checked before reading and the read itself is capped, so a device or a growing
    file cannot exhaust memory. ``what`` names the file kind in messages ("DH file"),
    ``expected`` the format ("TOML").

    Raises:
        FileFormatError: too large, or not UTF-8 text.
        OSError: the file cannot be read (missing, a folder, no permission).
    """
    from planner.errors import FileFormatError

    p = Path(path)
    size = p.stat().st_size
    too_big = f"more than {max_bytes} (the file is larger than allowed)"
    if size > max_bytes:
        raise FileFormatError(f"{p}: {what} is {size} bytes, {too_big}")
    with p.open("rb") as fh:
        raw = fh.read(max_bytes + 1)
    if len(raw) > max_bytes:
        raise FileFormatError(f"{p}: {what} is over {max_bytes} bytes, {too_big}")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise FileFormatError(
            f"{p}: {what} is not UTF-8 text (byte {exc.start}: {exc.reason}); expected {expected}"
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
