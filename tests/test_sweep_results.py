"""The resumable results log: torn final lines, duplicates, corrupt lines."""
from __future__ import annotations

import json

import pytest

from fgloc.sweep.results import ResultsError, ResultsLog


def _row(k, v=1.0):
    return {"key": k, "estimator": "ukf", "rmse_3d": v}


def test_append_and_reload(tmp_path):
    log = ResultsLog(tmp_path / "results.jsonl").load()
    log.append(_row("a", 0.1))
    log.append(_row("b", float("nan")))      # NaN stored as null, still valid JSON
    log.append(_row("a", 0.2))               # same key: not written twice
    again = ResultsLog(tmp_path / "results.jsonl").load()
    assert again.keys == {"a", "b"} and again.rows["a"]["rmse_3d"] == 0.1 and again.rows["b"]["rmse_3d"] is None
    assert len((tmp_path / "results.jsonl").read_text().splitlines()) == 2


def test_torn_final_line_is_dropped_and_repaired(tmp_path):
    p = tmp_path / "results.jsonl"
    p.write_text(json.dumps(_row("a")) + "\n" + json.dumps(_row("b"))[:17])   # killed mid-write
    log = ResultsLog(p).load()
    assert log.keys == {"a"} and log.repaired
    log.append(_row("b"))
    assert [json.loads(s)["key"] for s in p.read_text().splitlines()] == ["a", "b"]


def test_duplicate_rows_count_once(tmp_path):
    p = tmp_path / "results.jsonl"
    p.write_text("".join(json.dumps(_row(k, v)) + "\n" for k, v in (("a", 1.0), ("b", 2.0), ("a", 3.0))))
    log = ResultsLog(p).load()
    assert log.keys == {"a", "b"} and log.duplicates == 1 and log.rows["a"]["rmse_3d"] == 1.0
    assert [r["key"] for r in log.ordered(["b", "x", "a"])] == ["b", "a"]


def test_corrupt_middle_line_names_the_line(tmp_path):
    p = tmp_path / "results.jsonl"
    p.write_text(json.dumps(_row("a")) + "\n{oops\n" + json.dumps(_row("b")) + "\n")
    with pytest.raises(ResultsError, match=r"results.jsonl: line 2: not a results row"):
        ResultsLog(p).load()
