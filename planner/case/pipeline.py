"""The planning pipeline as library functions: waypoints -> timings -> plan -> comparisons.

Stages (each timed, see :attr:`PlanResult.timings`):

1. **case** -- :func:`load_paper_case` (the paper's IRB 2600 case, Section 4.2) or
   :func:`case_from_spec` (any robot, a waypoint file): joint waypoints, by DLS IK for Cartesian
   targets (cross-checked with the analytic OPW solutions on the IRB 2600), one consistent arm
   configuration (each point seeded from Table 8 / the previous waypoint).
2. **per_joint** -- every joint's time-optimal ``(t1, t2, t3)`` with the chosen optimizer
   (Table 10), each with its gap to :func:`planner.trajectory.timing.reference_optimum`.
3. **synchronize** -- the paper's max-per-segment synchronisation (re-checked for every joint)
   and the coupled problem (one shared timing under all limits), optimised with the chosen
   optimizer and checked against the reference optimum; the coupled one is the plan.
4. **manual** -- the hand-picked (4, 4, 4) s baseline.
5. **ablation** -- FHO, Tent-FHO, TFHO on one joint, ``runs`` runs each (Table 9, Figure 8),
   with the paper's penalty objective by default, plus two labelled extra rows (TFHO with the
   resolved defaults, PSO); see :data:`ABLATION_ALGORITHMS`.
6. **toppra** -- TOPP-RA retiming of the plan's own path and of a cubic spline.
7. **sample** -- the plan sampled at <= 10 ms with the knots, the tool path by FK.

Objective (``objective=``): ``"scaled"`` (default) or ``"penalty"``. ``"penalty"`` is the paper's
procedure as written (Section 4.2, step 4): the timing problem of
:mod:`planner.trajectory.timing`, total time plus a large graded penalty when a limit is
violated. ``"scaled"`` (:class:`ScaledObjective`) evaluates the same candidate after scaling it
onto the limits: the 3-5-3 peaks of velocity, acceleration and jerk scale as ``k^-1, k^-2,
k^-3`` when all durations are multiplied by ``k`` (positions do not change), so the smallest
feasible multiple of a candidate is known in closed form. Both have the same minimiser; with the
scaled form every optimizer reaches the reference optimum, so the plan uses it by default. The
ablation (Table 9) keeps the paper's penalty form by default (``ablation_objective=``), where the
optimizers really differ; see ``docs/reproduction.md``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from planner._io import robots_dir
from planner.case.waypoints import WaypointSpec
from planner.errors import IKError, InfeasibleError, InputError
from planner.trajectory.limits import JointLimits, check_feasibility, compute_peaks
from planner.trajectory.poly353 import Trajectory353
from planner.trajectory.timing import (
    CoupledTimingProblem,
    JointTimingProblem,
    manual_baseline,
    reference_optimum,
    synchronize_max,
)

try:
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

__all__ = [
    "ABLATION_ALGORITHMS",
    "OBJECTIVES",
    "Case",
    "PaperReference",
    "PlanResult",
    "ScaledObjective",
    "case_from_spec",
    "load_paper_case",
    "plan_case",
]

#: TFHO options of the Table 9 reading: absolute mutation steps (s), the literal late-phase
#: progress ``p = FEs / theta`` of Eqs. 24/26 (the scale passes through zero at 60 % of the
#: budget: a fine local search), and the mutants *added* to the population (Table 1: "Add N ...
#: particles"), so the current individuals stay in the selection pool.
TFHO_TABLE9_OPTIONS: dict[str, Any] = {
    "steps": "absolute",
    "late_progress": "literal",
    "keep_parents": True,
}
#: The ablation's rows (Table 9 and labelled extras): name -> (registry name, options).
ABLATION_ALGORITHMS: dict[str, tuple[str, dict[str, Any]]] = {
    "FHO": ("fho", {}),
    "Tent-FHO": ("tent-fho", {}),
    "TFHO": ("tfho", TFHO_TABLE9_OPTIONS),
    "TFHO (parents replaced)": ("tfho", {"steps": "absolute", "late_progress": "literal"}),
    "TFHO (resolved defaults)": ("tfho", {}),
    "PSO": ("pso", {}),
}
#: The three rows of the paper's Table 9.
TABLE9_ROWS = ("FHO", "Tent-FHO", "TFHO")
#: Objective formulations (see the module docstring).
OBJECTIVES = ("scaled", "penalty")
#: Sample step of the written trajectory (s); the knots are added.
SAMPLE_DT = 0.01
#: Penalty of the scaled objective for candidates whose scaled timing leaves the box or violates
#: a position limit (s); any feasible total is far below it.
SCALED_PENALTY = 1e3
#: Relative margin of the scale factor: ``k`` is enlarged by it so that the scaled timing is
#: strictly feasible after rounding (it costs ~1e-9 s on a 10 s plan).
SCALE_MARGIN = 1e-10

Progress = Callable[[str, int], Any]


# ------------------------------------------------------------------------------------------
# Data
# ------------------------------------------------------------------------------------------
@dataclass
class PaperReference:
    """The paper's numbers for the IRB 2600 case (paper joint convention, SI units)."""

    table7_m: np.ndarray  # (4, 3)
    table8_rad: np.ndarray  # (4, 6)
    table9: dict[str, dict[str, float]]  # name -> {mean, std, best} (s)
    table10_s: np.ndarray  # (6, 3)
    total_s: float
    manual_total_s: float
    reduction_percent: float


@dataclass
class Case:
    """One planning case: a robot, four joint waypoints, limits, a search box.

    Attributes
    ----------
    name: case label. robot: the :class:`planner.Robot` the waypoints belong to.
    robot_name: its name. limits_preset: ``"paper"``, ``"datasheet"`` or ``"file"``.
    waypoints: ``(4, n)`` rad. limits: :class:`JointLimits` of the n joints.
    lower, upper: the duration box (s). manual: ``(3,)`` s.
    ik: IK diagnostics (``max_position_error_m``, ``max_orientation_error_rad``,
        ``max_deviation_from_table8_rad``, ...) or ``None`` for joint-space input.
    targets: ``(4, 3)`` target tool positions (m) when Cartesian, else ``None``.
    paper: the paper's numbers (IRB 2600 case only).
    notes: sentences the report must carry (assumed limits, mappings, fall-backs).
    ablation_joint: 0-based joint of the ablation (joint 1 in the paper).
    timings: seconds spent building the case (``"ik"``).
    """

    name: str
    robot: Any
    robot_name: str
    limits_preset: str
    waypoints: np.ndarray
    limits: JointLimits
    lower: float = 0.1
    upper: float = 4.0
    manual: np.ndarray = field(default_factory=lambda: np.array([4.0, 4.0, 4.0]))
    ik: dict[str, Any] | None = None
    targets: np.ndarray | None = None
    paper: PaperReference | None = None
    notes: list[str] = field(default_factory=list)
    ablation_joint: int = 0
    timings: dict[str, float] = field(default_factory=dict)
    waypoints_paper_convention: np.ndarray | None = None

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.waypoints.shape[1])


@dataclass
class PlanResult:
    """Everything the report, the figures and trajectory.csv are made of (SI units)."""

    case: Case
    algorithm: str
    objective: str
    seed: int
    max_fes: int
    pop_size: int
    per_joint_durations: np.ndarray  # (n, 3)
    per_joint_totals: np.ndarray  # (n,)
    per_joint_reference: np.ndarray  # (n,) reference optimum totals
    per_joint_reference_durations: np.ndarray  # (n, 3)
    sync_max: dict[str, Any]
    sync_coupled: dict[str, Any]
    manual: dict[str, Any]
    ablation: dict[str, Any]
    toppra: dict[str, Any]
    trajectory: Trajectory353
    samples: dict[str, np.ndarray]  # t, q, qd, qdd, qddd, ee (T, 3), ee_knots (4, 3)
    timings: dict[str, float]
    plan_name: str = "synchronized_coupled"
    #: the ablation still running (``plan_case(..., defer_ablation=True)``), else ``None``
    pending_ablation: Any = field(default=None, repr=False)

    def finish_ablation(self, progress: Progress | None = None) -> dict[str, Any]:
        """Wait for a deferred ablation and store it in :attr:`ablation` (no-op otherwise)."""
        runner, self.pending_ablation = self.pending_ablation, None
        if runner is not None:
            t0 = time.perf_counter()
            try:
                ablation = runner.collect(progress)
            finally:
                runner.close()
            ablation["reference_optimum_s"] = float(
                self.per_joint_reference[self.case.ablation_joint]
            )
            _add_speed(ablation)
            self.timings["ablation_wait"] = time.perf_counter() - t0
            self.timings["ablation"] = float(ablation.pop("wall_s", self.timings["ablation_wait"]))
            self.ablation = ablation
        return self.ablation

    def close(self) -> None:
        """Stop a deferred ablation that will not be collected (errors, Ctrl-C)."""
        runner, self.pending_ablation = self.pending_ablation, None
        if runner is not None:
            runner.close()


# ------------------------------------------------------------------------------------------
# Objectives
# ------------------------------------------------------------------------------------------
class ScaledObjective:
    """Evaluate a timing candidate at its smallest feasible multiple (see the module docstring).

    For a candidate ``t`` (``(m, 3)``, s) let ``k_lim = max_j max(qd_j/v_j, sqrt(qdd_j/a_j),
    cbrt(qddd_j/jerk_j))`` over the limited quantities (the peaks of the 3-5-3 with durations
    ``t``) and ``k = max(k_lim, max_i lower_i / t_i)``. Then ``k t`` is the fastest feasible
    timing on the ray through ``t`` (a uniform time scaling keeps the positions), and the value
    is ``sum(k t)``. If ``k t`` exceeds the box, or a position limit is violated (which no
    scaling repairs), the value is ``SCALED_PENALTY`` plus the relative excess.

    Parameters
    ----------
    waypoints: ``(4, n)`` rad. limits: :class:`JointLimits` of the n joints.
    lower, upper: the duration box (s).
    """

    def __init__(self, waypoints: np.ndarray, limits: JointLimits, lower: float, upper: float):
        self.waypoints = np.asarray(waypoints, dtype=float)
        if self.waypoints.ndim == 1:
            self.waypoints = self.waypoints[:, None]
        self.limits = limits
        self.lower, self.upper = float(lower), float(upper)
        self.bounds = np.array([[self.lower, self.upper]] * 3)
        which = limits.limited
        if not any(w in which for w in ("qd", "qdd", "qddd")):
            raise InputError("the scaled objective needs a velocity, acceleration or jerk limit")
        self._which = which

    def scale(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(k (m,), position_excess (m,))`` for positive candidates ``X`` ``(m, 3)`` (s).

        ``k`` includes a relative margin of :data:`SCALE_MARGIN` so that ``k X`` passes the
        exact (strict) feasibility check despite rounding.
        """
        X = np.atleast_2d(np.asarray(X, dtype=float))
        pk = compute_peaks(self.waypoints, X, which=self._which, validate=False)
        lim = self.limits
        k = self.lower / X.min(axis=1)
        if pk.qd is not None:
            k = np.maximum(k, (pk.qd / lim.velocity).max(axis=1) * (1.0 + SCALE_MARGIN))
        if pk.qdd is not None:
            k = np.maximum(
                k, np.sqrt((pk.qdd / lim.acceleration).max(axis=1)) * (1.0 + SCALE_MARGIN)
            )
        if pk.qddd is not None:
            k = np.maximum(k, np.cbrt((pk.qddd / lim.jerk).max(axis=1)) * (1.0 + SCALE_MARGIN))
        if pk.q_min is None:
            return k, np.zeros(X.shape[0])
        n = self.waypoints.shape[1]
        lo = lim.lower if lim.lower is not None else np.full(n, -np.inf)
        up = lim.upper if lim.upper is not None else np.full(n, np.inf)
        pos = np.maximum(np.maximum(lo - pk.q_min, pk.q_max - up), 0.0).sum(axis=1)
        return k, pos

    def scaled(self, X: np.ndarray) -> np.ndarray:
        """The scaled candidates ``k t`` (``(m, 3)``, s)."""
        X = np.atleast_2d(np.asarray(X, dtype=float))
        k, _ = self.scale(X)
        return X * k[:, None]

    def __call__(self, X: np.ndarray) -> np.ndarray:
        """``(m, 3)`` durations (s) -> ``(m,)`` values (s)."""
        X = np.atleast_2d(np.asarray(X, dtype=float))
        ok = (X > 0).all(axis=1) & np.isfinite(X).all(axis=1)
        all_ok = bool(ok.all())
        Xs = X if all_ok else np.where(ok[:, None], X, 1.0)
        k, pos = self.scale(Xs)
        total = Xs.sum(axis=1) * k
        over = np.maximum(Xs.max(axis=1) * k - self.upper, 0.0) / self.upper
        bad = (over > 0.0) | (pos > 0.0)
        if bad.any():
            total = np.where(
                bad, total + SCALED_PENALTY * (1.0 + np.minimum(over + pos, 1e6)), total
            )
        if not np.isfinite(total).all():
            total = np.where(np.isfinite(total), total, 1e12)
        return total if all_ok else np.where(ok, total, 1e12)


def _objective(
    kind: str, waypoints: np.ndarray, limits: JointLimits, lower: float, upper: float
) -> tuple[Callable[[np.ndarray], np.ndarray], Callable[[np.ndarray], np.ndarray]]:
    """``(objective, to_durations)``: the function to minimise and the map from the
    optimizer's point to the timing it stands for."""
    box = (lower, upper)
    if kind == "penalty":
        w = np.asarray(waypoints, dtype=float)
        prob = (
            JointTimingProblem(w[:, 0], limits, box)
            if w.shape[1] == 1
            else CoupledTimingProblem(w, limits, box)
        )
        return prob, lambda x: np.asarray(x, dtype=float).copy()
    if kind == "scaled":
        obj = ScaledObjective(waypoints, limits, lower, upper)
        return obj, lambda x: obj.scaled(np.asarray(x, dtype=float)[None, :])[0]
    raise InputError(f"objective must be one of {OBJECTIVES}, got {kind!r}")


def _feasible(waypoints: np.ndarray, limits: JointLimits, d: np.ndarray, lower, upper) -> bool:
    if not np.all(np.isfinite(d)):
        return False
    if np.any(d < lower * (1 - 1e-12)) or np.any(d > upper * (1 + 1e-12)):
        return False
    return bool(check_feasibility(waypoints, d[None, :], limits).feasible[0])


# ------------------------------------------------------------------------------------------
# Cases
# ------------------------------------------------------------------------------------------
def _read_toml(path) -> dict:
    from planner.errors import FileFormatError

    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError as exc:
        raise FileFormatError(f"{path}: file not found") from exc
    except tomllib.TOMLDecodeError as exc:
        raise FileFormatError(f"{path}: not valid TOML: {exc}") from exc


def _paper_reference(doc: dict) -> PaperReference:
    t9 = {k: {kk: float(vv) for kk, vv in v.items()} for k, v in doc["table9"].items()}
    return PaperReference(
        table7_m=np.asarray(doc["table7"]["positions_mm"], dtype=float) * 1e-3,
        table8_rad=np.asarray(doc["table8"]["joints_rad"], dtype=float),
        table9=t9,
        table10_s=np.asarray(doc["table10"]["durations_s"], dtype=float),
        total_s=float(doc["table10"]["total_s"]),
        manual_total_s=float(doc["table10"]["manual_total_s"]),
        reduction_percent=float(doc["table10"]["reduction_percent"]),
    )


def _paper_poses(doc: dict, robot, ref: PaperReference, notes: list[str]) -> np.ndarray:
    """Target tool poses ``(4, 4, 4)`` of the four points (m)."""
    poses = doc.get("poses")
    if poses and "rotations" in poses:
        R = np.asarray(poses["rotations"], dtype=float)
        p = np.asarray(poses.get("positions_mm", doc["table7"]["positions_mm"]), float) * 1e-3
    else:  # the data file predates its [poses] table: FK of Table 8 gives the orientations
        fk = np.array([robot.fk(q) for q in ref.table8_rad])
        R, p = fk[:, :3, :3], fk[:, :3, 3]
        notes.append("Target orientations are FK of Table 8 (paper_case.toml has no [poses]).")
    T = np.tile(np.eye(4), (4, 1, 1))
    T[:, :3, :3] = R
    T[:, :3, 3] = p
    return T


def _solve_ik_chain(
    robot, targets: list, seeds: list[np.ndarray | None], position_only: bool
) -> tuple[np.ndarray, list]:
    """DLS IK of each target, seeded from ``seeds[k]`` or the previous solution."""
    sols, results = [], []
    prev = None
    for k, target in enumerate(targets):
        q0 = seeds[k] if seeds[k] is not None else prev
        res = robot.ik(
            target,
            q0=q0,
            position_only=position_only,
            closest=q0 is not None,
            restarts=20,
            seed=k,
        )
        if not res.success:
            raise IKError(f"waypoint {k + 1} is unreachable: {res.message}")
        sols.append(res.q)
        results.append(res)
        prev = res.q
    return np.asarray(sols), results


def load_paper_case(limits: str = "paper") -> Case:
    """The paper's IRB 2600 case (``robots/irb2600/paper_case.toml``), IK included.

    ``limits="paper"``: the paper model (``irb2600-paper``) and the paper's only limit, 80 deg/s
    on every joint. ``limits="datasheet"``: the same arm poses planned for the ABB-convention
    model (``irb2600``): the paper -> ABB joint mapping applied to the waypoints, the real axis
    ranges and speeds, and the ASSUMED acceleration and jerk limits of ``abb.dh.toml``.
    """
    from planner.kinematics.robot import Robot

    if limits not in ("paper", "datasheet"):
        raise InputError(f"limits preset must be 'paper' or 'datasheet', got {limits!r}")
    t0 = time.perf_counter()
    path = robots_dir() / "irb2600" / "paper_case.toml"
    doc = _read_toml(path)
    ref = _paper_reference(doc)
    robot = Robot.load(str(doc.get("robot", "irb2600-paper")))
    notes: list[str] = []
    T = _paper_poses(doc, robot, ref, notes)
    # DLS IK, each point seeded from its Table 8 row (one consistent arm configuration)
    q_ik, results = _solve_ik_chain(robot, list(T), list(ref.table8_rad), position_only=False)
    fk = np.array([robot.fk(q) for q in q_ik])
    pos_err = np.linalg.norm(fk[:, :3, 3] - T[:, :3, 3], axis=1)
    rot_err = np.array([r.orientation_error for r in results])
    ik = {
        "method": "DLS (Pinocchio), seeded from Table 8",
        "max_position_error_m": float(pos_err.max()),
        "max_orientation_error_rad": float(rot_err.max()),
        "max_deviation_from_table8_rad": float(np.abs(q_ik - ref.table8_rad).max()),
        "max_deviation_from_table7_m": float(
            np.linalg.norm(fk[:, :3, 3] - ref.table7_m, axis=1).max()
        ),
    }
    try:
        from planner.kinematics.opw import irb2600_ik_paper, nearest_solution

        sols = irb2600_ik_paper(T)  # (4, 8, 6)
        near = nearest_solution(sols, q_ik)
        ik["opw_max_difference_rad"] = float(np.nanmax(np.abs(near - q_ik)))
        ik["opw_solutions_per_point"] = [int(np.sum(~np.isnan(s).any(axis=1))) for s in sols]
    except ImportError:  # pragma: no cover - the analytic IK module is part of the package
        ik["opw_max_difference_rad"] = None
        notes.append("The OPW cross-check was skipped: planner.kinematics.opw is missing.")
    if ik.get("opw_max_difference_rad") is not None and ik["opw_max_difference_rad"] > 1e-6:
        raise IKError(
            f"DLS and OPW IK disagree by {ik['opw_max_difference_rad']:.3g} rad on the paper case"
        )
    box = doc.get("search", {})
    lower, upper = float(box.get("lower_s", 0.1)), float(box.get("upper_s", 4.0))
    manual = np.asarray(box.get("manual_durations_s", [4.0, 4.0, 4.0]), dtype=float)
    # shared by both presets; ``ik`` and ``notes`` are filled further below for the datasheet
    common = {"lower": lower, "upper": upper, "manual": manual, "ik": ik, "paper": ref,
              "notes": notes}
    if limits == "paper":
        v = math.radians(float(doc["limits"]["velocity_deg_s"]))
        lim = JointLimits.uniform(6, velocity=v)
        case = Case(
            name=str(doc.get("name", "irb2600-paper-case")),
            robot=robot,
            robot_name=robot.name,
            limits_preset="paper",
            waypoints=q_ik,
            limits=lim,
            targets=T[:, :3, 3].copy(),
            **common,
        )
    else:
        from planner.kinematics.irb2600 import abb_range_report, paper_to_abb

        abb = Robot.load("irb2600")
        w_abb = paper_to_abb(q_ik)
        rep = abb_range_report(q_ik)
        if rep.violations:
            raise InfeasibleError(f"paper waypoints outside the IRB 2600 axis ranges: {rep}")
        lim = JointLimits.from_robot(abb)
        fk_abb = np.array([abb.fk(q) for q in w_abb])
        notes.append(
            "Datasheet preset: ABB-convention model `irb2600`, waypoints mapped with q_abb = "
            "(q1, q2 - 90 deg, q3, q4 + 180 deg, -q5, q6 - 90 deg); real axis ranges and speeds "
            "(175, 175, 175, 360, 360, 500 deg/s)."
        )
        if abb.acceleration_limits is not None or abb.jerk_limits is not None:
            notes.append(
                "The acceleration and jerk limits are ASSUMPTIONS (abb.dh.toml): ABB publishes "
                "none."
            )
        ik["max_mapped_tool_position_difference_m"] = float(
            np.linalg.norm(fk_abb[:, :3, 3] - fk[:, :3, 3], axis=1).max()
        )
        case = Case(
            name=str(doc.get("name", "irb2600-paper-case")) + "-datasheet",
            robot=abb,
            robot_name=abb.name,
            limits_preset="datasheet",
            waypoints=w_abb,
            limits=lim,
            targets=fk_abb[:, :3, 3].copy(),
            waypoints_paper_convention=q_ik,
            **common,
        )
    case.timings["ik"] = time.perf_counter() - t0
    return case


def case_from_spec(robot, spec: WaypointSpec, robot_name: str | None = None) -> Case:
    """A planning case for any robot from a parsed waypoint file.

    Joint waypoints are checked against the robot's joint count and position limits; Cartesian
    ones are solved by DLS IK (the first from ``spec.seed`` or the middle of the joint range,
    the next ones from the previous solution, so one arm configuration is kept).

    Raises :class:`IKError` for an unreachable Cartesian waypoint and :class:`InputError` for
    joint waypoints of the wrong size or outside the robot's range.
    """
    t0 = time.perf_counter()
    nq = int(robot.nq)
    notes: list[str] = []
    ik = None
    targets = None
    if spec.kind == "joint":
        W = np.asarray(spec.joints, dtype=float)
        if W.shape[1] != nq:
            raise InputError(
                f"{spec.source}: [waypoints] has {W.shape[1]} joint values per row; robot "
                f"{robot.name} has {nq} joints"
            )
        lo, up = np.asarray(robot.lower), np.asarray(robot.upper)
        bad = np.argwhere((W < lo - 1e-9) | (W > up + 1e-9))
        if bad.size:
            r, j = (int(v) for v in bad[0])
            raise InputError(
                f"{spec.source}: waypoint {r + 1} joint {j + 1} = {W[r, j]:.6g} rad is outside "
                f"the robot's range [{lo[j]:.6g}, {up[j]:.6g}] rad"
            )
    else:
        seed = spec.seed
        if seed is not None and seed.shape != (nq,):
            raise InputError(
                f"{spec.source}: [waypoints] seed has {seed.shape[0]} values; robot {robot.name} "
                f"has {nq} joints"
            )
        if spec.rotations is not None:
            T = np.tile(np.eye(4), (4, 1, 1))
            T[:, :3, :3] = spec.rotations
            T[:, :3, 3] = spec.positions
            tg = list(T)
            position_only = False
        else:
            tg = list(spec.positions)
            position_only = True
            notes.append("Cartesian waypoints without orientations: position-only IK.")
        seeds: list[np.ndarray | None] = [seed] + [None] * 3
        W, results = _solve_ik_chain(robot, tg, seeds, position_only)
        fk = np.array([robot.fk(q) for q in W])
        ik = {
            "method": "DLS (Pinocchio), chained from the previous waypoint",
            "max_position_error_m": float(
                np.linalg.norm(fk[:, :3, 3] - spec.positions, axis=1).max()
            ),
            "max_orientation_error_rad": float(max(r.orientation_error for r in results)),
            "max_deviation_from_table8_rad": None,
        }
        targets = np.asarray(spec.positions, dtype=float)
    lim_arr = spec.limit_arrays(nq)
    limits = JointLimits(
        lower=np.asarray(robot.lower, dtype=float),
        upper=np.asarray(robot.upper, dtype=float),
        velocity=lim_arr["velocity"],
        acceleration=lim_arr["acceleration"],
        jerk=lim_arr["jerk"],
        n=nq,
    )
    case = Case(
        name=spec.name or robot.name,
        robot=robot,
        robot_name=robot_name or robot.name,
        limits_preset="file",
        waypoints=W,
        limits=limits,
        lower=spec.lower,
        upper=spec.upper,
        manual=np.asarray(spec.manual_durations, dtype=float),
        ik=ik,
        targets=targets,
        notes=notes,
    )
    case.timings["ik"] = time.perf_counter() - t0
    return case


# ------------------------------------------------------------------------------------------
# Optimisation helpers
# ------------------------------------------------------------------------------------------
def _optimize(
    kind: str,
    waypoints: np.ndarray,
    limits: JointLimits,
    lower: float,
    upper: float,
    algorithm: str,
    pop_size: int,
    max_fes: int,
    seed: int | np.random.SeedSequence,
    **options: Any,
) -> tuple[np.ndarray, float, Any]:
    """Minimise one timing problem; return ``(durations (3,), total, OptimizeResult)``."""
    from planner.optimize import minimize

    obj, to_d = _objective(kind, waypoints, limits, lower, upper)
    rng_seed = (
        int(np.random.SeedSequence(seed).generate_state(1)[0])
        if not isinstance(seed, int)
        else seed
    )
    res = minimize(
        obj,
        np.array([[lower, upper]] * 3),
        algorithm=algorithm,
        pop_size=pop_size,
        max_fes=max_fes,
        seed=rng_seed,
        **options,
    )
    d = to_d(res.x)
    return d, float(np.sum(d)), res


def _ablation_run(
    kind: str,
    waypoints: np.ndarray,
    limits: JointLimits,
    lower: float,
    upper: float,
    algorithm: str,
    pop_size: int,
    max_fes: int,
    seed: int,
    options: dict[str, Any] | None = None,
) -> tuple[float, bool, np.ndarray, np.ndarray]:
    """One ablation run: ``(total of the timing found, feasible, history nfev, history best)``."""
    d, total, res = _optimize(
        kind, waypoints, limits, lower, upper, algorithm, pop_size, max_fes, seed,
        **(options or {}),
    )
    feas = _feasible(waypoints, limits, d, lower, upper)
    return total, feas, np.asarray(res.history.nfev), np.asarray(res.history.best)


#: Tolerance of the "evaluations to the optimum" statistic of the ablation (s).
REACH_TOL = 1e-6


def _add_speed(ablation: dict[str, Any]) -> None:
    """Per algorithm: median over runs of the evaluations after which the best-so-far is
    within :data:`REACH_TOL` of the reference optimum (``None`` if fewer than half get there)."""
    ref = ablation.get("reference_optimum_s")
    for name, runs in ablation.get("curves", {}).items():
        hits = []
        for nfev, best in runs:
            ok = np.nonzero(np.asarray(best) <= ref + REACH_TOL)[0]
            hits.append(float(np.asarray(nfev)[ok[0]]) if ok.size else math.inf)
        med = float(np.median(hits)) if hits else math.inf
        ablation[name]["evaluations_to_optimum"] = med if math.isfinite(med) else None
    ablation["reach_tolerance_s"] = REACH_TOL


def _ablation_indexed(item: tuple[int, tuple]) -> tuple[int, tuple]:
    return item[0], _ablation_run(*item[1])


class _AblationRunner:
    """The ablation runs, started early in worker processes so that they overlap the other
    phases of the pipeline (they depend on nothing but the case).

    With ``n_jobs > 1`` on a platform with ``fork``, ``n_jobs`` forked workers (no re-import,
    milliseconds to start) take the runs as soon as :meth:`start` is called; :meth:`collect`
    waits for them. Otherwise (``n_jobs == 1``, or no fork: joblib's loky backend) the runs
    happen in :meth:`collect`. Results keep the order of the jobs; each run has its own seed, so
    the numbers do not depend on ``n_jobs``.
    """

    def __init__(
        self,
        case: Case,
        kind: str,
        runs: int,
        pop_size: int,
        max_fes: int,
        seed: int,
        n_jobs: int,
    ) -> None:
        j = case.ablation_joint
        w = case.waypoints[:, j : j + 1]
        lim = case.limits.subset(j)
        self.meta: dict[str, Any] = {
            "runs": int(runs),
            "max_fes": int(max_fes),
            "pop_size": int(pop_size),
            "joint": int(j + 1),
            "objective": kind,
            "algorithms": {
                name: {"algorithm": alg, "options": dict(opts)}
                for name, (alg, opts) in ABLATION_ALGORITHMS.items()
            },
        }
        self.jobs: list[tuple[str, tuple]] = []
        for a_idx, (name, (alg, opts)) in enumerate(ABLATION_ALGORITHMS.items()):
            for r in range(max(0, runs)):
                s = int(np.random.SeedSequence([seed, 1000 + a_idx, r]).generate_state(1)[0])
                self.jobs.append(
                    (
                        name,
                        (kind, w, lim, case.lower, case.upper, alg, pop_size, max_fes, s, opts),
                    )
                )
        self.n_jobs = max(1, min(int(n_jobs), len(self.jobs) or 1))
        self._pool = None
        self._iter = None
        self.t_start = time.perf_counter()

    def start(self) -> _AblationRunner:
        """Hand the runs to forked workers (no-op for ``n_jobs == 1`` or no fork)."""
        if self.n_jobs > 1 and self.jobs:
            import multiprocessing as mp

            try:
                ctx = mp.get_context("fork")
            except ValueError:  # pragma: no cover - no fork on this platform
                return self
            self._pool = ctx.Pool(self.n_jobs)
            items = list(enumerate(a for _, a in self.jobs))
            self._iter = self._pool.imap_unordered(_ablation_indexed, items, chunksize=2)
        self.t_start = time.perf_counter()
        return self

    def close(self) -> None:
        """Stop the workers (also on errors and Ctrl-C)."""
        if self._pool is not None:
            self._pool.terminate()
            self._pool.join()
            self._pool = None

    def _results(self, progress: Progress | None) -> list[tuple]:
        args = [a for _, a in self.jobs]
        out: list[tuple | None] = [None] * len(args)
        if self._iter is not None:
            for i, r in self._iter:
                out[i] = r
                if progress:
                    progress("ablation", 1)
            self.close()
        elif self.n_jobs > 1:  # pragma: no cover - platforms without fork
            from joblib import Parallel, delayed

            res = Parallel(n_jobs=self.n_jobs)(delayed(_ablation_run)(*a) for a in args)
            out = list(res)
            if progress:
                progress("ablation", len(args))
        else:
            for i, a in enumerate(args):
                out[i] = _ablation_run(*a)
                if progress:
                    progress("ablation", 1)
        return out  # type: ignore[return-value]

    def collect(self, progress: Progress | None = None) -> dict[str, Any]:
        """Wait for every run; return the ablation summary (Table 9) with the curves."""
        out = dict(self.meta)
        if not self.jobs:
            for name in ABLATION_ALGORITHMS:
                out[name] = {"best": None, "mean": None, "std": None}
            out["curves"] = {}
            return out
        try:
            results = self._results(progress)
        finally:
            self.close()
        curves: dict[str, list] = {name: [] for name in ABLATION_ALGORITHMS}
        finals: dict[str, list] = {name: [] for name in ABLATION_ALGORITHMS}
        infeasible: dict[str, int] = dict.fromkeys(ABLATION_ALGORITHMS, 0)
        for (name, _), (total, feas, nfev, best) in zip(self.jobs, results, strict=True):
            finals[name].append(total if feas else math.nan)
            infeasible[name] += 0 if feas else 1
            curves[name].append((nfev, best))
        for name in ABLATION_ALGORITHMS:
            vals = np.asarray(finals[name], dtype=float)
            good = vals[np.isfinite(vals)]
            out[name] = {
                "best": float(good.min()) if good.size else None,
                "mean": float(good.mean()) if good.size else None,
                "std": float(good.std(ddof=1)) if good.size > 1 else 0.0 if good.size else None,
                "infeasible_runs": int(infeasible[name]),
                "values": vals.tolist(),
            }
        out["curves"] = curves
        out["wall_s"] = time.perf_counter() - self.t_start
        return out


# ------------------------------------------------------------------------------------------
# The pipeline
# ------------------------------------------------------------------------------------------
def _sync_dict(sr, reference_total: float | None = None) -> dict[str, Any]:
    d = {
        "durations_s": [float(v) for v in sr.durations],
        "total_s": float(sr.total_s),
        "feasible": bool(sr.feasible),
    }
    rep = sr.report
    if rep.peaks.qd is not None:
        d["peak_velocity_rad_s"] = rep.peaks.qd[0].tolist()
    if rep.peaks.qdd is not None:
        d["peak_acceleration_rad_s2"] = rep.peaks.qdd[0].tolist()
    if reference_total is not None:
        d["reference_total_s"] = float(reference_total)
    return d


def plan_case(
    case: Case,
    algorithm: str = "tfho",
    max_fes: int = 15000,
    pop_size: int = 30,
    runs: int = 30,
    seed: int = 0,
    objective: str = "scaled",
    n_jobs: int = 2,
    progress: Progress | None = None,
    toppra: bool = True,
    defer_ablation: bool = False,
    ablation_objective: str = "penalty",
) -> PlanResult:
    """Run stages 2-7 of the pipeline on ``case`` (see the module docstring).

    Parameters
    ----------
    case: from :func:`load_paper_case` or :func:`case_from_spec`.
    algorithm: optimizer registry name (``"tfho"``, ``"fho"``, ``"pso"``...).
    max_fes, pop_size: budget and population of every optimisation (evaluations, individuals).
    runs: ablation runs per algorithm (0 skips the ablation).
    seed: master seed; every optimisation gets its own child seed.
    objective: ``"scaled"`` or ``"penalty"`` (see the module docstring).
    n_jobs: processes for the ablation (joblib); 1 runs it in this process.
    progress: ``callback(phase, steps_done)`` for progress bars.
    toppra: run the TOPP-RA comparison.
    ablation_objective: objective of the ablation, ``"penalty"`` (default: the paper's Table 9
        setting) or ``"scaled"``.
    defer_ablation: return while the ablation still runs in its worker processes (it started
        first and overlaps everything else); :meth:`PlanResult.finish_ablation` waits for it
        (:func:`planner.case.report.write_outputs` does). Call :meth:`PlanResult.close` if the
        result is abandoned.

    Raises
    ------
    InfeasibleError: no timing in the box satisfies the limits (per joint or coupled).
    """
    from planner.optimize import ALGORITHMS

    if algorithm not in ALGORITHMS:
        raise InputError(f"unknown algorithm {algorithm!r}; valid: {', '.join(ALGORITHMS)}")
    for label, value in (("objective", objective), ("ablation_objective", ablation_objective)):
        if value not in OBJECTIVES:
            raise InputError(f"{label} must be one of {OBJECTIVES}, got {value!r}")
    timings = dict(case.timings)
    # the ablation depends on nothing else: start it first, it overlaps the other phases
    ablation_runner = _AblationRunner(
        case, ablation_objective, runs, pop_size, max_fes, seed, n_jobs
    )
    ok = False
    try:
        res = _plan_phases(
            case,
            algorithm,
            max_fes,
            pop_size,
            seed,
            objective,
            progress,
            toppra,
            timings,
            ablation_runner.start(),
        )
        res.pending_ablation = ablation_runner
        if not defer_ablation:
            res.finish_ablation(progress)
        ok = True
        return res
    finally:
        if not ok:
            ablation_runner.close()


def _plan_phases(
    case: Case,
    algorithm: str,
    max_fes: int,
    pop_size: int,
    seed: int,
    objective: str,
    progress: Progress | None,
    toppra: bool,
    timings: dict[str, float],
    ablation_runner: _AblationRunner,
) -> PlanResult:
    W, lim, lo, up = case.waypoints, case.limits, case.lower, case.upper
    n = case.n
    box = (lo, up)

    # ---- feasibility first: the reference optimum of the coupled problem -------------------
    t0 = time.perf_counter()
    coupled_ref = reference_optimum(CoupledTimingProblem(W, lim, box))
    if not coupled_ref.feasible:
        raise InfeasibleError(
            f"no timing in the box [{lo}, {up}] s satisfies the limits for all joints "
            f"(smallest relative violation {coupled_ref.min_violation:.4g} at t = "
            f"{np.round(coupled_ref.least_violating, 4).tolist()} s)"
        )
    refs = []
    for j in range(n):
        r = reference_optimum(JointTimingProblem.for_joint(W, lim, j, box))
        refs.append(r)
        if progress:
            progress("reference", 1)
    timings["reference"] = time.perf_counter() - t0

    # ---- per joint --------------------------------------------------------------------------
    t0 = time.perf_counter()
    per_d = np.zeros((n, 3))
    for j in range(n):
        s = int(np.random.SeedSequence([seed, 1, j]).generate_state(1)[0])
        d, _, _ = _optimize(
            objective, W[:, j : j + 1], lim.subset(j), lo, up, algorithm, pop_size, max_fes, s
        )
        if not _feasible(W[:, j : j + 1], lim.subset(j), d, lo, up):
            # the optimizer ended on an infeasible point: keep the reference optimum and say so
            case.notes.append(
                f"Joint {j + 1}: {algorithm} found no feasible timing; the reference optimum "
                "is used for it."
            )
            d = refs[j].durations.copy()
        per_d[j] = d
        if progress:
            progress("per_joint", 1)
    timings["per_joint"] = time.perf_counter() - t0

    # ---- synchronisation ------------------------------------------------------------------
    t0 = time.perf_counter()
    smax = synchronize_max(per_d, W, lim)
    s = int(np.random.SeedSequence([seed, 2]).generate_state(1)[0])
    dc, _, _ = _optimize(objective, W, lim, lo, up, algorithm, pop_size, max_fes, s)
    coupled_note = None
    if not _feasible(W, lim, dc, lo, up):
        coupled_note = (
            f"{algorithm} found no feasible shared timing; the plan uses the reference optimum."
        )
        dc = coupled_ref.durations.copy()
    from planner.trajectory.timing import SyncResult

    rep_c = check_feasibility(W, dc[None, :], lim)
    scoup = SyncResult(dc, float(dc.sum()), bool(rep_c.feasible[0]), rep_c)
    sync_max = _sync_dict(smax)
    sync_coupled = _sync_dict(scoup, coupled_ref.total_s)
    sync_coupled["gap_to_reference_s"] = float(scoup.total_s - coupled_ref.total_s)
    sync_coupled["reference_durations_s"] = coupled_ref.durations.tolist()
    if coupled_note:
        sync_coupled["note"] = coupled_note
        case.notes.append(coupled_note)
    timings["synchronize"] = time.perf_counter() - t0

    # ---- manual baseline ------------------------------------------------------------------
    man = manual_baseline(W, lim, case.manual)
    manual = _sync_dict(man)

    # ---- the plan, sampled ----------------------------------------------------------------
    t0 = time.perf_counter()
    traj = Trajectory353(W, dc)
    t, q, qd, qdd, qddd = traj.sample(SAMPLE_DT)
    ee = case.robot.fk_batch(q)[:, :3, 3]
    ee_knots = case.robot.fk_batch(W)[:, :3, 3]
    samples = {"t": t, "q": q, "qd": qd, "qdd": qdd, "qddd": qddd, "ee": ee, "ee_knots": ee_knots}
    timings["sample"] = time.perf_counter() - t0

    # ---- TOPP-RA ------------------------------------------------------------------------------
    t0 = time.perf_counter()
    toppra_out: dict[str, Any] = {}
    if toppra:
        toppra_out = _toppra(case, traj, samples)
    timings["toppra"] = time.perf_counter() - t0

    ablation: dict[str, Any] = dict(ablation_runner.meta)  # filled by finish_ablation()

    return PlanResult(
        case=case,
        algorithm=algorithm,
        objective=objective,
        seed=int(seed),
        max_fes=int(max_fes),
        pop_size=int(pop_size),
        per_joint_durations=per_d,
        per_joint_totals=per_d.sum(axis=1),
        per_joint_reference=np.array([r.total_s for r in refs]),
        per_joint_reference_durations=np.array([r.durations for r in refs]),
        sync_max=sync_max,
        sync_coupled=sync_coupled,
        manual=manual,
        ablation=ablation,
        toppra=toppra_out,
        trajectory=traj,
        samples=samples,
        timings=timings,
    )


def _toppra(case: Case, traj: Trajectory353, samples: dict[str, np.ndarray]) -> dict[str, Any]:
    """TOPP-RA on the plan's path and on a cubic spline through the waypoints."""
    from planner.baseline import retime_ppoly, retime_spline

    lim = case.limits
    pk = traj.peaks()
    vel = np.asarray(lim.velocity, dtype=float)
    if lim.acceleration is not None and np.all(np.isfinite(lim.acceleration)):
        acc = np.asarray(lim.acceleration, dtype=float)
        source = "the robot's acceleration limits"
    else:
        acc = np.asarray(pk.qdd, dtype=float).copy()
        source = "the peak acceleration of each joint in the 3-5-3 plan (no acceleration limit)"
    # a joint that does not move has a zero peak: give it a harmless positive limit
    acc = np.where(acc > 1e-12, acc, 1.0)
    same = retime_ppoly(traj.to_ppoly(), vel, acc)
    spline = retime_spline(case.waypoints, vel, acc)
    return {
        "same_path": same,
        "spline_path": spline,
        "acceleration_limits_rad_s2": acc.tolist(),
        "velocity_limits_rad_s": vel.tolist(),
        "acceleration_source": source,
        "plan_peak_velocity_rad_s": np.asarray(pk.qd).tolist(),
        "plan_peak_acceleration_rad_s2": np.asarray(pk.qdd).tolist(),
        "plan_peak_jerk_rad_s3": np.asarray(pk.qddd).tolist(),
    }
