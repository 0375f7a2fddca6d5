"""The thesis-defect switches of the UKF (each off by default, each changing only what it
names), the thesis_as_implemented preset against Table 6.2, the NIS warning and the
innovation gate with misread landmark ids."""
import dataclasses as dc

import numpy as np
import pytest

from fgloc.align import telemetry_at
from fgloc.evaluation.outliers import reassign_landmark_ids
from fgloc.evaluation.table import THESIS_TABLE_6_2, accuracy
from fgloc.measurements import frame_times
from fgloc.models import attitude_from_autopilot, cartesian_to_rae, measurement_model
from fgloc.sim import load_sim_config, simulate
from ukf_baseline import UnscentedKalmanFilter, load_ukf_config, run_ukf, run_ukf_detailed
from ukf_baseline.config import ThesisDefects
from ukf_baseline.sigma_points import ScaledSigmaPoints
from ukf_baseline.thesis import azimuth_eq_4_26, measurement_model_eq_4_26, nis_check
from ukf_baseline.unscented import angle_aware_mean, angle_aware_residual


@pytest.fixture(scope="module")
def sims():
    return [simulate(load_sim_config(), seed=s) for s in range(2)]


def _with(cfg, **kw):
    return dc.replace(cfg, defects=dc.replace(cfg.defects, **kw))


def test_defaults_are_off_and_explicit_off_is_bit_identical(sims):
    base = load_ukf_config()
    assert base.defects == ThesisDefects() and base.velocity == "interval_mean" and base.innovation_gate is None
    explicit = dc.replace(base, defects=ThesisDefects(azimuth_eq_4_26=False, reuse_sigma_points=False,
                                                      attitude_lag_frames=0))
    a, b = (run_ukf_detailed(sims[0].flight, c, progress=False) for c in (base, explicit))
    assert np.array_equal(a.x, b.x) and np.array_equal(a.P, b.P)
    assert a.trajectory.info["thesis_defects"] == []


def test_azimuth_eq_4_26_is_atan2_plus_pi_for_negative_y():
    v = np.array([[0.1, 0.3, -2.0], [0.1, -0.3, -2.0], [-0.2, 1e-4, -3.0], [-0.2, -1e-4, -3.0]])
    ours = cartesian_to_rae(v)[:, 1]
    lit = azimuth_eq_4_26(v)
    by_hand = np.pi / 2 - np.arctan(v[:, 2] / -v[:, 1])
    assert np.allclose(lit, by_hand)
    assert np.allclose(lit[[0, 2]], ours[[0, 2]])                         # y_B > 0: the same angle
    assert np.allclose(lit[[1, 3]], ours[[1, 3]] + np.pi)                 # y_B < 0: off by pi (no quadrant)


def test_azimuth_eq_4_26_breaks_the_update_when_sigma_points_straddle_nadir():
    """Straight above a landmark with a 1 cm position sigma: the quadrant-correct model predicts
    the measured azimuth, the literal one averages points pi apart and is far off."""
    points = ScaledSigmaPoints(7, 1.08, 2.0, 0.0)
    lm = np.array([0.0, 0.0, 0.0])
    x = np.array([0.0, -0.002, 3.0, 0.0, 0.0, np.pi, 0.3])   # body x along X_L, upside down: z_B down
    P = np.diag([1e-4, 1e-4, 1e-4, 1e-8, 1e-8, 1e-8, 1e-8])
    R = np.diag([1e-8, 1e-10, 1e-10])
    out = {}
    for name, hx in (("atan2", measurement_model), ("eq. 4.26", measurement_model_eq_4_26)):
        f = UnscentedKalmanFilter(7, 3, fx=lambda s, **k: s, hx=hx, points=points,
                                  x_mean_fn=angle_aware_mean((3, 4, 5, 6)), z_mean_fn=angle_aware_mean((1, 2)),
                                  residual_x=angle_aware_residual((3, 4, 5, 6)),
                                  residual_z=angle_aware_residual((1, 2)), vectorized=True)
        f.x, f.P = x.copy(), P.copy()
        z = hx(x, p_landmark_L=lm)
        y, S, *_ = f.innovation(z, R=R, p_landmark_L=lm)
        out[name] = (abs(y[1]), S[1, 1])
    assert out["atan2"][0] < 0.05
    assert out["eq. 4.26"][0] > 0.3 or out["eq. 4.26"][1] > 100 * out["atan2"][1]


def test_reused_sigma_points_leave_qp_out_of_the_first_update():
    """Linear identity model, H = I: with the re-draw S = P + Q + R (Table 6.1 step 5); reusing
    the propagated points S = P + R (hand-computed)."""
    points = ScaledSigmaPoints(2, 1.0, 2.0, 1.0)
    P0, Q, R = np.diag([1.0, 2.0]), np.diag([0.5, 0.25]), np.diag([0.1, 0.1])
    f = UnscentedKalmanFilter(2, 2, fx=lambda s: s, hx=lambda s: s, points=points, vectorized=True)
    f.x, f.P = np.zeros(2), P0
    f.predict(Q=Q)
    _, S_redraw, *_ = f.innovation(np.zeros(2), R=R)
    _, S_reuse, *_ = f.innovation(np.zeros(2), R=R, sigmas=f.sigmas_f)
    assert np.allclose(S_redraw, P0 + Q + R) and np.allclose(S_reuse, P0 + R)


def test_reuse_changes_only_the_first_update_of_each_frame(sims):
    base = load_ukf_config()
    a = run_ukf_detailed(sims[0].flight, base, progress=False)
    b = run_ukf_detailed(sims[0].flight, _with(base, reuse_sigma_points=True), progress=False)
    start = a.trajectory.info["start_frame"]
    assert np.array_equal(a.x_prior[start], b.x_prior[start])        # same prior at the start frame
    first = [i for i, d in enumerate(a.innovations) if d["frame"] == start]
    assert len(first) >= 3
    # the first update's S lacks Qp's attitude part, so it is smaller
    assert np.trace(b.innovations[first[0]]["S"]) < np.trace(a.innovations[first[0]]["S"])
    assert np.allclose(a.innovations[first[0]]["y"], b.innovations[first[0]]["y"], atol=1e-5)   # same prior mean


def test_attitude_lag_uses_the_previous_frames_autopilot_attitude(sims):
    flight = sims[0].flight
    cfg = _with(load_ukf_config(), attitude_lag_frames=1)
    run = run_ukf_detailed(flight, cfg, progress=False)
    _, t = frame_times(flight)
    rpy = telemetry_at(flight.telemetry, t, flight.meta.time_offset).rpy
    start = run.trajectory.info["start_frame"]
    for k in (start + 1, start + 10, len(t) - 1):                     # forward pass: g's eq. 4.14 input
        o_la = run.x_prior[k, 6]
        lagged = attitude_from_autopilot(*rpy[k - 1], o_la)
        on_time = attitude_from_autopilot(*rpy[k], o_la)
        assert np.allclose(run.x_prior[k, 3:6], lagged, atol=1e-9)
        assert not np.allclose(run.x_prior[k, 3:6], on_time, atol=1e-6)
    assert run.trajectory.info["thesis_defects"] == ["attitude_lag_frames"]


def test_thesis_as_implemented_reproduces_table_6_2_x_and_y(sims):
    stated, impl = load_ukf_config("thesis_as_stated"), load_ukf_config("thesis_as_implemented")
    assert stated == load_ukf_config()
    assert impl.defects.attitude_lag_frames == 1 and impl.velocity == "frame"
    world = load_sim_config("thesis_as_implemented")
    assert dc.replace(world, name=load_sim_config().name) == load_sim_config()      # the same world
    xy = np.array([[accuracy(run_ukf(s.flight, impl, progress=False), s.flight.groundtruth)[k]
                    for k in ("x_cm", "y_cm")] for s in sims]).mean(axis=0)
    ratio = xy / [THESIS_TABLE_6_2["x_cm"], THESIS_TABLE_6_2["y_cm"]]
    assert np.all((ratio > 0.5) & (ratio < 2.0)), ratio
    assert xy[1] > xy[0]                                               # Table 6.2's Y > X


def test_nis_check_flags_windows_far_from_chi2():
    cfg = load_ukf_config()
    rng = np.random.default_rng(0)
    ok = [{"frame": i, "mahalanobis": float(v), "applied": True} for i, v in enumerate(rng.chisquare(3, 200))]
    assert nis_check(ok, cfg)["warnings"] == []
    bad = [dict(d, mahalanobis=d["mahalanobis"] * (1000 if 100 <= d["frame"] < 120 else 1)) for d in ok]
    res = nis_check(bad, cfg)
    assert res["windows_outside"] == 1 and len(res["warnings"]) == 1
    assert "frames 100-119" in res["warnings"][0] and "\n" not in res["warnings"][0]


def _corrupted(sim, share, seed):
    det, changed = reassign_landmark_ids(sim.flight.detections, sim.flight.landmarks.by_id(), share, rng=seed)
    return dc.replace(sim.flight, detections=det), changed


def test_reassign_landmark_ids():
    sim = simulate(load_sim_config(), seed=0)
    det0 = sim.flight.detections
    flight, changed = _corrupted(sim, 0.3, 5)
    ids = flight.detections.landmark_id
    assert 0.2 < changed.mean() < 0.4
    assert np.all(ids[changed] != det0.landmark_id[changed]) and np.array_equal(ids[~changed], det0.landmark_id[~changed])
    assert set(ids.tolist()) <= set(sim.flight.landmarks.by_id())
    assert np.array_equal(det0.landmark_id, simulate(load_sim_config(), seed=0).flight.detections.landmark_id)


def test_wrong_ids_warn_and_the_gate_holds_within_2x_of_clean(sims):
    base = load_ukf_config()
    gated = dc.replace(base, innovation_gate=16.27)
    for seed, sim in enumerate(sims):
        clean = run_ukf(sim.flight, base, progress=False)
        assert clean.info["warnings"] == []
        clean_xyz = np.array([accuracy(clean, sim.flight.groundtruth)[k] for k in ("x_cm", "y_cm", "z_cm")])
        flight, changed = _corrupted(sim, 0.1, 100 + seed)
        plain = run_ukf(flight, base, progress=False)
        assert len(plain.info["warnings"]) == 1 and "inconsistent innovations" in plain.info["warnings"][0]
        plain_xyz = np.array([accuracy(plain, flight.groundtruth)[k] for k in ("x_cm", "y_cm", "z_cm")])
        assert plain_xyz.max() > 10 * clean_xyz.max()                 # the thesis filter is lost
        g = run_ukf(flight, gated, progress=False)
        g_xyz = np.array([accuracy(g, flight.groundtruth)[k] for k in ("x_cm", "y_cm", "z_cm")])
        assert np.all(g_xyz < 2 * clean_xyz), (g_xyz, clean_xyz)
        assert g.info["warnings"] == [] and g.info["innovation_gate"] == 16.27
        assert 0.5 * changed.sum() < g.info["updates_gated"] <= changed.sum() + 3


def test_gated_start_leaves_out_a_misread_landmark(sims):
    sim = sims[0]
    base = load_ukf_config()
    start = run_ukf(sim.flight, base, progress=False).info["start_frame"]
    det = sim.flight.detections
    ids = det.landmark_id.copy()
    row = int(np.flatnonzero(det.frame == start)[0])
    ids[row] = (ids[row] + 6) % 15                                    # misread id in the start frame
    flight = dc.replace(sim.flight, detections=dc.replace(det, landmark_id=ids))
    g = run_ukf(flight, dc.replace(base, innovation_gate=16.27), progress=False)
    acc = accuracy(g, flight.groundtruth)
    assert g.info["start_frame"] >= start and acc["x_cm"] < 1.0 and acc["y_cm"] < 1.0
    assert g.info["updates_gated"] >= 1
