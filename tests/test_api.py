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
    assert len(lines) == 2 and all(l.endswith("mm RMSE") for l in lines)
    assert out.err == ""                                          # quiet: no progress bars
    assert (tmp_path / "demo-flight" / "groundtruth.csv").is_file()
    mm = [float(re.search(r": ([\d.]+) mm", l).group(1)) for l in lines]
    assert mm[0] < 20.0 and mm[0] < mm[1]                         # the smoother beats the thesis UKF
    # the figure is the same as evaluating against the simulator's own truth
    ev = scope["fgloc"].evaluate(scope["track"], scope["result"])
    assert 1000 * ev.summary["ape_rmse"] == pytest.approx(mm[1], abs=0.051)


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
