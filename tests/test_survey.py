"""fgloc landmarks layout: the thesis pattern, grids, and surveys in local metres and in
latitude / longitude (with O_LA), against maps built by hand."""
from __future__ import annotations

import numpy as np
import pytest

from fgloc.cli import main
from fgloc.errors import FlightFormatError
from fgloc.flight import Landmark, LandmarkMap, read_landmarks
from fgloc.frames import rot_z
from fgloc.geodesy import WGS84_A, WGS84_E2, R_ENU_ECEF, lla_to_ecef
from fgloc.survey import grid_map, survey_map, thesis_map


def test_thesis_and_grid_maps():
    th = thesis_map()
    assert [lm.id for lm in th.landmarks] == list(range(15))
    np.testing.assert_allclose(th.by_id()[4].position, [0, 2, 0])        # id 2k at (0, k)
    np.testing.assert_allclose(th.by_id()[7].position, [1, 3.5, 0])      # id 2k+1 at (1, k + 0.5)
    g = grid_map(3, 2, 1.5)
    np.testing.assert_allclose([lm.position for lm in g.landmarks],
                               [[0, 0, 0], [1.5, 0, 0], [3, 0, 0], [0, 1.5, 0], [1.5, 1.5, 0], [3, 1.5, 0]])
    with pytest.raises(ValueError, match="at most 16"):
        grid_map(5, 4, 1.0)


def _truth():
    lms = (Landmark(0, np.zeros(3), 0.0), Landmark(3, np.array([1.2, 0.4, 0.02]), 0.7),
           Landmark(5, np.array([-0.3, 2.1, -0.01]), -2.5))
    return LandmarkMap(0.07, (4, 5), 4, lms)


def _survey_rows(points):
    return "".join(f"{lid},{k},{float(a)!r},{float(b)!r},{float(c)!r}\n" for lid, k, (a, b, c) in points)


def test_local_survey_recovers_positions_and_yaws(tmp_path):
    truth = _truth()
    shift = np.array([105.0, -33.0, 2.0])            # a survey frame with another origin
    pts = [(lm.id, k, truth.corners_L(lm.id)[k] + shift) for lm in truth.landmarks for k in (0, 11 if lm.id == 5 else 2)]
    p = tmp_path / "survey.csv"
    p.write_text("id,corner,x,y,z\n" + _survey_rows(pts))
    res = survey_map(p)
    assert res.o_la is None
    for lm, got in zip(truth.landmarks, res.landmarks.landmarks):
        assert got.id == lm.id
        np.testing.assert_allclose(got.position, lm.position, atol=1e-9)
        assert abs(np.angle(np.exp(1j * (got.yaw - lm.yaw)))) < 1e-9
    assert not any("apart" in n for n in res.notes)


def _ecef_to_lla(x):
    """ECEF -> lat, lon, h by fixed-point iteration (written here, independently)."""
    lon = np.arctan2(x[1], x[0])
    p = np.hypot(x[0], x[1])
    lat = np.arctan2(x[2], p * (1 - WGS84_E2))
    for _ in range(20):
        n = WGS84_A / np.sqrt(1 - WGS84_E2 * np.sin(lat) ** 2)
        h = p / np.cos(lat) - n
        lat = np.arctan2(x[2], p * (1 - WGS84_E2 * n / (n + h)))
    return np.array([lat, lon, h])


def test_latlon_survey_gives_o_la(tmp_path):
    truth = _truth()
    o_la = 0.3
    origin = np.array([np.radians(47.3977), np.radians(8.5456), 488.0])
    R = R_ENU_ECEF(origin[0], origin[1])
    rows = []
    for lm in truth.landmarks:
        for k in (0, 9):
            enu = rot_z(o_la) @ truth.corners_L(lm.id)[k]              # spec section 1: v_ENU = Rz(O_LA) v_L
            lla = _ecef_to_lla(lla_to_ecef(origin) + R.T @ enu)
            rows.append((lm.id, k, (np.degrees(lla[0]), np.degrees(lla[1]), lla[2])))
    p = tmp_path / "rtk.csv"
    p.write_text("id,corner,lat,lon,alt\n" + _survey_rows(rows))
    res = survey_map(p)
    assert res.o_la == pytest.approx(o_la, abs=1e-8)
    for lm, got in zip(truth.landmarks, res.landmarks.landmarks):
        np.testing.assert_allclose(got.position, lm.position, atol=2e-6)
        assert abs(np.angle(np.exp(1j * (got.yaw - lm.yaw)))) < 1e-6
    out = tmp_path / "landmarks.yaml"
    assert main(["landmarks", "layout", "--survey", str(p), "--out", str(out)]) == 0
    assert read_landmarks(out).by_id()[3].yaw == pytest.approx(0.7, abs=1e-6)
    assert (tmp_path / "landmarks_layout.pdf").stat().st_size > 1000
    site = read_landmarks(out)                      # spec v3: the site's origin (degrees) and O_LA
    assert site.o_la == pytest.approx(o_la, abs=1e-8)
    lat0, lon0, h0 = rows[0][2]                     # landmark 0's corner 0 is L's origin
    np.testing.assert_allclose(site.origin_lla, [lat0, lon0, h0], atol=1e-9)


def test_bad_surveys_are_named(tmp_path):
    p = tmp_path / "s.csv"
    p.write_text("id,corner,x,y\n0,0,1,2\n")
    with pytest.raises(FlightFormatError, match=r"s.csv:1: expected the header"):
        survey_map(p)
    p.write_text("id,corner,x,y,z\n0,2,1,2,0\n0,5,1,2,0\n")
    with pytest.raises(FlightFormatError, match="landmark 0: corner 0 not surveyed"):
        survey_map(p)
    p.write_text("id,corner,x,y,z\n0,0,0,0,0\n0,2,0.3,0,0\n")            # the board says 0.14 m
    assert any("0.300 m apart" in n for n in survey_map(p).notes)
    p.write_text("id,corner,x,y,z\n0,0,0,0,0\n0,2,abc,0,0\n")
    with pytest.raises(FlightFormatError, match=r"s.csv:3: expected numbers"):
        survey_map(p)


def test_cli_layout_thesis_and_grid(tmp_path, capsys):
    out = tmp_path / "landmarks.yaml"
    assert main(["landmarks", "layout", "--thesis", "--out", str(out), "--page", "A3"]) == 0
    lm = read_landmarks(out)
    assert len(lm.landmarks) == 15 and lm.square_size == 0.07
    np.testing.assert_allclose([l.position for l in lm.landmarks], [l.position for l in thesis_map().landmarks])
    assert main(["landmarks", "layout", "--grid", "3x2", "--out", str(out)]) == 1
    assert "--spacing" in capsys.readouterr().err
    assert main(["landmarks", "layout", "--grid", "3x2", "--spacing", "2", "--out", str(out)]) == 0
    assert read_landmarks(out).by_id()[5].position.tolist() == [4.0, 2.0, 0.0]


def test_layout_sheet_pages(tmp_path):
    from pypdf import PdfReader

    from fgloc.vision.layout_sheet import write_layout_sheet
    for page, (w, h) in {"A4": (595.28, 841.89), "A3": (841.89, 1190.55)}.items():
        pdf = write_layout_sheet(thesis_map(), tmp_path, stem=page, page=page)[1]
        box = PdfReader(pdf).pages[0].mediabox
        assert sorted([float(box.width), float(box.height)]) == pytest.approx([w, h], abs=0.5)
