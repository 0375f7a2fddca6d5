"""Simulator worlds: the ideal world is the simulator as it was, each real-flight error source
changes only what it names, and the truth of every constant is right."""
from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from fgloc.cli import main
from fgloc.config import config_path
from fgloc.errors import ConfigError
from fgloc.flight import read_flight, read_groundtruth
from fgloc.frames import R_BODY_CAMERA_THESIS, R_L_B_from_autopilot, l_to_ned, quat_to_matrix, rot_x, rot_y, rot_z
from fgloc.sim import (CALIBRATION_KEYS, REFERENCE_FILE, SOURCES, SimConfig, World, load_world, simulate,
                       write_simulation)
from fgloc.sim.layouts import make_layout
from fgloc.sim.world import ReferenceNoise, effective_misalignment, reference_noise, so3_exp, so3_log

THESIS = SimConfig()
SHORT = THESIS.replace(duration=16.0)          # climb and the first landmarks: fast to simulate
CLEAN = SHORT.replace(detection__pixel_sigma=0.0, telemetry__velocity_sigma=(0.0, 0.0, 0.0),
                      telemetry__attitude_sigma=(0.0, 0.0, 0.0))
REAL = load_world("real")

# The simulator before worlds existed: the values of the files it wrote for the thesis flight
# with seed 3 and for a lawnmower over a grid with placement error and a declared-config clock
# offset, seed 5 (tests/data/sim_before_worlds.npz).  Values, not bytes: PnP's iterations and
# the libraries' float work move the written digits by ~1e-7 px or m.
REFERENCE_VALUES = Path(__file__).parent / "data" / "sim_before_worlds.npz"
FILES = ("telemetry.csv", "detections.csv", "groundtruth.csv", "frames.csv", "camera.yaml", "landmarks.yaml")
CASES = {
    "thesis_seed3": (THESIS, 3),
    "lawnmower_seed5": (THESIS.replace(trajectory__kind="lawnmower", layout__kind="grid", layout__n_landmarks=9,
                                       layout__placement_error_sigma=0.004, layout__placement_yaw_sigma=0.005,
                                       time_offset=0.07), 5),
}
#: tolerance of one written value, in its own unit (m, rad, px, s)
VALUE_TOL = 1e-5


def _numbers(node) -> list:
    """Every number of a parsed YAML document, depth first, keys sorted."""
    if isinstance(node, bool) or node is None or isinstance(node, str):
        return []
    if isinstance(node, (int, float)):
        return [float(node)]
    if isinstance(node, dict):
        return [x for k in sorted(node, key=str) for x in _numbers(node[k])]
    return [x for item in node for x in _numbers(item)]


def file_values(folder: Path) -> dict:
    """``{"<file>:values": array, "<file>:header"/":text": array of str}`` of the written files:
    a CSV as its header, its numeric cells (text cells as 0) and its text cells; a YAML file as
    every number it holds."""
    out = {}
    for name in FILES:
        path = folder / name
        if name.endswith(".yaml"):
            out[f"{name}:values"] = np.array(_numbers(yaml.safe_load(path.read_text())))
            continue
        header, *rows = [line.split(",") for line in path.read_text().splitlines()]
        values, text = np.zeros((len(rows), len(header))), []
        for j, column in enumerate(zip(*rows)):
            try:
                values[:, j] = [float(x) if x else np.nan for x in column]
            except ValueError:                                   # image names: compared as text
                text.extend(column)
        out[f"{name}:header"] = np.array(header)
        out[f"{name}:values"] = values
        out[f"{name}:text"] = np.array(text, dtype=str)
    return out


def assert_values_match(got: dict, want: dict) -> None:
    assert set(got) == set(want)
    for key, w in want.items():
        g = got[key]
        if w.dtype.kind in "US":
            assert g.tolist() == w.tolist(), key
        else:
            assert g.shape == w.shape, key
            np.testing.assert_allclose(g, w, rtol=0, atol=VALUE_TOL, equal_nan=True, err_msg=key)


def _want(case: str) -> dict:
    with np.load(REFERENCE_VALUES) as z:
        prefix = f"{case}/"
        return {k[len(prefix):]: z[k] for k in z.files if k.startswith(prefix)}


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("world", [None, "ideal", "real with every source off"])
def test_ideal_world_equals_the_simulator_before_worlds(case, world, tmp_path):
    cfg, seed = CASES[case]
    worlds = {None: None, "ideal": load_world("ideal"), "real with every source off": REAL.without(*SOURCES)}
    assert worlds[world] is None or worlds[world].is_ideal
    res = simulate(cfg, seed=seed, world=worlds[world])
    out = write_simulation(res, tmp_path / "f")
    assert_values_match(file_values(out), _want(case))
    assert not (out / REFERENCE_FILE).exists()
    assert yaml.safe_load((out / "flight.yaml").read_text())["time_offset"] == 0.0


def test_the_comparison_sees_a_moved_corner_and_swapped_rows(tmp_path):
    """The check above can fail: one corner moved by 1e-4 px, two telemetry rows swapped."""
    out = write_simulation(simulate(*CASES["thesis_seed3"]), tmp_path / "f")
    want = _want("thesis_seed3")
    assert_values_match(file_values(out), want)
    det = (out / "detections.csv").read_text().splitlines()
    cells = det[1].split(",")
    col = det[0].split(",").index("u0")
    cells[col] = repr(float(cells[col]) + 1e-4)
    (out / "detections.csv").write_text("\n".join([det[0], ",".join(cells), *det[2:]]) + "\n")
    with pytest.raises(AssertionError, match="detections.csv"):
        assert_values_match(file_values(out), want)
    write_simulation(simulate(*CASES["thesis_seed3"]), out)
    tel = (out / "telemetry.csv").read_text().splitlines()
    tel[5], tel[6] = tel[6], tel[5]
    (out / "telemetry.csv").write_text("\n".join(tel) + "\n")
    with pytest.raises(AssertionError, match="telemetry.csv"):
        assert_values_match(file_values(out), want)


def test_cli_default_world_is_ideal(tmp_path, capsys):
    assert main(["simulate", str(tmp_path / "out"), "--seed", "3"]) == 0
    assert "world ideal" in capsys.readouterr().out
    assert_values_match(file_values(tmp_path / "out"), _want("thesis_seed3"))


def test_bundled_worlds_name_every_source():
    assert load_world("ideal") == World() and World().is_ideal
    for name in ("ideal", "real"):
        section = yaml.safe_load(config_path(f"world_{name}.yaml").read_text())["world"]
        assert set(section) == {"name", *SOURCES}
    assert not REAL.is_ideal
    # every source of the real world is on (the drift and its period excepted: off by default)
    for s in SOURCES:
        if s.startswith("attitude_drift"):
            continue
        assert getattr(REAL, s) != getattr(World(), s), s


# --------------------------------------------------------------------------- one source at a time
def _outputs(res) -> dict:
    f, tr = res.flight, res.truth
    tel, det = f.telemetry, f.detections
    return {
        "telemetry.t": tel.t, "telemetry.v": tel.v_ned, "telemetry.rpy": tel.rpy,
        "telemetry.rates": np.zeros(0) if tel.rates_frd is None else tel.rates_frd,
        "frames.t": f.frames.t, "detections.rows": np.c_[det.frame, det.landmark_id], "detections.t": det.t,
        "detections.p_C": det.p_C,
        "detections.corners": det.corners_px, "groundtruth": np.c_[f.groundtruth.t, f.groundtruth.p_L],
        "reference": np.zeros(0) if tr.reference is None else tr.reference.p_L,
        "camera": np.r_[f.camera.K.ravel(), f.camera.dist, f.camera.R_body_camera.ravel(),
                        f.camera.readout_time, f.camera.exposure_time or 0.0, f.camera.pixel_sigma or 0.0],
        "landmarks.yaml": np.r_[[np.r_[m.position, m.yaw] for m in f.landmarks.landmarks]].ravel().tolist()
        + [f.landmarks.placement_sigma or 0.0],
    }


def _changed(a: dict, b: dict) -> set:
    return {k for k in a if not (np.shape(a[k]) == np.shape(b[k]) and np.array_equal(a[k], b[k]))}


#: What each source alone changes (required) and may change (rows: which boards are seen);
#: everything else stays bit-identical to the ideal world.
DET = {"detections.p_C", "detections.corners"}
ROWS = {"detections.rows", "detections.t"}           # a sheet moved in or out of view
EXPECTED = {
    "time_offset": ({"frames.t", "detections.t", "groundtruth"}, set()),
    "velocity_latency": ({"telemetry.v"}, set()),
    "placement_sigma": (DET | {"landmarks.yaml"}, ROWS),
    "placement_yaw_sigma": (DET, ROWS),
    "mount_error": (DET, ROWS),
    "attitude_bias_sigma": ({"telemetry.rpy"}, set()),
    "attitude_drift_sigma": ({"telemetry.rpy"}, set()),
    "attitude_drift_amplitude": ({"telemetry.rpy"}, set()),
    "attitude_drift_period": (set(), set()),
    "readout_time": (DET | {"camera"}, ROWS),
    "exposure_time": ({"camera"}, set()),
    "lens": (DET, ROWS),
    "pixel_sigma": (DET | {"camera"}, set()),
    "declared_pixel_sigma": ({"camera"}, set()),
    "gyro_sigma": ({"telemetry.rates"}, set()),
    "reference": ({"reference"}, set()),
}


@pytest.fixture(scope="module")
def ideal_short():
    return simulate(SHORT, seed=4)


@pytest.fixture(scope="module")
def real_short():
    return simulate(SHORT, seed=4, world=REAL)


def test_expected_table_covers_every_source():
    assert set(EXPECTED) == set(SOURCES)


@pytest.mark.parametrize("source", SOURCES)
def test_each_source_alone_changes_only_what_it_names(source, ideal_short):
    world = REAL.only(source)
    if source.startswith("attitude_drift") and source != "attitude_drift_period":
        world = World(**{source: 0.002})                       # off in world_real: switch it on here
    res = simulate(SHORT, seed=4, world=world)
    required, allowed = EXPECTED[source]
    changed = _changed(_outputs(res), _outputs(ideal_short))
    assert required <= changed <= required | allowed


@pytest.mark.parametrize("source", ["mount_error", "attitude_bias_sigma", "lens", "gyro_sigma", "reference",
                                    "velocity_latency", "pixel_sigma"])
def test_switching_one_source_off_leaves_the_others_draws(source, real_short):
    """The real world without one source equals the real world in everything that source
    does not touch (independent random streams per source)."""
    res = simulate(SHORT, seed=4, world=REAL.without(source))
    changed = _changed(_outputs(res), _outputs(real_short))
    required, allowed = EXPECTED[source]
    assert changed and changed <= required | allowed
    a, b = res.truth.calibration, real_short.truth.calibration
    keep = {"mount_error": ("attitude_bias",), "attitude_bias_sigma": ("mount_error",)}.get(
        source, ("mount_error", "attitude_bias"))
    for key in keep + ("landmark_offsets", "time_offset"):
        assert a[key] == b[key]


# --------------------------------------------------------------------------- truth of the constants
def test_rotation_helpers_agree_with_opencv():
    rng = np.random.default_rng(0)
    for angle in (1e-9, 1e-3, 0.5, 3.0):                   # Log returns angles below pi
        w = rng.normal(size=3)
        w *= angle / np.linalg.norm(w)
        R, _ = cv2.Rodrigues(w)
        np.testing.assert_allclose(so3_exp(w), R, atol=1e-12)
        np.testing.assert_allclose(so3_log(R), w, atol=1e-10)


def test_camera_misalignment_identity_on_a_constructed_pose():
    """R_L_B_rep R_bc Exp(m) is the camera's true orientation R_L_B_true R_bc Exp(mu)."""
    rng = np.random.default_rng(1)
    R_true = rot_z(1.1) @ rot_y(0.08) @ rot_x(-0.05)
    beta = np.deg2rad([0.3, -0.2, 0.4])
    mu = np.deg2rad([0.5, 0.3, -0.2])
    for R_bc in (R_BODY_CAMERA_THESIS, so3_exp(rng.normal(size=3))):
        R_rep = R_true @ so3_exp(beta)
        m = effective_misalignment(R_bc, mu, beta)
        np.testing.assert_allclose(R_rep @ R_bc @ so3_exp(m), R_true @ R_bc @ so3_exp(mu), atol=1e-14)
        # not the naive sum: the bias enters through the mounting
        assert np.linalg.norm(m - (mu - beta)) > 1e-4


def test_truth_misalignment_matches_the_simulated_telemetry(tmp_path):
    """From the written telemetry (noise-free) and the truth's m, the camera's orientation
    equals the true body attitude times the true mounting."""
    res = simulate(CLEAN, seed=2, world=REAL.only("mount_error", "attitude_bias_sigma"))
    out = write_simulation(res, tmp_path / "f")
    f = read_flight(out)
    cal = yaml.safe_load((out / "truth.yaml").read_text())["calibration"]
    m = np.asarray(cal["camera_misalignment"])
    tel = f.telemetry
    R_rep = R_L_B_from_autopilot(tel.rpy[:, 0], tel.rpy[:, 1], tel.rpy[:, 2], res.truth.o_la)
    R_true = res.truth.path.state(tel.t).R_L_B
    R_cam_true = R_true @ res.truth.camera.R_body_camera
    np.testing.assert_allclose(R_rep @ f.camera.R_body_camera @ so3_exp(m), R_cam_true, atol=1e-9)
    np.testing.assert_allclose(R_rep, R_true @ so3_exp(np.asarray(cal["attitude_bias"])), atol=1e-9)
    assert np.linalg.norm(cal["mount_error"]) == pytest.approx(REAL.mount_error)
    # camera.yaml keeps the nominal mounting
    np.testing.assert_array_equal(f.camera.R_body_camera, R_BODY_CAMERA_THESIS)


def test_truth_yaml_calibration(tmp_path, real_short):
    out = write_simulation(real_short, tmp_path / "f")
    truth = yaml.safe_load((out / "truth.yaml").read_text())
    cal = truth["calibration"]
    assert tuple(cal) == CALIBRATION_KEYS
    assert cal == real_short.truth.calibration
    assert cal["world"] == "real" and cal["time_offset"] == 0.12 and cal["velocity_latency"] == 0.05
    assert cal["readout_time"] == 0.05 and cal["pixel_sigma"] == REAL.pixel_sigma
    nominal = make_layout(SHORT.layout)
    for lm in truth["landmarks_true"]:
        expect = np.asarray(lm["position"]) - nominal.by_id()[lm["id"]].position
        np.testing.assert_allclose(cal["landmark_offsets"][lm["id"]], expect, atol=1e-15)
    off = np.array(list(cal["landmark_offsets"].values()))
    assert np.all(off[:, 2] == 0) and 0.001 < off[:, :2].std() < 0.008
    f = read_flight(out)
    assert f.meta.time_offset == 0.0                       # the user does not know it
    assert f.landmarks.placement_sigma == pytest.approx(REAL.placement_sigma)
    assert f.camera.readout_time == 0.05 and f.camera.exposure_time == 0.004
    assert f.camera.pixel_sigma == pytest.approx(REAL.declared_pixel_sigma)     # what a calibration would report
    # the true lens differs from camera.yaml's by about the stated sigmas
    dK = np.asarray(truth["camera_true"]["K"]) - f.camera.K
    assert 0 < np.abs(dK[0, 0]) < 5 * REAL.lens.K_sigma[0] and 0 < np.abs(dK[0, 2]) < 5 * REAL.lens.K_sigma[2]


# --------------------------------------------------------------------------- clocks
def test_clock_offset_and_velocity_latency_sample_the_truth_at_the_shifted_time(tmp_path):
    world = REAL.only("time_offset", "velocity_latency")
    res = simulate(CLEAN, seed=0, world=world)
    f = read_flight(write_simulation(res, tmp_path / "f"))
    tr = res.truth
    # a frame stamped t was taken at telemetry time t + 0.12, and flight.yaml says nothing
    np.testing.assert_allclose(f.frames.t + 0.12, tr.t_capture, atol=1e-12)
    assert f.meta.time_offset == 0.0
    # velocity: v_reported(t) = v_true(t - 0.05), here by a central difference of the position
    t = f.telemetry.t - 0.05
    h = 1e-4
    v_L = (tr.path.state(t + h).p_L - tr.path.state(t - h).p_L) / (2 * h)
    np.testing.assert_allclose(f.telemetry.v_ned, l_to_ned(v_L, tr.o_la), atol=1e-6)
    assert np.abs(f.telemetry.v_ned - l_to_ned(tr.path.state(f.telemetry.t).v_L, tr.o_la)).max() > 5e-3
    # attitude on time: the truth at the telemetry's own stamps
    R = R_L_B_from_autopilot(*f.telemetry.rpy.T, tr.o_la)
    np.testing.assert_allclose(R, tr.path.state(f.telemetry.t).R_L_B, atol=1e-9)
    # groundtruth on the camera clock, the true pose at capture
    np.testing.assert_allclose(f.groundtruth.t, f.frames.t)
    np.testing.assert_allclose(quat_to_matrix(f.groundtruth.q_L_B), tr.R_L_B, atol=1e-9)


# --------------------------------------------------------------------------- rolling shutter
@pytest.fixture(scope="module")
def rolling():
    return simulate(CLEAN, seed=0, world=REAL.only("readout_time"))


def test_rolling_shutter_corner_is_the_projection_at_its_own_row_time(rolling):
    tr, det, cam = rolling.truth, rolling.flight.detections, rolling.truth.camera
    H = cam.image_size[1]
    assert len(det.frame) > 20
    worst, shift = 0.0, 0.0
    global_ = simulate(CLEAN, seed=0)
    for j in range(len(det.frame)):
        k, lid = int(det.frame[j]), int(det.landmark_id[j])
        uv = tr.corners_px_true[j]
        t_row = tr.t_capture[k] + 0.05 * uv[:, 1] / H             # spec section 1
        st = tr.path.state(t_row)
        X = tr.landmarks.corners_L(lid)
        for c in range(12):
            X_C = cam.R_body_camera.T @ (st.R_L_B[c].T @ (X[c] - st.p_L[c]))
            px, _ = cv2.projectPoints(X_C.reshape(1, 1, 3), np.zeros(3), np.zeros(3), cam.K, cam.dist)
            worst = max(worst, float(np.abs(px.ravel() - uv[c]).max()))
        g = np.flatnonzero((global_.flight.detections.frame == k) & (global_.flight.detections.landmark_id == lid))
        if len(g):
            shift = max(shift, float(np.abs(global_.truth.corners_px_true[g[0]] - uv).max()))
    assert worst < 1e-6
    assert shift > 3.0                  # premise: the rolling shutter moves corners by pixels
    # PnP on those corners as the real pipeline: p_C carries the distortion (noise-free here)
    err = np.linalg.norm(det.p_C - tr.p_C_true, axis=1)
    assert err.max() > 1e-3


def test_readout_zero_gives_the_global_shutter_corners():
    a = simulate(CLEAN, seed=0, world=World(readout_time=0.0, exposure_time=0.004))
    b = simulate(CLEAN, seed=0)
    np.testing.assert_array_equal(a.truth.corners_px_true, b.truth.corners_px_true)
    np.testing.assert_array_equal(a.flight.detections.p_C, b.flight.detections.p_C)


# --------------------------------------------------------------------------- telemetry extras
def test_attitude_bias_in_the_reported_euler_angles():
    res = simulate(CLEAN, seed=5, world=REAL.only("attitude_bias_sigma"))
    tel, tr = res.flight.telemetry, res.truth
    beta = np.asarray(tr.calibration["attitude_bias"])
    assert np.all(np.abs(beta) < 4 * REAL.attitude_bias_sigma) and np.linalg.norm(beta) > 1e-4
    R = R_L_B_from_autopilot(*tel.rpy.T, tr.o_la)
    np.testing.assert_allclose(R, tr.path.state(tel.t).R_L_B @ so3_exp(beta), atol=1e-10)


def test_attitude_drift_random_walk_and_sinusoid():
    t = np.arange(0.0, 200.0, 0.1)
    from fgloc.sim.world import attitude_error
    walk = attitude_error(World(attitude_drift_sigma=0.001), np.zeros(3), t, np.random.default_rng(0))
    steps = np.diff(walk, axis=0)
    assert steps.std() == pytest.approx(0.001 * np.sqrt(0.1), rel=0.05)
    sine = attitude_error(World(attitude_drift_amplitude=0.002, attitude_drift_period=50.0), np.ones(3) * 0.01, t,
                          np.random.default_rng(0))
    np.testing.assert_allclose(sine.mean(axis=0), 0.01, atol=2e-4)
    np.testing.assert_allclose(sine.max(axis=0) - 0.01, 0.002, atol=1e-5)


def test_body_rates_frd_and_gyro_noise():
    res = simulate(CLEAN, seed=0, world=World(gyro_sigma=0.0))
    tel, path = res.flight.telemetry, res.truth.path
    dt = 1e-3
    R0, R1 = path.state(tel.t - dt).R_L_B, path.state(tel.t + dt).R_L_B
    w_flu = np.stack([so3_log(a.T @ b) for a, b in zip(R0, R1)]) / (2 * dt)
    w_frd = w_flu * np.array([1.0, -1.0, -1.0])               # FLU -> FRD (spec section 1)
    np.testing.assert_allclose(tel.rates_frd, w_frd, atol=1e-5)
    # the snake turns: r (about FRD down) is minus the yaw rate of the heading in L (Z up)
    yaw = np.unwrap(np.arctan2(path.state(tel.t).R_L_B[:, 1, 0], path.state(tel.t).R_L_B[:, 0, 0]))
    dyaw = np.gradient(yaw, tel.t)
    assert np.corrcoef(dyaw, -tel.rates_frd[:, 2])[0, 1] > 0.99
    noisy = simulate(CLEAN, seed=0, world=World(gyro_sigma=0.005)).flight.telemetry
    d = noisy.rates_frd - tel.rates_frd
    np.testing.assert_allclose(d.std(axis=0), 0.005, rtol=0.2)


def test_reference_receiver_file_beside_the_exact_groundtruth(tmp_path):
    res = simulate(THESIS, seed=1, world=REAL.only("reference"))
    out = write_simulation(res, tmp_path / "f")
    ref, gt = read_groundtruth(out / REFERENCE_FILE), read_groundtruth(out / "groundtruth.csv")
    np.testing.assert_array_equal(ref.t, gt.t)
    np.testing.assert_allclose(gt.p_L, res.truth.p_L, atol=1e-12)
    d = ref.p_L - gt.p_L
    np.testing.assert_allclose(d.std(axis=0), REAL.reference.sigma, rtol=0.25)
    ref_cfg = ReferenceNoise(sigma=(0.0, 0.0, 0.0), correlated_sigma=(0.01, 0.01, 0.03), correlation_time=5.0)
    t = np.arange(0.0, 2000.0, 0.2)
    slow = reference_noise(ref_cfg, t, np.random.default_rng(0))
    np.testing.assert_allclose(slow.std(axis=0), ref_cfg.correlated_sigma, rtol=0.15)
    lag1 = np.corrcoef(slow[1:, 0], slow[:-1, 0])[0, 1]
    assert lag1 == pytest.approx(np.exp(-0.2 / 5.0), abs=0.01)


# --------------------------------------------------------------------------- world files
@pytest.mark.parametrize("text, key", [
    ("world:\n  time_ofset: 0.1\n", "time_ofset"),
    ("world:\n  placement_sigma: -0.004\n", "placement_sigma"),
    ("world:\n  lens: {K_sigma: [0.5, 0.5, -1.0, 1.0]}\n", "lens.K_sigma"),
    ("world:\n  reference: {sigma: [0.01, 0.01, 0.03], corelated_sigma: [0, 0, 0]}\n", "corelated_sigma"),
    ("world:\n  readout_time: 0.5\n", "readout_time"),
    ("world:\n  gyro_sigma: nan\n", "gyro_sigma"),
    ("wrld:\n  time_offset: 0.1\n", "wrld"),
])
def test_bad_world_file_is_one_line_naming_file_and_key(text, key, tmp_path, capsys):
    bad = tmp_path / "my_world.yaml"
    bad.write_text(text)
    assert main(["simulate", str(tmp_path / "x"), "--world", str(bad)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and key in err and ("my_world.yaml" in err or "readout_time" in key)
    assert not (tmp_path / "x").exists()


def test_user_world_file_named_after_the_file(tmp_path):
    f = tmp_path / "windy_day.yaml"
    f.write_text("world:\n  time_offset: 0.3\n  readout_time: 0.03\n")
    w = load_world(f)
    assert w.name == "windy_day" and w.time_offset == 0.3 and w.readout_time == 0.03 and w.mount_error == 0.0
    res = simulate(CLEAN, seed=0, world=w)
    assert res.truth.calibration["world"] == "windy_day" and res.truth.calibration["time_offset"] == 0.3


def test_unknown_world_name(capsys):
    with pytest.raises(ConfigError, match="no such"):
        load_world("realistic.yaml")
    assert main(["simulate", "/nonexistent/x", "--world", "marsh"]) == 1
    assert "world_marsh" in capsys.readouterr().err


def test_cli_real_world(tmp_path, capsys):
    out = tmp_path / "real"
    assert main(["simulate", str(out), "--world", "real", "--seed", "4"]) == 0
    assert "world real" in capsys.readouterr().out
    f = read_flight(out)
    assert f.telemetry.rates_frd is not None and f.camera.readout_time == 0.05
    assert (out / REFERENCE_FILE).exists()
    ref = simulate(THESIS, seed=4, world=REAL)
    np.testing.assert_array_equal(f.detections.p_C, ref.flight.detections.p_C)


@pytest.mark.slow
def test_cli_real_world_with_images(tmp_path):
    """--world real --images: the images are rendered through the true camera with the
    rolling shutter; the truth corners equal the simulator's noise-free corners, and the
    noisy corners of detections.csv lie within a few pixel sigmas of them."""
    from fgloc.vision.render import read_truth_corners

    sim = tmp_path / "sim.yaml"
    sim.write_text("simulation:\n  trajectory: {kind: hover, climb_time: 2.0, hover_time: 2.0, "
                   "tail_time: 0.0, accel_time: 0.5, altitude: 2.0, hover_radius: 0.5}\n")
    ren = tmp_path / "render.yaml"
    ren.write_text("render:\n  resolution_scale: 0.25\n  supersample: 2\n")
    out = tmp_path / "out"
    assert main(["simulate", str(out), "--config", str(sim), "--world", "real", "--images",
                 "--render-config", str(ren), "--seed", "1"]) == 0
    f = read_flight(out)
    assert f.camera.readout_time == 0.05 and tuple(f.camera.image_size) == (648, 486)
    truth = read_truth_corners(out / "truth_corners.csv")
    det = f.detections
    assert len(det.frame) > 0
    for j in range(len(det.frame)):
        uv = truth[(int(det.frame[j]), int(det.landmark_id[j]))]
        assert np.abs(det.corners_px[j] - uv).max() < 6 * REAL.pixel_sigma


def test_corner_noise_measurement_pipeline():
    """evaluation/measure_corner_noise.py on two small frames: every board in view is found
    and its corners land well inside the stated pixel_sigma's scale of the truth."""
    import runpy
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "evaluation" / "measure_corner_noise.py"
    measure = runpy.run_path(str(script))["measure"]
    err, found, total = measure("real", n_frames=2, seed=0, scale=0.25, progress=False)
    assert total > 0 and found == total and len(err) == 12 * found
    assert np.sqrt(np.mean(err**2)) < 0.1
