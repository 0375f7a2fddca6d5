"""fgloc.measurements: detections grouped per frame (body vectors, RAE) and frame times,
against hand-made rows (frames out of order, an unknown landmark id, no frames.csv)."""
import numpy as np

from fgloc import flight as fl
from fgloc.measurements import frame_times, group_by_frame

# the thesis mounting R_body_camera = [[0,1,0],[1,0,0],[0,0,-1]]: v_B = (y_C, x_C, -z_C)
CAMERA = fl.Camera(image_size=(640, 480), K=np.array([[500.0, 0, 320], [0, 500, 240], [0, 0, 1]]),
                   dist=np.zeros(5), R_body_camera=np.array([[0.0, 1, 0], [1, 0, 0], [0, 0, -1]]),
                   t_body_camera=np.array([0.0, 0.0, 0.1]))


def _detections():
    p_C = np.array([[0.1, 0.2, 2.0], [0.0, 0.0, 1.0], [-0.3, 0.4, 3.0], [0.5, -0.5, 2.5], [0.0, 1.0, 1.5]])
    return fl.Detections(frame=np.array([5, 3, 5, 3, 9]), t=np.array([0.5, 0.3, 0.5, 0.3, 0.9]),
                         landmark_id=np.array([2, 4, 7, 2, 4]), p_C=p_C,
                         corners_px=np.arange(5 * 12 * 2, dtype=float).reshape(5, 12, 2))


def test_rows_grouped_per_frame_in_order_with_unknown_ids_left_out():
    det = _detections()
    groups, unknown = group_by_frame(det, CAMERA, known_ids={2, 4})
    assert list(groups) == [3, 5, 9] and unknown.tolist() == [2]          # landmark 7 is unknown
    assert groups[3].rows.tolist() == [1, 3] and groups[5].rows.tolist() == [0] and groups[9].rows.tolist() == [4]
    assert groups[3].landmark_id.tolist() == [4, 2] and groups[3].t == 0.3 and groups[3].frame == 3
    # by hand: v_B = (y_C, x_C, -z_C) + (0, 0, 0.1)
    np.testing.assert_allclose(groups[3].v_B, [[0.0, 0.0, -0.9], [-0.5, 0.5, -2.4]], atol=1e-15)
    r = np.sqrt(0.5**2 + 0.5**2 + 2.4**2)
    # range, azimuth atan2(y_B, -z_B), elevation atan2(-x_B, hypot(y_B, z_B)) (fgloc.models)
    np.testing.assert_allclose(groups[3].rae[1], [r, np.arctan2(0.5, 2.4), np.arctan2(0.5, np.hypot(0.5, 2.4))])
    np.testing.assert_allclose(groups[3].rae[0], [0.9, 0.0, 0.0], atol=1e-15)           # straight below
    np.testing.assert_array_equal(groups[9].corners_px, det.corners_px[[4]])


def test_all_ids_known_and_none_known():
    det = _detections()
    groups, unknown = group_by_frame(det, CAMERA)
    assert {f: g.rows.tolist() for f, g in groups.items()} == {3: [1, 3], 5: [0, 2], 9: [4]} and len(unknown) == 0
    groups, unknown = group_by_frame(det, CAMERA, known_ids=set())
    assert groups == {} and unknown.tolist() == [0, 1, 2, 3, 4]
    assert group_by_frame(None, CAMERA)[0] == {}


def test_frame_times_from_detections_when_there_is_no_frames_csv():
    flight = fl.Flight(root=None, camera=CAMERA, landmarks=None, telemetry=None, detections=_detections())
    frames, t = frame_times(flight)
    assert frames.tolist() == [3, 5, 9] and t.tolist() == [0.3, 0.5, 0.9]
