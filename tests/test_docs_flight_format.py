"""docs/flight-format.md documents every key the YAML readers accept and every column the
CSV readers and writers name (the key lists are the readers' own)."""
from __future__ import annotations

from pathlib import Path

import pytest

from fgloc.antenna import files as antenna_files
from fgloc.flight import files as flight_files
from fgloc.flight.outputs import TRAJECTORY_COLUMNS, TRAJECTORY_EXTRA_COLUMNS

DOC = (Path(__file__).resolve().parents[1] / "docs" / "flight-format.md").read_text(encoding="utf-8")


@pytest.mark.parametrize("keys", [flight_files.CAMERA_KEYS, flight_files.LANDMARKS_KEYS, flight_files.LANDMARK_KEYS,
                                  flight_files.META_KEYS, tuple(flight_files.DEFAULT_FILES),
                                  antenna_files.ANTENNA_KEYS, antenna_files.AUT_KEYS, antenna_files.SOURCE_KEYS],
                         ids=["camera", "landmarks", "landmark", "flight", "files", "antenna", "aut", "source"])
def test_every_yaml_key_is_documented(keys):
    missing = [k for k in keys if f"`{k}`" not in DOC and f"{{{k}," not in DOC and f" {k}," not in DOC]
    assert not missing, f"docs/flight-format.md does not document {missing}"


def test_every_column_is_documented():
    cols = (flight_files.TELEMETRY_COLUMNS + flight_files.FRAMES_COLUMNS + flight_files.DETECTIONS_COLUMNS
            + flight_files.GROUNDTRUTH_COLUMNS + flight_files.QUAT_COLUMNS + flight_files.LLA_COLUMNS
            + flight_files.RATE_COLUMNS + TRAJECTORY_COLUMNS + TRAJECTORY_EXTRA_COLUMNS
            + antenna_files.SAMPLE_TIME_COLUMNS + antenna_files.SOURCE_COLUMNS)
    missing = sorted({c for c in cols if c not in DOC})
    assert not missing, missing
