"""Property-based tests (hypothesis) across the engine.

* Feasibility (:mod:`planner.constraints.limits`, :mod:`planner.timing`): a candidate
  called feasible never violates a limit on a dense sample of the trajectory, and the exact
  peaks bound the sampled ones from above without overestimating them.
* Optimizers (:func:`planner.optimize.minimize`, every algorithm of the registry): the objective
  is never called outside the bounds or beyond ``max_fes``, whatever it returns (inf, -inf, NaN,
  everything NaN, constants, huge values); the result is the best finite value seen.
* IK (:meth:`planner.Robot.ik`): ``success`` is never claimed with a pose error above the
  tolerance, re-measured with the independent numpy DH product of the same table.

``max_examples`` is kept modest so that the file runs in well under a minute.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

SETTINGS = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True)

# ==================================================================================== feasibility

_POINTS_PER_PIECE = 1501


def _dense(traj, order: int) -> np.ndarray:
    """Values of derivative ``order`` on a dense grid of every joint's pieces: ``(T, n)``.

    The grid holds every knot plus ``_POINTS_PER_PIECE`` points per piece (jerk, which is
    discontinuous at the knots, is sampled just inside each piece).
    """
    kn = np.unique(traj.knots.ravel())
    grids = []
    for a, b in zip(kn[:-1], kn[1:], strict=True):
        if b - a <= 0:
            continue
        eps = 1e-12 * max(1.0, b)
        grids.append(np.linspace(a + eps, b - eps, _POINTS_PER_PIECE))
    t = np.concatenate(grids + [kn])
    return traj.evaluate(t, order)


# waypoints drawn from a coarse set so that repeated values (zero-motion segments) occur
_value = st.one_of(
    st.sampled_from([0.0, 0.5, -1.0, 2.0]),
    st.floats(-3.0, 3.0, allow_nan=False, allow_infinity=False),
)
_duration = st.floats(0.1, 4.0, allow_nan=False, allow_infinity=False)


@st.composite
def _case(draw):
    n = draw(st.integers(1, 3))
    w = np.array([[draw(_value) for _ in range(n)] for _ in range(4)], dtype=float)
    per_joint = draw(st.booleans())
    if per_joint:
        d = np.array([[draw(_duration) for _ in range(3)] for _ in range(n)])
    else:
        d = np.array([draw(_duration) for _ in range(3)])
    # each limit set near the sampled peak: the check must decide close calls right
    factors = [draw(st.floats(0.95, 1.05)) for k in range(4)]
    margin = draw(st.floats(-0.02, 0.02))
    # which limits are set (None = unlimited); a position range may be open on one side
    use = draw(st.lists(st.booleans(), min_size=4, max_size=4))
    if not any(use):
        use[1] = True
    open_side = draw(st.sampled_from(["none", "lower", "upper"]))
    return w, d, factors, margin, use, open_side


@settings(max_examples=150, **SETTINGS)
@given(case=_case())
def test_feasible_means_dense_samples_within_limits(case):
    from planner.constraints import JointLimits, check_feasibility
    from planner.trajectory import Trajectory353

    w, d, factors, margin, use, open_side = case
    traj = Trajectory353(w, d)
    n = w.shape[1]
    sampled = [np.abs(_dense(traj, k)).max(axis=0) for k in (1, 2, 3)]
    q = _dense(traj, 0)
    qmin, qmax = q.min(axis=0), q.max(axis=0)
    inf = np.full(n, np.inf)
    vel, acc, jerk = (
        np.maximum(s * f, 1e-9) if on else inf
        for s, f, on in zip(sampled, factors, use[1:], strict=False)
    )
    lower, upper = qmin - margin, qmax + margin
    upper = np.maximum(upper, lower)  # a negative margin on a joint that does not move
    if open_side == "lower":
        lower = -inf
    elif open_side == "upper":
        upper = inf
    limits = JointLimits(
        lower=lower if use[0] else None,
        upper=upper if use[0] else None,
        velocity=vel if use[1] else None,
        acceleration=acc if use[2] else None,
        jerk=jerk if use[3] else None,
        n=n,
    )
    if not use[0]:
        lower, upper = -inf, inf
    dur = d[None] if d.ndim == 2 else d[None, :]
    rep = check_feasibility(w, dur, limits)

    # exact peaks bound every sample from above (a hair of float slack) ...
    pk = rep.peaks
    for exact, s in ((pk.qd, sampled[0]), (pk.qdd, sampled[1]), (pk.qddd, sampled[2])):
        if exact is None:  # not requested: that limit is not set
            continue
        assert np.all(exact[0] >= s * (1 - 1e-9) - 1e-12)
        # ... and are not wildly above them (the dense grid misses little near a smooth peak)
        assert np.all(exact[0] <= s * (1 + 1e-3) + 1e-9)
    if pk.q_min is not None:
        assert np.all(pk.q_min[0] <= qmin + 1e-12) and np.all(pk.q_max[0] >= qmax - 1e-12)

    if rep.feasible[0]:
        tol = 1e-9
        assert np.all(sampled[0] <= vel * (1 + tol) + 1e-12)
        assert np.all(sampled[1] <= acc * (1 + tol) + 1e-12)
        assert np.all(sampled[2] <= jerk * (1 + tol) + 1e-12)
        assert np.all(qmin >= lower - 1e-12) and np.all(qmax <= upper + 1e-12)
    # any limit set clearly below a sampled peak must be reported as violated
    clearly_below = (
        np.any(sampled[0] > vel * (1 + 1e-6) + 1e-12)
        or np.any(sampled[1] > acc * (1 + 1e-6) + 1e-12)
        or np.any(sampled[2] > jerk * (1 + 1e-6) + 1e-12)
        or np.any(qmin < lower - 1e-9)
        or np.any(qmax > upper + 1e-9)
    )
    if clearly_below:
        assert not rep.feasible[0]
        assert rep.violation[0] > 0
    assert n == rep.excess_velocity.shape[1]


@settings(max_examples=80, **SETTINGS)
@given(
    w=st.lists(_value, min_size=4, max_size=4),
    t=st.lists(_duration, min_size=3, max_size=3),
    vfac=st.floats(0.9, 1.1),
    afac=st.floats(0.9, 1.1),
)
def test_timing_problem_feasible_means_dense_samples_within_limits(w, t, vfac, afac):
    """The objective the optimizers see: ``is_feasible`` and a total-only value agree with
    dense sampling."""
    from planner.constraints import JointLimits
    from planner.timing import JointTimingProblem
    from planner.trajectory import Trajectory353

    wj = np.array(w)
    assume(np.ptp(wj) > 1e-6)
    d = np.array(t)
    traj = Trajectory353(wj[:, None], d)
    v_s = np.abs(_dense(traj, 1)).max()
    a_s = np.abs(_dense(traj, 2)).max()
    limits = JointLimits(velocity=[v_s * vfac], acceleration=[a_s * afac])
    prob = JointTimingProblem(wj, limits)
    feasible = bool(prob.is_feasible(d[None])[0])
    value = float(prob(d[None])[0])
    if feasible:
        assert v_s <= v_s * vfac * (1 + 1e-9) and a_s <= a_s * afac * (1 + 1e-9)
        assert math.isclose(value, d.sum(), rel_tol=1e-12)
    if vfac < 1 - 1e-6 or afac < 1 - 1e-6:
        assert not feasible and value > 1e3


@settings(max_examples=60, **SETTINGS)
@given(
    w=st.lists(_value, min_size=8, max_size=8),
    t=st.lists(_duration, min_size=3, max_size=3),
    rates=st.lists(st.floats(0.2, 20.0), min_size=3, max_size=3),
    use=st.lists(st.booleans(), min_size=3, max_size=3),
)
def test_scaled_objective_values_are_feasible_timings(w, t, rates, use):
    """The ``scaled`` objective (planner.objectives.ScaledTime): a value below the penalty is
    the total of a timing ``k t`` that dense sampling shows feasible, and a slightly faster
    timing on the same ray violates a limit (unless the box bound binds)."""
    from planner.constraints import JointLimits
    from planner.timing import DurationProblem
    from planner.trajectory import Trajectory353

    W = np.array(w).reshape(4, 2)
    assume(np.ptp(W, axis=0).max() > 1e-3)
    if not any(use):
        use = [True, False, False]
    v, a, j = (np.full(2, r) if on else None for r, on in zip(rates, use, strict=True))
    limits = JointLimits(velocity=v, acceleration=a, jerk=j, n=2)
    obj = DurationProblem(W, limits, (0.1, 4.0), objective="scaled")
    x = np.array(t)[None]
    value = float(obj(x)[0])
    kt = obj.decode_batch(x)[0]
    if value >= 1000.0:  # the penalty base of the [0.1, 4] s box
        assert kt.max() > 4.0 * (1 - 1e-12)  # only the box makes it infeasible here
        return
    assert math.isclose(value, kt.sum(), rel_tol=1e-12)
    assert np.all(kt >= 0.1 * (1 - 1e-12)) and np.all(kt <= 4.0 * (1 + 1e-12))
    traj = Trajectory353(W, kt)
    for on, lim, order in zip(use, (v, a, j), (1, 2, 3), strict=True):
        if on:
            assert np.all(np.abs(_dense(traj, order)).max(axis=0) <= lim * (1 + 1e-9))
    if kt.min() > 0.1 * (1 + 1e-6):  # a rate limit binds: 0.1 % faster must violate it
        fast = Trajectory353(W, kt * (1 - 1e-3))
        over = any(
            np.any(np.abs(_dense(fast, order)).max(axis=0) > lim)
            for on, lim, order in zip(use, (v, a, j), (1, 2, 3), strict=True)
            if on
        )
        assert over


def test_sample_refuses_an_absurd_step():
    """BUG (planner/trajectory/poly353.py): ``sample(dt)`` accepts any dt > 0; dt = 1e-300
    asks numpy for ~1e300 samples (a bare ValueError), and dt = 1e-8 on the 12 s manual plan
    would allocate ~1e9 samples per joint. Expected: InputError naming dt and the sample count.
    """
    from planner.errors import InputError
    from planner.trajectory import Trajectory353

    traj = Trajectory353(np.array([[0.0], [0.5], [1.0], [2.0]]), [4.0, 4.0, 4.0])
    with pytest.raises(InputError, match="dt"):
        traj.sample(1e-300)


# ==================================================================================== optimizers
import planner.optimize as optimize  # noqa: E402


class _Recorder:
    """A vectorised objective of a chosen kind that records every point it is given."""

    def __init__(self, kind: str, shift: np.ndarray) -> None:
        self.kind, self.shift = kind, shift
        self.points: list[np.ndarray] = []
        self.values: list[np.ndarray] = []

    def __call__(self, X: np.ndarray) -> np.ndarray:
        X = np.array(X, dtype=float, copy=True)
        assert X.ndim == 2
        self.points.append(X)
        s = ((X - self.shift) ** 2).sum(axis=1)
        k = self.kind
        if k == "sphere":
            f = s
        elif k == "nan_half":  # NaN on half of the box
            f = np.where(X[:, 0] > self.shift[0], np.nan, s)
        elif k == "inf_some":
            f = np.where(np.sin(7.0 * X.sum(axis=1)) > 0.3, np.inf, s)
        elif k == "neg_inf_some":  # -inf must count as the WORST, not the best
            f = np.where(np.cos(5.0 * X[:, 0]) > 0.5, -np.inf, s)
        elif k == "all_nan":
            f = np.full(X.shape[0], np.nan)
        elif k == "constant":
            f = np.full(X.shape[0], 3.0)
        elif k == "huge":
            with np.errstate(over="ignore"):  # overflows to inf for some points
                f = 1e308 * (1.0 + np.tanh(s))
        elif k == "list":  # a plain Python list of ints
            return [int(v) for v in np.floor(s)]
        else:  # pragma: no cover
            raise AssertionError(k)
        self.values.append(np.asarray(f, dtype=float))
        return f


_KINDS = ["sphere", "nan_half", "inf_some", "neg_inf_some", "all_nan", "constant", "huge", "list"]


@st.composite
def _opt_case(draw):
    dim = draw(st.integers(1, 4))
    lo = np.array([draw(st.floats(-100, 99, allow_nan=False)) for _ in range(dim)])
    width = np.array([draw(st.floats(1e-3, 200, allow_nan=False)) for _ in range(dim)])
    hi = lo + width
    shift = lo + width * np.array([draw(st.floats(0, 1)) for _ in range(dim)])
    kind = draw(st.sampled_from(_KINDS))
    pop = draw(st.integers(3, 12))
    max_fes = draw(st.one_of(st.none(), st.integers(1, 400)))
    if max_fes is None:
        max_iter = draw(st.integers(0, 8))
    else:  # both budgets sometimes: whichever ends first
        max_iter = draw(st.one_of(st.none(), st.integers(0, 8)))
    seed = draw(st.integers(0, 2**31))
    return np.stack([lo, hi], axis=1), shift, kind, pop, max_fes, max_iter, seed


def _algorithms() -> list[str]:
    return sorted(optimize.ALGORITHMS)


@pytest.mark.parametrize("algorithm", _algorithms())
@settings(max_examples=40, **SETTINGS)
@given(case=_opt_case())
def test_optimizer_stays_in_bounds_and_budget(algorithm, case):
    bounds, shift, kind, pop, max_fes, max_iter, seed = case
    obj = _Recorder(kind, shift)
    res = optimize.minimize(
        obj,
        bounds,
        algorithm=algorithm,
        pop_size=pop,
        max_fes=max_fes,
        max_iter=max_iter,
        seed=seed,
    )
    lb, ub = bounds[:, 0], bounds[:, 1]
    n_points = sum(p.shape[0] for p in obj.points)
    assert res.nfev == n_points
    if max_fes is not None:
        assert n_points <= max_fes
    for P in obj.points:
        assert P.shape[1] == bounds.shape[0]
        assert np.all(np.isfinite(P))
        assert np.all(P >= lb) and np.all(P <= ub), (P.min(axis=0), P.max(axis=0), lb, ub)
    assert res.x.shape == (bounds.shape[0],)
    assert np.all(res.x >= lb) and np.all(res.x <= ub)
    assert not math.isnan(res.fun)
    # the result is the best FINITE value seen (NaN, +-inf count as the worst)
    if kind == "list":
        seen = np.concatenate([np.floor(((p - shift) ** 2).sum(axis=1)) for p in obj.points])
    else:
        seen = np.concatenate(obj.values) if obj.values else np.array([])
    finite = seen[np.isfinite(seen)]
    if finite.size:
        assert res.fun == finite.min()
        assert res.success
    else:
        assert res.fun == math.inf and not res.success
    hist = res.history
    assert np.all(hist.best[1:] <= hist.best[:-1]) and np.all(np.diff(hist.nfev) >= 0)
    assert hist.nfev[-1] == res.nfev


@settings(max_examples=60, **SETTINGS)
@given(
    pop=st.one_of(st.none(), st.integers(-3, 40), st.floats(allow_nan=True), st.text(max_size=3)),
    seed=st.one_of(st.none(), st.integers(0, 2**40), st.floats(), st.text(max_size=3)),
    algorithm=st.sampled_from(sorted(optimize.ALGORITHMS) + ["nope", ""]),
)
def test_minimize_settings_only_raise_optimizer_error(pop, seed, algorithm):
    """Any pop_size / seed / algorithm: a result within budget, or OptimizerError.

    BUG (planner/optimize/base.py): pop_size=None fails an ``assert`` (AssertionError),
    pop_size=1e300 passes validation and numpy raises "Maximum allowed dimension exceeded",
    and a float or negative seed reaches numpy's SeedSequence (TypeError/ValueError).
    """
    from planner.errors import OptimizerError

    try:
        res = optimize.minimize(
            lambda X: (X**2).sum(axis=1),
            [[-1.0, 1.0]],
            algorithm=algorithm,
            pop_size=pop,
            max_fes=40,
            seed=seed,
        )
    except OptimizerError as exc:
        assert str(exc)
    else:
        assert res.nfev <= 40 and -1.0 <= res.x[0] <= 1.0


# ==================================================================================== IK
@pytest.fixture(scope="module", params=["irb2600-paper", "irb2600"])
def paper_robot(request):
    """Both IRB 2600 models, each with its DH table (the independent FK oracle)."""
    from planner import Robot
    from planner.kinematics.dh import load_dh

    robot = Robot.load(request.param)
    return robot, load_dh(robot.dh_path)


def _pose_errors(T: np.ndarray, target: np.ndarray) -> tuple[float, float]:
    pe = float(np.linalg.norm(T[:3, 3] - target[:3, 3]))
    c = (np.trace(T[:3, :3].T @ target[:3, :3]) - 1.0) / 2.0
    oe = float(math.acos(min(1.0, max(-1.0, c))))
    if oe < 1e-6:  # acos is ill-conditioned near 0: use the skew part instead
        S = T[:3, :3].T @ target[:3, :3]
        oe = float(np.linalg.norm([S[2, 1] - S[1, 2], S[0, 2] - S[2, 0], S[1, 0] - S[0, 1]]) / 2)
    return pe, oe


@settings(max_examples=60, **SETTINGS)
@given(
    u=st.lists(st.floats(0.0, 1.0), min_size=6, max_size=6),
    du=st.lists(st.floats(-0.3, 0.3), min_size=6, max_size=6),
    offset=st.lists(st.floats(-0.05, 0.05), min_size=3, max_size=3),
    perturb=st.booleans(),
    pos_tol=st.sampled_from([1e-9, 1e-6, 1e-4, 1e-2]),
    rot_tol=st.sampled_from([1e-9, 1e-6, 1e-3]),
    position_only=st.booleans(),
    use_q0=st.booleans(),
)
def test_ik_success_implies_pose_within_tolerance(
    paper_robot, u, du, offset, perturb, pos_tol, rot_tol, position_only, use_q0
):
    robot, table = paper_robot
    lo = np.maximum(robot.lower, -math.pi)
    hi = np.minimum(robot.upper, math.pi)
    q_true = lo + (hi - lo) * np.array(u)
    target = table.fk(q_true)  # DH product, independent of Pinocchio
    if perturb:  # maybe unreachable
        target = target.copy()
        target[:3, 3] += np.array(offset)
    q0 = np.clip(q_true + np.array(du), robot.lower, robot.upper) if use_q0 else None
    res = robot.ik(
        target,
        q0=q0,
        position_only=position_only,
        pos_tol=pos_tol,
        rot_tol=rot_tol,
        restarts=6,
        max_iter=60,
    )
    assert res.q.shape == (robot.nq,) and np.all(np.isfinite(res.q))
    if res.success:
        assert np.all(res.q >= robot.lower - 1e-12) and np.all(res.q <= robot.upper + 1e-12)
        pe, oe = _pose_errors(table.fk(res.q), target)
        assert pe <= pos_tol * (1 + 1e-6) + 1e-12, (pe, pos_tol)
        if not position_only:
            assert oe <= rot_tol * (1 + 1e-6) + 1e-9, (oe, rot_tol)
        assert "converged" in res.message
    else:
        assert "IK failed" in res.message
    # the reported errors are the true ones
    pe, oe = _pose_errors(robot.fk(res.q), target)
    assert math.isclose(res.position_error, pe, rel_tol=1e-6, abs_tol=1e-12)
    if not position_only:
        assert math.isclose(res.orientation_error, oe, rel_tol=1e-4, abs_tol=1e-8)


@settings(max_examples=10, **SETTINGS)
@given(
    direction=st.lists(st.floats(-1, 1), min_size=3, max_size=3),
    distance=st.floats(2.3, 1e3),
)
def test_ik_never_succeeds_beyond_reach(paper_robot, direction, distance):
    robot, _ = paper_robot
    v = np.array(direction)
    assume(np.linalg.norm(v) > 1e-3)
    p = v / np.linalg.norm(v) * distance
    res = robot.ik(p)
    assert not res.success and res.position_error > 0.1
