"""Pareto planning: time / energy / smoothness fronts of a case, for both trajectory families.

:func:`plan_pareto` turns a :class:`planner.case.results.Case` into a multi-objective problem
of one family and returns a typed :class:`ParetoPlan`:

1. **problem** -- :class:`PlanningProblem`: the decision vector is the family's own
   (``"353"``: the N-1 segment durations of the 3-5-...-5-3 polynomials in the
   :class:`planner.timing.DurationProblem` box; ``"jerk-limited"``: the
   :class:`planner.timing.knot_states.KnotStateProblem` normalised knot states in ``[-1, 1]``);
   the objectives (:data:`OBJECTIVES`) are evaluated on a whole population at once, the
   infeasible rows (limits, joint ranges, box, torques) get the summed relative violation as
   pymoo's constraint ``G`` and no objective values;
2. **front** -- :func:`planner.optimize.minimize_pareto` (NSGA-II / NSGA-III / SMS-EMOA);
3. **comparison** -- :func:`planner.optimize.weighted_sum_front` of our optimizers (TFHO, PSO,
   ...) at the same evaluation budget; every hypervolume is taken at one common reference
   point (the given one, else the nadir of all fronts plus 10 % of their range);
4. **verification** -- every front point's torques are recomputed on a dense grid
   (:data:`CHECK_DT`); a point whose torque exceeds a limit between the search's samples is
   removed (the report says how many);
5. **knee** -- the front's knee point (:func:`planner.optimize.knee_index`) planned in full:
   trajectory, samples, peaks against the limits, torques and energy on the dense grid.

Energy (the "small adapter"): :class:`BatchDynamics` samples every candidate at
``samples_per_piece`` points per piece (``batch.piece_samples``), computes the joint torques by
RNEA (:func:`planner.kinematics.dynamics.joint_torques`) and integrates
:func:`~planner.kinematics.dynamics.mechanical_energy` (``sum_j integral |tau_j qd_j| dt``, J)
and :func:`~planner.kinematics.dynamics.thermal_proxy` (``sum_j integral tau_j^2 dt``) piece by
piece with the trapezoid rule, and the peak torque over its limit from the same samples. It
needs a robot with inertias (an :class:`InputError` naming the massless links otherwise).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner.case.results import Case
from planner.errors import InputError
from planner.families import FAMILY_NAMES, JERK_LIMITED, POLYNOMIAL
from planner.families import family as lookup_family
from planner.kinematics.dynamics import (
    EnergyMetrics,
    energy_metrics,
    joint_torques,
    mechanical_energy,
    thermal_proxy,
)
from planner.objectives.jerk import IntegratedSquaredJerk, PeakJerkRatio
from planner.trajectory.jerk_limited import TrajectoryBatch
from planner.trajectory.peaks import Peaks
from planner.trajectory.samples import PieceSamples

__all__ = [
    "CHECK_DT",
    "DEFAULT_SAMPLES",
    "FAMILIES",
    "OBJECTIVES",
    "BatchDynamics",
    "FrontComparison",
    "KneePlan",
    "ObjectiveSpec",
    "ParetoPlan",
    "PhaseBatch",
    "PlanningProblem",
    "parse_objectives",
    "parse_ref_point",
    "plan_pareto",
]

_Arr = NDArray[np.float64]

#: Trajectory families a front can be planned for (:mod:`planner.families`).
FAMILIES = FAMILY_NAMES
#: Samples per piece of the energy and torque evaluation during the search.
DEFAULT_SAMPLES = 16
#: Step (s) of the dense torque check of the front points and of the knee's energy figures.
CHECK_DT = 0.005
#: Sample step (s) of the knee's trajectory.csv and animation (the knots are added).
SAMPLE_DT = 0.01
#: A dense torque peak up to this relative amount over the limit counts as within it (rounding).
TORQUE_TOLERANCE = 1e-9


@dataclass(frozen=True)
class ObjectiveSpec:
    """One objective a front can trade off.

    ``name`` (CLI), ``label`` (figures, reports), ``unit``, ``column`` (front.csv header),
    ``dynamics`` (needs the robot's inertias), ``description`` (one sentence for the report).
    """

    name: str
    label: str
    unit: str
    column: str
    dynamics: bool
    description: str

    @property
    def axis(self) -> str:
        """Axis label with the unit, e.g. ``"total time (s)"``."""
        return f"{self.label} ({self.unit})" if self.unit != "1" else self.label


#: The objectives by name (``--objectives time,energy,jerk``).
OBJECTIVES: dict[str, ObjectiveSpec] = {
    s.name: s
    for s in (
        ObjectiveSpec("time", "total time", "s", "time_s", False,
                      "total duration of the motion, the sum of the segment durations"),
        ObjectiveSpec("energy", "mechanical energy", "J", "energy_J", True,
                      "sum_j integral abs(tau_j qd_j) dt: the work of every joint's motor, "
                      "braking counted as spent (no regeneration)"),
        ObjectiveSpec("thermal", "thermal proxy", "N^2 m^2 s", "thermal_N2m2s", True,
                      "sum_j integral tau_j^2 dt: proportional to the copper losses of motors "
                      "with equal torque constants and winding resistances"),
        ObjectiveSpec("jerk", "integrated squared jerk", "rad^2/s^5", "jerk_rad2_s5", False,
                      "sum_j integral qddd_j^2 dt, exact for both families"),
        ObjectiveSpec("peak-jerk", "peak jerk / limit", "1", "peak_jerk_ratio", False,
                      "max_j peak |qddd_j| / jerk limit_j, from the exact peaks"),
    )
}  # fmt: skip


def parse_objectives(spec: str | Sequence[str]) -> tuple[str, ...]:
    """Objective names from ``"time,energy"`` or a sequence: at least 2, known, no repeats.

    Raises :class:`InputError` naming the bad entry and the valid names.
    """
    names = [s.strip() for s in spec.split(",")] if isinstance(spec, str) else [
        str(s).strip() for s in spec
    ]
    names = [s for s in names if s]
    bad = [s for s in names if s not in OBJECTIVES]
    if bad:
        raise InputError(
            f"unknown objective(s) {bad}; expected a comma list of {list(OBJECTIVES)}"
        )
    dup = sorted({s for s in names if names.count(s) > 1})
    if dup:
        raise InputError(f"objective(s) {dup} given twice in {names}")
    if len(names) < 2:
        raise InputError(
            f"a Pareto front needs at least 2 objectives, got {names}; e.g. time,energy "
            "(for time alone use `planner plan`)"
        )
    return tuple(names)


def parse_ref_point(spec: str | ArrayLike | None, k: int) -> _Arr | None:
    """A reference point of ``k`` finite numbers from ``"12,300"`` or an array (``None`` stays).

    In the objectives' units (s, J, ...). Raises :class:`InputError` for a wrong count or a
    non-number.
    """
    if spec is None:
        return None
    if isinstance(spec, str):
        parts = [p.strip() for p in spec.split(",")]
        try:
            vals = [float(p) for p in parts]
        except ValueError:
            raise InputError(
                f"reference point {spec!r} must be {k} comma-separated numbers (one per "
                "objective, in their units)"
            ) from None
    else:
        vals = list(np.asarray(spec, dtype=float).ravel())
    r = np.asarray(vals, dtype=float)
    if r.shape != (k,) or not np.all(np.isfinite(r)):
        raise InputError(
            f"reference point {spec!r} must be {k} finite numbers (one per objective), got "
            f"{r.tolist()}"
        )
    return r


# ------------------------------------------------------------------------------------------
# Batches of built jerk-limited trajectories, sampled in one vectorised pass
# ------------------------------------------------------------------------------------------
class PhaseBatch(TrajectoryBatch):
    """A :class:`TrajectoryBatch` of :class:`~planner.trajectory.jerk_limited.
    JerkLimitedTrajectory` objects whose :meth:`piece_samples` evaluates all candidates and
    joints at once from their phase tables (the same values as ``evaluate``, one searchsorted
    per joint instead of four evaluations)."""

    def piece_samples(self, k: int) -> PieceSamples:
        """``k`` samples per segment, both ends included: ``t (m, P, k)``, values
        ``(m, P, k, n)``; at a knot the next segment's jerk, after the end jerk 0."""
        if k in self._samples:
            return self._samples[k]
        m, P, n = self.m, self.n_pieces, self.n
        s = np.linspace(0.0, 1.0, int(k))
        kn = np.array([np.asarray(t.knots, dtype=float) for t in self.trajectories])  # (m, N)
        t = kn[:, :-1, None] + np.diff(kn, axis=1)[:, :, None] * s  # (m, P, k)
        tables = [tr.phase_table() for tr in self.trajectories]
        S, P0, V0, A0, J, L = (np.array([tb[i] for tb in tables]) for i in range(6))  # (m,n,K)
        K = S.shape[2]
        flat = t.reshape(m, -1)  # (m, T)
        tc = np.clip(flat, 0.0, kn[:, -1:])
        idx = np.empty((m, n, flat.shape[1]), dtype=np.intp)
        for i in range(m):
            for j in range(n):
                idx[i, j] = np.searchsorted(S[i, j], tc[i], side="right") - 1
        np.clip(idx, 0, K - 1, out=idx)
        g = lambda a: np.take_along_axis(a, idx, axis=2)  # noqa: E731
        s0, p0, v0, a0, jj, ln = g(S), g(P0), g(V0), g(A0), g(J), g(L)
        tau = np.clip(tc[:, None, :] - s0, 0.0, ln)
        q = p0 + tau * (v0 + tau * (0.5 * a0 + tau * jj / 6.0))
        qd = v0 + tau * (a0 + 0.5 * tau * jj)
        qdd = a0 + tau * jj
        qddd = np.where(tc[:, None, :] >= kn[:, -1:, None], 0.0, jj)

        def shape(a: _Arr) -> _Arr:  # (m, n, P*k) -> (m, P, k, n)
            return np.ascontiguousarray(a.reshape(m, n, P, k).transpose(0, 2, 3, 1))

        out = PieceSamples(t, shape(q), shape(qd), shape(qdd), shape(qddd))
        self._samples[k] = out
        return out


# ------------------------------------------------------------------------------------------
# The energy adapter
# ------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class DynamicsValues:
    """Dynamics of ``m`` candidates from their piece samples.

    ``mechanical`` ``(m,)`` J, ``thermal`` ``(m,)`` N^2 m^2 s, ``peak_torque`` ``(m, n)`` N m
    (at the samples), ``torque_ratio`` ``(m, n)`` peak / limit (``None`` without limits).
    """

    mechanical: _Arr
    thermal: _Arr
    peak_torque: _Arr
    torque_ratio: _Arr | None


class BatchDynamics:
    """Torques, energy and torque ratios of a batch of candidates (the energy adapter).

    Parameters
    ----------
    robot: a :class:`planner.Robot` with inertias (:meth:`Robot.require_inertias`).
    samples_per_piece: samples per piece (both ends included) of the RNEA and the trapezoid
        integrals (>= 3).
    torque_limits: ``(n,)`` symmetric torque limits (N m, ``inf`` = unlimited) or ``None``
        (no torque check).

    :meth:`evaluate` ``(batch) -> DynamicsValues``; ``calls`` counts the RNEA evaluations.
    """

    def __init__(
        self,
        robot: Any,
        samples_per_piece: int = DEFAULT_SAMPLES,
        torque_limits: ArrayLike | None = None,
    ) -> None:
        robot.require_inertias("the energy and torque objectives")
        if not isinstance(samples_per_piece, (int, np.integer)) or samples_per_piece < 3:
            raise InputError(
                f"samples_per_piece must be an integer >= 3, got {samples_per_piece!r}"
            )
        self.robot = robot
        self.k = int(samples_per_piece)
        self.torque_limits = None if torque_limits is None else _torque_limits(
            torque_limits, robot.nq
        )
        self.calls = 0

    def evaluate(self, batch: Any) -> DynamicsValues:
        """Dynamics of every candidate of ``batch`` (``piece_samples``, ``m`` rows)."""
        s = batch.piece_samples(self.k)
        tau = joint_torques(self.robot, s.q, s.qd, s.qdd)  # (m, P, k, n)
        self.calls += int(np.prod(tau.shape[:-1]))
        mech = mechanical_energy(s.t, tau, s.qd).sum(axis=1)  # pieces (m, P) -> (m,)
        therm = thermal_proxy(s.t, tau).sum(axis=1)
        peak = np.abs(tau).max(axis=(1, 2))  # (m, n)
        ratio = None
        if self.torque_limits is not None:
            ratio = np.where(np.isfinite(self.torque_limits), peak / self.torque_limits, 0.0)
        return DynamicsValues(mech, therm, peak, ratio)


def _torque_limits(value: ArrayLike, n: int) -> _Arr:
    a = np.asarray(value, dtype=float)
    if a.ndim == 0:
        a = np.full(n, float(a))
    if a.shape != (n,) or np.any(np.isnan(a)) or np.any(a <= 0):
        raise InputError(
            f"torque limits must be {n} values > 0 N m (inf: unlimited), got {np.ravel(a)[:8]}"
        )
    return a.copy()


# ------------------------------------------------------------------------------------------
# The multi-objective problem of one family
# ------------------------------------------------------------------------------------------
class PlanningProblem:
    """The vectorised multi-objective problem of one family on one case.

    Parameters
    ----------
    case: the planning case (waypoints, limits, duration box, robot).
    objectives: names from :data:`OBJECTIVES` (>= 2, see :func:`parse_objectives`).
    family: ``"353"`` (durations) or ``"jerk-limited"`` (knot states).
    torque_limits: ``None`` (the robot's effort limits when it has inertias and effort limits,
        else no torque check), ``False`` (no torque check) or ``(n,)`` N m.
    samples_per_piece: of the energy and torque evaluation (:class:`BatchDynamics`).

    ``dim``, ``bounds (dim, 2)``; :meth:`evaluate` ``(X (m, dim)) -> (F (m, k), V (m,))``;
    :meth:`objectives_fn` and :meth:`constraint_fn` are what :func:`minimize_pareto` takes
    (one evaluation serves both: the last batch is cached). ``F`` is ``inf`` in infeasible
    rows (``V > 0``), which are never evaluated for their objectives.
    """

    def __init__(
        self,
        case: Case,
        objectives: Sequence[str] | str,
        family: str = "353",
        torque_limits: ArrayLike | bool | None = None,
        samples_per_piece: int = DEFAULT_SAMPLES,
    ) -> None:
        self.case = case
        self.names = parse_objectives(objectives)
        self.specs = tuple(OBJECTIVES[s] for s in self.names)
        try:
            self._family = lookup_family(family)
        except InputError:
            raise InputError(f"family must be one of {list(FAMILIES)}, got {family!r}") from None
        self.family = family = self._family.name
        poly = self._family is POLYNOMIAL
        lim = case.limits
        robot = case.robot
        notes: list[str] = []
        from planner.case.plan import case_constraints

        #: the constraint hooks' limits that join the front (planner.case.hooks, in_pareto)
        self.extra = case_constraints(case, pareto=True)
        if self.extra:
            notes.append(
                "Every front point also keeps: "
                + "; ".join(c.describe() for c in self.extra) + "."
            )
        if poly:
            self.problem: Any = POLYNOMIAL.problem(
                case.waypoints, lim, case.bounds, objective="penalty", constraints=self.extra
            )
            self.bounds = self.problem.bounds.copy()
        else:
            if lim.acceleration is None or lim.jerk is None:
                missing = [k for k, v in (("acceleration", lim.acceleration), ("jerk", lim.jerk))
                           if v is None]  # fmt: skip
                raise InputError(
                    f"the jerk-limited family needs acceleration and jerk limits per joint; "
                    f"{' and '.join(missing)} not given (add [limits] acceleration_* / jerk_* "
                    "to the task file, or use --family 353)"
                )
            self.problem = JERK_LIMITED.problem(case.waypoints, lim, constraints=self.extra)
            if self.problem.dim == 0:
                raise InputError(
                    "the jerk-limited family with 2 waypoints has no free knot state: its only "
                    "motion is the time-optimal one, there is no front"
                )
            self.bounds = self.problem.bounds.copy()
        if "peak-jerk" in self.names:
            if lim.jerk is None:
                raise InputError(
                    "the peak-jerk objective needs jerk limits; give [limits] jerk_* in the "
                    "task file (or use the jerk objective, the integrated squared jerk)"
                )
            if not poly:
                raise InputError(
                    "the peak-jerk objective is 1 for every motion of the jerk-limited family "
                    "(each time-optimal ruckig segment drives some joint at its full jerk), so "
                    "it trades nothing off; use the jerk objective (integrated squared jerk) or "
                    "--family 353"
                )
            self._peak_jerk = PeakJerkRatio(lim.jerk)
        self._isj = IntegratedSquaredJerk()
        needs_dyn = any(s.dynamics for s in self.specs)
        if torque_limits is False:
            tl = None
            self.torque_source = "no torque check (torque_limits=False)"
        elif torque_limits is None or torque_limits is True:
            eff = getattr(robot, "effort_limits", None)
            if eff is not None and bool(getattr(robot, "has_inertias", False)):
                tl = np.asarray(eff, dtype=float)
                self.torque_source = f"the effort limits of {robot.name}"
            else:
                if torque_limits is True:
                    robot.require_inertias("the torque check")
                    raise InputError(f"robot {robot.name!r} has no effort limits to check")
                tl = None
                lacks = "inertias" if not getattr(robot, "has_inertias", False) else (
                    "effort limits")
                self.torque_source = f"no torque check ({robot.name} has no {lacks})"
        else:
            tl = _torque_limits(torque_limits, case.n)
            self.torque_source = "given torque limits"
        self.dynamics = (
            BatchDynamics(robot, samples_per_piece, tl) if (needs_dyn or tl is not None) else None
        )
        self.torque_limits = None if self.dynamics is None else self.dynamics.torque_limits
        self.notes = notes
        self.nfev = 0
        self.eval_s = 0.0
        self._last: tuple[_Arr, _Arr, _Arr] | None = None

    # ---- shape -----------------------------------------------------------------------------
    @property
    def dim(self) -> int:
        """Number of decision variables."""
        return int(self.bounds.shape[0])

    @property
    def k(self) -> int:
        """Number of objectives."""
        return len(self.names)

    # ---- batches ---------------------------------------------------------------------------
    def _kinematic(self, X: _Arr) -> tuple[_Arr, NDArray[np.bool_]]:
        """``(violation (m,), ok (m,))`` of the family's own checks (limits, ranges, box)."""
        V = np.asarray(self.problem.violation(X), dtype=float)
        V = np.where(np.isnan(V), np.inf, V)
        return V, V <= 0.0

    def batch(self, X: ArrayLike) -> Any:
        """The family's batch of ``(m, dim)`` candidates that pass the kinematic checks
        (:class:`PolyBatch` of durations or :class:`PhaseBatch` of built trajectories)."""
        A = np.atleast_2d(np.asarray(X, dtype=float))
        if self._family is POLYNOMIAL:
            return POLYNOMIAL.batch(self.problem, A)
        return PhaseBatch([self.problem.trajectory(x) for x in A])

    def trajectory(self, x: ArrayLike) -> Any:
        """The trajectory of one candidate ``x (dim,)`` (``Trajectory353`` / ``PolyTrajectory``
        / ``JerkLimitedTrajectory``)."""
        return self._family.trajectory(self.problem, x)

    def segment_durations(self, X: ArrayLike) -> _Arr:
        """``(m, N-1)`` segment durations (s) of feasible candidates."""
        A = np.atleast_2d(np.asarray(X, dtype=float))
        if self._family is POLYNOMIAL:
            return A.copy()
        return np.array([self.problem.trajectory(x).segment_durations for x in A]).reshape(
            A.shape[0], -1
        )

    # ---- evaluation ------------------------------------------------------------------------
    def values(self, batch: Any) -> tuple[_Arr, _Arr]:
        """``(F (m, k), torque violation (m,))`` of a batch of kinematically feasible rows."""
        cols = []
        dyn = self.dynamics.evaluate(batch) if self.dynamics is not None else None
        for name in self.names:
            if name == "time":
                cols.append(np.asarray(batch.totals, dtype=float))
            elif name == "energy":
                cols.append(dyn.mechanical)  # type: ignore[union-attr]
            elif name == "thermal":
                cols.append(dyn.thermal)  # type: ignore[union-attr]
            elif name == "jerk":
                cols.append(self._isj.values(self.problem, batch))
            else:
                cols.append(self._peak_jerk.values(self.problem, batch))
        F = np.stack(cols, axis=1)
        tv = np.zeros(F.shape[0])
        if dyn is not None and dyn.torque_ratio is not None:
            tv = np.maximum(dyn.torque_ratio - 1.0, 0.0).sum(axis=1)
        return F, tv

    def evaluate(self, X: ArrayLike) -> tuple[_Arr, _Arr]:
        """``(F (m, k), V (m,))``: objective values (``inf`` where infeasible) and the summed
        relative violation (kinematic limits, joint ranges, box, torques; 0 iff feasible)."""
        t0 = time.perf_counter()
        A = np.atleast_2d(np.asarray(X, dtype=float))
        if A.ndim != 2 or A.shape[1] != self.dim:
            raise InputError(f"candidates must have shape (m, {self.dim}), got {A.shape}")
        m = A.shape[0]
        V, ok = self._kinematic(A)
        F = np.full((m, self.k), np.inf)
        rows = np.nonzero(ok)[0]
        if rows.size:
            Fi, tv = self.values(self.batch(A[rows]))
            F[rows] = Fi
            V = V.copy()
            V[rows] += tv
            F[rows[tv > 0]] = np.inf
        self.nfev += m
        self.eval_s += time.perf_counter() - t0
        return F, V

    def objectives_fn(self, X: _Arr) -> _Arr:
        """``(m, dim) -> (m, k)`` (caches the violation for :meth:`constraint_fn`)."""
        F, V = self.evaluate(X)
        self._last = (np.array(X, dtype=float, copy=True), F, V)
        return F

    def constraint_fn(self, X: _Arr) -> _Arr:
        """``(m, dim) -> (m,)`` violation (served from the last :meth:`objectives_fn` call)."""
        last = self._last
        if last is not None and last[0].shape == np.shape(X) and np.array_equal(last[0], X):
            return last[2]
        return self.evaluate(X)[1]

    # ---- dense check -----------------------------------------------------------------------
    def dense_torques(self, trajectory: Any, dt: float = CHECK_DT) -> tuple[Any, _Arr]:
        """``(samples, tau (T, n))`` of one trajectory on a grid of step <= ``dt`` (knots in)."""
        from planner.trajectory.samples import Samples

        s = Samples(*trajectory.sample(dt))
        return s, joint_torques(self.case.robot, s.q, s.qd, s.qdd)


# ------------------------------------------------------------------------------------------
# Results
# ------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class FrontComparison:
    """One front of the comparison at the common reference point.

    ``label`` (``"nsga2"``, ``"weighted-sum/tfho"``, ...), ``result`` the
    :class:`planner.optimize.ParetoResult`, ``hypervolume`` at :attr:`ParetoPlan.ref_point`
    (0 when no point dominates it), ``wall_s`` its wall time (s), ``removed`` points dropped by
    the dense torque check.
    """

    label: str
    result: Any
    hypervolume: float
    wall_s: float
    removed: int = 0

    @property
    def n_points(self) -> int:
        """Front points."""
        return int(self.result.n_points)


@dataclass(frozen=True, eq=False)
class KneePlan:
    """The knee point of the front planned in full.

    ``index`` row of the front, ``x (dim,)`` decision vector, ``objectives (k,)`` its values,
    ``trajectory`` the trajectory object, ``samples`` (:class:`planner.case.results.
    PlanSamples` at :data:`SAMPLE_DT` with the knots), ``segment_durations (N-1,)`` s,
    ``peaks`` exact :class:`Peaks` of ``(n,)`` arrays, ``velocity_ratio`` /
    ``acceleration_ratio`` / ``jerk_ratio`` ``(n,)`` peak / limit (``None`` without the limit),
    ``torque_ratio (n,)`` dense peak torque / limit and ``energy`` its
    :class:`EnergyMetrics` on the dense grid (``None`` without inertias).
    """

    index: int
    x: _Arr
    objectives: _Arr
    trajectory: Any
    samples: Any
    segment_durations: _Arr
    peaks: Peaks
    velocity_ratio: _Arr | None
    acceleration_ratio: _Arr | None
    jerk_ratio: _Arr | None
    torque_ratio: _Arr | None
    energy: EnergyMetrics | None

    @property
    def total_s(self) -> float:
        """Duration (s)."""
        return float(self.trajectory.duration)


@dataclass(frozen=True, eq=False)
class ParetoPlan:
    """A planned front (result of :func:`plan_pareto`), SI units.

    Attributes
    ----------
    case: the :class:`Case`. family: ``"353"`` or ``"jerk-limited"``.
    objectives: the :class:`ObjectiveSpec` of each column of ``front.F``.
    front: the pymoo front (:class:`planner.optimize.ParetoResult`, verified: every point
        passed the dense torque check).
    comparisons: the pymoo front first, then each weighted-sum front, all at ``ref_point``.
    ref_point: ``(k,)`` common reference point; ``ref_point_given``: the caller gave it.
    segment_durations: ``(p, N-1)`` s of every front point. torque_ratio: ``(p, n)`` dense peak
        torque / limit of every front point (``None`` without a torque check).
    knee: :class:`KneePlan`. time_optimum_s: the family's minimum time under the kinematic
        limits (353 family: the reference solver; ``None`` otherwise).
    torque_limits: ``(n,)`` N m or ``None``; torque_source: where they come from.
    algorithm, seed, max_fes, pop_size, samples_per_piece: the settings.
    timings: seconds per stage. notes: sentences the report must carry.
    """

    case: Case
    family: str
    objectives: tuple[ObjectiveSpec, ...]
    front: Any
    comparisons: tuple[FrontComparison, ...]
    ref_point: _Arr
    ref_point_given: bool
    segment_durations: _Arr
    torque_ratio: _Arr | None
    knee: KneePlan
    time_optimum_s: float | None
    torque_limits: _Arr | None
    torque_source: str
    algorithm: str
    seed: int
    max_fes: int
    pop_size: int
    samples_per_piece: int
    weighted_sum_weights: int
    weighted_sum_pop: int
    timings: dict[str, float] = field(default_factory=dict)
    notes: tuple[str, ...] = ()

    @property
    def names(self) -> tuple[str, ...]:
        """Objective names in column order."""
        return tuple(s.name for s in self.objectives)

    @property
    def hypervolume(self) -> float:
        """Hypervolume of the pymoo front at :attr:`ref_point`."""
        return float(self.comparisons[0].hypervolume)


# ------------------------------------------------------------------------------------------
# Orchestration
# ------------------------------------------------------------------------------------------
Progress = Callable[[str], Any]


def _child_seed(*entropy: int) -> int:
    return int(np.random.SeedSequence(list(entropy)).generate_state(1)[0])


def _ratio(peak: _Arr | None, limit: _Arr | None) -> _Arr | None:
    if peak is None or limit is None:
        return None
    lim = np.asarray(limit, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(np.isfinite(lim), np.asarray(peak, dtype=float) / lim, 0.0)


def _verify(pp: PlanningProblem, result: Any) -> tuple[Any, _Arr | None, int, float]:
    """Dense torque check of every front point: ``(result without the failing points, torque
    ratios (p, n) of the kept ones, removed count, worst removed excess)``."""
    if pp.torque_limits is None or result.n_points == 0:
        return result, None, 0, 0.0
    lim = pp.torque_limits
    ratios = []
    for x in result.X:
        _, tau = pp.dense_torques(pp.trajectory(x))
        ratios.append(np.where(np.isfinite(lim), np.abs(tau).max(axis=0) / lim, 0.0))
    R = np.array(ratios)
    keep = R.max(axis=1) <= 1.0 + TORQUE_TOLERANCE
    removed = int((~keep).sum())
    worst = float(R[~keep].max() - 1.0) if removed else 0.0
    if removed == 0:
        return result, R, 0, 0.0
    X, F = result.X[keep], result.F[keep]
    for a in (X, F):
        a.setflags(write=False)
    from planner.optimize import hypervolume

    hv = hypervolume(F, result.ref_point, strict=False) if F.shape[0] else 0.0
    out = replace(result, X=X, F=F, hypervolume=float(hv), success=bool(F.shape[0]))
    return out, R[keep], removed, worst


#: Tolerance (m) of the certified clearance check of every front point.
FRONT_CLEARANCE_TOL = 0.005


def _stage(progress: Any, phase: str, total: int, message: str) -> None:
    """A stage begins: ``progress.start(phase, total)`` for the phase protocol
    (:func:`planner.case.progress.has_phases`), else ``progress(message)`` (a text line)."""
    from planner.case.progress import has_phases

    if has_phases(progress):
        progress.start(phase, int(total))
    elif progress:
        progress(message)


def _steps(progress: Any, phase: str, n: int = 1) -> None:
    """``n`` more steps of ``phase`` (the phase protocol only)."""
    from planner.case.progress import has_phases

    if n > 0 and has_phases(progress):
        progress(phase, int(n))


def _counted(fn: Callable[[_Arr], _Arr], progress: Any, phase: str, budget: int):
    """``fn`` (``(m, dim) -> (m, k)``) reporting its evaluations as steps of ``phase``, never
    more than ``budget`` in all; ``finish()`` reports what the search left of the budget (the
    stage is over)."""
    done = [0]

    def counted(X: _Arr) -> _Arr:
        out = fn(X)
        m = int(np.shape(X)[0]) if np.ndim(X) == 2 else 1
        k = min(m, budget - done[0])
        done[0] += max(k, 0)
        _steps(progress, phase, k)
        return out

    def finish() -> None:
        _steps(progress, phase, budget - done[0])
        done[0] = budget

    counted.finish = finish  # type: ignore[attr-defined]
    return counted


def _route_for_front(
    case: Case, route: str, settings: Any, progress: Progress | None,
    timings: dict[str, float],
) -> Case:  # fmt: skip
    """``case`` with OMPL's via points in every segment whose straight joint line breaks the
    margin (``route="auto"``), else ``case``."""
    from planner.case.routing import ROUTE_MODES, route_case
    from planner.route import blocked_segments

    if route not in ROUTE_MODES:
        raise InputError(f"route must be one of {', '.join(ROUTE_MODES)}, got {route!r}")
    if route == "off" or getattr(case, "route", None) is not None:
        return case
    blocked = blocked_segments(case.checker, case.waypoints)
    if not blocked:
        return case
    from planner.case.progress import has_phases

    if progress and not has_phases(progress):
        progress(f"routing {len(blocked)} blocked segment(s) with OMPL")
    # its note names the routed segments; with the phase protocol it reports its own bar
    out = route_case(case, blocked, settings, progress if has_phases(progress) else None)
    timings["route"] = out.timings.get("route", 0.0)
    return out


def _verify_clearance(
    pp: PlanningProblem, result: Any, tratio: _Arr | None = None
) -> tuple[Any, _Arr | None, int]:
    """Certified clearance check of every front point (``clearance_of``): ``(result without
    the points that break the margin, ``tratio`` rows of the kept ones, removed count)``."""
    if result.n_points == 0:
        return result, tratio, 0
    checker = pp.case.checker
    keep = np.array([checker.clearance_of(pp.trajectory(x), tol=FRONT_CLEARANCE_TOL).clear
                     for x in result.X], dtype=bool)  # fmt: skip
    removed = int((~keep).sum())
    if removed == 0:
        return result, tratio, 0
    X, F = result.X[keep], result.F[keep]
    for a in (X, F):
        a.setflags(write=False)
    from planner.optimize import hypervolume

    hv = hypervolume(F, result.ref_point, strict=False) if F.shape[0] else 0.0
    out = replace(result, X=X, F=F, hypervolume=float(hv), success=bool(F.shape[0]))
    return out, (None if tratio is None else tratio[keep]), removed


def _knee_plan(pp: PlanningProblem, result: Any) -> KneePlan:
    from planner.case.results import PlanSamples

    case = pp.case
    i = int(result.knee())
    x = np.asarray(result.X[i], dtype=float)
    traj = pp.trajectory(x)
    t, q, qd, qdd, qddd = traj.sample(SAMPLE_DT)
    samples = PlanSamples(
        t=t, q=q, qd=qd, qdd=qdd, qddd=qddd,
        ee=case.robot.fk_batch(q)[:, :3, 3], ee_knots=case.robot.fk_batch(case.waypoints)[:, :3, 3],
    )  # fmt: skip
    pk = traj.peaks()
    lim = case.limits
    torque_ratio = energy = None
    if getattr(case.robot, "has_inertias", False):
        s, tau = pp.dense_torques(traj)
        energy = energy_metrics(s.t, tau, s.qd)
        if pp.torque_limits is not None:
            torque_ratio = _ratio(energy.peak_torque, pp.torque_limits)
    return KneePlan(
        index=i,
        x=x.copy(),
        objectives=np.asarray(result.F[i], dtype=float).copy(),
        trajectory=traj,
        samples=samples,
        segment_durations=np.diff(np.asarray(traj.knots, dtype=float)),
        peaks=pk,
        velocity_ratio=_ratio(pk.qd, lim.velocity),
        acceleration_ratio=_ratio(pk.qdd, lim.acceleration),
        jerk_ratio=_ratio(pk.qddd, lim.jerk),
        torque_ratio=torque_ratio,
        energy=energy,
    )


def plan_pareto(
    case: Case,
    objectives: Sequence[str] | str = ("time", "energy"),
    family: str = "353",
    algorithm: str | None = None,
    max_fes: int = 5000,
    pop_size: int = 50,
    seed: int = 0,
    weighted_sum: Sequence[str] = ("tfho",),
    ws_weights: int = 10,
    ws_pop: int = 20,
    ref_point: ArrayLike | str | None = None,
    torque_limits: ArrayLike | bool | None = None,
    samples_per_piece: int = DEFAULT_SAMPLES,
    reference: bool = True,
    progress: Progress | None = None,
    route: str = "auto",
    route_settings: Any = None,
) -> ParetoPlan:
    """Plan the Pareto front of ``objectives`` for one family of ``case`` (module docstring).

    A case with obstacles (``case.checker``): with ``route="auto"`` every segment whose straight
    joint line breaks the clearance margin (certified) is routed first (OMPL via points,
    :func:`planner.case.routing.route_case` with ``route_settings``; the front has no single
    plan that could fail, so the straight line decides), the front is searched through the
    user's waypoints plus the via points, and every front point is then certified against the
    margin (``clearance_of``): the points that break it are removed (a note says how many).

    Parameters
    ----------
    case: from :func:`planner.case.load_paper_case` or :func:`planner.case.case_from_spec`.
    objectives: >= 2 names of :data:`OBJECTIVES` (``"time,energy"`` or a sequence).
    family: ``"353"`` (segment durations) or ``"jerk-limited"`` (knot states).
    algorithm: pymoo method ``"nsga2"``, ``"nsga3"``, ``"smsemoa"``; ``None``: NSGA-II for 2
        objectives, NSGA-III for 3+.
    max_fes, pop_size: evaluation budget (never exceeded) and population (the front has at
        most ``pop_size`` points) of the pymoo run; every weighted-sum front gets the same
        ``max_fes`` in total.
    seed: master seed (pymoo gets it, the weighted sums child seeds): same seed, same bytes.
    weighted_sum: our algorithms (:data:`planner.optimize.ALGORITHMS`) whose weighted-sum
        sweeps are compared, e.g. ``("tfho", "pso")``; ``()`` for none.
    ws_weights, ws_pop: weight vectors and population per run of each sweep.
    ref_point: ``(k,)`` in the objectives' units, or ``None``: the nadir of all fronts plus 10 %
        of their range. A given point that no front point dominates is an :class:`InputError`.
    torque_limits: see :class:`PlanningProblem`.
    samples_per_piece: of the energy and torque evaluation during the search.
    reference: 353 family: also solve the minimum time under the kinematic limits (the
        reference solver, a few seconds) for the report and the reference-point check.
    progress: a :class:`planner.case.progress.Progress` with ``start(phase, total)`` (the
        phase protocol: ``route`` (blocked segments), ``front`` and ``weighted_sum/NAME``
        (evaluations of the budget), ``front_torque`` and ``front_clearance`` (fronts
        checked), ``knee`` (1)), or a plain ``callback(message)`` called at the start of each
        stage.

    Raises
    ------
    InputError: bad objectives, family, budgets, reference point; energy for a robot without
        inertias; the jerk-limited family without acceleration and jerk limits.
    InfeasibleError: no feasible point was found.
    """
    from planner.errors import InfeasibleError
    from planner.optimize import ALGORITHMS, hypervolume, minimize_pareto, weighted_sum_front
    from planner.optimize.pareto import default_ref_point

    timings: dict[str, float] = {}
    if getattr(case, "checker", None) is not None:
        case = _route_for_front(case, route, route_settings, progress, timings)
    t0 = time.perf_counter()
    pp = PlanningProblem(case, objectives, family, torque_limits, samples_per_piece)
    k = pp.k
    ref = parse_ref_point(ref_point, k)
    from planner.errors import OptimizerError
    from planner.optimize import PARETO_ALGORITHMS

    if algorithm is not None and algorithm not in PARETO_ALGORITHMS:
        hint = " (that is a single-objective method: see --weighted-sum)" if (
            algorithm in ALGORITHMS) else ""
        raise OptimizerError(
            f"unknown algorithm {algorithm!r}{hint}; expected one of {list(PARETO_ALGORITHMS)}"
        )
    ws = [str(a).strip() for a in weighted_sum if str(a).strip()]
    bad = [a for a in ws if a not in ALGORITHMS]
    if bad:
        raise InputError(
            f"unknown weighted-sum algorithm(s) {bad}; expected a comma list of "
            f"{sorted(ALGORITHMS)}"
        )
    if len(set(ws)) != len(ws):
        raise InputError(f"weighted-sum algorithms repeat: {ws}")
    for label, value, low in (("max_fes", max_fes, 1), ("pop_size", pop_size, 4),
                              ("ws_weights", ws_weights, 2), ("ws_pop", ws_pop, 4)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
            raise InputError(f"{label} must be an integer >= {low}, got {value!r}")
    if ws and max_fes // max(ws_weights, 1) < ws_pop:
        raise InputError(
            f"max_fes={max_fes} over {ws_weights} weights gives {max_fes // ws_weights} "
            f"evaluations per weighted-sum run, fewer than ws_pop={ws_pop}; raise max_fes or "
            "lower ws_weights / ws_pop"
        )
    notes = list(pp.notes)
    t_opt = None
    if pp._family is POLYNOMIAL and reference:
        from planner.timing import reference_optimum

        r = reference_optimum(pp.problem)
        t_opt = float(r.total_s) if r.feasible else None
        if ref is not None and "time" in pp.names and t_opt is not None:
            j = pp.names.index("time")
            if ref[j] <= t_opt:
                raise InputError(
                    f"reference point {ref.tolist()} dominates nothing: its time {ref[j]:g} s is "
                    f"not above the minimum time {t_opt:.6g} s of any feasible motion; expected "
                    "a point beyond the front's nadir"
                )
    timings["setup"] = time.perf_counter() - t0

    _stage(progress, "front", max_fes,
           f"front: {algorithm or 'default method'}, {max_fes} evaluations")  # fmt: skip
    t0 = time.perf_counter()
    fn = _counted(pp.objectives_fn, progress, "front", max_fes)
    front = minimize_pareto(
        fn, pp.bounds, algorithm=algorithm, pop_size=pop_size, max_fes=max_fes,
        seed=seed, constraint=pp.constraint_fn, ref_point=ref, strict=ref is not None,
    )  # fmt: skip
    fn.finish()
    wall_front = time.perf_counter() - t0
    timings["front"] = wall_front
    if front.n_points == 0:
        raise InfeasibleError(
            f"no feasible point found in {front.nfev} evaluations ({front.message}); the limits "
            "may be unreachable inside the box, or the budget too small"
        )
    others: list[tuple[str, Any, float]] = []
    for i, name in enumerate(ws):
        phase = f"weighted_sum/{name}"
        _stage(progress, phase, max_fes,
               f"weighted sums of {name}: {ws_weights} weights, {max_fes} evaluations")  # fmt: skip
        t1 = time.perf_counter()
        fn = _counted(pp.objectives_fn, progress, phase, max_fes)
        res = weighted_sum_front(
            fn, pp.bounds, name, n_weights=ws_weights, max_fes=max_fes,
            seed=_child_seed(seed, 7, i), constraint=pp.constraint_fn, ref_point=ref,
            pop_size=ws_pop, strict=False,
        )  # fmt: skip
        fn.finish()
        others.append((res.algorithm, res, time.perf_counter() - t1))
        timings[f"weighted_sum/{name}"] = others[-1][2]

    _stage(progress, "front_torque", 1 + len(others), "dense torque check of the front points")
    t0 = time.perf_counter()
    front, tratio, removed, worst = _verify(pp, front)
    _steps(progress, "front_torque")
    if removed:
        notes.append(
            f"{removed} point(s) of the {front.algorithm} front exceeded a torque limit between "
            f"the search's {pp.dynamics.k} samples per piece (by up to {100 * worst:.3g} % on "  # type: ignore[union-attr]
            f"the {CHECK_DT * 1e3:g} ms grid) and were removed."
        )
    if front.n_points == 0:
        raise InfeasibleError(
            "every front point exceeded a torque limit on the dense grid; raise "
            "samples_per_piece"
        )
    checked = []
    for label, res, wall in others:
        r2, _, rem, _ = _verify(pp, res)
        checked.append((label, r2, wall, rem))
        _steps(progress, "front_torque")
    if getattr(case, "checker", None) is not None:
        _stage(progress, "front_clearance", 1 + len(checked),
               "certified clearance of the front points")  # fmt: skip
        front, tratio, c_removed = _verify_clearance(pp, front, tratio)
        _steps(progress, "front_clearance")
        removed += c_removed
        notes.append(
            f"Every front point was certified against the clearance margin "
            f"{case.checker.margin * 1e3:.4g} mm (clearance_of, {FRONT_CLEARANCE_TOL * 1e3:g} mm "
            f"tolerance): {c_removed} point(s) of the {front.algorithm} front broke it and were "
            "removed (the front's search does not see the obstacles)."
        )
        if front.n_points == 0:
            raise InfeasibleError(
                "every front point breaks the clearance margin; route the blocked segments "
                "(--route auto) or plan one motion with `planner plan`, whose search keeps it"
            )
        checked2 = []
        for lb, r2, wall, rem in checked:
            r3, _, rc = _verify_clearance(pp, r2)
            checked2.append((lb, r3, wall, rem + rc))
            _steps(progress, "front_clearance")
        checked = checked2
    timings["verify"] = time.perf_counter() - t0

    allF = np.vstack([front.F] + [c[1].F for c in checked if c[1].n_points])
    given = ref is not None
    common = ref if given else default_ref_point(allF)
    comps = [FrontComparison(front.algorithm, front, hypervolume(front.F, common, strict=False),
                             wall_front, removed)]  # fmt: skip
    for label, res, wall, rem in checked:
        hv = hypervolume(res.F, common, strict=False) if res.n_points else 0.0
        comps.append(FrontComparison(label, res, float(hv), wall, rem))

    _stage(progress, "knee", 1, "the knee point, planned in full")
    t0 = time.perf_counter()
    knee = _knee_plan(pp, front)
    _steps(progress, "knee")
    durs = pp.segment_durations(front.X)
    timings["knee"] = time.perf_counter() - t0
    notes.append(f"Torque check: {pp.torque_source}.")
    if t_opt is not None and "time" in pp.names:
        fastest = float(front.F[:, pp.names.index("time")].min())
        notes.append(
            f"The fastest front point takes {fastest:.4f} s; the minimum time under the "
            f"kinematic limits (reference solver) is {t_opt:.4f} s."
        )
    if case.robot_name.startswith("irb2600") and pp.dynamics is not None:
        notes.append(
            "The IRB 2600 inertias and torque limits are ESTIMATES (ASSUMPTION, see "
            "docs/dynamics.md): its energy values are indicative."
        )
    return ParetoPlan(
        case=case,
        family=pp.family,
        objectives=pp.specs,
        front=front,
        comparisons=tuple(comps),
        ref_point=np.asarray(common, dtype=float).copy(),
        ref_point_given=given,
        segment_durations=durs,
        torque_ratio=tratio,
        knee=knee,
        time_optimum_s=t_opt,
        torque_limits=None if pp.torque_limits is None else pp.torque_limits.copy(),
        torque_source=pp.torque_source,
        algorithm=front.algorithm,
        seed=int(seed),
        max_fes=int(max_fes),
        pop_size=int(pop_size),
        samples_per_piece=int(samples_per_piece),
        weighted_sum_weights=int(ws_weights),
        weighted_sum_pop=int(ws_pop),
        timings=timings,
        notes=tuple(notes),
    )
