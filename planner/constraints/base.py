"""The constraint contract and the set of constraints a timing problem evaluates.

A *batch* (see :mod:`planner.trajectory.batch`) stands for ``m`` candidate trajectories of ``n``
joints; a constraint asks it for what it needs (``batch.peaks(which)``: exact peaks, ``(m, n)``
arrays; ``batch.piece_samples(k)``: samples per piece) and returns

* :meth:`Constraint.violation` ``(m,)``: the summed RELATIVE violation (0 iff satisfied),
* :meth:`Constraint.excess` ``(m, n)``: the absolute excess per joint in the constraint's unit,
* :meth:`Constraint.ratio` ``(m, n)``: peak / limit per joint (<= 1 iff satisfied; position:
  the excess over the range width),
* :meth:`Constraint.min_scale` ``(m,)`` (only when :attr:`Constraint.time_scalable`): the
  smallest factor ``k`` such that the candidate slowed down uniformly by ``k`` (``t -> k t``)
  satisfies the constraint; ``inf`` where no factor helps.

Under ``t -> k t`` positions are unchanged, velocities scale by ``1/k``, accelerations by
``1/k^2`` and jerks by ``1/k^3``: for a derivative limit of order ``p`` the smallest factor is
``max_j (peak_j / limit_j)^(1/p)`` in closed form.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner.errors import InputError

__all__ = [
    "Constraint",
    "ConstraintSet",
    "DerivativeLimit",
    "FeasibilityReport",
    "PeaksBatch",
    "ReportPeaks",
    "as_joint_array",
]

_Arr = NDArray[np.float64]


def as_joint_array(value: ArrayLike, n: int | None, name: str, positive: bool) -> _Arr:
    """``value`` as a float ``(n,)`` array (a scalar is broadcast); checks NaN and sign."""
    a = np.asarray(value, dtype=float)
    if a.ndim == 0:
        a = np.full(1 if n is None else n, float(a))
    if a.ndim != 1 or (n is not None and a.shape[0] != n):
        want = "n" if n is None else str(n)
        raise InputError(f"{name} must be a scalar or a ({want},) array, got shape {a.shape}")
    if np.any(np.isnan(a)):
        raise InputError(f"{name} must not contain NaN, got {a.tolist()}")
    if positive and np.any(a <= 0):
        raise InputError(
            f"{name} limits must be > 0 (use inf for no limit), got {float(a[a <= 0][0])!r}"
        )
    return a.copy()


class BindingLabels(Sequence):
    """Per candidate, the labels of the limits at (or beyond) their limit, worst first
    (``labels[i]`` is a ``list[str]``): built when read, since naming them is a Python loop per
    row and a report of thousands of candidates is usually asked about a few."""

    def __init__(self, constraints: ConstraintSet, batch: Any, near: NDArray[np.bool_]):
        self._cs, self._batch, self._near = constraints, batch, near
        self._cache: dict[int, list[str]] = {}

    def __len__(self) -> int:
        return int(self._near.shape[0])

    def _row(self, i: int) -> list[str]:
        if i not in self._cache:
            self._cache[i] = self._cs.binding(self._batch, i) if self._near[i] else []
        return self._cache[i]

    def __getitem__(self, i):  # type: ignore[override]
        if isinstance(i, slice):
            return [self._row(k) for k in range(len(self))[i]]
        k = int(i)
        if k < 0:
            k += len(self)
        if not 0 <= k < len(self):
            raise IndexError(f"candidate {i} out of range for {len(self)} candidates")
        return list(self._row(k))

    def __repr__(self) -> str:
        return f"BindingLabels({len(self)} candidates)"


class ReportPeaks:
    """The exact peaks of a report's batch, each field computed when first read: a check of a
    velocity limit alone computes velocity peaks alone, while ``report.peaks.qdd`` still
    answers (one more pass, cached by the batch). Fields as
    :class:`planner.trajectory.peaks.Peaks` (``(m, n)``); ``q_min``/``q_max`` None unless a
    joint range is checked."""

    def __init__(self, batch: Any, pos_bounds: Any) -> None:
        self._batch, self._pos = batch, pos_bounds

    def _get(self, name: str) -> Any:
        key = "q" if name in ("q_min", "q_max") else name
        return getattr(self._batch.peaks(frozenset({key}), self._pos), name)

    @property
    def q_min(self) -> _Arr | None:
        """``(m, n)`` rad (None unless a joint range is checked)."""
        return None if self._pos is None else self._get("q_min")

    @property
    def q_max(self) -> _Arr | None:
        """``(m, n)`` rad (None unless a joint range is checked)."""
        return None if self._pos is None else self._get("q_max")

    @property
    def qd(self) -> _Arr:
        """``(m, n)`` rad/s."""
        return self._get("qd")

    @property
    def qdd(self) -> _Arr:
        """``(m, n)`` rad/s^2."""
        return self._get("qdd")

    @property
    def qddd(self) -> _Arr:
        """``(m, n)`` rad/s^3."""
        return self._get("qddd")

    def squeeze_batch(self) -> Any:
        """The peaks of a batch of one as a :class:`planner.trajectory.peaks.Peaks` of ``(n,)``
        arrays."""
        from planner.trajectory.peaks import Peaks

        f = lambda a: None if a is None else a[0]  # noqa: E731
        return Peaks(f(self.q_min), f(self.q_max), f(self.qd), f(self.qdd), f(self.qddd))

    def __repr__(self) -> str:
        return f"ReportPeaks({self._batch.m} candidates)"


@dataclass(frozen=True, eq=False)
class FeasibilityReport:
    """Every constraint checked on ``m`` candidates, per joint.

    ``feasible`` ``(m,)`` (all constraints, and the box when the problem checks it),
    ``violation`` ``(m,)`` summed relative violation, ``excess`` kind -> ``(m, n)`` absolute
    excess, ``ratio`` kind -> ``(m, n)`` peak / limit, ``peaks`` the exact peaks ``(m, n)`` (a
    :class:`ReportPeaks`: the fields of a :class:`planner.trajectory.peaks.Peaks`, computed
    when read; ``q_min``/``q_max`` only when a joint range is checked, else None), ``binding``
    per candidate the joint limits at (or
    beyond) their limit, worst first. ``excess_position``, ``excess_velocity``,
    ``excess_acceleration``, ``excess_jerk`` are ``(m, n)`` (zeros where not limited).
    """

    feasible: NDArray[np.bool_]
    violation: _Arr
    excess: dict[str, _Arr]
    ratio: dict[str, _Arr]
    peaks: Any
    binding: Sequence[list[str]]

    def _ex(self, kind: str) -> _Arr:
        e = self.excess.get(kind)
        if e is not None:
            return e
        shape = next((a.shape for a in self.excess.values()), (self.feasible.shape[0], 0))
        return np.zeros(shape)

    @property
    def excess_position(self) -> _Arr:
        """``(m, n)`` rad outside the joint ranges."""
        return self._ex("position")

    @property
    def excess_velocity(self) -> _Arr:
        """``(m, n)`` rad/s above the velocity limit."""
        return self._ex("velocity")

    @property
    def excess_acceleration(self) -> _Arr:
        """``(m, n)`` rad/s^2 above the acceleration limit."""
        return self._ex("acceleration")

    @property
    def excess_jerk(self) -> _Arr:
        """``(m, n)`` rad/s^3 above the jerk limit."""
        return self._ex("jerk")


class PeaksBatch:
    """A batch whose exact peaks are already known (``Peaks`` of ``(m, n)`` arrays): lets the
    constraints check peaks computed elsewhere (per-joint durations, another family)."""

    def __init__(self, peaks: Any) -> None:
        self._peaks = peaks
        first = next(a for a in (peaks.qd, peaks.qdd, peaks.qddd, peaks.q_min) if a is not None)
        self.m, self.n = (int(v) for v in np.shape(first))

    def peaks(self, which: frozenset[str], pos_bounds: Any = None) -> Any:
        """The known peaks (every quantity computed up front)."""
        return self._peaks


class Constraint(ABC):
    """A limit on every candidate of a batch (see the module docstring for the contract)."""

    #: short name of the limited quantity ("velocity", "torque", ...)
    kind: ClassVar[str] = ""
    #: unit of :meth:`excess` ("rad/s", "N m", ...)
    unit: ClassVar[str] = ""
    #: True if slowing the motion down uniformly can repair a violation
    time_scalable: ClassVar[bool] = False
    #: peak quantities the constraint reads from ``batch.peaks`` ("q", "qd", "qdd", "qddd")
    needs: ClassVar[frozenset[str]] = frozenset()

    @property
    @abstractmethod
    def n(self) -> int:
        """Number of joints the constraint covers."""

    @abstractmethod
    def ratio(self, batch: Any) -> _Arr:
        """``(m, n)`` peak / limit per joint (<= 1 iff satisfied)."""

    @abstractmethod
    def excess(self, batch: Any) -> _Arr:
        """``(m, n)`` absolute excess over the limit (0 where satisfied), in :attr:`unit`."""

    @abstractmethod
    def violation(self, batch: Any) -> _Arr:
        """``(m,)`` summed relative violation over joints; 0 iff satisfied."""

    def min_scale(self, batch: Any) -> _Arr:
        """``(m,)`` smallest uniform slow-down factor that satisfies the constraint."""
        raise NotImplementedError(f"a {self.kind} limit cannot be repaired by a time scaling")

    def slacks(self, batch: Any) -> _Arr:
        """``(m, s)`` signed relative slacks (>= 0 iff satisfied), each a smooth function of the
        candidate where possible (one entry per joint and piece): what a gradient-based polish
        (SLSQP) constrains. Default: ``1 - max ratio`` (one entry)."""
        return 1.0 - np.asarray(self.ratio(batch)).max(axis=1, keepdims=True)

    def binding_labels(self, batch: Any, row: int, tol: float = 1e-6) -> list[tuple[float, str]]:
        """``(ratio, label)`` of what is at or beyond its limit for candidate ``row`` (default:
        one entry per joint, ``"joint 3 velocity (1.0000 x limit)"``; a constraint of the whole
        arm, such as clearance, names its own)."""
        r = np.asarray(self.ratio(batch))[row]
        return [
            (float(r[j]), f"joint {j + 1} {self.kind} ({r[j]:.4f} x limit)")
            for j in np.nonzero(r >= 1.0 - tol)[0]
        ]

    @abstractmethod
    def describe(self) -> str:
        """One line for reports, e.g. ``"velocity <= 1.396 rad/s (all joints)"``."""

    def subset(self, joints: Sequence[int] | NDArray[np.int_]) -> Constraint:
        """The same constraint restricted to some joints (for per-joint problems)."""
        raise NotImplementedError(f"{type(self).__name__} has no per-joint subset")

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.describe()})"


def _fmt(values: _Arr, unit: str) -> str:
    fin = values[np.isfinite(values)]
    if fin.size == 0:
        return "unlimited"
    if np.all(values == values[0]):
        return f"{values[0]:.4g} {unit} (all joints)"
    return "[" + ", ".join(f"{v:.4g}" for v in values) + f"] {unit}"


class DerivativeLimit(Constraint):
    """``|d^p q_j / dt^p| <= limit_j`` for every joint ``j`` (p = 1, 2, 3).

    Subclasses set :attr:`order` and :attr:`peak_key`. ``limit``: scalar or ``(n,)``, > 0, ``inf``
    for an unlimited joint.
    """

    time_scalable: ClassVar[bool] = True
    order: ClassVar[int] = 1
    peak_key: ClassVar[str] = "qd"

    def __init__(self, limit: ArrayLike, n: int | None = None) -> None:
        self.limit = as_joint_array(limit, n, self.kind, positive=True)

    @property
    def n(self) -> int:
        return int(self.limit.shape[0])

    def _peak(self, batch: Any) -> _Arr:
        return getattr(batch.peaks(self.needs), self.peak_key)

    def ratio(self, batch: Any) -> _Arr:
        return self._peak(batch) / self.limit

    def excess(self, batch: Any) -> _Arr:
        return np.maximum(self._peak(batch) - self.limit, 0.0)

    def violation(self, batch: Any) -> _Arr:
        return (np.maximum(self._peak(batch) - self.limit, 0.0) / self.limit).sum(axis=1)

    def min_scale(self, batch: Any) -> _Arr:
        r = (self._peak(batch) / self.limit).max(axis=1)
        if self.order == 1:
            return r
        return np.sqrt(r) if self.order == 2 else np.cbrt(r)

    def slacks(self, batch: Any) -> _Arr:
        pk = getattr(batch.piece_peaks(self.needs), self.peak_key)  # (m, n, P)
        sl = (self.limit[None, :, None] - pk) / self.limit[None, :, None]
        sl = np.where(np.isfinite(self.limit)[None, :, None], sl, 1.0)
        return sl.reshape(sl.shape[0], -1)

    def describe(self) -> str:
        return f"{self.kind} <= {_fmt(self.limit, self.unit)}"

    def subset(self, joints: Sequence[int] | NDArray[np.int_]) -> DerivativeLimit:
        return type(self)(self.limit[np.atleast_1d(joints)])


class ConstraintSet:
    """The constraints of one problem, evaluated together on a batch.

    The peaks every member needs are computed once per batch (``batch.prefetch``); violations
    are summed in the order of the members; :meth:`min_scale` is the largest factor over the
    time-scalable members; :meth:`fixed_violation` sums the members no time scaling repairs
    (joint ranges, clearance).
    """

    def __init__(self, constraints: Iterable[Constraint]) -> None:
        self.members: tuple[Constraint, ...] = tuple(constraints)
        for c in self.members:
            if not isinstance(c, Constraint):
                raise InputError(f"constraints must be Constraint objects, got {c!r}")
        ns = {c.n for c in self.members}
        if len(ns) > 1:
            raise InputError(f"constraints cover different joint counts: {sorted(ns)}")
        self.needs: frozenset[str] = frozenset().union(*(c.needs for c in self.members))
        self.scalable = tuple(c for c in self.members if c.time_scalable)
        self.fixed = tuple(c for c in self.members if not c.time_scalable)
        self._fixed_needs: frozenset[str] = frozenset().union(*(c.needs for c in self.fixed))
        # the derivative limits' factors in one pass where the batch can (max_scale)
        derivs = [c for c in self.scalable if isinstance(c, DerivativeLimit)]
        self._fused: dict[str, _Arr] = {}
        for c in derivs:
            old = self._fused.get(c.peak_key)
            self._fused[c.peak_key] = c.limit if old is None else np.minimum(old, c.limit)
        self._unfused = tuple(c for c in self.scalable if not isinstance(c, DerivativeLimit))
        pos = [c for c in self.members if c.kind == "position"]
        self.pos_bounds: tuple[_Arr, _Arr] | None = (
            (pos[0].lower, pos[0].upper) if pos else None
        )

    def __iter__(self):
        return iter(self.members)

    def __len__(self) -> int:
        return len(self.members)

    @property
    def kinds(self) -> tuple[str, ...]:
        """Kinds of the members, in order."""
        return tuple(c.kind for c in self.members)

    def get(self, kind: str) -> Constraint | None:
        """The member of that kind, or ``None``."""
        for c in self.members:
            if c.kind == kind:
                return c
        return None

    def prefetch(self, batch: Any) -> None:
        """Compute once, on ``batch``, the peaks every member needs."""
        if self.needs:
            batch.peaks(self.needs, self.pos_bounds)

    def violation(self, batch: Any) -> _Arr:
        """``(m,)`` summed relative violation of all members (NaN counts as inf)."""
        self.prefetch(batch)
        if len(self.members) == 1:
            v = self.members[0].violation(batch)
        else:
            v = np.zeros(batch.m)
            for c in self.members:
                v = v + c.violation(batch)
        return np.where(np.isnan(v), np.inf, v)

    def fixed_violation(self, batch: Any) -> _Arr:
        """``(m,)`` summed relative violation of the members no time scaling repairs."""
        if self._fixed_needs:
            batch.peaks(self._fixed_needs, self.pos_bounds)
        v = np.zeros(batch.m)
        for c in self.fixed:
            v = v + c.violation(batch)
        return v

    def min_scale(self, batch: Any) -> _Arr:
        """``(m,)`` largest :meth:`Constraint.min_scale` over the time-scalable members (0 when
        there is none). The derivative limits go through ``batch.max_scale`` when the batch has
        it (one pass over all joints and limits: the same values, fewer exact roots); a joint
        range is then computed in that pass too."""
        fused = getattr(batch, "max_scale", None) if self._fused else None
        k = None
        if fused is not None:
            pos = self.pos_bounds if "q" in self._fixed_needs else None
            k = fused(self._fused, pos)
        if k is None:
            self.prefetch(batch)
            k = np.zeros(batch.m)
            for c in self.scalable:
                k = np.maximum(k, c.min_scale(batch))
            return k
        for c in self._unfused:
            k = np.maximum(k, c.min_scale(batch))
        return k

    def binding(self, batch: Any, row: int = 0, tol: float = 1e-6) -> list[str]:
        """Names of the joint limits at or beyond their limit for candidate ``row``, worst
        first (e.g. ``["joint 6 velocity (1.0000 x limit)"]``)."""
        self.prefetch(batch)
        items: list[tuple[float, str]] = []
        for c in self.members:
            items.extend(c.binding_labels(batch, row, tol))
        items.sort(key=lambda it: -it[0])
        return [s for _, s in items]

    def slacks(self, batch: Any) -> _Arr:
        """``(m, s)`` all members' :meth:`Constraint.slacks`, side by side."""
        if self.needs and hasattr(batch, "piece_peaks"):
            batch.piece_peaks(self.needs)  # one computation for every member
        parts = [c.slacks(batch) for c in self.members]
        return np.concatenate(parts, axis=1) if parts else np.ones((batch.m, 1))

    def report(self, batch: Any, extra_violation: Any = 0.0) -> FeasibilityReport:
        """Every member checked on ``batch`` (``extra_violation`` ``(m,)``, e.g. the box, is
        added to the violation and to ``feasible``)."""
        v = self.violation(batch) + extra_violation
        ratios = [np.asarray(c.ratio(batch)) for c in self.members]
        # only rows with some ratio at (or beyond) 1 - tol name a binding limit: the labels are
        # built (a Python loop) for those rows alone
        near = np.zeros(batch.m, dtype=bool)
        for r in ratios:
            near |= (r >= 1.0 - 1e-6).any(axis=1)
        return FeasibilityReport(
            feasible=v <= 0.0,
            violation=v,
            excess={c.kind: c.excess(batch) for c in self.members},
            ratio={c.kind: r for c, r in zip(self.members, ratios, strict=True)},
            # computed when read: the members' peaks are there already, the others (and the
            # position extrema only where a joint range is checked) cost nothing unless asked
            peaks=ReportPeaks(batch, self.pos_bounds),
            binding=BindingLabels(self, batch, near),
        )

    def subset(self, joints: Sequence[int] | NDArray[np.int_]) -> ConstraintSet:
        """The set restricted to some joints."""
        return ConstraintSet(c.subset(joints) for c in self.members)

    def describe(self) -> list[str]:
        """One line per member."""
        return [c.describe() for c in self.members]
