"""Initial values for the smoother, from the data only (never from truth).

1. Attitude at every frame from the telemetry (slerp at the frame time, ``align.telemetry_at``)
   mapped into L with O_LA (spec section 1).
2. O_LA by a 1-D robust search: every detection gives, for a candidate O_LA, a hypothesis of
   the body position ``p = p_lm - R_L_B(O_LA) v_B``; hypotheses of *different* landmarks in the
   same or nearby frames (dead-reckoned with the telemetry velocity between them) agree only at
   the right O_LA.  Writing ``R_L_B = Rz(-O_LA) A`` and the dead reckoning ``Rz(-O_LA) d_ENU``,
   every hypothesis is ``p_lm - Rz(-O_LA) w`` with ``w`` fixed, so the pair disagreement is a
   closed-form function of O_LA evaluated on a grid, then refined.  (This is the attitude vs
   vision-yaw comparison, done on all pairs at once: one landmark alone cannot fix O_LA.)
3. Positions: per frame, the per-detection hypotheses that agree with a robust (densest
   cluster, :func:`_mode`) dead-reckoned consensus of the neighbouring frames are averaged; frames without an agreeing
   detection take the consensus (the velocity).  Wrong landmark ids thus never pull the start.
4. Misread ids (:func:`reidentify`): a detection that disagrees with its frame's position but
   whose landmark, seen from that position, lies at another landmark of the map (and at no
   second one) takes that landmark's id; the initialisation then runs again with those ids.
5. When no two distinct landmarks are ever seen close in time (one landmark per frame, e.g.
   flying low), O_LA comes from the vision yaw instead: :func:`vision_o_la` solves PnP on the
   corner pixels (both IPPE solutions of the planar two-fold ambiguity), keeps the one whose
   gravity direction agrees with the autopilot's, and compares its yaw with the attitude's.
Only numpy here (PnP through ``fgloc.vision.pnp``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fgloc.frames import R_ENU_NED, autopilot_A, rot_z, wrap_angle


@dataclass(frozen=True)
class InitialEstimate:
    """o_la (rad); R_L_B (n, 3, 3); p_L (n, 3); from_vision (n,) bool: position from agreeing
    detections (else from the velocity); agreeing (m,) bool per detection used;
    ola_observable: False when fewer than two distinct landmarks were seen."""

    o_la: float
    R_L_B: np.ndarray
    p_L: np.ndarray
    from_vision: np.ndarray
    agreeing: np.ndarray
    ola_observable: bool
    o_la_source: str = "pairs"
    vision_detections: int = 0
    ippe_second_chosen: int = 0


def _pair_terms(lm, w, frame_idx, lm_id, t, window, max_pairs, rng):
    """Pairs of detections of different landmarks within ``window`` seconds: per pair
    (|dl_xy|^2 + |dw_xy|^2 + dz^2, dl.dw, dl x dw) so that the squared disagreement is
    ``A - 2 (cos o B + sin o C)``."""
    order = np.argsort(t[frame_idx], kind="stable")
    tt = t[frame_idx][order]
    ii, jj = [], []
    hi = np.searchsorted(tt, tt + window, side="right")
    for a in range(len(order)):
        b = np.arange(a + 1, hi[a])
        ii.append(np.full(len(b), a))
        jj.append(b)
    ii = order[np.concatenate(ii)] if ii else np.zeros(0, int)
    jj = order[np.concatenate(jj)] if jj else np.zeros(0, int)
    keep = lm_id[ii] != lm_id[jj]
    ii, jj = ii[keep], jj[keep]
    if len(ii) > max_pairs:
        sel = rng.choice(len(ii), max_pairs, replace=False)
        ii, jj = ii[sel], jj[sel]
    dl, dw = lm[ii] - lm[jj], w[ii] - w[jj]
    A = np.sum(dl[:, :2] ** 2 + dw[:, :2] ** 2, 1) + (dl[:, 2] - dw[:, 2]) ** 2
    B = dl[:, 0] * dw[:, 0] + dl[:, 1] * dw[:, 1]
    C = dl[:, 0] * dw[:, 1] - dl[:, 1] * dw[:, 0]
    return A, B, C


def estimate_o_la(lm, w, frame_idx, lm_id, t, radius: float, step: float, window: float = 1.0,
                  max_pairs: int = 20000, rng=None) -> tuple[float, bool]:
    """Robust 1-D search of O_LA (rad) over [-pi, pi) (see module doc).

    lm (m, 3) landmark positions in L of each detection, w (m, 3) its ENU vector
    ``A v_B + d_ENU``, frame_idx (m,), lm_id (m,), t (n,) frame times.  Cost: Geman-McClure
    ``r^2 / (r^2 + radius^2)`` summed over pairs.  Returns (o_la, observable).
    """
    rng = np.random.default_rng(0 if rng is None else rng)
    A, B, C = _pair_terms(lm, w, frame_idx, lm_id, t, window, max_pairs, rng)
    if len(A) == 0:
        return 0.0, False

    def cost(o):
        o = np.atleast_1d(o)
        r2 = np.clip(A[None, :] - 2 * (np.cos(o)[:, None] * B + np.sin(o)[:, None] * C), 0, None)
        return np.sum(r2 / (r2 + radius**2), axis=1)

    grid = np.arange(-np.pi, np.pi, step)
    c = np.concatenate([cost(g) for g in np.array_split(grid, max(1, len(grid) // 64))])
    best = grid[int(np.argmin(c))]
    lo, hi = best - step, best + step                      # golden-section refinement
    g = (np.sqrt(5) - 1) / 2
    for _ in range(40):
        m1, m2 = hi - g * (hi - lo), lo + g * (hi - lo)
        if cost(m1)[0] < cost(m2)[0]:
            hi = m2
        else:
            lo = m1
    return float(wrap_angle(0.5 * (lo + hi))), True


def vision_attitude(corners_px, corners_own, yaw_lm: float, A, camera) -> tuple[np.ndarray, int] | None:
    """R_L_B (3, 3) of the body from one landmark's corners, and which IPPE candidate (0/1).

    Each PnP candidate gives ``R_L_B = Rz(yaw_lm) R_C_O^T R_body_camera^T``; the one whose
    body-frame up direction ``R_L_B^T e_z`` is closest to the autopilot's ``A^T e_z``
    (independent of O_LA, a rotation about up) is chosen.  None when PnP fails.
    """
    r = vision_pose(corners_px, corners_own, yaw_lm, A, camera)
    return None if r is None else (r[0], r[2])


def vision_pose(corners_px, corners_own, yaw_lm: float, A, camera):
    """(R_L_B (3, 3), t_C (3,) corner 0 in C, IPPE candidate) of the gravity-consistent PnP
    candidate (see :func:`vision_attitude`), or None when PnP fails."""
    from fgloc.vision.pnp import solve_pnp_candidates
    cands = solve_pnp_candidates(corners_px, corners_own, camera.K, camera.dist,
                                 getattr(camera, "distortion_model", "plumb_bob"))
    if not cands:
        return None
    up_tel = np.asarray(A)[2]                       # A^T e_z
    R_bc = np.asarray(camera.R_body_camera, float)
    best, best_i, best_c = None, -1, -np.inf
    for i, c in enumerate(cands):
        R = rot_z(yaw_lm) @ c.R_C_O.T @ R_bc.T
        cos = float(R[2] @ up_tel)
        if cos > best_c:
            best, best_i, best_c = R, i, cos
    return best, np.asarray(cands[best_i].t_C, float), best_i


def vision_o_la(A_det, corners_px, yaw_det, corners_own, camera, max_detections: int = 200):
    """Circular median of ``o_la`` from vision attitudes: ``Rz(o_la) = A R_L_B_vis^T``.

    A_det (m, 3, 3) autopilot A at each detection's frame; corners_px (m, 12, 2); yaw_det (m,).
    Returns (o_la or None, number of detections used, times the second IPPE candidate won).
    """
    idx = np.linspace(0, len(A_det) - 1, min(len(A_det), max_detections)).astype(int)
    angles, second = [], 0
    for i in np.unique(idx):
        r = vision_attitude(corners_px[i], corners_own, float(yaw_det[i]), A_det[i], camera)
        if r is None:
            continue
        M = A_det[i] @ r[0].T
        angles.append(np.arctan2(M[1, 0], M[0, 0]))
        second += int(r[1] != 0)
    if not angles:
        return None, 0, 0
    a = np.asarray(angles)
    centre = np.arctan2(np.mean(np.sin(a)), np.mean(np.cos(a)))
    return float(wrap_angle(centre + np.median(wrap_angle(a - centre)))), len(a), second


#: At most this many of a window's votes are tried as its consensus (evenly spaced in time).
MODE_CANDIDATES = 32


def _mode(votes, radius: float) -> np.ndarray:
    """The most supported vote (3,): of the median and up to :data:`MODE_CANDIDATES` of the
    ``votes`` (k, 3), the one with the most votes within ``radius``, averaged with them.

    Votes of right ids cluster within centimetres; misread ones scatter over the map's other
    landmarks, so the densest cluster is the right one even when half the votes are wrong,
    where a median is dragged towards the side the other landmarks lie on."""
    med = np.median(votes, axis=0)
    if len(votes) < 3:
        return med
    pick = votes[np.unique(np.linspace(0, len(votes) - 1, min(len(votes), MODE_CANDIDATES)).astype(int))]
    cand = np.vstack([med[None], pick])
    near = np.linalg.norm(cand[:, None, :] - votes[None, :, :], axis=2) < radius      # (c, k)
    support = near.sum(axis=1)
    best = int(np.argmax(support))                       # ties: the median first
    return votes[near[best]].mean(axis=0) if support[best] else med


def initialise(t, rpy_ned, d_ned, detections, landmark_pos, config, vision=None) -> InitialEstimate:
    """Initial O_LA, attitudes and positions.

    Parameters
    ----------
    t : (n,) frame times; rpy_ned : (n, 3) autopilot roll, pitch, yaw at the frames;
    d_ned : (n, 3) dead-reckoned NED displacement from the first frame (the cumulative
        telemetry velocity integrals between frames);
    detections : (frame_idx (m,), landmark_id (m,), v_B (m, 3)) over all used detections;
    landmark_pos : dict id -> (3,) corner 0 in L; config : ``InitialisationConfig``;
    vision : optional (corners_px (m, 12, 2), landmark yaw (m,), corners_own (12, 3), camera)
        for :func:`vision_o_la` when the pair search cannot see O_LA.
    """
    frame_idx, lm_id, v_B = detections
    n = len(t)
    A = autopilot_A(rpy_ned)
    d_enu = d_ned @ R_ENU_NED.T
    lm = np.array([landmark_pos[int(i)] for i in lm_id], float).reshape(-1, 3)
    w = np.einsum("mij,mj->mi", A[frame_idx], v_B) + d_enu[frame_idx]
    o_la, observable = estimate_o_la(lm, w, frame_idx, lm_id, np.asarray(t, float),
                                     config.cluster_radius, config.ola_grid_step, config.pair_window,
                                     config.max_pairs)
    o_source, n_vision, n_second = ("pairs" if observable else "none"), 0, 0
    if not observable and vision is not None:
        corners_px, yaw_det, corners_own, camera = vision
        o_v, n_vision, n_second = vision_o_la(A[frame_idx], corners_px, yaw_det, corners_own, camera,
                                              config.vision_max_detections)
        if o_v is not None:
            o_la, o_source = o_v, "vision-yaw"
    Rz_T = rot_z(o_la).T
    R_L_B = Rz_T @ A
    D = d_enu @ Rz_T.T                                   # dead reckoning in L
    hyp = lm - np.einsum("mij,mj->mi", R_L_B[frame_idx], v_B)
    off = hyp - D[frame_idx]                             # each detection's vote for p_0
    t = np.asarray(t, float)
    t_det = t[frame_idx]
    order = np.argsort(t_det, kind="stable")
    t_sorted, off_sorted = t_det[order], off[order]
    p = np.empty((n, 3))
    from_vision = np.zeros(n, bool)
    agreeing = np.zeros(len(lm_id), bool)
    half = 0.5 * config.window
    for k in range(n):
        a, b = np.searchsorted(t_sorted, [t[k] - half, t[k] + half])
        if b <= a:                                        # no detection nearby: nearest ones
            j = int(np.clip(np.searchsorted(t_sorted, t[k]), 0, len(t_sorted) - 1))
            j0 = j - 1 if j > 0 and abs(t_sorted[j - 1] - t[k]) < abs(t_sorted[j] - t[k]) else j
            nb = config.fallback_neighbours
            a, b = max(0, j0 - nb), min(len(t_sorted), j0 + nb + 1)
        consensus = D[k] + _mode(off_sorted[a:b], config.cluster_radius)
        mine = np.flatnonzero(frame_idx == k)
        close = mine[np.linalg.norm(hyp[mine] - consensus, axis=1) < config.cluster_radius]
        if len(close):
            p[k] = hyp[close].mean(axis=0)
            from_vision[k] = True
            agreeing[close] = True
        else:
            p[k] = consensus
    return InitialEstimate(o_la=o_la, R_L_B=R_L_B, p_L=p, from_vision=from_vision, agreeing=agreeing,
                           ola_observable=observable and len(np.unique(lm_id)) >= 2, o_la_source=o_source,
                           vision_detections=n_vision, ippe_second_chosen=n_second)


def reidentify(init: InitialEstimate, frame_idx, lm_id, v_B, landmark_pos, radius: float) -> np.ndarray:
    """The detections' ids with misread ones corrected (m,).

    A detection that does not agree with its frame's initial position (``init.agreeing``) puts
    its landmark at ``q = p_L + R_L_B v_B`` in L (its geometry is that of the landmark really
    seen; only the id circle was misread).  When exactly one landmark of the map lies within
    ``radius`` of ``q`` and it is another than the detection's own, the detection takes that id.

    frame_idx (m,), lm_id (m,), v_B (m, 3) as for :func:`initialise`; landmark_pos : dict id
    -> (3,) corner 0 in L.
    """
    lm_id = np.asarray(lm_id).copy()
    suspect = np.flatnonzero(~np.asarray(init.agreeing, bool))
    if not len(suspect) or len(landmark_pos) < 2:
        return lm_id
    ids = np.array(sorted(landmark_pos), int)
    P = np.array([landmark_pos[int(i)] for i in ids], float)
    k = np.asarray(frame_idx)[suspect]
    q = init.p_L[k] + np.einsum("mij,mj->mi", init.R_L_B[k], np.asarray(v_B, float)[suspect])
    d = np.linalg.norm(q[:, None, :] - P[None, :, :], axis=2)            # (s, landmarks)
    near = d < radius
    unique = near.sum(axis=1) == 1
    best = ids[np.argmin(d, axis=1)]
    take = unique & (best != lm_id[suspect])
    lm_id[suspect[take]] = best[take]
    return lm_id
