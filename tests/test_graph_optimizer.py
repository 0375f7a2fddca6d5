"""The batch smoother's Python-driven Levenberg-Marquardt (``smoother.levenberg_marquardt``,
vectorised residuals of fgloc.graph.evaluator) against ``gtsam.LevenbergMarquardtOptimizer`` on the same
``gtsam.NonlinearFactorGraph`` (every factor evaluating itself): same iterations, damping,
solution, final error and ``gtsam.Marginals`` covariances - on the hand-built synthetic
flight and on a short simulated one, started far from the solution so that steps get
rejected and the damping grows - and the ``optimizer.backend`` switch end to end."""
from __future__ import annotations

import dataclasses

import gtsam
import numpy as np
import pytest

from fgloc.errors import ConfigError
from fgloc.graph import SmootherConfig, load_smoother_config, smooth
from fgloc.graph.build import build_problem
from fgloc.graph.keys import OLA, X
from fgloc.graph.smoother import _graph, levenberg_marquardt, lm_params
from tests.graph_synthetic import synthetic_flight

CFG = SmootherConfig()
GTSAM_CFG = dataclasses.replace(CFG, optimizer=dataclasses.replace(CFG.optimizer, backend="gtsam"))


@pytest.fixture(scope="module")
def short_sim():
    from fgloc.sim import SimConfig, simulate
    return simulate(SimConfig().replace(detection__pixel_sigma=0.5, duration=15.0), seed=11)   # ~75 frames


def _shifted_start(prob, shift_L):
    """The problem's initial values with every position moved by ``shift_L`` (m, L)."""
    v = gtsam.Values(prob.initial)
    for k in range(len(prob.t)):
        pose = v.atPose3(X(k))
        v.update(X(k), gtsam.Pose3(pose.rotation(), pose.translation() + np.asarray(shift_L, float)))
    return v


def _rot_err(Ra, Rb):
    return float(np.linalg.norm(gtsam.Rot3.Logmap(gtsam.Rot3(Ra.T @ Rb))))


def _compare_lm(flight, shift_L, truth_p_L, tol):
    prob = build_problem(flight, CFG)
    graph, error = _graph(prob, set())
    start = _shifted_start(prob, shift_L)
    stats: dict = {}
    ours, iterations = levenberg_marquardt(prob, graph, start, CFG, stats=stats, error=error)
    assert not prob.factors.holds(start)                # vectorised inside, released after
    opt = gtsam.LevenbergMarquardtOptimizer(graph, start, lm_params(CFG.optimizer))
    ref = opt.optimize()
    # the same algorithm step for step: accepted steps, rejected ones (damping raised) and lambda
    assert stats["rejected"] > 0, "the start should make some steps fail (tests the damping path)"
    assert iterations == opt.iterations()
    assert stats["lambda"] == pytest.approx(opt.lambda_(), rel=1e-9)
    n = len(prob.t)
    for k in range(n):
        a, b = ours.atPose3(X(k)), ref.atPose3(X(k))
        assert np.linalg.norm(a.translation() - b.translation()) < 1e-6
        assert _rot_err(a.rotation().matrix(), b.rotation().matrix()) < 1e-6
    assert abs(ours.atVector(OLA)[0] - ref.atVector(OLA)[0]) < 1e-9
    assert graph.error(ours) == pytest.approx(graph.error(ref), rel=1e-9, abs=1e-12)
    assert graph.error(ours) < 0.1 * graph.error(start)
    m_ours, m_ref = gtsam.Marginals(graph, ours), gtsam.Marginals(graph, ref)
    for key in [X(k) for k in range(n)] + [OLA]:
        np.testing.assert_allclose(m_ours.marginalCovariance(key), m_ref.marginalCovariance(key),
                                   rtol=1e-6, atol=1e-14)
    seen = np.array([len(lfs) > 0 for lfs in prob.landmarks])
    err = (np.array([ours.atPose3(X(k)).translation() for k in range(n)]) - truth_p_L)[seen]   # vs the truth
    assert np.sqrt(np.mean(np.sum(err**2, axis=1))) < tol
    return graph.error(ours)


def test_python_lm_equals_gtsam_lm_on_the_synthetic_flight():
    flight, truth = synthetic_flight()
    _compare_lm(flight, [5.0, 0.0, 3.0], truth["p_L"], 1e-6)          # noise-free


@pytest.mark.slow
def test_python_lm_equals_gtsam_lm_on_a_short_simulated_flight(short_sim):
    final = _compare_lm(short_sim.flight, [0.0, 0.0, 20.0], short_sim.truth.p_L, 0.01)
    assert final > 10.0                                      # a real least-squares problem, not zero


@pytest.mark.slow
@pytest.mark.parametrize("which", ["synthetic", "simulated"])
def test_backend_switch_gives_the_same_trajectory_and_covariances(which, short_sim):
    flight = synthetic_flight()[0] if which == "synthetic" else short_sim.flight
    a = smooth(flight, CFG, progress=False)
    b = smooth(flight, GTSAM_CFG, progress=False)
    # the same gate decisions and the same optimum; how many LM steps each backend takes to reach
    # it is the libraries' float work, not the model (a step either side of a tolerance)
    assert a.info["rejected_rows"] == b.info["rejected_rows"]
    np.testing.assert_allclose(a.p_L, b.p_L, atol=1e-6)
    assert max(_rot_err(Ra, Rb) for Ra, Rb in zip(a.R_L_B, b.R_L_B)) < 1e-6
    assert abs(a.o_la - b.o_la) < 1e-9
    assert a.info["final_error"] == pytest.approx(b.info["final_error"], rel=1e-9, abs=1e-12)
    np.testing.assert_allclose(a.position_cov, b.position_cov, rtol=1e-6, atol=1e-14)
    np.testing.assert_allclose(a.attitude_sigma, b.attitude_sigma, rtol=1e-6)
    assert a.o_la_sigma == pytest.approx(b.o_la_sigma, rel=1e-6)


def test_backend_is_read_from_the_config(tmp_path):
    assert load_smoother_config().optimizer.backend == "python"
    cfg = tmp_path / "s.yaml"
    cfg.write_text("smoother:\n  optimizer:\n    backend: gtsam\n")
    assert load_smoother_config(cfg).optimizer.backend == "gtsam"


@pytest.mark.parametrize("entry,message", [("backend: ceres", r"s.yaml: line 3: smoother.optimizer.backend"),
                                           ("lambda_factor: 1.0", r"s.yaml: optimizer.lambda_factor must be > 1")])
def test_bad_optimizer_settings_are_config_errors(tmp_path, entry, message):
    cfg = tmp_path / "s.yaml"
    cfg.write_text(f"smoother:\n  optimizer:\n    {entry}\n")
    with pytest.raises(ConfigError, match=message):
        load_smoother_config(cfg)
