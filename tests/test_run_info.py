"""RunInfo: the one typed record both estimators put beside their trajectory, and the
summary.json keys it becomes."""
from __future__ import annotations

import json

import pytest

from fgloc.flight import read_flight, write_estimator_outputs
from fgloc.trajectory import RUN_INFO_KEYS, RunInfo
from tests.foreign_flight import write_foreign_flight


def test_shared_keys_are_fields_the_rest_extras():
    info = RunInfo.from_mapping({"unknown_id_detections": 2, "unknown_ids": [99], "warnings": [], "updates": 7})
    assert info.unknown_id_detections == 2 and info.unknown_ids == [99] and info.warnings == []
    assert info.extras == {"updates": 7} and info.calibration is None
    assert info["updates"] == 7 and info["unknown_ids"] == [99] and info.get("calibration") is None
    assert "calibration" not in info and "updates" in info
    assert info.as_summary() == {"unknown_id_detections": 2, "unknown_ids": [99], "warnings": [], "updates": 7}
    assert dict(info) == info.as_summary() and info == info.as_summary()
    assert RunInfo.from_mapping(info.as_summary()) == info
    assert set(RUN_INFO_KEYS) == {"unknown_id_detections", "unknown_ids", "repeated_id_detections", "init_o_la",
                                  "warnings", "calibration"}


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    root = tmp_path_factory.mktemp("run_info") / "flight"
    write_foreign_flight(root, n_frames=12)
    return read_flight(root)


def _ukf(flight):
    from ukf_baseline import load_ukf_config, run_ukf
    return run_ukf(flight, load_ukf_config(), progress=False)


def _smoother(flight):
    from fgloc.graph import load_smoother_config, smooth
    return smooth(flight, load_smoother_config(), mode="batch", progress=False)


@pytest.mark.parametrize("estimate", [_ukf, _smoother], ids=["ukf", "smoother"])
def test_both_estimators_fill_the_shared_fields(flight, estimate, tmp_path):
    tr = estimate(flight)
    assert isinstance(tr.info, RunInfo)
    for name in ("unknown_id_detections", "unknown_ids", "repeated_id_detections", "init_o_la", "warnings"):
        assert getattr(tr.info, name) is not None, name
    write_estimator_outputs(tr, tmp_path)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["unknown_id_detections"] == tr.info.unknown_id_detections
    assert summary["repeated_id_detections"] == tr.info.repeated_id_detections
    assert set(tr.info.extras) <= set(summary)
