"""Simulator config: shipped YAML = dataclass defaults, strict keys, range checks."""
from __future__ import annotations

import numpy as np
import pytest
import yaml

from fgloc.config import config_path
from fgloc.errors import ConfigError
from fgloc.config import from_mapping
from fgloc.models import MeasurementNoise, ProcessNoise
from fgloc.sim import SimConfig, load_sim_config


def test_shipped_config_equals_defaults():
    assert load_sim_config() == SimConfig()
    assert load_sim_config(config_path("thesis_sim.yaml")) == SimConfig()


def test_thesis_values():
    cfg = SimConfig()
    assert cfg.frame_rate == 5.0
    assert cfg.layout.n_landmarks == 15 and cfg.trajectory.altitude == 3.0
    # Raspicam: 3.6 mm / 1.4 um = 2571.4 px, 2592 x 1944, principal point at the centre
    assert cfg.camera.f_px == pytest.approx(3.6e-3 / 1.4e-6)
    np.testing.assert_allclose(cfg.camera.K, [[2571.428571, 0, 1296.0], [0, 2571.428571, 972.0], [0, 0, 1]], atol=1e-6)
    # horizontal / vertical field of view 53 / 41 deg (thesis 3.3.3)
    fov = 2 * np.degrees(np.arctan(np.array(cfg.camera.image_size) / 2 / cfg.camera.f_px))
    np.testing.assert_allclose(fov, [53.5, 41.4], atol=0.1)


def test_ukf_noise_section_matches_models_dataclasses():
    data = yaml.safe_load(config_path("thesis_sim.yaml").read_text())
    ukf = data["ukf"]
    proc = from_mapping(ProcessNoise, {k: ukf["process"][k] for k in ("velocity_sigma", "attitude_sigma", "o_la_sigma")})
    meas = from_mapping(MeasurementNoise, {k: ukf["measurement"][k] for k in ("range_c", "azimuth_sigma", "elevation_sigma")})
    assert meas.range_c == 1.5e-8
    cfg = SimConfig()
    # the filter assumes the noise the simulator adds (thesis 6.4): velocity per axis, and the
    # telemetry's (roll, pitch, yaw) reordered to the state's (yaw, pitch, roll)
    assert proc.velocity_sigma == cfg.telemetry.velocity_sigma
    assert proc.attitude_sigma == tuple(reversed(cfg.telemetry.attitude_sigma))


def test_unknown_key_named(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text("simulation:\n  trajectory:\n    altitud: 3.0\n")
    with pytest.raises(ConfigError, match=r"simulation\.trajectory: unknown key 'altitud'"):
        load_sim_config(p)


@pytest.mark.parametrize("text, key", [
    ("frame_rate: 0", "frame_rate"),
    ("detection: {pixel_sigma: -1}", "detection.pixel_sigma"),
    ("layout: {n_landmarks: 17}", "layout.n_landmarks"),
    ("layout: {kind: file}", "layout.path"),
    ("trajectory: {kind: spiral}", "trajectory.kind"),
    ("camera: {dist: [0, 0, 0]}", "camera.dist"),
])
def test_bad_values_named(tmp_path, text, key):
    p = tmp_path / "c.yaml"
    p.write_text("simulation:\n  " + text + "\n")
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        load_sim_config(p)


def test_replace_nested():
    cfg = SimConfig().replace(detection__pixel_sigma=0.0, o_la=1.0)
    assert cfg.detection.pixel_sigma == 0.0 and cfg.o_la == 1.0
    assert cfg.layout == SimConfig().layout


def test_file_layout_path_relative_to_config(tmp_path):
    from fgloc.flight import Landmark, LandmarkMap, write_landmarks
    from fgloc.sim.layouts import make_layout

    lm = LandmarkMap(square_size=0.07, squares=(4, 5), id_bits=4,
                     landmarks=(Landmark(0, np.zeros(3)), Landmark(3, np.array([0.5, 1.0, 0.0]), 0.2)))
    write_landmarks(lm, tmp_path / "maps" / "mine.yaml")
    p = tmp_path / "c.yaml"
    p.write_text("simulation:\n  layout: {kind: file, path: maps/mine.yaml}\n")
    cfg = load_sim_config(p)
    got = make_layout(cfg.layout)
    assert [m.id for m in got.landmarks] == [0, 3]
    np.testing.assert_allclose(got.by_id()[3].position, [0.5, 1.0, 0.0])
    assert got.by_id()[3].yaw == pytest.approx(0.2)
    assert got.placement_sigma is None
    # a simulated placement error is declared by the map, as for the built-in layouts
    perturbed = make_layout(cfg.replace(layout__placement_error_sigma=0.003).layout)
    assert perturbed.placement_sigma == 0.003
    np.testing.assert_array_equal(perturbed.by_id()[3].position, got.by_id()[3].position)
