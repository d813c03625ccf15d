"""The robot's joint tree as numpy data, and the lever arms of the certified clearance.

A point of a geometry carried by joints ``j`` moves at most ``sum_j |qd_j| L_j`` (m/s), ``L_j``
bounding the distance from joint j's axis to any point of that geometry over all configurations
(1 for a prismatic joint); a pair's distance changes at most at ``sum_j |qd_j| W[p, j]`` with
``W`` summing both sides' lever arms over the joints between the two bodies (docs/collisions.md).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

__all__ = ["joint_table", "lever_arms"]


@dataclass(frozen=True)
class _Joint:
    parent: int
    placement: NDArray[np.float64]  # (4, 4) in the parent joint frame
    axis: NDArray[np.float64]  # (3,) unit, local
    revolute: bool
    idx_q: int


def joint_table(model: Any) -> list[_Joint]:
    """Every joint of a Pinocchio ``Model`` (index 0: the universe): parent, placement, unit axis
    (local), revolute or prismatic, ``idx_q``."""
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    out = [_Joint(0, np.eye(4), np.zeros(3), True, -1)]
    for j in range(1, model.njoints):
        S = np.asarray(data.joints[j].S, dtype=float).reshape(6, -1)[:, 0]
        lin, ang = S[:3], S[3:]
        revolute = bool(np.linalg.norm(ang) > 0.5)
        axis = ang if revolute else lin
        out.append(
            _Joint(
                int(model.parents[j]),
                model.jointPlacements[j].homogeneous.copy(),
                axis / np.linalg.norm(axis),
                revolute,
                int(model.joints[j].idx_q),
            )
        )
    return out



def lever_arms(
    joints: Sequence[_Joint],
    joint_of: NDArray[np.intp],
    seg_local: NDArray[np.float64],
    radii: NDArray[np.float64],
    ga: NDArray[np.intp],
    gb: NDArray[np.intp],
    nq: int,
    lower: NDArray[np.float64],
    upper: NDArray[np.float64],
) -> NDArray:
    """``W (P, nq)``: the lever arms of both sides of every pair (m, or 1 for prismatic).

    Args:
        joints: :func:`joint_table`.
        joint_of: ``(G,)`` parent joint of every geometry (0: fixed).
        seg_local: ``(G, 2, 3)`` bounding-capsule segments in the parent joint frames (m).
        radii: ``(G,)`` bounding-capsule radii (m).
        ga, gb: ``(P,)`` geometry indices of the two sides of every pair.
        nq: configuration size; lower, upper: ``(nq,)`` joint limits (rad or m).
    """
    G = len(radii)
    qabs = np.maximum(np.abs(lower), np.abs(upper))

    def chain(j: int) -> list[int]:
        out = []
        while j != 0:
            out.append(j)
            j = joints[j].parent
        return out[::-1]  # root first

    # L[g, idx_q]: distance bound from joint axis to the points of geometry g
    L = np.zeros((G, nq))
    for g in range(G):
        jg = int(joint_of[g])
        if jg == 0:
            continue
        path = chain(jg)
        seg, rho = seg_local[g], radii[g]
        # reach[k]: bound on the distance from the origin of path[k]'s frame (after its own
        # motion) to any point of g, over all configurations
        reach = np.zeros(len(path))
        reach[-1] = float(np.linalg.norm(seg, axis=1).max()) + rho
        for k in range(len(path) - 2, -1, -1):
            child = joints[path[k + 1]]
            step = float(np.linalg.norm(child.placement[:3, 3]))
            if not child.revolute:
                step += float(qabs[child.idx_q])
            reach[k] = step + reach[k + 1]
        for k, j in enumerate(path):
            jt = joints[j]
            if not jt.revolute:
                L[g, jt.idx_q] = 1.0
                continue
            a = jt.axis
            if k == len(path) - 1:
                pts = seg
                extra = rho
            else:
                nxt = joints[path[k + 1]]
                pts = nxt.placement[:3, 3][None, :]
                extra = reach[k + 1] + (0.0 if nxt.revolute else float(qabs[nxt.idx_q]))
            perp = pts - (pts @ a)[:, None] * a[None, :]
            L[g, jt.idx_q] = float(np.linalg.norm(perp, axis=1).max()) + extra
    W = np.zeros((len(ga), nq))
    for p, (a, b) in enumerate(zip(ga, gb, strict=True)):
        ja, jb = int(joint_of[a]), int(joint_of[b])
        ca, cb = set(chain(ja)), set(chain(jb))
        common = ca & cb
        for g, cg in ((a, ca), (b, cb)):
            for j in cg - common:
                W[p, joints[j].idx_q] += L[g, joints[j].idx_q]
    return W
