"""The Python API: the README's example runs as written; ``import fgloc`` stays light."""
from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

README = Path(__file__).resolve().parents[1] / "README.md"


def _example() -> str:
    text = README.read_text(encoding="utf-8")
    m = re.search(r"<!-- api-example -->\s*```python\n(.*?)```\s*<!-- /api-example -->", text, re.S)
    assert m, "README: the api-example block is missing"
    return m.group(1)


@pytest.mark.slow
def test_readme_example_runs(tmp_path, monkeypatch, capsys):
    code = _example()
    assert len(code.strip().splitlines()) <= 10
    monkeypatch.chdir(tmp_path)
    scope: dict = {}
    exec(compile(code, str(README), "exec"), scope)
    out = capsys.readouterr()
    lines = out.out.strip().splitlines()
    pattern = (r"^(smoother-batch|ukf): 3-D RMSE over the (\d+) frames with landmarks in view: ([\d.]+) mm "
               r"\(over all (\d+) frames: ([\d.]+) mm\)$")
    found = [re.match(pattern, line) for line in lines]
    assert len(lines) == 2 and all(found), lines
    assert out.err == ""                                          # quiet: no progress bars
    assert (tmp_path / "demo-flight" / "groundtruth.csv").is_file()
    head = [float(m.group(3)) for m in found]
    every = [float(m.group(5)) for m in found]
    assert head[0] < 5.0 and head[0] < 0.8 * head[1]              # the smoother beats the thesis UKF where it sees
    assert all(e > h for e, h in zip(every, head))                # the unobserved climb only adds error
    # the figures are the same as evaluating against the simulator's own truth, recomputed here
    fg = scope["fgloc"]
    ev = fg.evaluate(scope["track"], scope["result"])
    t_sim = np.asarray(scope["result"].truth.t, float)
    track = scope["track"]
    i = np.searchsorted(t_sim, track.t)
    err = np.linalg.norm(track.p_L - np.asarray(scope["result"].truth.p_L)[i], axis=1)
    vis = np.asarray(track.landmarks_in_view) > 0
    assert int(found[1].group(2)) == int(vis.sum()) and int(found[1].group(4)) == len(track.t)
    assert 1000 * np.sqrt(np.mean(err[vis] ** 2)) == pytest.approx(head[1], abs=0.006)
    assert 1000 * np.sqrt(np.mean(err ** 2)) == pytest.approx(every[1], abs=0.006)
    assert 1000 * ev.summary["headline"]["rmse_3d_with_landmarks"] == pytest.approx(head[1], abs=0.006)
    # the README shows what the example prints: the same counts, the figures to 0.05 mm
    text = README.read_text(encoding="utf-8")
    shown = [re.match(pattern, line) for line in text[text.index("<!-- /api-example -->"):].splitlines()[:8]]
    shown = [m for m in shown if m]
    assert [m.group(1) for m in shown] == [m.group(1) for m in found]
    for a, b in zip(shown, found):
        assert (a.group(2), a.group(4)) == (b.group(2), b.group(4))
        assert float(a.group(3)) == pytest.approx(float(b.group(3)), abs=0.05)
        assert float(a.group(5)) == pytest.approx(float(b.group(5)), abs=0.05)


def test_import_fgloc_is_light():
    code = ("import sys, fgloc; heavy = [m for m in ('numpy', 'cv2', 'gtsam', 'matplotlib', 'pymavlink') "
            "if m in sys.modules]; print(','.join(heavy))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == ""
    import fgloc
    assert set(fgloc.__all__) >= {"read_flight", "smooth", "run_ukf", "evaluate", "simulate", "detect"}
    assert callable(fgloc.smooth) and "smooth" in dir(fgloc)
    with pytest.raises(AttributeError):
        fgloc.no_such_thing  # noqa: B018


def test_detect_returns_the_flight_with_its_detections(tmp_path):
    import fgloc
    from fgloc.sim.config import SimConfig

    from fgloc.vision.render import RenderConfig, render_flight

    cfg = SimConfig().replace(duration=12.0, frame_rate=0.5)
    res = fgloc.simulate(cfg, seed=2)
    folder = fgloc.write_simulation(res, tmp_path / "f")
    render_flight(res, folder, RenderConfig(resolution_scale=0.4), rng=0, progress=False)
    (folder / "detections.csv").unlink()
    flight = fgloc.detect(folder)
    assert flight.detections is not None and len(flight.detections.frame) > 0
    assert np.all(np.isin(flight.detections.landmark_id, [lm.id for lm in flight.landmarks.landmarks]))
