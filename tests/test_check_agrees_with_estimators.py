"""Property: ``fgloc check`` and the estimators agree on every numeric field of every flight file.

Hypothesis puts an arbitrary number (huge, tiny, negative, zero, NaN, inf, integers, plain
values) into one numeric field of one file of a tiny hand-written flight
(tests/foreign_flight.py, six frames), then runs ``fgloc check``, ``fgloc ukf`` and
``fgloc smooth`` in-process (``--measurement corners`` once, in the premise test: every
example in that mode too would make this test minutes long).  When check passes, both estimators finish without a traceback
(exit 0, or exit 1 with one ``fgloc: error:`` message: an estimator may still refuse a
flight, e.g. one whose only landmarks are now out of view).  When check
fails, it says so in one line naming the file -- and so does every estimator, which reads the
folder through the same validation.
"""
from __future__ import annotations

import math
import os
import shutil

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fgloc.cli import main
from fgloc.flight import read_telemetry
from tests.foreign_flight import write_foreign_flight
from tests.test_hardening_inputs import _set_yaml

#: Examples per field (few: the suite stays fast; set FGLOC_FUZZ_EXAMPLES for a deeper search).
EXAMPLES = int(os.environ.get("FGLOC_FUZZ_EXAMPLES", "3"))

#: Numbers a user (or damage) can put into a field: the pathological ones of the hardening
#: review, the edges of float64, and ordinary values of every sign and size.
SPECIAL = [0.0, -0.0, 1e-300, -1e-300, 5e-324, 1e308, -1e308, 1.7976931348623157e308, math.inf, -math.inf,
           math.nan, 1e10, -1e10, 1e5, 100000, -1, 1, 2, 3, 0.5, 1e-9, 7, 15, 16]
NUMBERS = st.one_of(st.sampled_from(SPECIAL),
                    st.floats(allow_nan=True, allow_infinity=True, width=64),
                    st.floats(-10.0, 10.0),
                    st.integers(-10**6, 10**6))

# (file, field): YAML fields as key paths; CSV fields as column names (a data row is drawn)
YAML_FIELDS = {
    "camera.yaml": [("K", 0, 0), ("K", 1, 1), ("K", 0, 2), ("K", 1, 2), ("K", 0, 1), ("dist", 0), ("dist", 4),
                    ("t_body_camera", 0), ("t_body_camera", 2), ("pixel_sigma",), ("image_size", 0),
                    ("image_size", 1), ("readout_time",), ("exposure_time",), ("R_body_camera", 0, 1)],
    "landmarks.yaml": [("square_size",), ("squares", 0), ("squares", 1), ("id_bits",), ("placement_sigma",),
                       ("landmarks", 0, "position", 0), ("landmarks", 1, "position", 2), ("landmarks", 0, "yaw"),
                       ("landmarks", 2, "id")],
    "flight.yaml": [("time_offset",), ("time_origin_unix",)],
}
CSV_FIELDS = {
    "telemetry.csv": ["t", "roll", "pitch", "yaw", "vn", "ve", "vd", "heading", "p", "r"],
    "frames.csv": ["frame", "t"],
    "detections.csv": ["frame", "t", "landmark_id", "x_c", "y_c", "z_c", "u0", "v5", "u11"],
    "groundtruth.csv": ["t", "x", "y", "z", "qx", "qw"],
}
FIELDS = [(f, k) for f, ks in YAML_FIELDS.items() for k in ks] + [(f, c) for f, cs in CSV_FIELDS.items() for c in cs]


@pytest.fixture(scope="module")
def tiny_flight(tmp_path_factory):
    root = tmp_path_factory.mktemp("tiny") / "flight"
    write_foreign_flight(root, n_frames=6)
    tel = root / "telemetry.csv"                     # with the v2 body-rate columns p, q, r
    lines = tel.read_bytes().decode().replace("\r\n", "\n").strip().split("\n")
    tel.write_text("\n".join([lines[0] + ",p,q,r"] + [line + ",0.01,-0.02,0.005" for line in lines[1:]]) + "\n")
    return root


def _number_text(x) -> str:
    if isinstance(x, float) and math.isnan(x):
        return "nan"
    if isinstance(x, float) and math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return repr(x)


def _set_csv(path, column, row, value):
    lines = path.read_bytes().decode().replace("\r\n", "\n").split("\n")
    head = lines[0].split(",")
    data_lines = [i for i, line in enumerate(lines) if i > 0 and line.strip()]
    i = data_lines[row % len(data_lines)]
    cells = lines[i].split(",")
    cells[head.index(column)] = _number_text(value)
    lines[i] = ",".join(cells)
    path.write_text("\n".join(lines))


def _run(argv, capsys):
    code = main(argv)              # any exception other than the CLI's own handling fails the test
    err = capsys.readouterr().err.strip().splitlines()
    return code, err


def _one_line(code, err, argv):
    assert code == 1, argv
    assert len([e for e in err if e.startswith("fgloc: error: ")]) == 1 and err[-1].startswith("fgloc: error: "), err
    assert "Traceback" not in "\n".join(err)


def _no_traceback(code, err, argv):
    """An estimator refusing a flight check accepted: exit 1 with one error message (its text
    may quote a library's own multi-line message), never a traceback."""
    assert code == 1, argv
    assert len([e for e in err if e.startswith("fgloc: error: ")]) == 1, err
    assert "Traceback" not in "\n".join(err)


def test_premise_the_tiny_flight_is_estimated(tiny_flight, tmp_path, capsys):
    root = tmp_path / "flight"
    shutil.copytree(tiny_flight, root)
    assert _run(["check", str(root)], capsys)[0] == 0
    assert _run(["ukf", str(root), "--no-progress", "--no-plots"], capsys)[0] == 0
    assert _run(["smooth", str(root), "--no-progress", "--no-plots"], capsys)[0] == 0
    assert _run(["smooth", str(root), "--no-progress", "--no-plots", "--measurement", "corners"], capsys)[0] == 0
    assert read_telemetry(root / "telemetry.csv").rates_frd is not None


@pytest.mark.parametrize("name,field", FIELDS, ids=[f"{f}:{k}" for f, k in FIELDS])
def test_check_and_estimators_agree(tiny_flight, tmp_path_factory, capsys, name, field):
    @settings(max_examples=EXAMPLES, deadline=None, database=None, derandomize=True,
              suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
    @given(value=NUMBERS, row=st.integers(0, 50))
    def prop(value, row):
        root = tmp_path_factory.mktemp("case") / "flight"
        shutil.copytree(tiny_flight, root)
        path = root / name
        if name.endswith(".yaml"):
            _set_yaml(path, field, value)
        else:
            _set_csv(path, field, row, value)
        code, err = _run(["check", str(root)], capsys)
        if code != 0:
            _one_line(code, err, "check")
            assert str(root) in err[-1], err[-1]          # names the file (or the cross-checked one)
        for argv in (["ukf", str(root), "--no-progress", "--no-plots"],
                     ["smooth", str(root), "--no-progress", "--no-plots"]):
            c, e = _run(argv, capsys)
            if code != 0:
                _one_line(c, e, argv)          # the same validation: the same refusal
            elif c != 0:
                _no_traceback(c, e, argv)      # accepted by check: no traceback

    prop()


def test_a_landmark_above_the_camera_in_corners_mode(tiny_flight, tmp_path, capsys):
    """Found by the property test: landmark 1 placed 7 m up (above the 2.5 m flight) is a valid
    landmarks.yaml, and a plausible one (a landmark on a roof); its detections then put it
    behind the camera during optimisation."""
    root = tmp_path / "flight"
    shutil.copytree(tiny_flight, root)
    _set_yaml(root / "landmarks.yaml", ("landmarks", 1, "position", 2), 7)
    assert _run(["check", str(root)], capsys)[0] == 0
    c, e = _run(["smooth", str(root), "--no-progress", "--no-plots", "--measurement", "corners"], capsys)
    if c != 0:
        _no_traceback(c, e, "smooth --measurement corners")
