"""Flight I/O round trips: write -> read is bit-equal for every file and the whole folder;
a flight written by hand (another tool) reads back consistent with its known geometry;
real TUM trajectories read with the values printed in the file."""
from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from fgloc import flight as fl
from fgloc.frames import R_BODY_CAMERA_THESIS, R_L_B_from_autopilot, camera_to_body, euler_zyx_to_matrix, ned_to_l, quat_to_matrix
from fgloc.models import landmark_in_body
from fgloc.trajectory import Trajectory
from tests.foreign_flight import write_foreign_flight


def bits_equal(a, b):
    """Bit-for-bit float equality (tells -0.0 from 0.0)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return a.shape == b.shape and np.array_equal(a.view(np.uint64), b.view(np.uint64))


def make_flight(root, rng=0, n_tel=30, n_frames=6, corners=True, quats=True):
    rng = np.random.default_rng(rng)
    cam = fl.Camera(image_size=(2592, 1944),
                    K=np.array([[3.6e-3 / 1.4e-6, 0.0, 1296.0], [0.0, 3.6e-3 / 1.4e-6, 972.0], [0.0, 0.0, 1.0]]),
                    dist=np.array([1e-5, -0.1234567890123, 1.5e-7, 0.0, 0.3]),
                    R_body_camera=R_BODY_CAMERA_THESIS.copy(), t_body_camera=np.array([0.01, -0.02, 1e-17]),
                    pixel_sigma=0.5)
    lms = fl.LandmarkMap(square_size=0.07, squares=(4, 5), id_bits=4, placement_sigma=0.005,
                         landmarks=tuple(fl.Landmark(i, np.array([i % 2 * 1.0, i // 2 + 0.5 * (i % 2), 0.0]),
                                                     0.1 * i) for i in range(15)))
    t_tel = np.cumsum(rng.uniform(0.05, 0.3, n_tel))
    v, rpy, heading = rng.normal(size=(n_tel, 3)), rng.normal(size=(n_tel, 3)) * 0.2, rng.uniform(0, 2 * np.pi, n_tel)
    g = rng.normal(size=(n_tel, 3))
    lla = np.column_stack([np.arctan(g[:, 0]), 2 * np.arctan(g[:, 1]), g[:, 2] * 1e3])   # lat, lon rad; alt m
    tel = fl.Telemetry(t=t_tel, v_ned=v, rpy=rpy, heading=heading, lla=lla)
    t_fr = np.linspace(t_tel[1], t_tel[-2], n_frames)
    frames = fl.Frames(frame=np.arange(n_frames) * 2 + 7, t=t_fr,
                       file=tuple(f"cam,{i:04d}.png" if i == 0 else f"{i:04d}.png" for i in range(n_frames)))
    det_f = np.repeat(frames.frame[:3], 2)
    det = fl.Detections(frame=det_f, t=np.repeat(t_fr[:3], 2), landmark_id=np.tile([3, 8], 3),
                        p_C=rng.normal(size=(6, 3)) + [0, 0, 3],
                        corners_px=rng.uniform(0, 2000, (6, 12, 2)) if corners else None)
    gt = fl.GroundTruth(t=t_tel.copy(), p_L=rng.normal(size=(n_tel, 3)),
                        q_L_B=(lambda q: q / np.linalg.norm(q, axis=1, keepdims=True))(rng.normal(size=(n_tel, 4)))
                        if quats else None)
    meta = fl.FlightMeta(name="round trip", notes="héllo: 'quoted', #not a comment", time_offset=-0.0125)
    return fl.Flight(root=Path(root), camera=cam, landmarks=lms, telemetry=tel, frames=frames,
                     detections=det, groundtruth=gt, meta=meta)


def assert_flights_equal(a: fl.Flight, b: fl.Flight):
    assert a.camera.image_size == b.camera.image_size
    for k in ("K", "dist", "R_body_camera", "t_body_camera"):
        assert bits_equal(getattr(a.camera, k), getattr(b.camera, k)), k
    assert a.camera.pixel_sigma == b.camera.pixel_sigma
    la, lb = a.landmarks, b.landmarks
    assert (la.square_size, la.squares, la.id_bits, la.placement_sigma) == \
           (lb.square_size, lb.squares, lb.id_bits, lb.placement_sigma)
    assert [m.id for m in la.landmarks] == [m.id for m in lb.landmarks]
    assert all(bits_equal(m.position, n.position) and m.yaw == n.yaw for m, n in zip(la.landmarks, lb.landmarks))
    for k in ("t", "v_ned", "rpy", "heading", "lla"):
        x, y = getattr(a.telemetry, k), getattr(b.telemetry, k)
        assert (x is None and y is None) or bits_equal(x, y), k
    assert np.array_equal(a.frames.frame, b.frames.frame) and bits_equal(a.frames.t, b.frames.t)
    assert a.frames.file == b.frames.file
    da, db = a.detections, b.detections
    assert np.array_equal(da.frame, db.frame) and np.array_equal(da.landmark_id, db.landmark_id)
    assert bits_equal(da.t, db.t) and bits_equal(da.p_C, db.p_C)
    assert (da.corners_px is None and db.corners_px is None) or bits_equal(da.corners_px, db.corners_px)
    ga, gb = a.groundtruth, b.groundtruth
    assert bits_equal(ga.t, gb.t) and bits_equal(ga.p_L, gb.p_L)
    assert (ga.q_L_B is None and gb.q_L_B is None) or bits_equal(ga.q_L_B, gb.q_L_B)
    assert a.meta == b.meta


@pytest.mark.parametrize("corners,quats", [(True, True), (False, False)])
def test_whole_flight_round_trip(tmp_path, corners, quats):
    f = make_flight(tmp_path, corners=corners, quats=quats)
    fl.write_flight(f, tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "camera.yaml", "detections.csv", "flight.yaml", "frames.csv", "groundtruth.csv", "landmarks.yaml",
        "telemetry.csv"]
    assert not list(tmp_path.glob(".*.tmp")), "atomic writes left temporary files"
    g = fl.read_flight(tmp_path)
    assert_flights_equal(f, g)
    assert g.telemetry.source == str(tmp_path / "telemetry.csv")
    # writing what was read gives the same bytes
    out = tmp_path / "again"
    fl.write_flight(g, out)
    for name in ("camera.yaml", "landmarks.yaml", "telemetry.csv", "detections.csv", "frames.csv"):
        assert (out / name).read_bytes() == (tmp_path / name).read_bytes(), name


def test_each_file_round_trip(tmp_path):
    f = make_flight(tmp_path)
    pairs = [(fl.write_camera, fl.read_camera, f.camera, "c.yaml"),
             (fl.write_landmarks, fl.read_landmarks, f.landmarks, "l.yaml"),
             (fl.write_telemetry, fl.read_telemetry, f.telemetry, "t.csv"),
             (fl.write_frames, fl.read_frames, f.frames, "f.csv"),
             (fl.write_detections, fl.read_detections, f.detections, "d.csv"),
             (fl.write_groundtruth, fl.read_groundtruth, f.groundtruth, "g.csv"),
             (fl.write_flight_meta, fl.read_flight_meta, f.meta, "m.yaml")]
    back = {}
    for write, read, obj, name in pairs:
        assert write(obj, tmp_path / name) == tmp_path / name
        back[name] = read(tmp_path / name)
    g = fl.Flight(root=tmp_path, camera=back["c.yaml"], landmarks=back["l.yaml"], telemetry=back["t.csv"],
                  frames=back["f.csv"], detections=back["d.csv"], groundtruth=back["g.csv"], meta=back["m.yaml"])
    assert_flights_equal(f, g)
    assert back["f.csv"].file[0] == "cam,0000.png"          # CSV quoting of a comma in a name


def test_file_name_overrides_round_trip(tmp_path):
    f = make_flight(tmp_path)
    files = {"telemetry": "log/tel.csv", "detections": "pnp.csv", "camera": "raspicam.yaml"}
    f = replace(f, meta=replace(f.meta, files=files))
    fl.write_flight(f, tmp_path)
    assert (tmp_path / "log/tel.csv").is_file() and not (tmp_path / "telemetry.csv").exists()
    assert (tmp_path / "raspicam.yaml").is_file() and (tmp_path / "pnp.csv").is_file()
    assert_flights_equal(f, fl.read_flight(tmp_path))


finite = st.floats(allow_nan=False, allow_infinity=False, width=64)


def within(bound):
    """Any float64 inside the reader's plausible range [-bound, bound] (subnormals included)."""
    return st.floats(-bound, bound, allow_nan=False, allow_infinity=False, width=64)


@settings(deadline=None, max_examples=25)
@given(v=hnp.arrays(float, (5, 3), elements=within(fl.PLAUSIBLE["speed"])),
       rpy=hnp.arrays(float, (5, 3), elements=within(math.pi / 2)),
       dt=hnp.arrays(float, 5, elements=st.floats(1e-9, 1e6)))
def test_telemetry_round_trip_is_bit_exact_for_any_float(tmp_path_factory, v, rpy, dt):
    path = tmp_path_factory.mktemp("tel") / "telemetry.csv"
    t = np.cumsum(dt) - 3.0
    if np.any(np.diff(t) <= 0):      # float rounding can merge huge + tiny steps
        return
    tel = fl.Telemetry(t=t, v_ned=v, rpy=rpy)
    fl.write_telemetry(tel, path)
    back = fl.read_telemetry(path)
    assert bits_equal(back.t, t) and bits_equal(back.v_ned, v) and bits_equal(back.rpy, rpy)
    assert back.heading is None and back.lla is None


@settings(deadline=None, max_examples=20)
@given(vals=hnp.arrays(float, (3, 3), elements=within(1.0)), pos=hnp.arrays(float, 3, elements=within(10.0)),
       yaw=within(2 * math.pi), sq=st.floats(1e-3, 10.0))
def test_yaml_round_trip_is_bit_exact_for_any_float(tmp_path_factory, vals, pos, yaw, sq):
    d = tmp_path_factory.mktemp("yaml")
    # focal lengths 100..1100 px, principal point and skew anywhere plausible for 640x480
    cam = fl.Camera(image_size=(640, 480), K=np.array([[1000 * abs(vals[0, 0]) + 100.0, 100 * vals[0, 1],
                                                        320 + 600 * vals[0, 2]],
                                                       [0.0, 1000 * abs(vals[1, 1]) + 100.0, 240 + 400 * vals[1, 2]],
                                                       [0.0, 0.0, 1.0]]),
                    dist=np.append(vals[2], [0.0, yaw]), R_body_camera=np.eye(3), t_body_camera=pos,
                    pixel_sigma=None)
    fl.write_camera(cam, d / "camera.yaml")
    back = fl.read_camera(d / "camera.yaml")
    assert bits_equal(back.K, cam.K) and bits_equal(back.t_body_camera, pos)
    assert bits_equal(back.dist, cam.dist) and back.pixel_sigma is None
    lms = fl.LandmarkMap(square_size=sq, squares=(3, 7), id_bits=3,
                         landmarks=(fl.Landmark(5, pos, yaw), fl.Landmark(0, vals[0], -yaw)))
    fl.write_landmarks(lms, d / "landmarks.yaml")
    lb = fl.read_landmarks(d / "landmarks.yaml")
    assert lb.square_size == sq and lb.squares == (3, 7) and lb.id_bits == 3 and lb.placement_sigma is None
    assert [m.id for m in lb.landmarks] == [5, 0] and bits_equal(lb.landmarks[0].position, pos)
    assert bits_equal([lb.landmarks[0].yaw, lb.landmarks[1].yaw], [yaw, -yaw])


def test_estimator_outputs_round_trip(tmp_path):
    rng = np.random.default_rng(3)
    n = 7
    R = euler_zyx_to_matrix(rng.uniform(-0.3, 0.3, n), rng.uniform(-0.3, 0.3, n), rng.uniform(-3, 3, n))
    cov = np.zeros((n, 3, 3))
    cov[:, [0, 1, 2], [0, 1, 2]] = rng.uniform(1e-6, 1e-2, (n, 3))
    att = rng.uniform(1e-4, 1e-2, (n, 3))
    att[0] = np.nan                                   # estimators may not provide attitude sigmas
    tr = Trajectory(t=np.arange(n) * 0.2 + 1.0, p_L=rng.normal(size=(n, 3)), R_L_B=R, position_cov=cov,
                    attitude_sigma=att, o_la=0.3, o_la_sigma=0.01, landmarks_in_view=np.array([0, 3, 4, 2, 0, 1, 5]),
                    estimator="ukf", info={"runtime_s": np.float64(1.5), "steps": np.int64(7), "bad": math.inf})
    out = fl.write_estimator_outputs(tr, tmp_path / "out" / "ukf", {"mean_abs_error_cm": [2.1, 4.6, 5.0]})
    header = (out / "trajectory.csv").read_text().splitlines()[0]
    assert header.startswith("t,x,y,z,roll,pitch,yaw,sigma_x,sigma_y,sigma_z")
    s = json.loads((out / "summary.json").read_text())
    assert s["estimator"] == "ukf" and s["landmark_alignment_angle"] == 0.3
    assert s["landmark_alignment_sigma"] == 0.01 and s["frames"] == 7 and s["frames_with_landmarks"] == 5
    assert s["runtime_s"] == 1.5 and s["steps"] == 7 and s["bad"] is None
    assert s["mean_abs_error_cm"] == [2.1, 4.6, 5.0]

    back = fl.read_trajectory_csv(out / "trajectory.csv")
    assert bits_equal(back.t, tr.t) and bits_equal(back.p_L, tr.p_L)
    assert np.allclose(back.R_L_B, tr.R_L_B, atol=1e-14)
    assert np.allclose(back.position_cov, cov, rtol=1e-14, atol=0)
    assert np.array_equal(np.isnan(back.attitude_sigma), np.isnan(att))
    assert bits_equal(back.attitude_sigma[1:], att[1:])
    assert np.array_equal(back.landmarks_in_view, tr.landmarks_in_view)
    assert (back.o_la, back.o_la_sigma, back.estimator) == (0.3, 0.01, "ukf")

    t, p, q = fl.read_tum(out / "trajectory.tum")
    assert bits_equal(t, tr.t) and bits_equal(p, tr.p_L)
    assert np.allclose(quat_to_matrix(q), R, atol=1e-14)


def test_read_tum_real_files(shared_data):
    """Real TUM files from evo's test data: comment lines, 4-decimal and %.18e numbers."""
    path = shared_data / "trajectories" / "freiburg1_xyz-groundtruth.txt"
    t, p, q = fl.read_tum(path)
    rows = [ln for ln in path.read_text().splitlines() if ln.strip() and not ln.startswith("#")]
    assert len(t) == len(rows) > 100
    # first pose, as printed on line 4 of the file
    assert t[0] == 1305031098.6659
    assert np.array_equal(p[0], [1.3563, 0.6305, 1.6380]) and np.array_equal(q[0], [0.6132, 0.5962, -0.3311, -0.3986])
    t2, p2, q2 = fl.read_tum(shared_data / "trajectories" / "V102.txt")
    assert t2[0] == pytest.approx(1.403715529112143517e+09, abs=0) and p2[0, 2] == 1.771199999999999997e-01


def test_foreign_flight_reads_and_matches_its_geometry(tmp_path):
    truth = write_foreign_flight(tmp_path, n_frames=12, o_la=0.3)
    f = fl.read_flight(tmp_path)
    assert f.meta.name == "foreign-hover" and f.meta.time_offset == 0.0
    assert f.telemetry.heading is not None and f.telemetry.lla is None       # battery_v ignored
    assert np.array_equal(f.frames.frame, truth["frame"]) and np.allclose(f.frames.t, truth["t"], atol=1e-9)
    assert len(f.detections.frame) == truth["n_detections"] and f.detections.corners_px.shape[1:] == (12, 2)
    assert f.camera.K[0, 0] == pytest.approx(3.6e-3 / 1.4e-6) and f.camera.K[0, 2] == 1296.0
    assert [lm.yaw for lm in f.landmarks.landmarks][:2] == [0.0, 0.0]          # omitted yaw -> 0
    # every detection equals the landmark seen from the true pose, through fgloc's frames
    pos = {lm.id: lm.position for lm in f.landmarks.landmarks}
    for k, frame in enumerate(truth["frame"]):
        rows = np.flatnonzero(f.detections.frame == frame)
        v_B = camera_to_body(f.detections.p_C[rows], f.camera.R_body_camera, f.camera.t_body_camera)
        expect = np.array([landmark_in_body(truth["p_L"][k], truth["R_L_B"][k], pos[i])
                           for i in f.detections.landmark_id[rows]])
        assert np.allclose(v_B, expect, atol=2e-9)
    # groundtruth orientation and telemetry attitude/velocity agree with the truth in L
    assert np.allclose(quat_to_matrix(f.groundtruth.q_L_B), truth["R_L_B"], atol=1e-8)
    tel = f.telemetry
    R_tel = R_L_B_from_autopilot(tel.rpy[:, 0], tel.rpy[:, 1], tel.rpy[:, 2], truth["o_la"])
    assert np.allclose(ned_to_l(tel.v_ned, truth["o_la"]), truth["v_L"], atol=1e-8)
    i = np.searchsorted(tel.t, truth["t"][3])          # a telemetry row near frame 3
    assert np.allclose(R_tel[i], truth["R_L_B"][3], atol=2e-3)


def test_foreign_flight_without_optional_parts(tmp_path):
    write_foreign_flight(tmp_path, n_frames=4, corners=False, groundtruth=False, time_offset=0.25)
    f = fl.read_flight(tmp_path)
    assert f.detections.corners_px is None and f.groundtruth is None and f.meta.time_offset == 0.25
