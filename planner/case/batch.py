"""Batch planning: many tasks, each planned and written like ``planner plan`` would, on one
machine or a Dask cluster (:func:`planner.parallel.run_items`).

:func:`run_batch` plans every :class:`planner.case.tasks.TaskRef` in a worker
(:func:`plan_task`: :func:`planner.case.plan_case`, then the report folder made with
:func:`planner.report.write.write_outputs` into a private temporary folder and returned as
bytes), and writes each task's folder ``DIR/<task>/`` in this process as soon as it arrives,
atomically, with a completion marker ``DIR/<task>/batch.json`` (the task's fingerprint, the
settings and its summary row). Workers therefore need no shared file system.

* One failing task (bad file, unreachable waypoint, infeasible limits, a bug) is a row with its
  error; its folder ``DIR/<task>/`` then holds only ``error.txt`` (the traceback) and no marker.
  The others are planned regardless.
* Resume: a task whose folder has a marker with the same fingerprint (task file bytes,
  settings) is not planned again (status ``resumed``); a changed file or other settings plan it
  again. Failed or unfinished tasks are retried.
* Every task is planned with the batch's seed: its result depends on the task and the settings
  only, never on the worker or the order, so ``--jobs`` and a Dask cluster give the same plans.

The summary (``summary.csv``, ``summary.md``: task, method, total time, feasible, compute time,
error) is written atomically at the end, also after an interruption (with the tasks not run
marked so).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

from planner._io import atomic_dir
from planner.case.settings import DEFAULTS, PlanSettings
from planner.case.tasks import TaskRef
from planner.errors import FileFormatError, InputError
from planner.families import family_of_plan

__all__ = [
    "MARKER",
    "BatchResult",
    "BatchRow",
    "BatchSettings",
    "PlannedTask",
    "plan_task",
    "run_batch",
]

#: The completion marker of a task folder.
MARKER = "batch.json"
#: Marker format version (a change plans every task again).
MARKER_VERSION = 1


@dataclass(frozen=True)
class BatchSettings:
    """How every task of a batch is planned (the arguments of :func:`planner.case.plan_case`).

    ``method`` ``None`` (each task's own ``method``, default ``auto``), ``"auto"``, ``"353"``,
    ``"jerk-limited"`` or ``"cartesian"`` (a ``[[moves]]`` task is planned by the Cartesian
    family, :data:`planner.families.CARTESIAN`; a family of the other task kind fails that
    task with one line); ``runs`` ablation runs per algorithm (default 0: no ablation; it runs
    in the task's worker, ``ablation_jobs`` processes); ``toppra`` the TOPP-RA comparison;
    ``animation`` write ``animation.html``; ``command`` the command line, for the reports.
    """

    method: str | None = None
    algorithm: str = DEFAULTS.algorithm
    max_fes: int = DEFAULTS.max_fes
    pop_size: int = DEFAULTS.pop_size
    runs: int = 0
    seed: int = DEFAULTS.seed
    objective: str = DEFAULTS.objective
    toppra: bool = DEFAULTS.toppra
    animation: bool = True
    ablation_jobs: int = 1
    command: str = ""

    def plan_settings(self) -> PlanSettings:
        """The :class:`PlanSettings` every task is planned with."""
        return PlanSettings.from_kwargs(
            method=self.method, algorithm=self.algorithm, max_fes=self.max_fes,
            pop_size=self.pop_size, runs=self.runs, seed=self.seed, objective=self.objective,
            n_jobs=self.ablation_jobs, toppra=self.toppra,
        )  # fmt: skip

    def validate(self) -> None:
        """Raise :class:`InputError` for a bad setting (one line naming it)."""
        for name, value, low in (("max_fes", self.max_fes, 1), ("pop_size", self.pop_size, 3),
                                 ("runs", self.runs, 0), ("ablation_jobs", self.ablation_jobs, 1)):
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise InputError(f"{name} must be an integer >= {low}, got {value!r}")
        self.plan_settings().validate()

    def planning_key(self) -> dict:
        """The settings a plan depends on (not ``command``, ``animation`` counts: it changes
        the folder)."""
        d = asdict(self)
        d.pop("command")
        d.pop("ablation_jobs")
        return d


@dataclass(frozen=True)
class BatchRow:
    """One task of the summary.

    ``task`` (name and folder), ``source`` (file or built-in, as given), ``method`` (the
    family that planned: ``"353"``, ``"jerk-limited"`` or ``"cartesian"``; ``None`` on error),
    ``total_s`` (the plan's duration), ``feasible`` (every limit of the plan holds),
    ``compute_s`` (wall time of planning and making the outputs in the worker), ``cpu_s`` (its
    CPU time), ``status`` (``"planned"``, ``"resumed"``, ``"failed"``, ``"not run"``),
    ``error`` (one line) and ``n_points``, ``n_joints``.
    """

    task: str
    source: str
    status: str
    method: str | None = None
    total_s: float | None = None
    feasible: bool | None = None
    compute_s: float | None = None
    cpu_s: float | None = None
    error: str | None = None
    n_points: int | None = None
    n_joints: int | None = None

    def to_dict(self) -> dict:
        """JSON-friendly form."""
        return asdict(self)


@dataclass(frozen=True)
class PlannedTask:
    """What a worker returns for one task: the summary fields and the folder's files
    (relative path -> bytes)."""

    task: str
    source: str
    method: str
    total_s: float
    feasible: bool
    n_points: int
    n_joints: int
    files: dict[str, bytes] = field(repr=False)


@dataclass(frozen=True)
class BatchResult:
    """The batch: ``rows`` in task order, ``out_dir``, ``wall_s`` (this run), ``settings``,
    ``layout`` (``"1 process"``, ``"N processes"`` or ``"dask <address>"``)."""

    rows: tuple[BatchRow, ...]
    out_dir: Path
    wall_s: float
    settings: BatchSettings
    layout: str

    @property
    def failed(self) -> list[BatchRow]:
        """Rows that did not plan (errors and tasks not run)."""
        return [r for r in self.rows if r.status in ("failed", "not run")]


def _job_key(ref: TaskRef, settings: BatchSettings) -> str:
    h = hashlib.sha256()
    h.update(ref.fingerprint().encode())
    h.update(json.dumps(settings.planning_key(), sort_keys=True).encode())
    h.update(str(MARKER_VERSION).encode())
    return h.hexdigest()


@dataclass(frozen=True)
class _Job:
    ref: TaskRef
    settings: BatchSettings


def plan_task(job: _Job) -> PlannedTask:
    """Plan one task and make its report folder (runs in a worker).

    Raises whatever planning raises (the runner turns it into the task's error row).
    """
    from planner.case import plan_case
    from planner.report.write import write_outputs

    ref, s = job.ref, job.settings
    moves = _moves_document(ref)
    if moves is not None:  # a [[moves]] program: the Cartesian family
        return _plan_moves_task(ref, s, moves)
    case = ref.load_case()
    res = plan_case(case, s.plan_settings())
    entry_key = family_of_plan(res.plan_name).key
    feasible = next((e.feasible for e in res.comparison if e.key == entry_key), None)
    if feasible is None:
        feasible = bool(res.coupled.feasible)
    tmp = Path(tempfile.mkdtemp(prefix="planner-batch-"))
    try:
        folder = tmp / "out"
        command = s.command or "planner batch"
        write_outputs(res, folder, command=f"{command}  (task {ref.spec})",
                      animation=s.animation)  # fmt: skip
        files = {
            p.relative_to(folder).as_posix(): p.read_bytes()
            for p in sorted(folder.rglob("*"))
            if p.is_file()
        }
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return PlannedTask(
        task=ref.name,
        source=ref.spec,
        method=family_of_plan(res.plan_name).name,
        total_s=float(res.plan_total_s),
        feasible=bool(feasible),
        n_points=case.n_points,
        n_joints=case.n,
        files=files,
    )


def _moves_document(ref: TaskRef) -> dict | None:
    """The parsed TOML of a ``[[moves]]`` task file (``None``: a built-in case, a waypoint
    task, or a file the waypoint reader reports)."""
    if ref.preset is not None:
        return None
    from planner._io import parse_toml_text
    from planner.cartesian.moves import is_moves_document
    from planner.errors import PlannerError

    try:
        doc = parse_toml_text(ref.source_bytes().decode("utf-8"), ref.spec, "task file")
    except (PlannerError, UnicodeDecodeError, OSError):
        return None
    return doc if is_moves_document(doc) else None


def _plan_moves_task(ref: TaskRef, s: BatchSettings, doc: dict) -> PlannedTask:
    """Plan a ``[[moves]]`` program (:data:`planner.families.CARTESIAN`) and make its folder as
    ``planner plan`` does; ``s.method`` must be ``None``, ``"auto"`` or ``"cartesian"``."""
    from planner.cartesian.moves import MAX_FILE_BYTES, parse_moves
    from planner.cartesian.report import write_moves_outputs
    from planner.families import family_for_task
    from planner.kinematics.robot import load_robot

    fam = family_for_task(s.method, "moves")
    if len(ref.source_bytes()) > MAX_FILE_BYTES:
        raise FileFormatError(f"{ref.spec}: task file is over {MAX_FILE_BYTES} bytes")
    task = parse_moves(doc, source=ref.spec)
    robot_spec = ref.robot or task.robot
    if robot_spec is None:
        raise InputError(f'{ref.spec}: no robot: give robot = "..." in the task file or --robot')
    robot = load_robot(robot_spec, relative_to=None if ref.robot else Path(ref.spec))
    plan = fam.plan(task, robot)
    tmp = Path(tempfile.mkdtemp(prefix="planner-batch-"))
    try:
        folder = tmp / "out"
        command = s.command or "planner batch"
        rd = write_moves_outputs(plan, folder, command=f"{command}  (task {ref.spec})",
                                 animation=s.animation)  # fmt: skip
        files = {
            p.relative_to(folder).as_posix(): p.read_bytes()
            for p in sorted(folder.rglob("*"))
            if p.is_file()
        }
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    # the dense check of every joint limit (per kind) and of the TCP speed, as planned
    worst = max((v for sg in plan.segments for v in sg.worst.values()), default=0.0)
    feasible = worst <= 1.0 + 1e-9 and (rd["max_tcp_speed_ratio"] or 0.0) <= 1.0 + 1e-9
    return PlannedTask(
        task=ref.name,
        source=ref.spec,
        method=fam.name,
        total_s=float(plan.duration),
        feasible=bool(feasible),
        n_points=len(task.moves) + 1,
        n_joints=len(plan.limits.velocity),
        files=files,
    )


def read_marker(folder: Path) -> dict | None:
    """The completion marker of a task folder (``None`` if absent or unreadable)."""
    p = folder / MARKER
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def _row_from_marker(data: dict, ref: TaskRef) -> BatchRow | None:
    row = data.get("row")
    if not isinstance(row, dict):
        return None
    try:
        fields = {k: row.get(k) for k in BatchRow.__dataclass_fields__}
        fields.update(task=ref.name, source=ref.spec, status="resumed", error=None)
        return BatchRow(**fields)
    except TypeError:
        return None


def _write_task(out_dir: Path, key: str, planned: PlannedTask, row: BatchRow) -> None:
    with atomic_dir(out_dir / planned.task) as tmp:
        for rel, data in planned.files.items():
            p = Path(tmp) / rel
            p.parent.mkdir(parents=True, exist_ok=True)
            p.write_bytes(data)
        marker = {"version": MARKER_VERSION, "key": key, "row": row.to_dict()}
        (Path(tmp) / MARKER).write_text(json.dumps(marker, indent=2) + "\n", encoding="utf-8")
        for p in Path(tmp).rglob("*"):
            p.chmod(0o755 if p.is_dir() else 0o644)
        Path(tmp).chmod(0o755)


def _write_failure(out_dir: Path, name: str, text: str) -> None:
    with atomic_dir(out_dir / name) as tmp:
        (Path(tmp) / "error.txt").write_text(text, encoding="utf-8")
        (Path(tmp) / "error.txt").chmod(0o644)
        Path(tmp).chmod(0o755)


def run_batch(
    refs: Sequence[TaskRef],
    out_dir: str | os.PathLike[str],
    settings: BatchSettings | None = None,
    *,
    n_jobs: int = 1,
    dask_scheduler: str | None = None,
    progress: bool = False,
    resume: bool = True,
    force: bool = False,
) -> BatchResult:
    """Plan every task into ``out_dir/<task>/`` and write ``summary.csv`` / ``summary.md``.

    ``n_jobs`` local processes (-1: all cores) or ``dask_scheduler`` (an address); ``resume``
    skips the tasks whose folder carries a matching completion marker (``resume=False`` plans
    all). Every task folder ``out_dir/<task>/`` is checked before any planning
    (:func:`planner._io.prepare_output_dir`): one the planner did not write is an
    :class:`InputError` unless ``force`` (then it is replaced when its task is planned);
    ``out_dir`` itself is kept. Returns the :class:`BatchResult`; task errors are rows, never
    raised.
    ``KeyboardInterrupt`` propagates after the summary of what finished is written.
    """
    from planner.parallel import available_cpus, run_items
    from planner.report.batch import write_summary

    settings = settings or BatchSettings()
    settings.validate()
    names = [r.name for r in refs]
    if len(set(names)) != len(names):
        raise InputError("two tasks share a name (their output folder): " + ", ".join(names))
    if not refs:
        raise InputError("no task given: expected one or more task files")
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out} is a file, expected a folder")
    from planner._io import prepare_output_dir

    for ref in refs:  # before any work: a folder the planner did not write needs --force
        prepare_output_dir(out / ref.name, force=force)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    keys = [_job_key(r, settings) for r in refs]
    rows: list[BatchRow | None] = [None] * len(refs)
    todo: list[int] = []
    for i, (ref, key) in enumerate(zip(refs, keys, strict=True)):
        marker = read_marker(out / ref.name) if resume else None
        row = _row_from_marker(marker, ref) if marker and marker.get("key") == key else None
        if row is not None:
            rows[i] = row
        else:
            todo.append(i)
    if dask_scheduler:
        layout = f"dask {dask_scheduler}"
    else:
        jobs = available_cpus() if n_jobs == -1 else n_jobs
        layout = f"{min(jobs, max(len(todo), 1))} process{'es' if jobs > 1 else ''}"

    def arrived(o) -> None:
        i = todo[o.index]
        ref = refs[i]
        if o.ok:
            p: PlannedTask = o.value
            row = BatchRow(
                task=ref.name, source=ref.spec, status="planned", method=p.method,
                total_s=p.total_s, feasible=p.feasible, compute_s=o.wall_s, cpu_s=o.cpu_s,
                n_points=p.n_points, n_joints=p.n_joints,
            )  # fmt: skip
            _write_task(out, keys[i], p, row)
        else:
            row = BatchRow(task=ref.name, source=ref.spec, status="failed",
                           compute_s=o.wall_s, cpu_s=o.cpu_s, error=o.error)  # fmt: skip
            _write_failure(out, ref.name, o.traceback or (o.error or "") + "\n")
        rows[i] = row

    try:
        run_items(
            plan_task,
            [_Job(refs[i], settings) for i in todo],
            keys=[refs[i].name for i in todo],
            n_jobs=n_jobs,
            dask_scheduler=dask_scheduler,
            progress=progress,
            desc="tasks",
            on_result=arrived,
        )
    finally:
        final = tuple(
            r if r is not None else BatchRow(task=ref.name, source=ref.spec, status="not run")
            for r, ref in zip(rows, refs, strict=True)
        )
        result = BatchResult(
            rows=final, out_dir=out, wall_s=time.perf_counter() - t0, settings=settings,
            layout=layout,
        )  # fmt: skip
        write_summary(result)
    return result

