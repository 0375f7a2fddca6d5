"""What an autopilot-log import used, dropped and found: :class:`ImportReport`."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from fgloc.flightdata import Telemetry


@dataclass(frozen=True)
class CameraTriggers:
    """Camera trigger / feedback events found in the log.

    ``t`` (n,) seconds on the autopilot clock (None when only Unix times are known and the
    log has no Unix offset); ``t_unix`` (n,) Unix seconds or None; ``index`` (n,) image
    numbers the autopilot reports; ``source`` the message name.
    """

    source: str
    t: np.ndarray | None
    t_unix: np.ndarray | None
    index: np.ndarray


@dataclass(frozen=True)
class ImportReport:
    """Everything :func:`fgloc.telemetry.read_log` decided, for printing and for tests.

    Times are seconds on the autopilot clock.  Counts are dictionaries keyed by message
    name.  ``unix_offset`` (s) converts the clock to Unix time: ``t_unix = t + unix_offset``.
    """

    path: str
    kind: str                                  # "tlog" or "dataflash"
    n_bytes: int
    n_messages: int                            # messages parsed (all types)
    used: dict[str, str | None]                # quantity -> message name or None
    available: dict[str, dict[str, int]]       # quantity -> {message: valid samples}
    counts: dict[str, int]                     # message -> messages in the log
    bad_data: int                              # corrupt chunks skipped by pymavlink
    bad_bytes: int                             # bytes in them (tlog) / not in any message (bin)
    truncated: bool                            # the log ends inside a message
    bad_values: dict[str, int]                 # message -> samples with non-finite/implausible values
    late: dict[str, int]                       # message -> out-of-order samples dropped
    duplicates: dict[str, int]                 # message -> repeated time stamps dropped
    spikes: dict[str, int]                     # message -> lone corrupt time stamps dropped
    boots: list[tuple[float, float, int]]      # attitude boot segments (t0, t1, samples)
    boot_used: int                             # index into boots
    other_boots_dropped: dict[str, int]        # message -> samples in boots not used
    t_start: float
    t_end: float
    rows: int
    rate_hz: float                             # median row rate
    max_gap: float
    gaps: list[tuple[float, float]]            # row intervals longer than max_gap
    rows_dropped_velocity_gap: int             # attitude rows inside a velocity gap
    rows_outside_velocity: int                 # attitude rows outside the velocity span
    unix_offset: float | None
    unix_offset_source: str | None
    unix_offset_spread: float | None           # max - min over the messages used, s
    camera: CameraTriggers | None
    system: tuple[int, int] | None             # tlog: (system id, component id) used
    ekf_cores: dict[int, int] = field(default_factory=dict)   # core -> XKF1/NKF1 samples used
    notes: tuple[str, ...] = ()
    elapsed_s: float = 0.0
    jumps: dict[str, int] = field(default_factory=dict)   # message -> damaged records that jump physically

    def format(self) -> str:
        """A human-readable summary, several lines."""
        kind = {"tlog": "MAVLink telemetry log", "dataflash": "DataFlash log"}[self.kind]
        head = f"{self.path}: {kind}, {self.n_bytes} bytes, {self.n_messages} messages"
        if self.system is not None:
            head += f" (vehicle system {self.system[0]}, component {self.system[1]})"
        lines = [head]
        for q in ("attitude", "velocity", "heading", "position", "rates"):
            used = self.used.get(q)
            avail = self.available.get(q, {})
            others = ", ".join(f"{m} {n}" for m, n in avail.items() if m != used)
            txt = f"{used} ({avail.get(used, 0)} samples)" if used else "none"
            lines.append(f"  {q:<9} {txt}" + (f"; also in log: {others}" if others else ""))
        if self.ekf_cores:
            lines.append("  EKF core samples used: " + ", ".join(f"core {c}: {n}" for c, n in self.ekf_cores.items()))
        lines.append(f"  rows      {self.rows}, t = {self.t_start:.3f} .. {self.t_end:.3f} s "
                     f"({self.t_end - self.t_start:.1f} s), median rate {self.rate_hz:.2f} Hz")
        if self.gaps:
            shown = ", ".join(f"{a:.2f}-{b:.2f}" for a, b in self.gaps[:5])
            more = f" (+{len(self.gaps) - 5} more)" if len(self.gaps) > 5 else ""
            lines.append(f"  gaps      {len(self.gaps)} longer than {self.max_gap:g} s: {shown}{more}")
        else:
            lines.append(f"  gaps      none longer than {self.max_gap:g} s")
        dropped = []
        for label, d in (("late (out-of-order)", self.late), ("duplicate time", self.duplicates),
                         ("corrupt time", self.spikes), ("bad value", self.bad_values),
                         ("in other boots", self.other_boots_dropped),
                         ("physical jump (damaged record)", self.jumps)):
            for m, n in d.items():
                if n:
                    dropped.append(f"{n} {m} {label}")
        if self.rows_dropped_velocity_gap:
            dropped.append(f"{self.rows_dropped_velocity_gap} attitude rows inside velocity gaps")
        if self.rows_outside_velocity:
            dropped.append(f"{self.rows_outside_velocity} attitude rows outside the velocity span")
        lines.append("  dropped   " + ("; ".join(dropped) if dropped else "nothing"))
        damage = []
        if self.bad_data or self.bad_bytes:
            damage.append(f"{self.bad_data} corrupt chunks, {self.bad_bytes} bad bytes skipped")
        if self.truncated:
            damage.append("log truncated (ends inside a message)")
        lines.append("  damage    " + ("; ".join(damage) if damage else "none"))
        if len(self.boots) > 1:
            segs = ", ".join(f"[{a:.1f}, {b:.1f}] s ({n})" for a, b, n in self.boots)
            lines.append(f"  reboots   {len(self.boots) - 1}: time went back; boots {segs}; "
                         f"used boot {self.boot_used}")
        else:
            lines.append("  reboots   none")
        if self.unix_offset is not None:
            lines.append(f"  unix time t_unix = t + {self.unix_offset:.3f} s (from {self.unix_offset_source}, "
                         f"spread {1e3 * (self.unix_offset_spread or 0.0):.1f} ms)")
        else:
            lines.append("  unix time unknown (no SYSTEM_TIME / GPS week time)")
        if self.camera is not None and len(self.camera.index):
            c = self.camera
            if c.t is not None:
                dt = np.diff(c.t)
                lines.append(f"  camera    {len(c.index)} triggers from {c.source}, t = {c.t[0]:.3f} .. "
                             f"{c.t[-1]:.3f} s" + (f", median interval {np.median(dt):.3f} s" if len(dt) else ""))
            else:
                lines.append(f"  camera    {len(c.index)} triggers from {c.source} (Unix times only)")
        else:
            others = ", ".join(f"{m} {n}" for m, n in self.available.get("camera", {}).items())
            lines.append("  camera    no triggers" + (f" in the boot used (log has {others})" if others else ""))
        for note in self.notes:
            lines.append(f"  note      {note}")
        lines.append(f"  read in   {self.elapsed_s:.2f} s")
        return "\n".join(lines)


@dataclass(frozen=True)
class TelemetryImport:
    """The result of :func:`fgloc.telemetry.read_log`: ``telemetry`` and its ``report``."""

    telemetry: Telemetry
    report: ImportReport

    def format(self) -> str:
        return self.report.format()
