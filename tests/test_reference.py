"""fgloc import-reference: an RTKLIB .pos track and a DataFlash GPS track, written here from a
simulated flight's truth with an independent geodetic conversion, back into L."""
from __future__ import annotations

import calendar
import math
import time
from dataclasses import replace

import numpy as np
import pytest

from fgloc.cli import main
from fgloc.errors import FglocError
from fgloc.flight import read_flight_meta, read_groundtruth, write_flight_meta
from fgloc.frames import rot_z
from fgloc.geodesy import R_ENU_ECEF, lla_to_ecef
from fgloc.reference import import_reference, read_log_gps
from fgloc.sim import SimConfig, simulate, write_simulation
from tests.telemetry_dataflash import DataFlashWriter
from tests.test_survey import _ecef_to_lla

ORIGIN = np.array([math.radians(-33.93), math.radians(18.86), 120.0])
T0 = 1_750_000_000.25            # Unix time of camera t = 0


def _to_lla(p_L, o_la):
    """L -> ENU (spec section 1) -> ECEF -> lat, lon, h, one point at a time."""
    R = R_ENU_ECEF(ORIGIN[0], ORIGIN[1])
    return np.array([_ecef_to_lla(lla_to_ecef(ORIGIN) + R.T @ (rot_z(o_la) @ p)) for p in p_L])


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    cfg = SimConfig().replace(duration=12.0, telemetry__attitude_sigma=(0.0, 0.0, 0.0))
    res = simulate(cfg, seed=4)
    root = write_simulation(res, tmp_path_factory.mktemp("ref") / "flight")
    meta = read_flight_meta(root / "flight.yaml")
    write_flight_meta(replace(meta, time_origin_unix=T0), root / "flight.yaml")
    return res, root


def _pos_file(path, t_unix, lla, q, leap=18.0):
    lines = ["% program   : RTKLIB ver.2.4.3", "% (lat/lon/height=WGS84/ellipsoidal,Q=1:fix,2:float,3:sbas,4:dgps,5:single)",
             "%  GPST                  latitude(deg) longitude(deg)  height(m)   Q  ns   sdn(m)   sde(m)   sdu(m)"]
    for t, (la, lo, h), qq in zip(t_unix, lla, q):
        g = t + leap                                             # GPST = UTC + leap seconds
        whole = math.floor(g)
        st = time.gmtime(whole)
        stamp = f"{st.tm_year:04d}/{st.tm_mon:02d}/{st.tm_mday:02d} {st.tm_hour:02d}:{st.tm_min:02d}:{st.tm_sec + (g - whole):06.3f}"
        lines.append(f"{stamp}  {math.degrees(la):.11f} {math.degrees(lo):.11f} {h:10.4f} {qq:3d} 12 0.0040 0.0040 0.0100")
    path.write_text("\n".join(lines) + "\n")
    return path


def test_rtklib_track_with_lever_arm_back_into_L(flight, tmp_path, capsys):
    res, root = flight
    tr = res.truth
    lever = np.array([0.10, -0.05, 0.25])                       # antenna above and ahead of the camera
    ant = tr.p_L + np.einsum("nij,j->ni", tr.R_L_B, lever)
    q = np.ones(len(tr.t), int)
    q[[3, 4, 10]] = 2                                            # float solutions
    t_unix = np.round((T0 + tr.t) * 1000) / 1000                # .pos resolution: 1 ms
    pos = _pos_file(tmp_path / "rover.pos", t_unix, _to_lla(ant, tr.o_la), q)
    out = tmp_path / "gt.csv"
    # a southern latitude as its own argument: a value, not an option
    origin = ["--origin", f"{math.degrees(ORIGIN[0])!r},{math.degrees(ORIGIN[1])!r},{float(ORIGIN[2])!r}"]
    assert origin[1].startswith("-")
    assert main(["import-reference", str(pos), "--flight", str(root), *origin, "--o-la", repr(float(tr.o_la)),
                 "--lever-arm", ",".join(repr(float(v)) for v in lever), "--out", str(tmp_path / "dropped.csv")]) == 0
    said = capsys.readouterr().out
    assert f"dropped 3 of {len(tr.t)} rows without an RTK fixed solution: 3 float (2)" in said
    dropped = read_groundtruth(tmp_path / "dropped.csv")
    assert len(dropped.t) == len(tr.t) - 3
    assert main(["import-reference", str(pos), "--flight", str(root), *origin, "--o-la", repr(float(tr.o_la)),
                 "--lever-arm", ",".join(repr(float(v)) for v in lever), "--out", str(out), "--keep-unfixed"]) == 0
    assert f"3 of {len(tr.t)} rows without an RTK fixed solution kept" in capsys.readouterr().out
    gt = read_groundtruth(out)                                   # the spec's reader takes it
    inside = np.isin(np.round(gt.t, 3), np.round(t_unix - T0, 3))
    assert inside.all()
    i = np.searchsorted(tr.t, gt.t - 1e-4)
    np.testing.assert_allclose(gt.t, tr.t[i], atol=1e-3)
    # positions: the .pos keeps 1e-11 degrees; attitude interpolated between telemetry rows
    assert np.abs(gt.p_L - tr.p_L[i]).max() < 0.001
    text = out.read_text().splitlines()
    assert text[0] == "t,x,y,z,fixed,quality"
    fixed = np.array([int(l.split(",")[4]) for l in text[1:]])
    assert (fixed == 0).sum() == int(np.isin(i, [3, 4, 10]).sum())
    _, only = import_reference(pos, root, ORIGIN, tr.o_la, lever_arm_B=lever, out=tmp_path / "f.csv")
    assert only.fixed.all() and len(only.t) == len(gt.t) - (fixed == 0).sum()
    np.testing.assert_allclose(only.p_L, dropped.p_L, atol=1e-9)


def test_a_reference_that_does_not_fit_the_flight_is_refused(flight, tmp_path, capsys):
    res, root = flight
    tr = res.truth
    lla = _to_lla(tr.p_L, tr.o_la)
    t_unix = np.round((T0 + tr.t) * 1000) / 1000
    far = ORIGIN + [math.radians(0.5), 0.0, 0.0]                 # 55 km north of the data
    pos = _pos_file(tmp_path / "rover.pos", t_unix, lla, np.ones(len(tr.t), int))
    out = tmp_path / "gt.csv"
    with pytest.raises(FglocError, match=r"rover.pos: the reference lies 5\d.\d km from L's origin"):
        import_reference(pos, root, far, tr.o_la, out=out)
    years = _pos_file(tmp_path / "old.pos", t_unix - 3 * 365.25 * 86400, lla, np.ones(len(tr.t), int))
    assert main(["import-reference", str(years), "--flight", str(root), "--origin",
                 ",".join(repr(float(v)) for v in (math.degrees(ORIGIN[0]), math.degrees(ORIGIN[1]), ORIGIN[2])),
                 "--o-la", repr(float(tr.o_la)), "--out", str(out)]) == 1
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "old.pos" in err and "3.0 years before the flight's frames" in err
    assert not out.exists()                                      # nothing written


def test_dataflash_fix_types_are_named_when_no_row_is_fixed(tmp_path):
    w = DataFlashWriter()
    w.define("GPS", "QBBIHfffLLf", "TimeUS,I,Status,GMS,GWk,Spd,GCrs,VZ,Lat,Lng,Alt")
    for k, status in enumerate((1, 1, 3, 5)):
        w.write("GPS", 1_000_000 * (k + 1), 0, status, 300_000_000 + 200 * k, 2350, 0.0, 0.0, 0.0, -33.93, 18.86, 120.0)
    log = w.save(tmp_path / "nofix.bin")
    from fgloc.reference import reference_in_L
    with pytest.raises(FglocError, match=r"nofix.bin GPS: no RTK fixed solution among its 4 rows "
                                         r"\(2 no fix \(1\), 1 3D fix \(3\), 1 RTK float \(5\)\)"):
        reference_in_L(read_log_gps(log), ORIGIN, 0.0, T0)


@pytest.mark.parametrize("fmt", ["tum", "csv"])
def test_poses_in_L_as_tum_or_csv_back_as_groundtruth(flight, tmp_path, capsys, fmt):
    from fgloc.frames import matrix_to_quat
    res, root = flight
    tr = res.truth
    q = matrix_to_quat(tr.R_L_B)
    if fmt == "tum":                                             # evo's layout, Unix times
        src = tmp_path / "ref.tum"
        src.write_text("".join(" ".join(repr(float(v)) for v in (T0 + t, *p, *a)) + "\n"
                               for t, p, a in zip(tr.t, tr.p_L, q)))
    else:                                                        # groundtruth.csv's layout, camera clock
        src = tmp_path / "ref.csv"
        src.write_text("t,x,y,z\n" + "".join(",".join(repr(float(v)) for v in (t, *p)) + "\n"
                                               for t, p in zip(tr.t, tr.p_L)))
    out = tmp_path / "gt.csv"
    assert main(["import-reference", str(src), "--flight", str(root), "--out", str(out)]) == 0
    assert f"{len(tr.t)} rows" in capsys.readouterr().out
    gt = read_groundtruth(out)
    np.testing.assert_allclose(gt.t, tr.t, atol=1e-6)            # T0 + t in a double: microseconds
    np.testing.assert_allclose(gt.p_L, tr.p_L, atol=1e-12)
    assert (gt.q_L_B is not None) == (fmt == "tum")
    # a lever arm moves each pose along its own orientation
    if fmt == "tum":
        lever = np.array([0.0, 0.0, 0.2])
        assert main(["import-reference", str(src), "--flight", str(root), "--out", str(out),
                     "--lever-arm", "0,0,0.2"]) == 0
        np.testing.assert_allclose(read_groundtruth(out).p_L, tr.p_L - tr.R_L_B @ lever, atol=1e-9)


def test_dataflash_gps_rtk_status(tmp_path):
    w = DataFlashWriter()
    w.define("GPS", "QBBIHfffLLf", "TimeUS,I,Status,GMS,GWk,Spd,GCrs,VZ,Lat,Lng,Alt")
    p_L = np.array([[0.0, 0.0, 1.0], [0.5, 0.2, 1.1], [1.0, 0.4, 1.2], [1.5, 0.6, 1.3]])
    lla = _to_lla(p_L, 0.2)
    week, ms0 = 2350, 300_000_000
    for k, (la, lo, h) in enumerate(lla):
        for inst, status in ((0, 6 if k != 2 else 5), (1, 3)):      # GPS: RTK fixed (one float); GPS2: 3D fix
            w.write("GPS", 1_000_000 * (k + 1), inst, status, ms0 + 200 * k, week, 0.0, 0.0, 0.0,
                    math.degrees(la), math.degrees(lo), h)
    log = w.save(tmp_path / "rtk.bin")
    track = read_log_gps(log)                                         # the receiver with RTK fixes
    assert track.fixed.tolist() == [True, True, False, True]
    gps_epoch = calendar.timegm((1980, 1, 6, 0, 0, 0, 0, 0, 0))
    np.testing.assert_allclose(track.t_unix, gps_epoch + week * 604800 + (ms0 + 200 * np.arange(4)) / 1000 - 18)
    from fgloc.reference import reference_in_L
    ref = reference_in_L(track, ORIGIN, 0.2, T0)                     # the RTK float row dropped
    np.testing.assert_allclose(ref.p_L, p_L[[0, 1, 3]], atol=0.02)  # Lat/Lng logged to 1e-7 degrees
    assert "dropped 1 of 4 rows without an RTK fixed solution: 1 RTK float (5)" in ref.notes
    kept = reference_in_L(track, ORIGIN, 0.2, T0, fixed_only=False)
    np.testing.assert_allclose(kept.p_L, p_L, atol=0.02)
    assert not read_log_gps(log, instance=1).fixed.any()


def test_bad_inputs_are_one_line(flight, tmp_path, capsys):
    res, root = flight
    pos = tmp_path / "x.pos"
    pos.write_text("% GPST latitude(deg) longitude(deg) height(m) Q ns\n2025/01/01 00:00:00.000 abc 18.0 100 1 9\n")
    assert main(["import-reference", str(pos), "--flight", str(root), "--origin", "1,2,3", "--o-la", "0"]) == 1
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "x.pos:2" in err
    with pytest.raises(FglocError, match="needs L's origin and O_LA"):
        import_reference(pos, root)
    bare = tmp_path / "bare"
    bare.mkdir()
    with pytest.raises(FglocError, match="no time_origin_unix"):
        import_reference(pos, bare, ORIGIN, 0.0)
