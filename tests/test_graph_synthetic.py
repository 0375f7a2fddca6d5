"""The smoother on tiny hand-built flights (tests/graph_synthetic.py): exact recovery on
noise-free data, frames without landmarks, and the documented bad-input behaviour."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from fgloc.errors import EstimationError
from fgloc.graph import SmootherConfig, smooth
from tests.graph_synthetic import synthetic_flight

CFG = SmootherConfig()


def _rot_err(Ra, Rb):
    return np.arccos(np.clip((np.trace(Ra.T @ Rb) - 1) / 2, -1, 1))


@pytest.mark.parametrize("mode", ["batch", "fixed-lag"])
@pytest.mark.parametrize("yaw,o_la", [(1.0, 0.4), (np.pi - 1e-3, -np.pi + 2e-3)])
def test_noise_free_flight_is_recovered_exactly(mode, yaw, o_la):
    flight, truth = synthetic_flight(rpy=(0.02, -0.03, yaw), o_la=o_la)
    tr = smooth(flight, CFG, mode=mode, progress=False)
    assert tr.estimator == f"smoother-{mode}"
    assert len(tr) == len(truth["t"])
    np.testing.assert_allclose(tr.p_L, truth["p_L"], atol=1e-6)
    assert max(_rot_err(R, truth["R_L_B"]) for R in tr.R_L_B) < 1e-6
    assert abs(np.angle(np.exp(1j * (tr.o_la - o_la)))) < 1e-6
    assert 0 < tr.o_la_sigma < 0.05
    assert np.all(np.linalg.eigvalsh(tr.position_cov) > 0)
    assert tr.info["detections"] == len(flight.detections.frame)
    assert tr.info["rejected"] == 0 and tr.info["down_weighted"] == 0


def test_frames_without_landmarks_follow_the_velocity_with_growing_sigma():
    hidden = tuple(range(6, 16))
    flight, truth = synthetic_flight(n_frames=22, hide=hidden)
    tr = smooth(flight, CFG, progress=False)
    np.testing.assert_allclose(tr.p_L, truth["p_L"], atol=1e-6)      # exact velocity: exact bridge
    assert list(np.flatnonzero(tr.landmarks_in_view == 0)) == list(hidden)
    sig = tr.position_sigma[:, 0]
    assert sig[10] > 3 * sig[3] and sig[10] > sig[7] > sig[5]          # grows into the gap


def test_unknown_landmark_ids_are_skipped_and_counted():
    flight, truth = synthetic_flight()
    det = flight.detections
    ids = det.landmark_id.copy()
    ids[::7] = 99                                                       # not in landmarks.yaml
    tr = smooth(dataclasses.replace(flight, detections=dataclasses.replace(det, landmark_id=ids)), CFG, progress=False)
    assert tr.info["unknown_id_detections"] == len(ids[::7])
    assert tr.info["unknown_ids"] == [99]
    np.testing.assert_allclose(tr.p_L, truth["p_L"], atol=1e-6)


def test_no_landmark_ever_seen_is_a_clear_error():
    flight, _ = synthetic_flight()
    det = flight.detections
    all_unknown = dataclasses.replace(det, landmark_id=np.full(len(det.landmark_id), 42))
    with pytest.raises(EstimationError, match=r"no landmark was seen.*ids missing from landmarks.yaml \(\[42\]\)"):
        smooth(dataclasses.replace(flight, detections=all_unknown), CFG, progress=False)
    empty = dataclasses.replace(det, frame=det.frame[:0], t=det.t[:0], landmark_id=det.landmark_id[:0], p_C=det.p_C[:0])
    with pytest.raises(EstimationError, match="no landmark was seen"):
        smooth(dataclasses.replace(flight, detections=empty), CFG, progress=False)


def test_frames_outside_the_telemetry_span_are_left_out_and_counted():
    flight, truth = synthetic_flight(n_frames=20, tel_span=(10.0, 12.5))   # frames run to 13.8 s
    tr = smooth(flight, CFG, progress=False)
    inside = truth["t"] <= 12.5 + 0.063
    assert tr.info["frames_outside_telemetry"] == int((~inside).sum()) > 0
    np.testing.assert_allclose(tr.t, truth["t"][inside])
    np.testing.assert_allclose(tr.p_L, truth["p_L"][inside], atol=1e-6)


def test_telemetry_gap_is_an_error_or_bridged_and_counted():
    flight, truth = synthetic_flight(n_frames=20, drop_tel=(11.0, 12.6))
    with pytest.raises(EstimationError, match=r"telemetry gap of 1.700 s \(10.963-12.663 s, longer than motion.max_gap = 1 s\) between frames 4 and 5"):
        smooth(flight, CFG, progress=False)
    cfg = dataclasses.replace(CFG, motion=dataclasses.replace(CFG.motion, gap_policy="inflate"))
    tr = smooth(flight, cfg, progress=False)
    assert tr.info["telemetry_gaps_bridged"] >= 8
    np.testing.assert_allclose(tr.p_L, truth["p_L"], atol=1e-5)


def test_fixed_lag_holds_the_calibration_of_a_batch_run():
    flight, truth = synthetic_flight()
    batch = smooth(flight, CFG, progress=False)
    tr = smooth(flight, CFG, mode="fixed-lag", progress=False)
    assert tr.info["calibration_held_from"] == "batch"          # the window cannot calibrate: batch did
    # carried at the batch's value (here pinned there: constant motion cannot time it)
    assert tr.info["calibration"]["time_offset"] == pytest.approx(batch.info["calibration"]["time_offset"], abs=1e-9)
    assert "camera_misalignment" not in tr.info["calibration"]   # held, not estimated again
    assert tr.o_la == pytest.approx(batch.o_la, abs=1e-6) and tr.o_la_sigma == pytest.approx(batch.o_la_sigma)
    np.testing.assert_allclose(tr.p_L, truth["p_L"], atol=1e-4)
    given = smooth(flight, CFG, mode="fixed-lag", progress=False, calibration={"time_offset": 0.0})
    assert given.info["calibration_held_from"] == "given"
    np.testing.assert_allclose(given.p_L, truth["p_L"], atol=1e-4)
    # constant velocity and attitude: the batch run cannot see the offset, and says so
    assert any(w.startswith("time_offset is not observable") for w in batch.info["warnings"])


def test_one_landmark_without_corners_reports_o_la_as_unobservable():
    from tests.graph_synthetic import thesis_map
    one = thesis_map(n=1)
    flight, truth = synthetic_flight(p0=(0.1, -0.2, 2.0), v_L=(0.02, 0.05, 0.0), lmap=one)
    assert set(flight.detections.landmark_id) == {0}
    tr = smooth(flight, CFG, progress=False)
    assert tr.info["init_o_la_source"] == "none" and not tr.info["o_la_observable"]
    assert tr.o_la_sigma > 1.0                  # the weak prior is all there is: said, not hidden
    # positions relative to the landmark are still right up to a rotation about it
    np.testing.assert_allclose(np.linalg.norm(tr.p_L[:, :2], axis=1), np.linalg.norm(truth["p_L"][:, :2], axis=1),
                               atol=1e-6)


def test_bad_arguments_and_non_finite_inputs_are_estimation_errors():
    flight, _ = synthetic_flight(n_frames=8)
    with pytest.raises(EstimationError, match="mode must be 'batch' or 'fixed-lag', got 'smooth'"):
        smooth(flight, CFG, mode="smooth", progress=False)
    for lag in (0.0, -1.0, float("nan")):
        with pytest.raises(EstimationError, match="fixed-lag window must be a positive number of seconds"):
            smooth(flight, CFG, mode="fixed-lag", lag=lag, progress=False)
    p_C = flight.detections.p_C.copy()
    p_C[3, 1] = np.nan
    bad = dataclasses.replace(flight, detections=dataclasses.replace(flight.detections, p_C=p_C))
    with pytest.raises(EstimationError, match=r"detections: row 3 .* non-finite p_C"):
        smooth(bad, CFG, progress=False)
    v = flight.telemetry.v_ned.copy()
    v[5, 0] = np.inf
    bad = dataclasses.replace(flight, telemetry=dataclasses.replace(flight.telemetry, v_ned=v))
    with pytest.raises(EstimationError, match=r"synthetic telemetry: row 5 .* non-finite t, v_ned or rpy"):
        smooth(bad, CFG, mode="fixed-lag", progress=False)
