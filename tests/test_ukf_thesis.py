"""The thesis localiser on synthetic flights built here from a known pose history
(tests/ukf_synthetic.py, numpy only — independent of the project's simulator)."""
import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from fgloc.errors import ConfigError, EstimationError
from fgloc.flight import Detections
from fgloc.frames import R_L_B_from_autopilot, autopilot_from_R_L_B, euler_zyx_to_matrix
from fgloc.models import MeasurementNoise, ProcessNoise
from tests.ukf_synthetic import make_flight, thesis_layout
from ukf_baseline import UkfConfig, initial_pose, load_ukf_config, run_ukf, run_ukf_detailed

CFG = UkfConfig(process=ProcessNoise((0.05, 0.05, 0.05), (0.002, 0.002, 0.004), 0.0),
                measurement=MeasurementNoise(1.5e-8, 1e-3, 1e-3))


@settings(deadline=None, max_examples=25)
@given(o_la=st.floats(-3.1, 3.1), yaw=st.floats(-3.1, 3.1), roll=st.floats(-0.2, 0.2), pitch=st.floats(-0.2, 0.2),
       x=st.floats(-1, 2), y=st.floats(0, 7), z=st.floats(1, 4))
def test_initial_pose_recovers_truth_from_exact_vectors(o_la, yaw, roll, pitch, x, y, z):
    lm = thesis_layout()
    ids = [2, 3, 4, 5]
    p_lm = np.stack([lm.by_id()[i].position for i in ids])
    p = np.array([x, y, z])
    R_L_B = euler_zyx_to_matrix(roll, pitch, yaw)
    v_B = (p_lm - p) @ R_L_B                           # R_L_B^T (p_lm - p), row-wise
    rpy = np.array(autopilot_from_R_L_B(R_L_B, o_la))
    x0, spread = initial_pose(v_B, p_lm, rpy)
    assert spread > 0.4
    assert np.allclose(x0[:3], p, atol=1e-9)
    assert np.allclose(euler_zyx_to_matrix(x0[5], x0[4], x0[3]), R_L_B, atol=1e-9)
    assert np.cos(x0[6] - o_la) == pytest.approx(1.0, abs=1e-12)


def test_two_even_landmarks_give_thesis_line_angle():
    # Fig. 6.7: two landmarks on the Y axis, level body; the line's inclination is the answer
    lm = thesis_layout().by_id()
    p_lm = np.stack([lm[0].position, lm[2].position])
    o_la, yaw_ned = 0.4, 1.0
    R_L_B = R_L_B_from_autopilot(0.0, 0.0, yaw_ned, o_la)
    v_B = (p_lm - np.array([0.3, 0.5, 2.0])) @ R_L_B
    x0, _ = initial_pose(v_B, p_lm, np.array([0.0, 0.0, yaw_ned]))
    assert x0[6] == pytest.approx(o_la, abs=1e-12)


def test_noise_free_flight_converges_to_truth_within_1mm():
    flight, truth = make_flight(duration=20.0, hidden=[(8.0, 10.0)])
    traj = run_ukf(flight, CFG, progress=False)
    assert len(traj) == len(truth["t"]) and np.array_equal(traj.t, truth["t"])
    err = traj.p_L - truth["p_L"]
    three = traj.landmarks_in_view >= 3
    assert three.sum() > 50
    assert np.abs(err[three]).max() <= 1e-3
    assert abs(traj.o_la - truth["o_la"]) < 1e-4
    # attitude too: angle of R_true^T R_est
    R_err = np.einsum("nji,njk->nik", truth["R_L_B"], traj.R_L_B)
    ang = np.arccos(np.clip((np.trace(R_err, axis1=1, axis2=2) - 1) / 2, -1, 1))
    assert ang[three].max() < 1e-3


@pytest.mark.parametrize("o_la", [3.1, -3.1])
def test_angles_wrapping_through_pi(o_la):
    # body yaw in L swings through +-pi and O_LA sits next to it: circular means and wrapped
    # residuals must keep the filter on the truth
    flight, truth = make_flight(duration=12.0, yaw0=np.pi - 0.1, o_la=o_la, rae_sigma=(1.5e-8, 1e-3, 1e-3), rng=5)
    run = run_ukf_detailed(flight, CFG, progress=False)
    yaw = run.x[:, 3]
    assert yaw.min() < -3.0 and yaw.max() > 3.0                   # the estimate crossed the branch cut
    err = run.trajectory.p_L - truth["p_L"]
    assert np.abs(err).max() < 0.02
    assert np.cos(run.trajectory.o_la - o_la) > np.cos(3 * run.trajectory.o_la_sigma + 1e-4)
    R_err = np.einsum("nji,njk->nik", truth["R_L_B"], run.trajectory.R_L_B)
    ang = np.arccos(np.clip((np.trace(R_err, axis1=1, axis2=2) - 1) / 2, -1, 1))
    assert ang.max() < 0.01


def test_noisy_flight_is_consistent():
    flight, truth = make_flight(duration=30.0, rae_sigma=(1.5e-8, 1e-3, 1e-3), rng=3, hidden=[(12.0, 14.0)])
    traj = run_ukf(flight, CFG, progress=False)
    err = traj.p_L - truth["p_L"]
    inside = np.abs(err) <= 3 * traj.position_sigma
    assert inside.mean(axis=0).min() >= 0.97
    assert np.abs(err[traj.with_landmarks]).mean() < 0.01


def test_start_rule_backward_rows_and_growing_covariance():
    flight, truth = make_flight(duration=10.0, hidden=[(0.0, 2.0), (5.0, 7.0)])
    run = run_ukf_detailed(flight, CFG, progress=False)
    traj = run.trajectory
    k0 = int(np.flatnonzero(traj.landmarks_in_view >= 3)[0])
    assert traj.info["start_frame"] == k0 and traj.info["frames_before_start"] == k0 > 0
    assert np.all(np.isfinite(traj.p_L)) and np.all(np.isfinite(traj.position_cov))
    sig = traj.position_sigma[:, 0]
    assert np.all(np.diff(sig[:k0 + 1]) < 0)                  # backward pass: grows away from the start
    gap = np.flatnonzero(traj.landmarks_in_view == 0)
    gap = gap[gap > k0]
    assert len(gap) >= 5 and np.all(np.diff(sig[gap]) > 0)   # prediction only: grows (Fig. 6.8)
    assert sig[gap[-1] + 1] < sig[gap[-1]] / 3                # and shrinks when landmarks return
    assert np.abs(traj.p_L - truth["p_L"]).max() < 5e-3       # dead reckoning on exact telemetry
    # prior/posterior snapshots: an update never increases the position variance
    tr_prior = np.trace(run.P_prior[:, :3, :3], axis1=1, axis2=2)
    tr_post = np.trace(run.P[:, :3, :3], axis1=1, axis2=2)
    assert np.all(tr_post <= tr_prior + 1e-15)


def test_time_offset_is_honoured():
    flight, truth = make_flight(duration=10.0, time_offset=0.15)
    good = run_ukf(flight, CFG, progress=False)
    wrong = run_ukf(dataclasses.replace(flight, meta=dataclasses.replace(flight.meta, time_offset=0.0)), CFG, progress=False)
    e_good = np.abs(good.p_L - truth["p_L"]).max()
    e_wrong = np.abs(wrong.p_L - truth["p_L"]).max()
    assert e_good < 1e-3 < e_wrong


def test_unknown_ids_are_skipped_and_counted():
    flight, truth = make_flight(duration=6.0, extra_ids=(99,))
    traj = run_ukf(flight, CFG, progress=False)
    assert traj.info.unknown_ids == [99]
    assert traj.info.unknown_id_detections == len(truth["t"])
    assert np.abs(traj.p_L - truth["p_L"]).max() < 1e-3


def test_innovation_gate_rejects_a_corrupt_detection():
    flight, truth = make_flight(duration=10.0)
    d = flight.detections
    p_C = d.p_C.copy()
    k = len(p_C) // 2
    p_C[k] += np.array([0.3, -0.2, 0.4])                       # one wrong PnP solution, mid-flight
    bad = dataclasses.replace(flight, detections=dataclasses.replace(d, p_C=p_C))
    plain = run_ukf(bad, CFG, progress=False)
    gated = run_ukf(bad, dataclasses.replace(CFG, innovation_gate=16.27), progress=False)
    assert plain.info["updates_gated"] == 0 and gated.info["updates_gated"] == 1
    assert np.abs(plain.p_L - truth["p_L"]).max() > 5e-3        # the thesis filter (no gate) is pulled off
    assert np.abs(gated.p_L - truth["p_L"]).max() < 1e-3


def test_no_landmark_ever_seen_raises():
    flight, _ = make_flight(duration=4.0)
    empty = Detections(frame=np.zeros(0, int), t=np.zeros(0), landmark_id=np.zeros(0, int), p_C=np.zeros((0, 3)))
    with pytest.raises(EstimationError, match="no known landmark"):
        run_ukf(dataclasses.replace(flight, detections=empty), CFG, progress=False)
    with pytest.raises(EstimationError, match="no detections.csv"):
        run_ukf(dataclasses.replace(flight, detections=None), CFG, progress=False)
    only_unknown = dataclasses.replace(flight.detections, landmark_id=np.full(len(flight.detections.frame), 42))
    with pytest.raises(EstimationError, match="42"):
        run_ukf(dataclasses.replace(flight, detections=only_unknown), CFG, progress=False)


def test_never_three_landmarks_raises():
    flight, _ = make_flight(duration=4.0)
    d = flight.detections
    keep = np.zeros(len(d.frame), bool)
    for f in np.unique(d.frame):
        keep[np.flatnonzero(d.frame == f)[:2]] = True        # at most two per frame
    two = Detections(frame=d.frame[keep], t=d.t[keep], landmark_id=d.landmark_id[keep], p_C=d.p_C[keep])
    with pytest.raises(EstimationError, match="3 or more"):
        run_ukf(dataclasses.replace(flight, detections=two), CFG, progress=False)
    # with the start rule lowered to two it runs
    traj = run_ukf(dataclasses.replace(flight, detections=two), dataclasses.replace(CFG, min_landmarks_to_start=2), progress=False)
    assert np.all(np.isfinite(traj.p_L))


def test_config_rejects_bad_values(tmp_path):
    p = tmp_path / "c.yaml"
    base = ("ukf:\n  process: {velocity_sigma: [0.1, 0.1, 0.1], attitude_sigma: [0.01, 0.01, 0.01], o_la_sigma: 0.0}\n"
            "  measurement: {range_c: 1.5e-8, azimuth_sigma: 0.001, elevation_sigma: 0.001}\n")
    p.write_text(base)
    cfg = load_ukf_config(p)
    assert (cfg.alpha, cfg.beta, cfg.kappa, cfg.min_landmarks_to_start) == (1.08, 2.0, 0.0, 3)
    for extra, key in (("  alpha: -1\n", "ukf.alpha"), ("  min_landmarks_to_start: 1\n", "min_landmarks_to_start"),
                       ("  bogus: 3\n", "bogus"), ("  velocity: fast\n", "velocity")):
        p.write_text(base + extra)
        with pytest.raises(ConfigError, match=key) as e:
            load_ukf_config(p)
        assert str(p) in str(e.value)
    p.write_text("ukf:\n  alpha: 1.0\n")
    with pytest.raises(ConfigError, match="process"):
        load_ukf_config(p)


def test_shipped_config_equals_dataclass_defaults():
    cfg = load_ukf_config()                                     # the bundled configs/thesis_sim.yaml
    assert cfg == UkfConfig(process=cfg.process, measurement=cfg.measurement)
    assert (cfg.alpha, cfg.beta, cfg.kappa) == (1.08, 2.0, 0.0) and cfg.measurement.range_c == 1.5e-8
