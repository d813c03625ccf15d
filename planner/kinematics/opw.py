"""Analytic inverse kinematics of ortho-parallel arms with a spherical wrist (OPW).

After Brandstoetter, Angerer, Hofbaur, "An analytical solution of the inverse kinematics problem
of industrial serial manipulators with an ortho-parallel basis and a spherical wrist" (2014).
The arm is described by seven lengths (a1, a2, b, c1, c2, c3, c4), joint offsets and signs; for
a pose there are up to 8 solutions: 2 shoulder x 2 elbow x 2 wrist. Everything is vectorised
over many poses: ``(m, 4, 4) -> (m, 8, 6)``, NaN where a branch does not exist.

Solution order (index k): 0..3 = (shoulder, elbow) branches (front/up, front/down, back/up,
back/down), 4..7 = the same with the wrist flipped (theta4 + pi, -theta5, theta6 - pi).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from planner.errors import IKError, InputError
from planner.kinematics.irb2600 import (
    PAPER_LOWER,
    PAPER_UPPER,
    abb_to_paper,
    pose_paper_to_abb,
)

#: arguments of acos/sqrt this far beyond their domain are rounded in (workspace boundary)
_DOMAIN_SLACK = 1e-10


@dataclass(frozen=True)
class OPWParams:
    """OPW geometry (m) with joint offsets (rad) and signs: ``q = sign * (theta + offset)``."""

    a1: float
    a2: float
    b: float
    c1: float
    c2: float
    c3: float
    c4: float
    offsets: tuple[float, ...] = (0.0,) * 6
    signs: tuple[float, ...] = (1.0,) * 6
    _off: np.ndarray = field(init=False, repr=False, compare=False)
    _sgn: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_off", np.asarray(self.offsets, dtype=float))
        object.__setattr__(self, "_sgn", np.asarray(self.signs, dtype=float))


#: ABB IRB 2600-12/1.65 and 20/1.65, ABB axis convention (reference.md section 2).
IRB2600_ABB = OPWParams(
    a1=0.150,
    a2=-0.115,
    b=0.0,
    c1=0.445,
    c2=0.700,
    c3=0.795,
    c4=0.085,
    offsets=(0.0, 0.0, -math.pi / 2, 0.0, 0.0, 0.0),
)


def _wrap(x: np.ndarray) -> np.ndarray:
    """Wrap angles to (-pi, pi]."""
    return np.pi - np.mod(np.pi - x, 2.0 * np.pi)


def _acos(x: np.ndarray) -> np.ndarray:
    x = np.where(np.abs(x) <= 1.0 + _DOMAIN_SLACK, np.clip(x, -1.0, 1.0), np.nan)
    return np.arccos(x)


def _sqrt(x: np.ndarray) -> np.ndarray:
    x = np.where(x >= -_DOMAIN_SLACK, np.maximum(x, 0.0), np.nan)
    return np.sqrt(x)


def _as_poses(T: np.ndarray) -> tuple[np.ndarray, bool]:
    T = np.asarray(T, dtype=float)
    single = T.shape == (4, 4)
    if single:
        T = T[None]
    if T.ndim != 3 or T.shape[1:] != (4, 4):
        raise InputError(f"poses must have shape (4, 4) or (m, 4, 4), got {T.shape}")
    if not np.isfinite(T).all():
        raise InputError("poses contain NaN or infinite values")
    return T, single


def opw_ik(T: np.ndarray, params: OPWParams = IRB2600_ABB) -> np.ndarray:
    """All 8 analytic IK solutions of the flange (tool0) poses.

    Args:
        T: flange poses in the base frame (m), ``(4, 4)`` or ``(m, 4, 4)``.
        params: the arm geometry.

    Returns:
        Joint values (rad) ``(8, 6)`` or ``(m, 8, 6)``, each wrapped to (-pi, pi]; NaN rows
        for branches that do not exist (target out of reach for that branch). Joint limits are
        not applied (see :func:`select_branch` / :func:`in_limits`). At a wrist singularity
        (theta5 = 0) theta4 is set from the formula's atan2 and theta6 completes the rotation.
    """
    T, single = _as_poses(T)
    p = params
    R = T[:, :3, :3]
    c = T[:, :3, 3] - p.c4 * R[:, :, 2]  # wrist centre
    cx0, cy0, cz0 = c[:, 0], c[:, 1], c[:, 2]

    with np.errstate(invalid="ignore"):
        nx1 = _sqrt(cx0**2 + cy0**2 - p.b**2) - p.a1
        tmp1 = np.arctan2(cy0, cx0)
        tmp2 = np.arctan2(p.b, nx1 + p.a1)
        th1_i = tmp1 - tmp2
        th1_ii = tmp1 + tmp2 - np.pi

        tmp3 = cz0 - p.c1
        s1_2 = nx1**2 + tmp3**2
        tmp4 = nx1 + 2.0 * p.a1
        s2_2 = tmp4**2 + tmp3**2
        kappa_2 = p.a2**2 + p.c3**2
        c2_2 = p.c2**2
        s1 = np.sqrt(s1_2)
        s2 = np.sqrt(s2_2)

        tmp5 = s1_2 + c2_2 - kappa_2
        ac1 = _acos(tmp5 / (2.0 * s1 * p.c2))
        at1 = np.arctan2(nx1, tmp3)
        th2_i = -ac1 + at1
        th2_ii = ac1 + at1
        tmp6 = s2_2 + c2_2 - kappa_2
        ac2 = _acos(tmp6 / (2.0 * s2 * p.c2))
        at2 = np.arctan2(tmp4, tmp3)
        th2_iii = -ac2 - at2
        th2_iv = ac2 - at2

        tmp9 = 2.0 * p.c2 * math.sqrt(kappa_2)
        at3 = math.atan2(p.a2, p.c3)
        ac3 = _acos((s1_2 - c2_2 - kappa_2) / tmp9)
        ac4 = _acos((s2_2 - c2_2 - kappa_2) / tmp9)
        th3_i = ac3 - at3
        th3_ii = -ac3 - at3
        th3_iii = ac4 - at3
        th3_iv = -ac4 - at3

        th1 = np.stack([th1_i, th1_i, th1_ii, th1_ii], axis=1)  # (m, 4)
        th2 = np.stack([th2_i, th2_ii, th2_iii, th2_iv], axis=1)
        th3 = np.stack([th3_i, th3_ii, th3_iii, th3_iv], axis=1)

        sn1, cs1 = np.sin(th1), np.cos(th1)
        s23, c23 = np.sin(th2 + th3), np.cos(th2 + th3)
        r = R[:, None, :, :]  # (m, 1, 3, 3)
        r11, r12, r13 = r[..., 0, 0], r[..., 0, 1], r[..., 0, 2]
        r21, r22, r23 = r[..., 1, 0], r[..., 1, 1], r[..., 1, 2]
        r31, r32, r33 = r[..., 2, 0], r[..., 2, 1], r[..., 2, 2]

        m = r13 * s23 * cs1 + r23 * s23 * sn1 + r33 * c23
        th5 = np.arctan2(_sqrt(1.0 - np.clip(m, -1.0, 1.0) ** 2), m)
        th4 = np.arctan2(r23 * cs1 - r13 * sn1, r13 * c23 * cs1 + r23 * c23 * sn1 - r33 * s23)
        th6 = np.arctan2(
            r12 * s23 * cs1 + r22 * s23 * sn1 + r32 * c23,
            -r11 * s23 * cs1 - r21 * s23 * sn1 - r31 * c23,
        )

        arm = np.stack([th1, th2, th3, th4, th5, th6], axis=-1)  # (m, 4, 6)
        flip = np.stack([th1, th2, th3, th4 + np.pi, -th5, th6 - np.pi], axis=-1)
        theta = np.concatenate([arm, flip], axis=1)  # (m, 8, 6)
        q = _wrap((theta + p._off) * p._sgn)
        bad = np.isnan(q).any(axis=-1)
        q[bad] = np.nan
    return q[0] if single else q


def opw_fk(q: np.ndarray, params: OPWParams = IRB2600_ABB) -> np.ndarray:
    """Forward kinematics of the OPW model (flange pose, m): ``(..., 6) -> (..., 4, 4)``.

    Implemented from the OPW geometry alone (independent of the DH tables; used to cross-check).
    """
    q = np.asarray(q, dtype=float)
    p = params
    th = q * p._sgn - p._off
    t1, t2, t3, t4, t5, t6 = np.moveaxis(th, -1, 0)
    s1, c1 = np.sin(t1), np.cos(t1)
    s2, c2 = np.sin(t2), np.cos(t2)
    s4, c4 = np.sin(t4), np.cos(t4)
    s5, c5 = np.sin(t5), np.cos(t5)
    s6, c6 = np.sin(t6), np.cos(t6)
    s23, c23 = np.sin(t2 + t3), np.cos(t2 + t3)

    # wrist centre in the base frame
    cx1 = p.c2 * s2 + p.c3 * s23 + p.a2 * c23 + p.a1
    cy1 = np.full_like(t1, p.b)
    cz1 = p.c2 * c2 + p.c3 * c23 - p.a2 * s23
    cx0 = cx1 * c1 - cy1 * s1
    cy0 = cx1 * s1 + cy1 * c1
    cz0 = cz1 + p.c1

    def rz(c: np.ndarray, s: np.ndarray) -> np.ndarray:
        z, o = np.zeros_like(c), np.ones_like(c)
        return np.stack(
            [np.stack([c, -s, z], -1), np.stack([s, c, z], -1), np.stack([z, z, o], -1)], -2
        )

    def ry(c: np.ndarray, s: np.ndarray) -> np.ndarray:
        z, o = np.zeros_like(c), np.ones_like(c)
        return np.stack(
            [np.stack([c, z, s], -1), np.stack([z, o, z], -1), np.stack([-s, z, c], -1)], -2
        )

    R0c = rz(c1, s1) @ ry(c23, s23)
    Rce = rz(c4, s4) @ ry(c5, s5) @ rz(c6, s6)
    R = R0c @ Rce
    pos = np.stack([cx0, cy0, cz0], axis=-1) + p.c4 * R[..., :, 2]
    T = np.zeros(q.shape[:-1] + (4, 4))
    T[..., :3, :3] = R
    T[..., :3, 3] = pos
    T[..., 3, 3] = 1.0
    return T


# ------------------------------------------------------------------ IRB 2600, paper convention
def _wrap_paper(q: np.ndarray) -> np.ndarray:
    """Paper-convention values: joint 2 in (-pi/2, 3 pi/2], the other joints in (-pi, pi]."""
    q = _wrap(q)
    q[..., 1] = np.where(q[..., 1] <= -np.pi / 2, q[..., 1] + 2 * np.pi, q[..., 1])
    return q


def irb2600_ik_abb(T_tool0: np.ndarray) -> np.ndarray:
    """All 8 solutions (ABB axis convention, rad) for IRB 2600 ``tool0`` poses ``(m, 4, 4)``."""
    return opw_ik(T_tool0, IRB2600_ABB)


def irb2600_ik_paper(T_paper: np.ndarray) -> np.ndarray:
    """All 8 solutions in the PAPER joint convention for paper-model tool poses.

    The paper pose is turned into the ABB ``tool0`` pose (``T @ Rz(+90 deg)``), solved with
    :data:`IRB2600_ABB` and mapped back with :func:`~planner.kinematics.irb2600.abb_to_paper`.
    Joint 2 is returned in (-90, 270] deg, the others in (-180, 180] deg.

    Args:
        T_paper: ``(4, 4)`` or ``(m, 4, 4)`` poses (m) of the paper model's tool frame.

    Returns:
        ``(8, 6)`` or ``(m, 8, 6)`` joint values (rad), NaN for missing branches.
    """
    T, single = _as_poses(T_paper)
    qa = opw_ik(pose_paper_to_abb(T), IRB2600_ABB)
    with np.errstate(invalid="ignore"):
        q = _wrap_paper(abb_to_paper(qa))
    return q[0] if single else q


# ------------------------------------------------------------------ choosing solutions
def shift_into_limits(
    q: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    ref: np.ndarray | None = None,
    periodic: np.ndarray | None = None,
) -> np.ndarray:
    """Add multiples of 2 pi to revolute joint values to bring them into [lower, upper].

    Among the in-range equivalents the one nearest ``ref`` (default: nearest the original
    value) is taken; values with no in-range equivalent are left as they are.

    Args:
        q: ``(..., n)`` joint values (rad); NaN stays NaN.
        lower, upper: ``(n,)`` limits (rad).
        ref: ``(n,)`` or broadcastable to q: preferred values.
        periodic: ``(n,)`` bool, joints that may be shifted (default all).
    """
    q = np.asarray(q, dtype=float)
    ref = q if ref is None else np.broadcast_to(np.asarray(ref, dtype=float), q.shape)
    ks = 2.0 * np.pi * np.arange(-3, 4)
    C = q[..., None] + ks
    ok = (C >= lower[:, None] - 1e-12) & (C <= upper[:, None] + 1e-12)
    dist = np.where(ok, np.abs(C - ref[..., None]), np.inf)
    k = np.argmin(dist, axis=-1)
    best = np.take_along_axis(C, k[..., None], axis=-1)[..., 0]
    any_ok = ok.any(axis=-1)
    out = np.where(any_ok, best, q)
    if periodic is not None:
        out = np.where(np.asarray(periodic, dtype=bool), out, q)
    return out


def in_limits(q: np.ndarray, lower: np.ndarray, upper: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """True where every joint of ``q (..., n)`` is finite and within [lower, upper]."""
    q = np.asarray(q, dtype=float)
    with np.errstate(invalid="ignore"):
        return np.all((q >= lower - tol) & (q <= upper + tol), axis=-1)


def nearest_solution(solutions: np.ndarray, q_ref: np.ndarray) -> np.ndarray:
    """The solution nearest ``q_ref`` per pose (Euclidean in joint space, NaN branches skipped).

    Args:
        solutions: ``(m, k, n)`` (e.g. from :func:`opw_ik`).
        q_ref: ``(n,)`` or ``(m, n)``.

    Returns:
        ``(m, n)``; a row of NaN where a pose has no solution.
    """
    S = np.asarray(solutions, dtype=float)
    ref = np.broadcast_to(np.asarray(q_ref, dtype=float), (S.shape[0], S.shape[2]))
    d = np.linalg.norm(S - ref[:, None, :], axis=-1)
    d = np.where(np.isnan(d), np.inf, d)
    k = np.argmin(d, axis=1)
    out = S[np.arange(S.shape[0]), k].copy()
    out[~np.isfinite(d[np.arange(S.shape[0]), k])] = np.nan
    return out


def select_branch(
    solutions: np.ndarray,
    lower: np.ndarray = PAPER_LOWER,
    upper: np.ndarray = PAPER_UPPER,
    q_ref: np.ndarray | None = None,
) -> tuple[int, np.ndarray]:
    """Pick ONE arm configuration (branch index) valid for all waypoints.

    Each branch k is shifted into the limits (2 pi multiples, continuing from the previous
    waypoint); branches with a missing or out-of-range solution at any waypoint are dropped.
    Among the rest the one with the shortest joint-space path (sum of ``|q_i - q_{i-1}|``,
    plus ``|q_1 - q_ref|`` when ``q_ref`` is given) wins.

    Args:
        solutions: ``(m, 8, n)`` solutions of m waypoints.
        lower, upper: ``(n,)`` joint limits (rad); default the paper-convention IRB 2600 ranges.
        q_ref: optional ``(n,)`` reference (e.g. the current robot configuration).

    Returns:
        ``(k, q)``: the branch index and its joint values ``(m, n)``.

    Raises:
        IKError: no branch reaches every waypoint within the limits.
    """
    S = np.asarray(solutions, dtype=float)
    if S.ndim != 3:
        raise InputError(f"solutions must have shape (m, k, n), got {S.shape}")
    m, nk, _ = S.shape
    best_k, best_cost, best_q = -1, math.inf, None
    for k in range(nk):
        q = S[:, k, :].copy()
        if np.isnan(q).any():
            continue
        prev = q_ref
        for i in range(m):
            q[i] = shift_into_limits(q[i], lower, upper, ref=prev)
            prev = q[i]
        if not in_limits(q, lower, upper).all():
            continue
        cost = float(np.abs(np.diff(q, axis=0)).sum())
        if q_ref is not None:
            cost += float(np.abs(q[0] - q_ref).sum())
        if cost < best_cost - 1e-9:  # ties: the lowest branch index
            best_k, best_cost, best_q = k, cost, q
    if best_q is None:
        raise IKError(
            f"no single arm configuration (of {nk}) reaches all {m} waypoints within the "
            "joint limits"
        )
    return best_k, best_q


__all__ = [
    "OPWParams",
    "IRB2600_ABB",
    "opw_ik",
    "opw_fk",
    "irb2600_ik_abb",
    "irb2600_ik_paper",
    "shift_into_limits",
    "in_limits",
    "nearest_solution",
    "select_branch",
]
