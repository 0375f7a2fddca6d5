"""The simulator end to end: determinism, consistency with the truth, clocks, placement error,
the written folder, the CLI and the noise derivation."""
from __future__ import annotations

import numpy as np
import pytest
import yaml

from fgloc.align import telemetry_at
from fgloc.cli import main
from fgloc.config import config_path
from fgloc.flight import read_flight
from fgloc.frames import R_L_B_from_autopilot, body_to_camera, quat_to_matrix
from fgloc.sim import SimConfig, make_camera, simulate, write_simulation
from fgloc.sim.layouts import make_layout
from fgloc.sim.noise import pnp_noise_study

THESIS = SimConfig()
CLEAN = THESIS.replace(detection__pixel_sigma=0.0, telemetry__velocity_sigma=(0.0, 0.0, 0.0),
                       telemetry__attitude_sigma=(0.0, 0.0, 0.0))


@pytest.fixture(scope="module")
def thesis_run():
    return simulate(THESIS, seed=7)


@pytest.fixture(scope="module")
def clean_run():
    return simulate(CLEAN, seed=7)


def _arrays(res):
    f = res.flight
    return [f.telemetry.t, f.telemetry.v_ned, f.telemetry.rpy, f.detections.frame, f.detections.landmark_id,
            f.detections.p_C, f.detections.corners_px, f.groundtruth.p_L, f.groundtruth.q_L_B]


def test_deterministic_per_seed(thesis_run):
    again = simulate(THESIS, seed=7)
    for a, b in zip(_arrays(thesis_run), _arrays(again)):
        np.testing.assert_array_equal(a, b)
    other = simulate(THESIS, seed=8)
    assert not np.array_equal(thesis_run.flight.telemetry.v_ned, other.flight.telemetry.v_ned)
    assert not np.array_equal(thesis_run.flight.detections.p_C, other.flight.detections.p_C)
    # same poses whatever the seed (the path is not random)
    np.testing.assert_array_equal(thesis_run.truth.p_L, other.truth.p_L)


def test_thesis_flight_as_the_thesis_describes(thesis_run):
    tr, f = thesis_run.truth, thesis_run.flight
    np.testing.assert_allclose(np.diff(f.frames.t), 0.2, atol=1e-12)          # 5 Hz
    assert tr.p_L[:, 2].max() == pytest.approx(3.0)
    n_vis = np.array([len(v) for v in tr.visible])
    assert n_vis.max() >= 3 and np.sum(n_vis >= 3) >= 30                     # staggered: >= 3 in view
    assert n_vis[0] == 0 and n_vis[-1] == 0                                  # none at take-off / at the end
    assert set(np.unique(f.detections.landmark_id)) == set(range(15))       # every landmark seen
    # detections rows are exactly the visible sets
    for k, ids in enumerate(tr.visible):
        np.testing.assert_array_equal(np.sort(f.detections.landmark_id[f.detections.frame == k]), ids)


def test_noise_free_detections_equal_truth(clean_run):
    """p_C from PnP on exact corners equals the true corner 0 in C — computed here
    independently from groundtruth.csv's pose and the true landmark map."""
    f, tr = clean_run.flight, clean_run.truth
    det, gt = f.detections, f.groundtruth
    R = quat_to_matrix(gt.q_L_B[det.frame])
    p = gt.p_L[det.frame]
    pos = np.stack([tr.landmarks.by_id()[int(i)].position for i in det.landmark_id])
    v_B = np.einsum("nji,nj->ni", R, pos - p)
    expect = body_to_camera(v_B, f.camera.R_body_camera, f.camera.t_body_camera)
    assert np.abs(det.p_C - expect).max() < 1e-6
    assert len(det.frame) > 100


def test_noisy_detection_errors_match_derived_range_noise(thesis_run):
    det, tr = thesis_run.flight.detections, thesis_run.truth
    err = det.p_C - tr.p_C_true
    rng_true = np.linalg.norm(tr.p_C_true, axis=1)
    # range error along the ray, normalised by the thesis's sigma_R = sqrt(C) R^2 (eq. 4.33)
    z = np.sum(err * tr.p_C_true, axis=1) / rng_true / (np.sqrt(1.5e-8) * rng_true**2)
    assert 0.4 < z.std() < 1.3
    assert abs(z.mean()) < 0.3


def test_telemetry_is_truth_on_its_own_clock_with_offset():
    cfg = CLEAN.replace(time_offset=0.06)
    res = simulate(cfg, seed=1)
    f, tr = res.flight, res.truth
    np.testing.assert_allclose(f.frames.t, tr.t_capture - 0.06)
    np.testing.assert_allclose(f.groundtruth.t, f.frames.t)
    # not aligned with frames, starting before the first capture
    assert f.telemetry.t[0] < tr.t_capture[0]
    assert np.min(np.abs(f.frames.t[:, None] + 0.06 - f.telemetry.t[None, :])) > 1e-3
    # fgloc.align with the true offset recovers the true attitude at capture (slerp between
    # 10 Hz samples of a slowly turning body: within 2 mrad)
    s = telemetry_at(f.telemetry, f.frames.t, time_offset=0.06)
    R = R_L_B_from_autopilot(s.rpy[:, 0], s.rpy[:, 1], s.rpy[:, 2], tr.o_la)
    ang = np.arccos(np.clip((np.einsum("nij,nij->n", R, tr.R_L_B) - 1) / 2, -1, 1))
    assert ang.max() < 2e-3
    # NED velocity (linear interpolation of a smooth path): within 1 cm/s, mapped with o_la
    from fgloc.frames import ned_to_l
    np.testing.assert_allclose(ned_to_l(s.v_ned, tr.o_la), tr.v_L, atol=1e-2)


def test_placement_error_true_map_differs_nominal_written(tmp_path):
    cfg = CLEAN.replace(layout__placement_error_sigma=0.01)
    res = simulate(cfg, seed=3)
    nominal = make_layout(cfg.layout)
    d = np.stack([a.position - b.position for a, b in zip(res.truth.landmarks.landmarks, nominal.landmarks)])
    assert np.all(d[:, 2] == 0) and 0.004 < d[:, :2].std() < 0.02
    out = write_simulation(res, tmp_path / "f")
    back = read_flight(out)
    np.testing.assert_allclose(np.stack([m.position for m in back.landmarks.landmarks]),
                               np.stack([m.position for m in nominal.landmarks]))
    assert back.landmarks.placement_sigma == pytest.approx(0.01)
    truth = yaml.safe_load((out / "truth.yaml").read_text())
    np.testing.assert_allclose([m["position"] for m in truth["landmarks_true"]],
                               np.stack([m.position for m in res.truth.landmarks.landmarks]), atol=1e-12)
    # measured against the true map: detections agree with the truth map, not the nominal one
    det = res.flight.detections
    assert np.abs(det.p_C - res.truth.p_C_true).max() < 1e-6


def test_written_folder_reads_back_equal(thesis_run, tmp_path):
    out = write_simulation(thesis_run, tmp_path / "flight")
    back = read_flight(out)
    f = thesis_run.flight
    np.testing.assert_allclose(back.telemetry.t, f.telemetry.t, rtol=0, atol=1e-12)
    np.testing.assert_allclose(back.telemetry.v_ned, f.telemetry.v_ned, rtol=0, atol=1e-12)
    np.testing.assert_allclose(back.detections.p_C, f.detections.p_C, rtol=0, atol=1e-12)
    np.testing.assert_allclose(back.detections.corners_px, f.detections.corners_px, rtol=0, atol=1e-9)
    np.testing.assert_allclose(back.groundtruth.q_L_B, f.groundtruth.q_L_B, atol=1e-12)
    np.testing.assert_allclose(back.camera.K, f.camera.K)
    assert back.camera.pixel_sigma == pytest.approx(THESIS.detection.pixel_sigma)
    assert len(back.frames.frame) == len(thesis_run.truth.t)
    truth = yaml.safe_load((out / "truth.yaml").read_text())
    assert truth["o_la"] == THESIS.o_la and truth["seed"] == 7


@pytest.mark.parametrize("kind, layout", [("lawnmower", "grid"), ("hover", "sparse")])
def test_other_trajectories_and_layouts(kind, layout):
    cfg = CLEAN.replace(trajectory__kind=kind, layout__kind=layout, layout__n_landmarks=9,
                        trajectory__hover_time=6.0)
    res = simulate(cfg, seed=0)
    assert len(res.flight.detections.frame) > 0
    assert np.abs(res.flight.detections.p_C - res.truth.p_C_true).max() < 1e-6


def test_cli_simulate(tmp_path, capsys):
    assert main(["simulate", str(tmp_path / "out"), "--seed", "2"]) == 0
    assert "simulated" in capsys.readouterr().out
    f = read_flight(tmp_path / "out")
    np.testing.assert_array_equal(f.detections.p_C, simulate(THESIS, seed=2).flight.detections.p_C)
    bad = tmp_path / "bad.yaml"
    bad.write_text("simulation:\n  frame_rte: 5\n")
    assert main(["simulate", str(tmp_path / "x"), "--config", str(bad)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "frame_rte" in err


def test_derived_pixel_sigma_gives_thesis_range_noise():
    """The shipped pixel sigma reproduces C = 1.5e-8 (eq. 5.3) at 1 and 3 m and the shipped
    UKF angle sigmas (fresh Monte Carlo; 600 samples: sigma^2 known to ~6 %)."""
    cam = make_camera(THESIS.camera)
    obj = make_layout(THESIS.layout).corners_own()
    rows = pnp_noise_study(cam, obj, [1.0, 3.0], THESIS.detection.pixel_sigma, n=600, rng=11)
    ukf = yaml.safe_load(config_path("thesis_sim.yaml").read_text())["ukf"]
    for r in rows:
        assert r.C == pytest.approx(1.5e-8, rel=0.25)
        assert r.sigma_azimuth == pytest.approx(ukf["measurement"]["azimuth_sigma"], rel=0.15)
        assert r.sigma_elevation == pytest.approx(ukf["measurement"]["elevation_sigma"], rel=0.15)


@pytest.mark.slow
def test_cli_simulate_images_share_one_camera(tmp_path):
    """--images at a render resolution scale: camera.yaml, detections' corner pixels and the
    images agree (the rendered board's dark squares lie where the corners say)."""
    import cv2

    sim = tmp_path / "sim.yaml"
    sim.write_text("simulation:\n  trajectory: {kind: hover, climb_time: 2.0, hover_time: 1.0, "
                   "tail_time: 0.0, accel_time: 0.5}\n")
    ren = tmp_path / "render.yaml"
    ren.write_text("render:\n  resolution_scale: 0.25\n  supersample: 1\n")
    out = tmp_path / "out"
    assert main(["simulate", str(out), "--config", str(sim), "--images", "--render-config", str(ren)]) == 0
    f = read_flight(out)
    assert tuple(f.camera.image_size) == (648, 486)
    det = f.detections
    assert len(det.frame) > 0
    k = int(det.frame[-1])
    img = cv2.imread(str(out / "images" / f.frames.file[k]), cv2.IMREAD_GRAYSCALE).astype(float)
    for uv in det.corners_px[det.frame == k]:
        # corner 0's neighbourhood: the squares diagonal to each other have equal colour, the
        # other diagonal the opposite (a chessboard X-junction) -> a strong contrast
        u, v = np.round(uv[0]).astype(int)
        patch = img[v - 3:v + 4, u - 3:u + 4]
        q = [patch[:3, :3].mean(), patch[:3, 4:].mean(), patch[4:, :3].mean(), patch[4:, 4:].mean()]
        assert abs((q[0] + q[3]) - (q[1] + q[2])) > 100


def test_flight_telemetry_noise_statistics(thesis_run, clean_run):
    """Same seed, same telemetry random stream: the noisy minus the clean flight's telemetry
    is exactly the added noise — white, zero mean, the configured sigmas (thesis 4.2.1)."""
    a, b = thesis_run.flight.telemetry, clean_run.flight.telemetry
    np.testing.assert_array_equal(a.t, b.t)
    dv, da = a.v_ned - b.v_ned, a.rpy - b.rpy
    da[:, 2] = (da[:, 2] + np.pi) % (2 * np.pi) - np.pi
    n = len(a.t)
    assert n > 300
    np.testing.assert_allclose(dv.std(axis=0), THESIS.telemetry.velocity_sigma, rtol=0.15)
    np.testing.assert_allclose(da.std(axis=0), THESIS.telemetry.attitude_sigma, rtol=0.15)
    assert np.all(np.abs(dv.mean(axis=0)) < 4 * np.array(THESIS.telemetry.velocity_sigma) / np.sqrt(n))
    lag1 = [np.corrcoef(dv[1:, i], dv[:-1, i])[0, 1] for i in range(3)]
    assert np.max(np.abs(lag1)) < 4 / np.sqrt(n)


def test_duration_knob():
    short = simulate(CLEAN.replace(duration=4.0), seed=0)
    assert len(short.truth.t) == 21 and short.truth.t_capture[-1] == pytest.approx(4.0)
    full = simulate(CLEAN, seed=0)
    np.testing.assert_array_equal(short.truth.p_L, full.truth.p_L[:21])
    assert short.flight.telemetry.t[-1] >= 4.0 and short.flight.telemetry.t[-1] < 4.2
