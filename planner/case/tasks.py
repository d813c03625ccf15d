"""References to planning tasks: a task file (:mod:`planner.case.waypoints`) or one of the
built-in IRB 2600 cases, as given on a command line.

``@paper`` is the paper's case (:func:`planner.case.load_paper_case` ``("paper")``: 80 deg/s,
no acceleration or jerk limit) and ``@datasheet`` the same poses with the ABB datasheet speeds
and the documented acceleration/jerk ASSUMPTIONS (``load_paper_case("datasheet")``); anything
else is a path to a task TOML file. A :class:`TaskRef` is small and picklable and carries the
task file's bytes, read once where the command runs: workers (other processes, other machines
of a Dask cluster) load the case from them (:meth:`TaskRef.load_case`) and need no access to the
file; they need the planner installed (its robot data and the robots it loads by name), and a
URDF the task names by path.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from planner._io import REPO_ROOT, named_os_error, parse_toml_text, robots_dir
from planner.case.results import Case
from planner.errors import FileFormatError, InputError

__all__ = ["BUILTIN_TASKS", "TaskRef", "check_same_robot", "task_ref", "task_refs"]

#: Built-in task names -> (``load_paper_case`` preset, folder name).
BUILTIN_TASKS: dict[str, tuple[str, str]] = {
    "@paper": ("paper", "irb2600-paper"),
    "@datasheet": ("datasheet", "irb2600-datasheet"),
}


@dataclass(frozen=True)
class TaskRef:
    """One task: ``spec`` as given (a path or a built-in name), ``name`` its label and output
    folder name (the file's stem, or the built-in's name), ``preset`` (``"paper"`` /
    ``"datasheet"`` for a built-in, else ``None``), ``robot`` an optional robot override (name or
    URDF path; default: the task file's own ``robot``, where a relative URDF path is taken
    beside the task file when it exists there, else from the working folder)."""

    spec: str
    name: str
    preset: str | None = None
    robot: str | None = None
    data: bytes | None = field(default=None, repr=False)

    @property
    def display(self) -> str:
        """``spec`` for reports: a file inside the repository relative to its root (no
        machine-specific folder), others as given."""
        if self.preset is not None:
            return self.spec
        try:
            return Path(self.spec).resolve().relative_to(REPO_ROOT).as_posix()
        except ValueError:
            return self.spec

    @property
    def path(self) -> Path | None:
        """The task file, ``None`` for a built-in case."""
        return None if self.preset is not None else Path(self.spec)

    def source_bytes(self) -> bytes:
        """The bytes the task is read from (the task file as read by :func:`task_ref`, or
        ``paper_case.toml``)."""
        if self.data is not None:
            return self.data
        p = robots_dir() / "irb2600" / "paper_case.toml" if self.path is None else self.path
        try:
            return p.read_bytes()
        except OSError as exc:
            raise named_os_error(exc, p, "task file") from None

    def fingerprint(self) -> str:
        """SHA-256 (hex) of the task's source bytes, its preset and robot override."""
        h = hashlib.sha256()
        h.update(f"{self.preset}|{self.robot}|".encode())
        h.update(self.source_bytes())
        return h.hexdigest()

    def load_case(self) -> Case:
        """The planning :class:`Case` (IK solved for Cartesian waypoints).

        Raises :class:`planner.errors.FileFormatError` for a bad task file, ``InputError`` when
        no robot is named, ``IKError`` for unreachable waypoints.
        """
        from planner.case import case_from_spec, load_paper_case

        if self.preset is not None:
            return load_paper_case(self.preset)
        from planner.case.waypoints import MAX_FILE_BYTES, parse_waypoints
        from planner.kinematics.robot import load_robot

        raw = self.source_bytes()
        if len(raw) > MAX_FILE_BYTES:
            raise FileFormatError(
                f"{self.spec}: waypoint file is over {MAX_FILE_BYTES} bytes (the file is "
                "larger than allowed)"
            )
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise FileFormatError(
                f"{self.spec}: waypoint file is not UTF-8 text (byte {exc.start}: "
                f"{exc.reason}); expected TOML"
            ) from None
        spec = parse_waypoints(parse_toml_text(text, self.spec, "waypoint file"), self.spec)
        robot_spec = self.robot or spec.robot
        if robot_spec is None:
            raise InputError(
                f"{self.spec}: no robot: give robot = \"...\" in the task file or a robot "
                "override"
            )
        # the file's own robot: a URDF path is relative to the file
        robot = load_robot(robot_spec, relative_to=None if self.robot else Path(self.spec))
        if self.robot and spec.robot is not None:
            check_same_robot(self.robot, robot, spec.robot, Path(self.spec))
        return case_from_spec(robot, spec, robot_name=robot.name)


def task_ref(spec: str, robot: str | None = None) -> TaskRef:
    """A :class:`TaskRef` from a command-line word: ``@paper``, ``@datasheet`` or a task file
    path (it must exist; ``InputError`` otherwise)."""
    s = str(spec)
    if s in BUILTIN_TASKS:
        preset, name = BUILTIN_TASKS[s]
        return TaskRef(spec=s, name=name, preset=preset, robot=None)
    if s.startswith("@"):
        raise InputError(
            f"unknown built-in task {s!r}; valid: {', '.join(BUILTIN_TASKS)} (or a task file)"
        )
    p = Path(s)
    if not p.is_file():
        raise InputError(f"task file {s!r} not found (expected a task TOML file, or "
                         f"{' / '.join(BUILTIN_TASKS)})")
    from planner.case.waypoints import MAX_FILE_BYTES

    try:
        with p.open("rb") as fh:  # capped: a huge file fails as its task, in the worker
            data = fh.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise named_os_error(exc, p, "task file") from None
    return TaskRef(spec=s, name=p.stem, preset=None, robot=robot, data=data)


def task_refs(specs: Sequence[str], robot: str | None = None) -> list[TaskRef]:
    """:func:`task_ref` of every word; ``InputError`` when two tasks would share a name (and so
    an output folder) or none is given."""
    if not specs:
        raise InputError("no task given: expected one or more task files (or @paper, @datasheet)")
    refs = [task_ref(s, robot) for s in specs]
    seen: dict[str, str] = {}
    for r in refs:
        if r.name in seen:
            raise InputError(
                f"tasks {seen[r.name]!r} and {r.spec!r} have the same name {r.name!r} (their "
                "output folder); rename one file or give each task once"
            )
        seen[r.name] = r.spec
    return refs


def check_same_robot(arg: str, rob: Any, named: str, task: Path) -> None:
    """Refuse ``--robot arg`` (loaded as ``rob``) when the task file ``task`` was written for
    another robot (``robot = named``): the same text, the same robot name or the same URDF file
    (a relative one beside the task file) pass; anything else raises
    :class:`planner.errors.InputError` naming both (the waypoints and limits of one robot are
    no plan for another)."""

    if arg == named or getattr(rob, "name", None) == named:
        return
    mine = getattr(rob, "urdf_path", None)
    for cand in (task.parent / named, Path(named)):
        try:
            if mine is not None and cand.is_file() and cand.resolve() == Path(mine).resolve():
                return
        except OSError:
            continue
    raise InputError(
        f"--robot {arg} is not the robot {task} was written for (robot = \"{named}\"): drop "
        f"--robot, or change robot = ... in the file to plan its waypoints on {arg}"
    )
