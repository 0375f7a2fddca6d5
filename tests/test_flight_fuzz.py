"""Property tests: the flight readers, fed mutated valid files (line drops, duplications,
swaps, cell edits, byte flips, truncation, insertions) and random bytes, either read the
file or raise FlightFormatError naming the file -- never any other exception."""
from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fgloc import flight as fl
from fgloc.cli.check import describe_flight
from fgloc.errors import FlightFormatError
from fgloc.trajectory import Trajectory
from tests.foreign_flight import write_foreign_flight
from tests.test_flight_roundtrip import make_flight

READERS = {
    "camera.yaml": fl.read_camera,
    "landmarks.yaml": fl.read_landmarks,
    "flight.yaml": fl.read_flight_meta,
    "telemetry.csv": fl.read_telemetry,
    "frames.csv": fl.read_frames,
    "detections.csv": fl.read_detections,
    "groundtruth.csv": fl.read_groundtruth,
    "trajectory.csv": fl.read_trajectory_csv,
    "trajectory.tum": fl.read_tum,
    "summary.json": fl.read_summary,
}

#: Cell / token replacements that break files in the ways users do.
NASTY = ["", " ", "nan", "NaN", "-inf", "inf", "1e400", "-1e400", "9" * 400, "9" * 5000, "abc", "1,2", "0x1F",
         "1_000", "\"", "'", "-", ".", "e5", "1e", "--1", "0", "-1", "-0.0", "1.5", "3.0", "null", "[", "]", "{",
         "}", ":", "- x", "&a", "*a", "!!python/object:os.system", "2001-02-30", "\x00", "\t", "\r", "é", "#",
         "true", "[1, 2]", "[[1,2,3],[4,5,6]]", "{a: 1}", "1.0e-05", "&a [*a]", "? x"]


def _valid_files() -> dict[str, bytes]:
    tmp = Path(tempfile.mkdtemp(prefix="h1fuzz"))
    try:
        f = make_flight(tmp / "own")
        fl.write_flight(f, tmp / "own")
        write_foreign_flight(tmp / "foreign", n_frames=4)
        n = 4
        tr = Trajectory(t=np.arange(n) * 0.2, p_L=np.ones((n, 3)), R_L_B=np.tile(np.eye(3), (n, 1, 1)),
                        position_cov=np.tile(np.eye(3) * 1e-4, (n, 1, 1)), attitude_sigma=np.full((n, 3), np.nan),
                        o_la=0.1, o_la_sigma=0.01, landmarks_in_view=np.arange(n), estimator="ukf")
        fl.write_estimator_outputs(tr, tmp / "out", {})
        out = {}
        for name in READERS:
            for src in ("own", "foreign", "out"):
                p = tmp / src / name
                if p.exists():
                    out[f"{src}/{name}"] = p.read_bytes()
        return out
    finally:
        shutil.rmtree(tmp)


VALID = _valid_files()
KEYS = sorted(VALID)


@st.composite
def mutated(draw):
    key = draw(st.sampled_from(KEYS))
    data = VALID[key]
    for _ in range(draw(st.integers(1, 3))):
        lines = data.split(b"\n")
        op = draw(st.sampled_from(["drop", "dup", "swap", "cell", "token", "flip", "truncate", "insert"]))
        i = draw(st.integers(0, max(len(lines) - 1, 0)))
        if op == "drop" and len(lines) > 1:
            del lines[i]
        elif op == "dup":
            lines.insert(i, lines[i])
        elif op == "swap" and len(lines) > 1:
            j = draw(st.integers(0, len(lines) - 1))
            lines[i], lines[j] = lines[j], lines[i]
        elif op == "cell":
            cells = lines[i].split(b",")
            j = draw(st.integers(0, len(cells) - 1))
            cells[j] = draw(st.sampled_from(NASTY) | st.text(max_size=8)).encode("utf-8")
            lines[i] = b",".join(cells)
        elif op == "token":        # YAML / TUM / JSON: replace one whitespace- or bracket-delimited token
            import re
            toks = list(re.finditer(rb"[^\s,\[\]{}:]+", lines[i]))
            if toks:
                m = toks[draw(st.integers(0, len(toks) - 1))]
                new = draw(st.sampled_from(NASTY)).encode("utf-8")
                lines[i] = lines[i][:m.start()] + new + lines[i][m.end():]
        data = b"\n".join(lines)
        if op == "flip" and data:
            k = draw(st.integers(0, len(data) - 1))
            data = data[:k] + bytes([data[k] ^ draw(st.integers(1, 255))]) + data[k + 1:]
        elif op == "truncate":
            data = data[:draw(st.integers(0, len(data)))]
        elif op == "insert":
            k = draw(st.integers(0, len(data)))
            data = data[:k] + draw(st.binary(min_size=1, max_size=6)) + data[k:]
    return key, data


def _read(name, data):
    with tempfile.TemporaryDirectory(prefix="h1fuzz") as d:
        path = Path(d) / name
        path.write_bytes(data)
        try:
            READERS[name](path)
        except FlightFormatError as exc:
            assert str(path) in str(exc), f"message does not name the file: {exc}"


FUZZ = settings(deadline=None, max_examples=300, suppress_health_check=[HealthCheck.too_slow])


@FUZZ
@given(case=mutated())
def test_mutated_files_raise_only_flight_format_error(case):
    key, data = case
    _read(key.split("/")[1], data)


@settings(deadline=None, max_examples=100)
@given(name=st.sampled_from(sorted(READERS)), data=st.binary(max_size=600))
def test_random_bytes_raise_only_flight_format_error(name, data):
    _read(name, data)


@settings(deadline=None, max_examples=60)
@given(name=st.sampled_from(sorted(READERS)),
       text=st.text(alphabet=st.sampled_from(list("0123456789.,-e:[]{} \n\r#\"'ab\t")), max_size=200))
def test_random_text_raise_only_flight_format_error(name, text):
    _read(name, text.encode("utf-8"))


@settings(deadline=None, max_examples=60, suppress_health_check=[HealthCheck.too_slow])
@given(case=mutated())
def test_read_flight_with_one_mutated_file(case):
    """A whole folder with one file mutated: read_flight (and the check summary) either
    succeed or raise FlightFormatError."""
    key, data = case
    src, name = key.split("/")
    if name not in ("camera.yaml", "landmarks.yaml", "flight.yaml", "telemetry.csv", "frames.csv",
                    "detections.csv", "groundtruth.csv"):
        return
    with tempfile.TemporaryDirectory(prefix="h1fuzz") as d:
        root = Path(d)
        for k, v in VALID.items():
            if k.startswith(src + "/"):
                (root / k.split("/")[1]).write_bytes(v)
        (root / name).write_bytes(data)
        try:
            f = fl.read_flight(root)
        except FlightFormatError:
            return
        assert describe_flight(f)


@pytest.mark.parametrize("data", [b"", b"\n\n", b"# only a comment\n", b"\xef\xbb\xbf", b"\xff\xfe\x00",
                                  b"- 1\n- 2\n", b"42", b"a: [1\n", b"[" * 1500, b"&a [*a]", b"\x00" * 10])
@pytest.mark.parametrize("name", sorted(READERS))
def test_degenerate_files(name, data):
    with tempfile.TemporaryDirectory(prefix="h1fuzz") as d:
        path = Path(d) / name
        path.write_bytes(data)
        if name == "flight.yaml" and data in (b"", b"\n\n", b"# only a comment\n", b"\xef\xbb\xbf"):
            assert fl.read_flight_meta(path) == fl.FlightMeta()     # every key is optional
            return
        with pytest.raises(FlightFormatError, match=path.name):
            READERS[name](path)
