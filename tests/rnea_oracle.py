"""An independent inverse-dynamics oracle for the tests: Newton-Euler written out in numpy.

Featherstone's recursive Newton-Euler algorithm in local joint frames, for a whole batch of
states at once (every 3-vector is a ``(3, m)`` array), written from the textbook equations
without calling any Pinocchio algorithm: it only reads the kinematic tree, joint placements,
joint axes, inertias and gravity of a Pinocchio model (revolute or prismatic joints of any
axis). ``tests/test_dynamics.py`` compares ``Robot.inverse_dynamics`` (``pinocchio.rnea``)
with it. (Measured: no faster than a ``pinocchio.rnea`` loop on batches of 1e2-1e5 states,
so it stays a test oracle, not a code path.)

Conventions (Pinocchio's): spatial motions are (linear, angular), expressed in the joint's
frame; ``liMi = jointPlacement_i * J_i(q_i)`` places joint i's frame in its parent's.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

__all__ = ["BatchRNEA"]


class InputError(ValueError):
    """A model or array the oracle does not handle."""


def _skew(a: ArrayLike) -> NDArray[np.float64]:
    """``[a]x``: the (3, 3) matrix with ``[a]x b = a x b``."""
    x, y, z = (float(v) for v in a)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def _cross(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Column-wise cross product of two ``(3, m)`` arrays."""
    out = np.empty_like(b)
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]
    return out


class BatchRNEA:
    """Inverse dynamics of many states at once for a Pinocchio model of 1-dof joints.

    Parameters
    ----------
    model: a ``pinocchio.Model`` whose joints are all revolute or prismatic (nq == nv).

    ``tau = batch(q, qd, qdd)`` with ``(m, nv)`` arrays (rad, rad/s, rad/s^2) gives ``(m, nv)``
    torques (N m); :meth:`gravity` gives ``g(q)``.
    """

    def __init__(self, model: Any) -> None:
        if model.nq != model.nv:
            raise InputError(f"BatchRNEA needs nq == nv, got nq = {model.nq}, nv = {model.nv}")
        self.n = int(model.nv)
        self.parents: list[int] = [int(p) for p in model.parents]
        self.idx: list[int] = []
        self.revolute: list[bool] = []
        self.axis: list[NDArray[np.float64]] = []
        self.R0: list[NDArray[np.float64]] = []
        self.p0: list[NDArray[np.float64]] = []
        self.mass: list[float] = []
        self.com: list[NDArray[np.float64]] = []
        self.Ic: list[NDArray[np.float64]] = []
        for i in range(1, model.njoints):
            jm = model.joints[i]
            if jm.nv != 1:
                raise InputError(f"BatchRNEA handles 1-dof joints only; joint {i} has {jm.nv}")
            jd = jm.createData()
            jm.calc(jd, np.zeros(jm.nq))
            S = np.asarray(jd.S, dtype=float).reshape(6)
            lin, ang = S[:3], S[3:]
            if np.linalg.norm(ang) > 1e-12 and np.linalg.norm(lin) < 1e-12:
                self.revolute.append(True)
                self.axis.append(ang / np.linalg.norm(ang))
            elif np.linalg.norm(lin) > 1e-12 and np.linalg.norm(ang) < 1e-12:
                self.revolute.append(False)
                self.axis.append(lin / np.linalg.norm(lin))
            else:
                raise InputError(f"BatchRNEA: joint {i} is neither revolute nor prismatic")
            self.idx.append(int(jm.idx_v))
            M = model.jointPlacements[i]
            self.R0.append(np.array(M.rotation))
            self.p0.append(np.array(M.translation))
            inert = model.inertias[i]
            self.mass.append(float(inert.mass))
            self.com.append(np.array(inert.lever))
            self.Ic.append(np.array(inert.inertia))
        self.gravity_vector = np.array(model.gravity.linear, dtype=float)
        self._K = [_skew(a) for a in self.axis]
        self._C = [_skew(c) for c in self.com]
        self._P0 = [_skew(p) for p in self.p0]
        self._R0t = [R.T.copy() for R in self.R0]
        # v_child = R0^T (v_par - p0 x w_par) = R0^T v_par + M2 w_par
        self._M2 = [-R.T @ P for R, P in zip(self.R0, self._P0, strict=True)]

    def __call__(self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike) -> NDArray[np.float64]:
        """Torques ``(m, nv)`` (N m) of states ``(m, nv)`` each (rad, rad/s, rad/s^2)."""
        Q, V, A = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (q, qd, qdd))
        if not Q.shape == V.shape == A.shape or Q.ndim != 2 or Q.shape[1] != self.n:
            raise InputError(
                f"q, qd, qdd must all be (m, {self.n}), got {Q.shape}, {V.shape}, {A.shape}"
            )
        m = Q.shape[0]
        n = self.n
        # every 3-vector quantity is a (3, m) array: one row per component, the batch along
        # the rows, so that constant rotations and cross products are single matrix products
        zero = np.zeros((3, m))
        vl, vw = [zero] * (n + 1), [zero] * (n + 1)
        al = [np.repeat(-self.gravity_vector[:, None], m, axis=1)] + [zero] * n
        aw = [zero] * (n + 1)
        fl, fn = [zero] * (n + 1), [zero] * (n + 1)
        cos, sin = [], []
        for j in range(n):
            i, par = j + 1, self.parents[j + 1]
            k = self.idx[j]
            ax = self.axis[j][:, None]
            K = self._K[j]
            R0t, M2 = self._R0t[j], self._M2[j]
            qd_j, qdd_j = V[:, k], A[:, k]
            if self.revolute[j]:
                c, s_ = np.cos(Q[:, k]), np.sin(Q[:, k])
                cos.append(c)
                sin.append(s_)

                def rot_t(x: NDArray[np.float64], c=c, s_=s_, ax=ax, K=K) -> NDArray[np.float64]:
                    # Rq(q)^T x = c x + (1 - c) a (a . x) - s (a x x)
                    return c * x + ax * ((1.0 - c) * (ax[:, 0] @ x)) - s_ * (K @ x)

                w = rot_t(R0t @ vw[par]) + ax * qd_j
                v = rot_t(R0t @ vl[par] + M2 @ vw[par])
                aw_i = rot_t(R0t @ aw[par]) + ax * qdd_j - qd_j * (K @ w)  # + w x (a qd)
                al_i = rot_t(R0t @ al[par] + M2 @ aw[par]) - qd_j * (K @ v)  # + v x (a qd)
            else:
                cos.append(None)
                sin.append(None)
                # prismatic: liMi = (R0, p0 + R0 a q); the parent's frame origin moves by q
                p = self.p0[j][:, None] + (self.R0[j] @ self.axis[j])[:, None] * Q[:, k]
                w = R0t @ vw[par]
                v = R0t @ (vl[par] - _cross(np.broadcast_to(p, (3, m)), vw[par])) + ax * qd_j
                aw_i = R0t @ aw[par]
                al_i = (
                    R0t @ (al[par] - _cross(np.broadcast_to(p, (3, m)), aw[par]))
                    + ax * qdd_j
                    - qd_j * (K @ w)  # + w x (a qd)
                )
            vw[i], vl[i], aw[i], al[i] = w, v, aw_i, al_i
            # f = I a + v x* (I v);  I (v, w) = (m (v - c x w), Ic w + c x m (v - c x w))
            mass, C, Ic = self.mass[j], self._C[j], self.Ic[j]
            h_l = mass * (v - C @ w)
            h_n = Ic @ w + C @ h_l
            ia_l = mass * (al_i - C @ aw_i)
            ia_n = Ic @ aw_i + C @ ia_l
            fl[i] = ia_l + _cross(w, h_l)
            fn[i] = ia_n + _cross(w, h_n) + _cross(v, h_l)
        tau = np.empty((m, n))
        for j in range(n - 1, -1, -1):
            i, par = j + 1, self.parents[j + 1]
            ax = self.axis[j]
            tau[:, self.idx[j]] = ax @ (fn[i] if self.revolute[j] else fl[i])
            if par > 0:
                if self.revolute[j]:
                    c, s_, a_col, K = cos[j], sin[j], self.axis[j][:, None], self._K[j]
                    # Rq x = c x + (1 - c) a (a . x) + s (a x x)
                    rf = c * fl[i] + a_col * ((1.0 - c) * (ax @ fl[i])) + s_ * (K @ fl[i])
                    rn = c * fn[i] + a_col * ((1.0 - c) * (ax @ fn[i])) + s_ * (K @ fn[i])
                    f_par = self.R0[j] @ rf
                    n_par = self.R0[j] @ rn + self._P0[j] @ f_par
                else:
                    p = self.p0[j][:, None] + (self.R0[j] @ ax)[:, None] * Q[:, self.idx[j]]
                    f_par = self.R0[j] @ fl[i]
                    n_par = self.R0[j] @ fn[i] + _cross(np.broadcast_to(p, (3, m)), f_par)
                fl[par] = fl[par] + f_par
                fn[par] = fn[par] + n_par
        return tau

    def gravity(self, q: ArrayLike) -> NDArray[np.float64]:
        """Gravity torques ``g(q)`` (N m) of positions ``(m, nv)``."""
        Q = np.atleast_2d(np.asarray(q, dtype=float))
        z = np.zeros_like(Q)
        return self(Q, z, z)


def _check_against_pinocchio(model: Any, seed: int = 0) -> float:  # pragma: no cover - debug
    """Largest |BatchRNEA - pinocchio.rnea| on 10 random states (N m)."""
    rng = np.random.default_rng(seed)
    q, v, a = (rng.normal(size=(10, model.nv)) for _ in range(3))
    data = model.createData()
    ref = np.array([pin.rnea(model, data, *x) for x in zip(q, v, a, strict=True)])
    return float(np.abs(BatchRNEA(model)(q, v, a) - ref).max())
