"""The smoother on simulated thesis flights (fgloc.sim, 0.5 px corner noise): accuracy against
the simulator's ground truth and the UKF, outliers (wrong landmark ids), time-offset
estimation, landmark refinement, a long fixed-lag run and single-landmark frames flown low.
The figures themselves are benchmarked by evaluation/bench_smoother_accuracy.py; these are
the small-seed versions with margins."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from fgloc.flight import Landmark
from fgloc.graph import SmootherConfig, smooth
from fgloc.sim import SimConfig, simulate

pytestmark = pytest.mark.slow
CFG = SmootherConfig()
SIM = SimConfig().replace(detection__pixel_sigma=0.5)


def _with(cfg=CFG, **sections):
    return dataclasses.replace(cfg, **{k: dataclasses.replace(getattr(cfg, k), **v) for k, v in sections.items()})


def _rmse(tr, truth, vis_only=True):
    err = tr.p_L - truth.p_L
    if vis_only:
        err = err[tr.landmarks_in_view > 0]
    return float(np.sqrt(np.mean(np.sum(err**2, axis=1))))


@pytest.fixture(scope="module")
def thesis_flight():
    return simulate(SIM, seed=11)


def test_accuracy_modes_and_honest_covariance(thesis_flight):
    res = thesis_flight
    out = {m: smooth(res.flight, _with(measurement={"model": m}), progress=False)
           for m in ("thesis", "propagated", "corners")}
    fl = smooth(res.flight, CFG, mode="fixed-lag", lag=2.0, progress=False)
    rm = {m: _rmse(tr, res.truth) for m, tr in out.items()}
    assert rm["propagated"] < 0.008                          # metres, frames with landmarks
    assert rm["corners"] < rm["propagated"] < rm["thesis"]
    assert _rmse(fl, res.truth) < 1.3 * rm["propagated"]
    tr = out["propagated"]
    err = tr.p_L - res.truth.p_L
    nees = np.einsum("ni,nij,nj->n", err, np.linalg.inv(tr.position_cov), err)
    assert 2.0 < nees.mean() < 4.5                           # chi-square(3): mean 3
    th = out["thesis"]                                        # the thesis noise is over-confident
    err = th.p_L - res.truth.p_L
    assert np.einsum("ni,nij,nj->n", err, np.linalg.inv(th.position_cov), err).mean() > 3 * nees.mean()
    assert abs(tr.o_la - res.truth.o_la) < 3 * tr.o_la_sigma + 1e-4
    import ukf_baseline as ukf
    u = ukf.run_ukf(res.flight, ukf.load_ukf_config(), progress=False)
    assert rm["propagated"] < 0.6 * _rmse(u, res.truth)


def _misread(flight, share, seed):
    det = flight.detections
    rng = np.random.default_rng(seed)
    ids = det.landmark_id.copy()
    bad = rng.choice(len(ids), int(round(share * len(ids))), replace=False)
    for i in bad:
        ids[i] = (ids[i] + rng.integers(1, 15)) % 15
    return dataclasses.replace(flight, detections=dataclasses.replace(det, landmark_id=ids)), bad


def test_wrong_landmark_ids_are_rejected(thesis_flight):
    res = thesis_flight
    corrupted, bad = _misread(res.flight, 0.1, 4)
    clean = smooth(res.flight, CFG, progress=False)
    plain = _with(initialisation={"reidentify": False})
    tr = smooth(corrupted, plain, progress=False)
    assert _rmse(tr, res.truth) <= 1.5 * _rmse(clean, res.truth)
    assert set(bad) <= set(tr.info["rejected_rows"])           # every wrong id was caught
    assert tr.info["rejected"] <= len(bad) + 5
    assert tr.info["reidentified_detections"] == 0
    fl = smooth(corrupted, plain, mode="fixed-lag", progress=False)
    assert _rmse(fl, res.truth) <= 1.5 * _rmse(clean, res.truth)


@pytest.mark.parametrize("share", [0.1, 0.5])
def test_misread_ids_are_reidentified(thesis_flight, share):
    """A misread id keeps the geometry of the landmark really seen: the detection takes the id of
    the landmark at the position it puts its landmark, and the flight is solved as if clean."""
    res = thesis_flight
    corrupted, bad = _misread(res.flight, share, 4)
    clean = smooth(res.flight, CFG, progress=False)
    tr = smooth(corrupted, CFG, progress=False)
    fixed = set(tr.info["reidentified_rows"])
    assert len(fixed & set(bad)) >= 0.9 * len(bad)
    assert len(fixed - set(bad)) == 0                          # no correct id was changed
    assert _rmse(tr, res.truth) <= 1.2 * _rmse(clean, res.truth)
    assert any("re-identified" in w for w in tr.info["warnings"])
    fl = smooth(corrupted, CFG, mode="fixed-lag", progress=False)
    assert _rmse(fl, res.truth) <= 1.5 * _rmse(tr, res.truth)


def test_time_offset_of_60_ms_is_recovered():
    res = simulate(SIM.replace(time_offset=0.06), seed=12)
    tr = smooth(res.flight, CFG, progress=False)                # calibration on: found from scratch
    cal = tr.info["calibration"]
    assert abs(cal["time_offset"] - 0.06) < 0.005
    assert 0 < cal["time_offset_sigma"] < 0.005
    assert abs(cal["time_offset"] - 0.06) < 4 * cal["time_offset_sigma"]


def test_landmark_refinement_absorbs_a_misplaced_landmark(thesis_flight):
    res = thesis_flight
    shift = np.array([0.03, -0.02, 0.0])
    lms = tuple(Landmark(lm.id, lm.position + shift if lm.id == 6 else lm.position, lm.yaw)
                for lm in res.flight.landmarks.landmarks)
    wrong_map = dataclasses.replace(res.flight, landmarks=dataclasses.replace(res.flight.landmarks, landmarks=lms,
                                                                              placement_sigma=0.005))
    plain = smooth(wrong_map, _with(refinement={"enabled": False}), progress=False)
    ref = smooth(wrong_map, CFG, progress=False)                  # placement_sigma given: refined by default
    off = ref.info["calibration"]["landmark_offsets"]
    sig_all = ref.info["calibration"]["landmark_offsets_sigma"]
    est, sig = np.array(off["6"][:2]), np.array(sig_all["6"][:2])
    assert np.all(np.abs(est + shift[:2]) < 3 * sig + 2e-3)      # it moved back by the shift
    others = [np.linalg.norm(v[:2]) for k, v in off.items() if k != "6"]
    assert max(others) < 0.012
    rows6 = set(np.flatnonzero(res.flight.detections.landmark_id == 6))
    # without refinement the misplaced sheet's detections are outliers; with it they are used
    assert len(rows6 & set(plain.info["rejected_rows"])) > 0.5 * len(rows6)
    assert len(rows6 & set(ref.info["rejected_rows"])) <= 2
    # freeing 15 exactly-placed sheets by 5 mm costs a little accuracy, never much
    assert _rmse(ref, res.truth) < 1.5 * _rmse(plain, res.truth)


def test_long_fixed_lag_run_stays_accurate_and_consistent():
    res = simulate(SIM.replace(trajectory__kind="lawnmower"), seed=13)       # ~530 frames
    fl = smooth(res.flight, CFG, mode="fixed-lag", lag=1.0, progress=False)
    assert len(fl) == len(res.truth.t) > 500
    assert _rmse(fl, res.truth) < 0.01
    assert abs(fl.o_la - res.truth.o_la) < 3 * fl.o_la_sigma
    vis = fl.landmarks_in_view > 0
    err = (fl.p_L - res.truth.p_L)[vis]
    assert np.einsum("ni,nij,nj->n", err, np.linalg.inv(fl.position_cov[vis]), err).mean() < 6
    n = len(fl)
    assert np.all(np.isfinite(fl.position_cov)) and np.all(np.linalg.eigvalsh(fl.position_cov) > 0)
    upd = np.asarray(fl.info["update_s"])
    assert upd[-100:].mean() < 5 * upd[100:200].mean() + 1e-3       # no blow-up over the run
    assert n == len(upd)


def test_single_landmark_frames_flown_low():
    """Hovering 1.1 m over the layout: one sheet in view per frame, so O_LA comes from the
    vision yaw (PnP, two-fold ambiguity resolved by gravity) and positions from single
    detections."""
    res = simulate(SIM.replace(trajectory__kind="hover", trajectory__altitude=1.1, o_la=-2.5), seed=3)
    assert max(len(v) for v in res.truth.visible) == 1
    tr = smooth(res.flight, CFG, progress=False)
    assert tr.info["init_o_la_source"] == "vision-yaw"
    assert abs(tr.info["init_o_la"] - (-2.5)) < 0.01
    assert abs(tr.o_la - (-2.5)) < 3 * tr.o_la_sigma
    assert _rmse(tr, res.truth) < 0.01
