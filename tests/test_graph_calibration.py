"""Self-calibration of a real flight, each constant recovered from a simulated flight that
carries only that error (fgloc.sim's real world, one source switched on), scored against the
simulator's truth; a global-shutter flight is solved the same with the rolling shutter modelled
at readout 0; a constant the flight cannot see stays at its prior and is named."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from fgloc.frames import so3_exp, so3_log
from fgloc.graph import SmootherConfig, smooth
from fgloc.sim import SimConfig, load_world, simulate

pytestmark = pytest.mark.slow
CFG = SmootherConfig()
SIM = SimConfig()
REAL = load_world("real")
PX = {"pixel_sigma": 0.1, "declared_pixel_sigma": 0.1}


def _flight(*sources, seed=5, **world):
    w = dataclasses.replace(REAL.only(*sources), **{**PX, **world})
    return simulate(SIM, seed=seed, world=w)


def _rmse(tr, truth):
    k = np.searchsorted(truth.t, tr.t)
    e = (tr.p_L - truth.p_L[k])[tr.landmarks_in_view > 0]
    return float(np.sqrt(np.mean(np.sum(e**2, 1))))


@pytest.mark.parametrize("offset", [0.12, 1.0])
def test_time_offset_found_from_scratch(offset):
    res = _flight("time_offset", time_offset=offset)
    assert res.flight.meta.time_offset == 0.0                     # nothing declared
    tr = smooth(res.flight, CFG, progress=False)
    cal = tr.info["calibration"]
    assert abs(cal["time_offset"] - offset) < 0.003               # within 3 ms, also from a whole second
    assert abs(cal["time_offset"] - offset) < 4 * cal["time_offset_sigma"]
    assert _rmse(tr, res.truth) < 0.004


def test_camera_misalignment_absorbs_mount_error_and_attitude_bias():
    res = _flight("mount_error", "attitude_bias_sigma")
    tr = smooth(res.flight, CFG, progress=False)
    cal = tr.info["calibration"]
    m_true = np.asarray(res.truth.calibration["camera_misalignment"])
    err = so3_log(so3_exp(np.asarray(cal["camera_misalignment"])).T @ so3_exp(m_true))
    sig = np.asarray(cal["camera_misalignment_sigma"])
    assert np.degrees(np.abs(err[:2])).max() < 0.05               # roll / pitch-like axes within 0.05 deg
    assert np.all(np.abs(err) < 4 * sig + 1e-4)                    # the yaw-like axis within its (larger) sigma
    uncal = smooth(res.flight, CFG.without_calibration(), progress=False)
    assert _rmse(tr, res.truth) < _rmse(uncal, res.truth)
    assert tr.info["nis_per_dof"] < uncal.info["nis_per_dof"]      # the residuals explained


def test_landmark_offsets_recovered():
    res = _flight("placement_sigma", "placement_yaw_sigma")
    assert res.flight.landmarks.placement_sigma is not None       # refined by default
    tr = smooth(res.flight, CFG, progress=False)
    est = tr.info["calibration"]["landmark_offsets"]
    true = {str(k): np.asarray(v) for k, v in res.truth.calibration["landmark_offsets"].items()}
    d = np.array([np.asarray(v)[:2] - true[k][:2] for k, v in est.items()])
    assert np.sqrt(np.mean(np.sum(d**2, 1))) < 0.003              # m RMS over the landmarks seen
    assert np.sqrt(np.mean(np.sum(d**2, 1))) < 0.6 * np.sqrt(np.mean([np.sum(v[:2] ** 2) for v in true.values()]))


def test_rolling_shutter_modelled_and_readout_estimated():
    res = _flight("readout_time")
    assert res.flight.camera.readout_time == pytest.approx(0.05)
    tr = smooth(res.flight, CFG, progress=False)
    off = dataclasses.replace(CFG, calibration=dataclasses.replace(
        CFG.calibration, rolling_shutter=dataclasses.replace(CFG.calibration.rolling_shutter, model=False)))
    ignored = smooth(res.flight, off, progress=False)
    assert tr.info["rolling_shutter_modelled"] and not ignored.info["rolling_shutter_modelled"]
    assert _rmse(tr, res.truth) < 0.25 * _rmse(ignored, res.truth)
    # refine a readout declared 20 % short
    short = dataclasses.replace(res.flight, camera=dataclasses.replace(res.flight.camera, readout_time=0.04))
    est = dataclasses.replace(CFG, calibration=dataclasses.replace(
        CFG.calibration, rolling_shutter=dataclasses.replace(CFG.calibration.rolling_shutter, estimate_readout=True)))
    tr2 = smooth(short, est, progress=False)
    assert abs(tr2.info["calibration"]["readout_time"] - 0.05) < 0.05 * 0.05   # within 5 %


def _nees(tr, truth):
    k = np.searchsorted(truth.t, tr.t)
    vis = tr.landmarks_in_view > 0
    e = (tr.p_L - truth.p_L[k])[vis]
    return float(np.mean(np.einsum("ni,nij,nj->n", e, np.linalg.inv(tr.position_cov[vis]), e)))


def test_lens_refined_within_its_calibration_uncertainty():
    """A lens that differs from camera.yaml by its calibration's own uncertainty: modelled, the
    trajectory is near the exact lens's and its covariances honest; left out, the shared lens
    error is a bias the covariances do not show."""
    res = _flight("lens", seed=2, pixel_sigma=0.025)
    exact = dataclasses.replace(res.flight, camera=dataclasses.replace(
        res.flight.camera, K=res.truth.camera.K, dist=res.truth.camera.dist))
    no_lens = dataclasses.replace(CFG, calibration=dataclasses.replace(
        CFG.calibration, intrinsics=dataclasses.replace(CFG.calibration.intrinsics, estimate=False)))
    tr = smooth(res.flight, CFG, progress=False)
    fixed = smooth(res.flight, no_lens, progress=False)
    known = smooth(exact, no_lens, progress=False)
    assert "intrinsics" not in tr.info["calibration_pinned"]
    assert _rmse(tr, res.truth) < 1.3 * _rmse(known, res.truth)
    assert _rmse(tr, res.truth) < 0.6 * _rmse(fixed, res.truth)
    assert _nees(tr, res.truth) < 3 * 3 and _nees(fixed, res.truth) > 3 * 3   # 3 dof: honest only when modelled
    cal = tr.info["calibration"]
    names = ("fx", "fy", "cx", "cy")
    K_true = np.asarray(res.truth.camera.K, float)
    true = np.array([K_true[0, 0], K_true[1, 1], K_true[0, 2], K_true[1, 2]])
    est = np.array([cal["intrinsics"][n] for n in names])
    sig = np.array([cal["intrinsics_sigma"][n] for n in names])
    assert np.all(np.abs(est - true) < 4 * sig)


def test_global_shutter_flight_is_the_same_with_readout_zero():
    res = _flight("time_offset")
    assert res.flight.camera.readout_time == 0.0
    a = smooth(res.flight, CFG, progress=False)
    off = dataclasses.replace(CFG, calibration=dataclasses.replace(
        CFG.calibration, rolling_shutter=dataclasses.replace(CFG.calibration.rolling_shutter, model=False)))
    b = smooth(res.flight, off, progress=False)
    assert not a.info["rolling_shutter_modelled"]
    np.testing.assert_array_equal(a.p_L, b.p_L)


def test_ideal_flight_loses_nothing_with_calibration_on():
    res = simulate(SIM, seed=6, world=dataclasses.replace(load_world("ideal"), **PX))
    on = smooth(res.flight, CFG, progress=False)
    off = smooth(res.flight, CFG.without_calibration(), progress=False)
    # the misalignment about the vertical trades with O_LA, which only the velocity's direction
    # separates: estimating it costs a few per cent in a world that has none
    assert _rmse(on, res.truth) <= 1.1 * _rmse(off, res.truth)


def test_a_constant_the_flight_cannot_see_stays_at_its_prior_and_is_named():
    """Hovering over one sheet: the misalignment and the offset are not observable."""
    res = simulate(SIM.replace(trajectory__kind="hover", trajectory__altitude=1.1, o_la=-2.5), seed=3)
    tr = smooth(res.flight, CFG, progress=False)
    pinned = tr.info["calibration_pinned"]
    assert pinned, "nothing was found unobservable"
    for name, mask in pinned.items():
        assert any(w.startswith(name) and "not observable" in w for w in tr.info["warnings"])
    if "camera_misalignment" in pinned:
        m = np.asarray(tr.info["calibration"]["camera_misalignment"])
        assert np.all(np.abs(m[np.asarray(pinned["camera_misalignment"])]) < 1e-6)   # at the prior: zero
    if tr.info["time_offset_coarse"]["attitude_cue"] is None:       # not timed: the range searched is all
        assert "time_offset" in pinned
        assert tr.info["calibration"]["time_offset_sigma"] == pytest.approx(
            CFG.calibration.time_offset.search_range / np.sqrt(3))


def test_fixed_lag_carries_the_batch_lens_with_its_uncertainty():
    """The fixed-lag smoother takes the lens a batch run refined as a variable whose prior is that
    run's posterior: its covariances stay honest; held fixed, they leave the lens's error out."""
    res = _flight("lens", seed=2, pixel_sigma=0.025)
    carried = smooth(res.flight, CFG, mode="fixed-lag", progress=False)
    fixed_cfg = dataclasses.replace(CFG, fixed_lag=dataclasses.replace(CFG.fixed_lag, calibration="fixed"))
    fixed = smooth(res.flight, fixed_cfg, mode="fixed-lag", progress=False)
    assert "intrinsics" in carried.info["calibration"] and "intrinsics" not in fixed.info["calibration"]
    assert _nees(carried, res.truth) < 3 * 3 < _nees(fixed, res.truth)
    assert _rmse(carried, res.truth) < 1.3 * _rmse(fixed, res.truth)
