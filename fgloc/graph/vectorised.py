"""Vectorised evaluation of the smoother's CustomFactors at one ``gtsam.Values``.

A ``gtsam.CustomFactor`` calls back into Python once per factor; with thousands of small numpy
evaluations the interpreter, not the maths, dominates.  :class:`VectorisedResiduals` keeps the
data of every RAE, velocity-between and attitude factor in arrays; :meth:`prepare` evaluates
all of them at once (the same ``fgloc.models`` / :mod:`fgloc.graph.factors` equations,
broadcast over factors) and the factors' callbacks then return their row.  Callers bracket a
``graph.linearize(values)`` / ``graph.error(values)`` with ``prepare(values)`` and
``release()``; outside that bracket (iSAM2, Marginals, tests) every factor computes itself.
A test checks both paths give identical linearisations.
"""
from __future__ import annotations

import gtsam
import numpy as np

from fgloc.graph.factors import _Rz_T, R_L_NED_fast, dR_L_NED_do, skew
from fgloc.graph.keys import OLA
from fgloc.models import cartesian_to_rae, landmark_in_body, rae_jacobian, rae_residual


class VectorisedResiduals:
    """Registry + one-shot evaluator of the smoother's factors (see module doc)."""

    def __init__(self):
        self.rae_pose, self.rae_z, self.rae_lm, self.rae_lm_key = [], [], [], []
        self.att_pose, self.att_A = [], []
        self.vel_prev, self.vel_cur, self.vel_delta = [], [], []
        self.active = False
        self._frozen = False

    # ---------------------------------------------------------------- registration
    def add_rae(self, pose_key, z, p_lm, landmark_key=None) -> int:
        self._frozen = False
        self.rae_pose.append(pose_key)
        self.rae_z.append(np.asarray(z, float))
        self.rae_lm.append(np.asarray(p_lm, float) if p_lm is not None else np.zeros(3))
        self.rae_lm_key.append(landmark_key)
        return len(self.rae_pose) - 1

    def add_attitude(self, pose_key, A) -> int:
        self._frozen = False
        self.att_pose.append(pose_key)
        self.att_A.append(np.asarray(A, float))
        return len(self.att_pose) - 1

    def add_velocity(self, key_prev, key_cur, delta) -> int:
        self._frozen = False
        self.vel_prev.append(key_prev)
        self.vel_cur.append(key_cur)
        self.vel_delta.append(np.asarray(delta, float))
        return len(self.vel_prev) - 1

    def _freeze(self):
        if self._frozen:
            return
        self.z = np.array(self.rae_z).reshape(-1, 3)
        self.lm = np.array(self.rae_lm).reshape(-1, 3)
        self.A = np.array(self.att_A).reshape(-1, 3, 3)
        self.delta = np.array(self.vel_delta).reshape(-1, 3)
        keys = sorted(set(self.rae_pose) | set(self.att_pose) | set(self.vel_prev) | set(self.vel_cur))
        row = {k: i for i, k in enumerate(keys)}
        self.pose_keys = keys
        self.i_rae = np.array([row[k] for k in self.rae_pose], int)
        self.i_att = np.array([row[k] for k in self.att_pose], int)
        self.i_prev = np.array([row[k] for k in self.vel_prev], int)
        self.i_cur = np.array([row[k] for k in self.vel_cur], int)
        self._frozen = True

    # ---------------------------------------------------------------- evaluation
    def prepare(self, values: gtsam.Values) -> None:
        """Evaluate every registered factor at ``values`` (residuals and Jacobians)."""
        self._freeze()
        poses = [values.atPose3(k) for k in self.pose_keys]
        R_all = np.array([p.rotation().matrix() for p in poses]).reshape(-1, 3, 3)
        p_all = np.array([p.translation() for p in poses]).reshape(-1, 3)

        o = float(values.atVector(OLA)[0]) if values.exists(OLA) else 0.0
        if self.rae_pose:
            R, p = R_all[self.i_rae], p_all[self.i_rae]
            lm = self.lm.copy()
            for i, key in enumerate(self.rae_lm_key):
                if key is not None:
                    lm[i] = values.atPoint3(key)
            v_B = landmark_in_body(p, R, lm)                         # eq. 4.22-4.24
            self.rae_e = rae_residual(cartesian_to_rae(v_B), self.z)  # eq. 4.25-4.27
            J = rae_jacobian(v_B)
            self.rae_Hp = np.concatenate([J @ skew(v_B), -J], axis=2)
            self.rae_Hl = J @ np.swapaxes(R, 1, 2)
        if self.att_pose:
            R = R_all[self.i_att]
            M = _Rz_T(o) @ self.A
            R_e = np.swapaxes(M, 1, 2) @ R
            e = np.empty((len(R), 3))
            Jinv = np.empty((len(R), 3, 3))
            Jk = np.zeros((3, 3), order="F")
            for i in range(len(R)):
                e[i] = gtsam.Rot3.Logmap(gtsam.Rot3(R_e[i]), Jk)
                Jinv[i] = Jk
            self.att_e = e
            self.att_Hp = np.concatenate([Jinv, np.zeros_like(Jinv)], axis=2)
            self.att_Ho = (Jinv @ R[:, 2, :, None])                    # Jr^-1 R^T e_z
        if self.vel_prev:
            Ra, pa = R_all[self.i_prev], p_all[self.i_prev]
            Rb, pb = R_all[self.i_cur], p_all[self.i_cur]
            self.vel_e = pb - pa - self.delta @ R_L_NED_fast(o).T
            n = len(pa)
            self.vel_Ha = np.concatenate([np.zeros((n, 3, 3)), -Ra], axis=2)
            self.vel_Hb = np.concatenate([np.zeros((n, 3, 3)), Rb], axis=2)
            self.vel_Ho = -(self.delta @ dR_L_NED_do(o).T)[:, :, None]
        self.active = True

    def release(self) -> None:
        self.active = False
