"""The camera-telemetry offset from the two clocks' UTC origins (flight.yaml
time_origin_unix, the log's GPS time) as the smoother's starting point."""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from fgloc.flightdata import FlightMeta
from fgloc.graph import load_smoother_config, smooth
from fgloc.graph.build import utc_time_offset
from tests.graph_synthetic import synthetic_flight

U = 1_700_000_000.0


def shifted(offset, origin=None, unix=None, declared=0.0):
    """The synthetic flight with its telemetry clock ``offset`` s ahead of the camera's."""
    f, truth = synthetic_flight(n_frames=25, with_corners=True)
    tel = replace(f.telemetry, t=f.telemetry.t + offset, unix_offset=unix)
    return replace(f, telemetry=tel, meta=FlightMeta(time_offset=declared, time_origin_unix=origin)), truth


def test_utc_origins_give_the_offset_unless_one_is_declared():
    f, _ = shifted(5.0, origin=U + 5.0, unix=U)
    assert utc_time_offset(f) == 5.0
    assert utc_time_offset(shifted(5.0, origin=U + 5.0, unix=None)[0]) == 0.0
    assert utc_time_offset(shifted(5.0, origin=None, unix=U)[0]) == 0.0
    assert utc_time_offset(shifted(5.0, origin=U + 5.0, unix=U, declared=4.9)[0]) == 4.9


def test_smoother_starts_from_the_utc_offset():
    # 5 s apart, beyond the +-2 s search around 0: the UTC origins bring the frames into the telemetry
    f, truth = shifted(5.0, origin=U + 5.03, unix=U)
    tr = smooth(f, load_smoother_config(), progress=False)
    assert abs(tr.info["calibration"]["time_offset"] - 5.0) < 0.06
    assert len(tr) == 25
    assert np.abs(tr.p_L - truth["p_L"]).max() < 0.02
