"""The report's antenna section: present when antenna.yaml is, with the verdict computed from
source.csv, its two figures, and a clear note instead when the samples are missing."""
from __future__ import annotations

import re

import numpy as np

import fgloc
from fgloc.antenna.files import Antenna, read_source, write_antenna, write_samples
from fgloc.report import build_report


def test_report_antenna_section(tmp_path):
    root = tmp_path / "flight"
    res = fgloc.simulate(seed=5, duration=12.0)
    fgloc.write_simulation(res, root)
    write_antenna(Antenna(aut_origin=np.array([0.5, 3.0, 0.3]), lever_arm=np.array([0.0, 0.0, -0.3]),
                          axis=np.array([0.0, 1.0, 0.0])), root / "antenna.yaml")
    out = tmp_path / "report"
    r = build_report(root, out, models=("corners",), smoother_modes=("batch",), ukf=False, progress=False)
    page = r.html_path.read_text()
    assert "Antenna measurement" in page and "no antenna section" in page and "samples.csv: not found" in page
    write_samples(np.arange(res.truth.t[0], res.truth.t[-1], 0.02), root / "samples.csv")
    r = build_report(root, out, models=("corners",), smoother_modes=("batch",), ukf=False, progress=False)
    page = r.html_path.read_text()
    src = read_source(out / "source.csv")
    pos = np.sqrt(src["sigma_x"] ** 2 + src["sigma_y"] ** 2 + src["sigma_z"] ** 2)
    share = 100 * np.mean(2 * pos <= 0.01)
    m = re.search(r"([\d.]+) % of the (\d+) samples have their source position within 1 cm at 2 sigma", page)
    assert m and abs(float(m.group(1)) - share) < 0.051 and int(m.group(2)) == len(pos)
    assert (out / "antenna_theta_phi.png").stat().st_size > 1000 and (out / "antenna_cuts.png").stat().st_size > 1000
    assert page.count('antenna_theta_phi.png') >= 1
