"""``fgloc smooth`` end to end on a flight written by another tool (tests/foreign_flight.py),
and the smoother's config file."""
from __future__ import annotations

import json

import numpy as np
import pytest

from fgloc.cli import main
from fgloc.errors import ConfigError
from fgloc.flight import read_trajectory_csv, read_tum
from fgloc.graph import SmootherConfig, load_smoother_config
from tests.foreign_flight import write_foreign_flight


@pytest.fixture(scope="module")
def foreign(tmp_path_factory):
    root = tmp_path_factory.mktemp("foreign") / "flight"
    truth = write_foreign_flight(root, n_frames=25)
    return root, truth


@pytest.mark.parametrize("args,name", [([], "smoother-batch"),
                                       (["--mode", "fixed-lag", "--lag", "1.0"], "smoother-fixed-lag"),
                                       (["--measurement", "corners"], "smoother-batch")])
def test_fgloc_smooth_on_a_foreign_flight(foreign, tmp_path, capsys, args, name):
    root, truth = foreign
    out = tmp_path / "out"
    assert main(["smooth", str(root), "--out", str(out), "--no-progress", "--no-plots"] + args) == 0
    text = capsys.readouterr().out
    assert f"{name}: 25 frames (25 with landmarks)" in text
    assert "O_LA = 0.30000" in text and "down-weighted" in text and "X-error" in text
    tr = read_trajectory_csv(out / "trajectory.csv")
    t, p, q = read_tum(out / "trajectory.tum")
    np.testing.assert_allclose(tr.t, truth["t"])
    np.testing.assert_allclose(p, truth["p_L"], atol=1e-5)       # the folder is noise-free
    summary = json.loads((out / "summary.json").read_text())
    assert summary["estimator"] == name
    assert summary["landmark_alignment_angle"] == pytest.approx(truth["o_la"], abs=1e-6)
    assert summary["frames_with_landmarks"] == 25
    assert summary["accuracy"]["x_cm"] < 1e-3


def test_fgloc_smooth_default_output_folder_and_plots(foreign, capsys):
    root, _ = foreign
    assert main(["smooth", str(root), "--no-progress"]) == 0
    out = root / "out" / "smoother-batch"
    assert (out / "trajectory.tum").is_file() and (out / "xy.png").is_file()


def test_fgloc_smooth_bad_input_is_one_line(tmp_path, capsys):
    import yaml
    root = tmp_path / "flight"
    write_foreign_flight(root, n_frames=10)
    lines = (root / "detections.csv").read_text().splitlines()
    col = lines[0].split(",").index("landmark_id")
    seen = {int(float(line.split(",")[col])) for line in lines[1:] if line.strip()}
    lm = yaml.safe_load((root / "landmarks.yaml").read_text())
    lm["landmarks"] = [d for d in lm["landmarks"] if d["id"] not in seen]     # every detection unknown
    (root / "landmarks.yaml").write_text(yaml.safe_dump(lm))
    assert main(["smooth", str(root), "--no-progress"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no landmark was seen" in err[0] and str(sorted(seen)) in err[0]
    assert main(["smooth", str(root), "--lag", "-1", "--mode", "fixed-lag"]) == 1
    assert "--lag: expected a positive number" in capsys.readouterr().err
    assert main(["smooth", str(root), "--config", str(tmp_path / "missing.yaml")]) == 1
    assert "missing.yaml" in capsys.readouterr().err


def test_shipped_config_equals_the_defaults(tmp_path):
    assert load_smoother_config() == SmootherConfig()
    bad = tmp_path / "s.yaml"
    bad.write_text("smoother:\n  robust:\n    kernal: huber\n")
    with pytest.raises(ConfigError, match=r"s.yaml: smoother.robust: unknown key 'kernal'"):
        load_smoother_config(bad)
    bad.write_text("smoother:\n  fixed_lag:\n    lag: -2\n")
    with pytest.raises(ConfigError, match=r"s.yaml: fixed_lag.lag must be > 0"):
        load_smoother_config(bad)
