"""Analytic Jacobians of the smoother's factors against numerical derivatives (GTSAM's
``numerical_derivative``), at random states including near nadir and at yaw = +-pi, and the
corner factor against its built-in twin ``GenericProjectionFactorCal3DS2``."""
from __future__ import annotations

import gtsam
import numpy as np
import pytest
from gtsam.utils.numerical_derivative import numericalDerivative11, numericalDerivative21, numericalDerivative22

from fgloc.frames import R_L_B_from_autopilot, euler_zyx_to_matrix, wrap_angle
from fgloc.graph import factors as F
from fgloc.graph.keys import LATENCY, MISALIGNMENT, OFFSET, OLA, READOUT, L, X
from fgloc.models import cartesian_to_rae, landmark_in_body

RNG = np.random.default_rng(7)


def random_pose(yaw=None, rng=RNG):
    yaw = rng.uniform(-np.pi, np.pi) if yaw is None else yaw
    R = euler_zyx_to_matrix(rng.normal(0, 0.1), rng.normal(0, 0.1), yaw)
    return gtsam.Pose3(gtsam.Rot3(R), np.array([rng.uniform(-1, 2), rng.uniform(0, 7), rng.uniform(1, 3)]))


def states():
    """(pose, landmark) pairs: random, near nadir (landmark straight below), yaw at +-pi."""
    out = []
    for yaw in (None, None, np.pi - 1e-9, -np.pi + 1e-9, np.pi / 2):
        pose = random_pose(yaw)
        lm = pose.translation() + pose.rotation().matrix() @ np.array([RNG.normal(0, 0.5), RNG.normal(0, 0.5), -2.0])
        out.append((pose, lm))
    pose = random_pose(np.pi)
    # near nadir: 1 mm off the point straight below the camera (body -z)
    out.append((pose, pose.translation() + pose.rotation().matrix() @ np.array([1e-3, -1e-3, -1.5])))
    return out


@pytest.mark.parametrize("pose,lm", states())
def test_rae_jacobians_match_numerical(pose, lm):
    z = cartesian_to_rae(landmark_in_body(pose.translation(), pose.rotation().matrix(), lm)) + RNG.normal(0, 1e-3, 3)

    def h(p, q):
        return F.rae_error(p.rotation().matrix(), p.translation(), q, z)[0]

    _, Hp, Hl = F.rae_error(pose.rotation().matrix(), pose.translation(), lm, z)
    np.testing.assert_allclose(Hp, numericalDerivative21(h, pose, lm, 1e-6), atol=1e-5 * max(1, np.abs(Hp).max()))
    np.testing.assert_allclose(Hl, numericalDerivative22(h, pose, lm, 1e-6), atol=1e-5 * max(1, np.abs(Hl).max()))


def test_rae_residual_wraps_azimuth():
    pose = gtsam.Pose3()
    lm = np.array([0.0, -1e-4, -2.0])   # a measurement given with its azimuth shifted by 2 pi
    z = cartesian_to_rae(landmark_in_body(np.zeros(3), np.eye(3), lm))
    z_shift = z.copy()
    z_shift[1] += 2 * np.pi
    e, _, _ = F.rae_error(np.eye(3), np.zeros(3), lm, z_shift)
    np.testing.assert_allclose(e, 0.0, atol=1e-12)


@pytest.mark.parametrize("yaw", [0.3, np.pi - 1e-9, -np.pi + 1e-9])
def test_velocity_between_jacobians(yaw):
    a, b = random_pose(yaw), random_pose(-yaw)
    o = wrap_angle(yaw + 0.4)
    d = RNG.normal(0, 0.3, 3)
    rate = RNG.normal(0, 0.5, 3)
    e, Ha, Hb, Ho, Ht = F.velocity_between_error(a.translation(), a.rotation().matrix(), b.translation(),
                                                 b.rotation().matrix(), o, d, rate)

    def f(pa, pb, oo=o, dd=d):
        return F.velocity_between_error(pa.translation(), pa.rotation().matrix(), pb.translation(),
                                        pb.rotation().matrix(), oo, dd)[0]

    np.testing.assert_allclose(Ha, numericalDerivative21(f, a, b), atol=1e-8)
    np.testing.assert_allclose(Hb, numericalDerivative22(f, a, b), atol=1e-8)
    np.testing.assert_allclose(Ho, numericalDerivative11(lambda oo: f(a, b, oo[0]), np.array([o])), atol=1e-8)
    np.testing.assert_allclose(Ht, numericalDerivative11(lambda t: f(a, b, o, d + t[0] * rate), np.array([0.0])),
                               atol=1e-8)
    # hand-computed value: at o_la = 0 a north displacement becomes +Y_L
    e0 = F.velocity_between_error(np.zeros(3), np.eye(3), np.array([0.0, 1.0, 0.0]), np.eye(3), 0.0,
                                  np.array([1.0, 0.0, 0.0]))[0]
    np.testing.assert_allclose(e0, 0.0, atol=1e-15)


@pytest.mark.parametrize("yaw", [0.7, np.pi - 1e-9, -np.pi + 1e-9])
def test_attitude_prior_jacobians(yaw):
    rpy = np.array([RNG.normal(0, 0.1), RNG.normal(0, 0.1), yaw])
    o = 0.5
    M = R_L_B_from_autopilot(*rpy, o)
    R = gtsam.Rot3(M).retract(RNG.normal(0, 0.05, 3))
    pose = gtsam.Pose3(R, np.array([1.0, 2.0, 3.0]))
    omega = RNG.normal(0, 0.3, 3)
    e, Hp, Ho, Ht = F.attitude_prior_error(R.matrix(), o, rpy, omega)

    def f(p, oo=o, rr=rpy):
        return F.attitude_prior_error(p.rotation().matrix(), oo, rr)[0]

    np.testing.assert_allclose(Hp, numericalDerivative11(f, pose), atol=1e-7)
    np.testing.assert_allclose(Ho, numericalDerivative11(lambda oo: f(pose, oo[0]), np.array([o])), atol=1e-7)

    def shifted(t):   # the autopilot attitude turning at omega_B (FLU body) for t seconds
        M_t = M @ gtsam.Rot3.Expmap(omega * t[0]).matrix()
        return gtsam.Rot3.Logmap(gtsam.Rot3(M_t.T @ R.matrix()))

    np.testing.assert_allclose(Ht, numericalDerivative11(shifted, np.array([0.0])), atol=1e-7)
    # zero residual when the pose equals the autopilot attitude
    np.testing.assert_allclose(F.attitude_prior_error(M, o, rpy)[0], 0.0, atol=1e-12)


def _calibrated_problem(measurement="propagated", n_frames=8):
    """A synthetic flight's problem with every calibration variable (time offset, latency,
    misalignment, landmarks, readout) and the rolling shutter on, and values moved away
    from the (exact) initial ones."""
    import dataclasses as dc
    from fgloc.graph import SmootherConfig
    from fgloc.graph.build import build_problem
    from tests.graph_synthetic import synthetic_flight
    cfg = SmootherConfig()
    cal = cfg.calibration
    cfg = dc.replace(cfg, refinement=dc.replace(cfg.refinement, enabled=True),
                     measurement=dc.replace(cfg.measurement, model=measurement),
                     calibration=dc.replace(cal, rolling_shutter=dc.replace(cal.rolling_shutter, estimate_readout=True),
                                            velocity_latency=dc.replace(cal.velocity_latency, estimate=True)))
    flight, _ = synthetic_flight(n_frames=n_frames, with_corners=measurement == "corners")
    flight = dc.replace(flight, camera=dc.replace(flight.camera, readout_time=0.03))
    prob = build_problem(flight, cfg)
    values = gtsam.Values(prob.initial)
    for k in range(n_frames):
        values.update(X(k), values.atPose3(X(k)).retract(RNG.normal(0, 0.02, 6)))
    values.update(OLA, values.atVector(OLA) + 0.01)
    values.update(OFFSET, values.atVector(OFFSET) + 0.02)
    values.update(LATENCY, values.atVector(LATENCY) - 0.01)
    values.update(READOUT, values.atVector(READOUT) + 0.005)
    values.update(MISALIGNMENT, values.atRot3(MISALIGNMENT).retract(np.array([0.01, -0.02, 0.005])))
    for j in prob.landmark_keys.values():
        values.update(j, values.atPoint3(j) + RNG.normal(0, 0.01, 3))
    return prob, values


@pytest.mark.parametrize("measurement", ["propagated", "corners"])
def test_custom_factors_linearise_to_numerical_derivatives(measurement):
    """Every kind of CustomFactor of a fully calibrated graph, evaluating itself: its
    linearisation equals central differences of its error along each of its keys' own
    retraction (this checks the residuals and how their Jacobians map onto the keys)."""
    prob, values = _calibrated_problem(measurement)
    fs = prob.factors
    unit = {d: gtsam.noiseModel.Unit.Create(d) for d in (3, 24)}
    facs = [fs.attitude_factor(3, unit[3]), fs.velocity_factor(2, unit[3])]
    d = 24 if measurement == "corners" else 3
    facs += [fs.landmark_factor(i, unit[d]) for i in (0, len(fs.lm.k) // 2, len(fs.lm.k) - 1)]
    assert any(len(f.keys()) >= 5 for f in facs)                  # poses, misalignment, landmark, readout
    for fac in facs:
        A, b = fac.linearize(values).jacobian()
        np.testing.assert_allclose(b, -fac.unwhitenedError(values), atol=1e-12)
        col = 0
        for key in fac.keys():
            dim = _dim(values, key)
            num = np.empty((len(b), dim))
            for j in range(dim):
                for sgn in (1, -1):
                    delta = gtsam.VectorValues()
                    dv = np.zeros(dim)
                    dv[j] = sgn * 1e-6
                    delta.insert(key, dv)
                    moved = values.retract(delta)
                    err = fac.unwhitenedError(moved)
                    num[:, j] = err if sgn == 1 else (num[:, j] - err) / 2e-6
            np.testing.assert_allclose(A[:, col:col + dim], num, rtol=1e-5, atol=1e-5 * max(1, np.abs(num).max()),
                                       err_msg=gtsam.DefaultKeyFormatter(key))
            col += dim


def _dim(values, key):
    for getter, dim in ((values.atPose3, 6), (values.atRot3, 3), (values.atPoint3, 3), (values.atVector, None)):
        try:
            v = getter(key)
        except RuntimeError:
            continue
        return dim if dim is not None else len(v)
    raise KeyError(key)


def test_corner_factor_matches_generic_projection_factor():
    cal = gtsam.Cal3DS2(2571.4, 2571.4, 0.0, 1296.0, 972.0, -0.05, 0.01, 1e-4, -2e-4)
    bTc = gtsam.Pose3(gtsam.Rot3(np.array([[0.0, 1, 0], [1, 0, 0], [0, 0, -1]])), np.array([0.01, 0.0, -0.02]))
    wTb = gtsam.Pose3(gtsam.Rot3(euler_zyx_to_matrix(0.05, -0.03, 1.0)), np.array([0.3, 1.2, 2.5]))
    corners_own = np.array([[c * 0.07, r * 0.07, 0.0] for r in range(4) for c in range(3)])
    R_L_lm = euler_zyx_to_matrix(0.0, 0.0, 0.3)
    p_lm = np.array([0.2, 1.0, 0.0])
    pts = corners_own @ R_L_lm.T + p_lm
    cam = gtsam.PinholeCameraCal3DS2(wTb.compose(bTc), cal)
    uv = np.array([cam.project(p) for p in pts]) + RNG.normal(0, 0.5, (12, 2))
    e, Hp, Hx = F.corner_error(wTb, bTc, cal, pts, uv)
    unit2 = gtsam.noiseModel.Unit.Create(2)
    v = gtsam.Values()
    v.insert(X(0), wTb)
    for i, p in enumerate(pts):
        v.insert(L(i), p)
        twin = gtsam.GenericProjectionFactorCal3DS2(uv[i], unit2, X(0), L(i), cal, bTc)
        np.testing.assert_allclose(twin.unwhitenedError(v), e[2 * i:2 * i + 2], atol=1e-9)
        A, _ = twin.linearize(v).jacobian()
        np.testing.assert_allclose(A[:, :6], Hp[2 * i:2 * i + 2], rtol=1e-7, atol=1e-6)
        np.testing.assert_allclose(A[:, 6:], Hx[i], rtol=1e-7, atol=1e-6)
    # landmark-variable version: d corner / d p_lm = I, numerically
    fac_fn = lambda p, q: F.corner_error(p, bTc, cal, corners_own @ R_L_lm.T + q, uv)[0]
    np.testing.assert_allclose(Hx.reshape(-1, 3), numericalDerivative22(fac_fn, wTb, p_lm, 1e-6), rtol=1e-5, atol=1e-3)
    np.testing.assert_allclose(Hp, numericalDerivative21(fac_fn, wTb, p_lm, 1e-6), rtol=1e-5, atol=1e-3)


@pytest.mark.parametrize("measurement", ["propagated", "corners"])
def test_prepared_evaluation_equals_per_factor_evaluation(measurement):
    """The smoother's vectorised path (fgloc.graph.evaluator) linearises every factor exactly
    as the factors do on their own, and answers only for the very Values it was prepared with."""
    from fgloc.graph.smoother import _Prepared, _graph
    prob, values = _calibrated_problem(measurement)
    graph, vector_error = _graph(prob, set())
    plain = graph.linearize(values)
    with _Prepared(prob, values):
        fast = graph.linearize(values)
        err_fast = graph.error(values)
        other = gtsam.Values(values)                       # a copy: the factors evaluate themselves
        other.update(X(0), other.atPose3(X(0)).retract(np.full(6, 0.01)))
        assert graph.error(other) != pytest.approx(err_fast, rel=1e-9)
        assert graph.error(other) == pytest.approx(_graph(prob, set())[0].error(other), rel=1e-12)
    A1, b1 = plain.jacobian()
    A2, b2 = fast.jacobian()
    np.testing.assert_allclose(A2, A1, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(b2, b1, rtol=1e-10, atol=1e-10)
    assert err_fast == pytest.approx(graph.error(values), rel=1e-12)
    # the error summed from the vectorised residuals is GTSAM's, robust kernels included, also
    # with detections left out
    assert vector_error(values) == pytest.approx(graph.error(values), rel=1e-10)
    assert vector_error(other) == pytest.approx(graph.error(other), rel=1e-10)
    rejected = {lf.row for lfs in prob.landmarks[:3] for lf in lfs}
    part, part_error = _graph(prob, rejected)
    assert part.size() < graph.size()
    assert part_error(other) == pytest.approx(part.error(other), rel=1e-10)
