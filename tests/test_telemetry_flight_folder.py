"""A flight folder whose telemetry is a tlog: read by
read_flight and used by the estimators exactly like the CSV it was made from."""
from __future__ import annotations

import shutil

import numpy as np
import pytest

from fgloc.cli import main
from fgloc.flight import read_flight, read_telemetry, read_trajectory_csv
from fgloc.telemetry import write_tlog
from tests.foreign_flight import write_foreign_flight


@pytest.fixture(scope="module")
def flights(tmp_path_factory):
    root = tmp_path_factory.mktemp("tlog_flight")
    csv_flight = root / "csv"
    write_foreign_flight(csv_flight, n_frames=12)
    tlog_flight = root / "tlog"
    shutil.copytree(csv_flight, tlog_flight)
    tel = read_telemetry(tlog_flight / "telemetry.csv")
    write_tlog(tel, tlog_flight / "telemetry.tlog", unix_offset=1.7e9)
    (tlog_flight / "telemetry.csv").unlink()
    return csv_flight, tlog_flight, tel


def test_read_flight_takes_the_tlog(flights):
    _, tlog_flight, tel = flights
    f = read_flight(tlog_flight)
    assert f.telemetry.source == "telemetry.tlog"
    np.testing.assert_allclose(f.telemetry.t, tel.t, atol=5e-4)            # whole ms in MAVLink
    np.testing.assert_allclose(f.telemetry.v_ned, tel.v_ned, atol=1e-6)    # float32
    d = np.angle(np.exp(1j * (f.telemetry.rpy - tel.rpy)))
    assert np.max(np.abs(d)) < 1e-6


@pytest.mark.parametrize("command", ["ukf", "smooth"])
def test_estimator_on_a_tlog_flight_matches_the_csv_flight(flights, tmp_path, command):
    csv_flight, tlog_flight, _ = flights
    extra = ["--no-plots"] if command == "ukf" else []
    for name, folder in (("csv", csv_flight), ("tlog", tlog_flight)):
        assert main([command, str(folder), "--out", str(tmp_path / name)] + extra) == 0
    a = read_trajectory_csv(tmp_path / "csv" / "trajectory.csv")
    b = read_trajectory_csv(tmp_path / "tlog" / "trajectory.csv")
    np.testing.assert_array_equal(a.t, b.t)
    # the only difference is MAVLink's float32 rounding of the telemetry (this flight's
    # telemetry times are whole milliseconds and its velocity is constant)
    assert np.max(np.abs(a.p_L - b.p_L)) < 1e-5
