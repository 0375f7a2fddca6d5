"""Telemetry import speed on the real autopilot logs, printed.

    python evaluation/bench_telemetry_import.py [--repeat N]

For each log in ../shared/data/mavlink/: file size, messages, rows produced, flight time
covered, and the wall time of :func:`fgloc.telemetry.read_log` (best of N runs; the machine
may be shared, so the best run is the fair figure), as seconds and as a fraction of the flight
time it covers.  Target: the 208 s vtol.tlog imports in well under its flight time.
Also times the tlog writer on a 20 Hz, 10 minute synthetic flight.
"""
from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from fgloc.flight import Telemetry
from fgloc.telemetry import read_log, write_tlog

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "mavlink"
LOGS = ["vtol.tlog", "test.BIN", "center_0003.bin", "pilot_0004.BIN"]


def best_of(fn, repeat):
    best, out = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    if not DATA.is_dir():
        print(f"{DATA} is not present")
        return 1
    print(f"{'log':<18}{'bytes':>10}{'messages':>10}{'rows':>7}{'flight [s]':>12}{'import [s]':>12}"
          f"{'import/flight':>15}{'msgs/s':>10}")
    for name in LOGS:
        path = DATA / name
        dt, res = best_of(lambda: read_log(path), args.repeat)
        r = res.report
        span = r.t_end - r.t_start
        print(f"{name:<18}{r.n_bytes:>10}{r.n_messages:>10}{r.rows:>7}{span:>12.1f}{dt:>12.3f}"
              f"{dt / span:>15.4f}{r.n_messages / dt:>10.0f}")
    n = 20 * 600
    t = 1.0 + np.arange(n) / 20.0
    tel = Telemetry(t=t, v_ned=np.stack([np.sin(t), np.cos(t), 0 * t], -1),
                    rpy=np.stack([0.1 * np.sin(t), 0.1 * np.cos(t), np.mod(t, 2 * np.pi) - np.pi], -1))
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "synthetic.tlog"
        dt_w, _ = best_of(lambda: write_tlog(tel, out, unix_offset=1.7e9), args.repeat)
        dt_r, res = best_of(lambda: read_log(out), args.repeat)
        print(f"\nsynthetic 20 Hz, 600 s: write_tlog {dt_w:.2f} s, read_log {dt_r:.2f} s "
              f"({res.report.n_messages} messages, {out.stat().st_size} bytes)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
