"""fgloc plan takes the flight's camera.yaml when it lies beside the landmarks.yaml."""
from __future__ import annotations

from dataclasses import replace

from fgloc.flight import write_camera, write_landmarks
from fgloc.plan import plan_camera, thesis_camera
from fgloc.survey import thesis_map


def test_plan_uses_the_flights_camera_beside_the_map(tmp_path):
    lm = write_landmarks(thesis_map(), tmp_path / "landmarks.yaml")
    cam, src = plan_camera(lm)
    assert src == "the thesis camera"
    wide = replace(thesis_camera(), K=thesis_camera().K * [[0.5], [0.5], [1.0]])
    write_camera(wide, tmp_path / "camera.yaml")
    cam, src = plan_camera(lm)
    assert src.endswith("camera.yaml") and cam.K[0, 0] == wide.K[0, 0]
    other = write_camera(thesis_camera(), tmp_path / "other.yaml")
    assert plan_camera(lm, other)[0].K[0, 0] == thesis_camera().K[0, 0]
