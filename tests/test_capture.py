"""fgloc import-images: EXIF times on real camera files, trigger matching on DataFlash logs
written byte by byte, pts files and videos written with OpenCV, and the bad inputs."""
from __future__ import annotations

import calendar
import time

import cv2
import numpy as np
import pytest
from PIL import Image

from fgloc.capture import (exif_capture_times, exif_time, import_images, match_triggers, read_pts, video_frames,
                           write_pts)
from fgloc.cli import main
from fgloc.errors import VisionError
from fgloc.flight import read_flight_meta, read_frames
from tests.conftest import SHARED_DATA
from tests.telemetry_dataflash import standard_writer

EXIF = SHARED_DATA / "exif"


def _shared(name):
    p = EXIF / name
    if not p.is_file():
        pytest.skip(f"shared data {p} not present")
    return p


def _utc(y, mo, d, h, mi, s):
    return float(calendar.timegm((y, mo, d, h, mi, s, 0, 0, 0)))


# --------------------------------------------------------------------------- EXIF, real files
def test_exif_real_sequence_and_time_zone():
    seq = [_shared(n) for n in ("DSCN0021.jpg", "DSCN0010.jpg", "DSCN0012.jpg")]
    cap = exif_capture_times(seq, utc_offset=3600.0)
    assert [p.name for p in cap.sources] == ["DSCN0010.jpg", "DSCN0012.jpg", "DSCN0021.jpg"]   # by time
    np.testing.assert_allclose(cap.t, [0.0, 70.0, 581.0])           # 16:28:39, 16:29:49, 16:38:20
    assert cap.time_origin_unix == _utc(2008, 10, 22, 16, 28, 39) - 3600.0
    rel = exif_capture_times(seq)                                   # no zone: relative times only
    assert rel.time_origin_unix is None and any("time zone" in n for n in rel.notes)
    nokia = exif_time(_shared("HMD_Nokia_8.3_5G.jpg"))
    assert nokia.utc_offset == 3 * 3600.0
    assert nokia.unix() == _utc(2022, 8, 14, 14, 12, 31) - 3 * 3600.0
    canon = exif_time(_shared("Canon_40D.jpg"))
    assert canon.subsec and canon.seconds == _utc(2008, 5, 30, 15, 56, 1)
    for name in ("36-memory_error.jpg", "87_OSError.jpg"):          # EXIF that breaks naive readers
        assert exif_time(_shared(name)) is not None


def test_import_real_exif_sequence_and_real_log_without_triggers(tmp_path, capsys):
    src = tmp_path / "src"
    src.mkdir()
    for name in ("DSCN0010.jpg", "DSCN0012.jpg", "DSCN0021.jpg"):
        (src / name).write_bytes(_shared(name).read_bytes())
    out = tmp_path / "fl"
    assert main(["import-images", str(src), "--out", str(out), "--utc-offset", "+02:00"]) == 0
    fr = read_frames(out / "frames.csv")
    np.testing.assert_allclose(fr.t, [0.0, 70.0, 581.0])
    assert read_flight_meta(out / "flight.yaml").time_origin_unix == _utc(2008, 10, 22, 14, 28, 39)
    log = SHARED_DATA / "mavlink" / "test.BIN"
    if not log.is_file():
        pytest.skip(f"shared data {log} not present")
    capsys.readouterr()
    assert main(["import-images", str(src), "--out", str(out), "--times", "trigger", "--log", str(log), "--force"]) == 1
    err = capsys.readouterr().err.strip().splitlines()[-1]          # after the progress bars
    assert err.startswith("fgloc: error: ") and "test.BIN: no camera trigger messages" in err


def _jpeg(path, stamp=None, subsec=None, offset=None, value=0):
    im = Image.fromarray(np.full((12, 16, 3), value, np.uint8))
    ex = Image.Exif()
    if stamp is not None:
        ifd = ex.get_ifd(0x8769)
        ifd[36867] = stamp
        if subsec is not None:
            ifd[37521] = subsec
        if offset is not None:
            ifd[36881] = offset
    im.save(path, exif=ex)
    return path


def test_exif_subseconds_and_offsets(tmp_path):
    a = _jpeg(tmp_path / "a.jpg", "2024:05:01 10:00:00", "25", "+02:00")
    b = _jpeg(tmp_path / "b.jpg", "2024:05:01 10:00:01", "5", "+02:00")
    cap = exif_capture_times([b, a])
    np.testing.assert_allclose(cap.t, [0.0, 1.25])                  # "25" = .25 s, "5" = .5 s
    assert cap.time_origin_unix == _utc(2024, 5, 1, 8, 0, 0) + 0.25


def test_images_without_exif_times_are_named(tmp_path):
    src = tmp_path / "src"
    src.mkdir()
    _jpeg(src / "ok.jpg", "2024:05:01 10:00:00")
    cv2.imwrite(str(src / "plain.png"), np.zeros((12, 16), np.uint8))
    _jpeg(src / "blank.jpg", "    :  :     :  :  ")                 # what some cameras write when unset
    with pytest.raises(VisionError, match=r"2 of 3 images have no EXIF capture time.*blank\.jpg, plain\.png"):
        import_images(src, tmp_path / "fl")
    (src / "fake.jpg").write_bytes(b"not a jpeg")
    with pytest.raises(VisionError, match="fake.jpg: cannot be read as an image"):
        import_images(src, tmp_path / "fl")
    (src / "fake.jpg").unlink()
    cv2.imwrite(str(src / "plain.png"), np.zeros((9, 8), np.uint8))       # another size than the JPEGs
    with pytest.raises(VisionError, match=r"plain.png: 8x9 pixels, but blank.jpg is 16x12"):
        import_images(src, tmp_path / "fl")


def test_whole_second_exif_duplicates_refused(tmp_path):
    src = tmp_path / "src"
    src.mkdir()
    _jpeg(src / "a.jpg", "2024:05:01 10:00:00")
    _jpeg(src / "b.jpg", "2024:05:01 10:00:00")
    with pytest.raises(VisionError, match=r"a.jpg and b.jpg have the same EXIF capture time \(EXIF has whole seconds only\)"):
        import_images(src, tmp_path / "fl")


def test_import_images_exif_cli_writes_the_flight(tmp_path, capsys):
    src = tmp_path / "src"
    src.mkdir()
    for k in range(4):
        _jpeg(src / f"img{k + 1}.jpg", f"2024:05:01 10:00:0{k // 2}", f"{(k % 2) * 5}", "-05:00", value=40 * k)
    out = tmp_path / "fl"
    assert main(["import-images", str(src), "--out", str(out)]) == 0
    fr = read_frames(out / "frames.csv")
    assert fr.file == ("img1.jpg", "img2.jpg", "img3.jpg", "img4.jpg")
    np.testing.assert_allclose(fr.t, [0.0, 0.5, 1.0, 1.5])
    assert read_flight_meta(out / "flight.yaml").time_origin_unix == _utc(2024, 5, 1, 15, 0, 0)
    assert (out / "images" / "img3.jpg").read_bytes() == (src / "img3.jpg").read_bytes()
    assert main(["import-images", str(src), "--out", str(out)]) == 1   # frames.csv exists: not replaced
    assert "already exists" in capsys.readouterr().err


# --------------------------------------------------------------------------- triggers
def _log_with_triggers(path, cam_times, n_cycles=None, gps=True):
    w = standard_writer()
    n = n_cycles or int(max(cam_times) / 0.1) + 20
    cam = sorted(cam_times)
    k = 0
    for i in range(n):
        t = 1.0 + 0.1 * i
        us = int(round(t * 1e6))
        w.write("ATT", us, 1.0, 2.0, 30.0)
        w.write("XKF1", us + 100, 0, 1.0, 0.0, 0.0)
        w.write("XKF4", us + 100, 0, 0)
        if gps and i % 5 == 0:       # GPS week 2300, 345600 s + t: a known Unix clock
            w.write("GPS", us + 200, 0, 3, int(round((345600.0 + t) * 1000)), 2300, 1.0, 0.0, 0.0, -35.0, 149.0, 500.0)
        while k < len(cam) and cam[k] < t + 0.1:
            w.write("CAM", int(round(cam[k] * 1e6)), k)
            k += 1
    return w.save(path)


def _pngs(folder, n):
    folder.mkdir(parents=True, exist_ok=True)
    for k in range(n):
        cv2.imwrite(str(folder / f"IMG_{k + 1}.png"), np.full((8, 8), k, np.uint8))
    return folder


def test_trigger_times_become_frame_times(tmp_path):
    cam_t = 2.0 + 0.5 * np.arange(8)
    log = _log_with_triggers(tmp_path / "f.bin", cam_t)
    src = _pngs(tmp_path / "src", 8)
    out = tmp_path / "fl"
    assert main(["import-images", str(src), "--out", str(out), "--times", "trigger", "--log", str(log)]) == 0
    fr = read_frames(out / "frames.csv")
    np.testing.assert_allclose(fr.t, cam_t, atol=1e-6)              # the autopilot's clock itself
    assert fr.file[0] == "IMG_1.png" and fr.file[-1] == "IMG_8.png"   # natural order (IMG_10 after IMG_9)
    meta = read_flight_meta(out / "flight.yaml")
    assert meta.time_offset == 0.0
    gps_epoch = calendar.timegm((1980, 1, 6, 0, 0, 0, 0, 0, 0)) + 2300 * 7 * 86400 + 345600.0
    assert abs(meta.time_origin_unix - (gps_epoch - 18.0)) < 0.05   # Unix time of t = 0, GPS - leap s


def test_unmatched_trigger_count_names_the_log(tmp_path, capsys):
    log = _log_with_triggers(tmp_path / "few.bin", 2.0 + 0.5 * np.arange(5))
    src = _pngs(tmp_path / "src", 3)                                   # 3 images, 5 triggers, no image times
    assert main(["import-images", str(src), "--out", str(tmp_path / "fl"), "--times", "trigger", "--log", str(log)]) == 1
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith("fgloc: error: ") and "few.bin: CAM triggers: 3 images but 5 camera triggers" in err
    assert not (tmp_path / "fl" / "frames.csv").exists()


def test_dropped_trigger_is_interpolated_from_the_gap():
    g = np.r_[0.0, 0.5, 1.0, 2.0, 2.5]                               # the trigger at 1.5 s is missing
    m = match_triggers(g, 6)
    np.testing.assert_allclose(m.t, [0.0, 0.5, 1.0, 1.5, 2.0, 2.5])
    assert m.interpolated.tolist() == [False, False, False, True, False, False]
    with pytest.raises(VisionError, match="account for 1 missing trigger.*not 2"):
        match_triggers(g, 7)
    with pytest.raises(VisionError, match="the camera missed 1 trigger"):
        match_triggers(g, 4)


def test_missed_trigger_found_from_image_times():
    g = 100.0 + 0.5 * np.arange(10)                                  # 10 triggers, image 5 never taken
    e = np.delete(g, 5) - 100.0 + 7.3 + np.random.default_rng(0).normal(0, 0.02, 9)   # another clock
    m = match_triggers(g, 9, e)
    np.testing.assert_allclose(m.t, np.delete(g, 5))
    assert m.unmatched_triggers.tolist() == [5]
    # whole-second image times at a 0.5 s trigger interval: several matchings fit, refused
    with pytest.raises(VisionError, match="ambiguous|do not line up"):
        match_triggers(g, 9, np.floor(e))


def test_trigger_log_without_triggers_is_one_line(tmp_path):
    log = _log_with_triggers(tmp_path / "n.bin", [], n_cycles=30)
    src = _pngs(tmp_path / "src", 3)
    with pytest.raises(VisionError, match=r"n.bin: no camera trigger messages"):
        import_images(src, tmp_path / "fl", times="trigger", log=log)


# --------------------------------------------------------------------------- pts and video
def _video(path, n=12, fps=10.0):
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (64, 48))
    assert w.isOpened()
    rng = np.random.default_rng(1)
    for _ in range(n):
        w.write(rng.integers(0, 255, (48, 64, 3), dtype=np.uint8))
    w.release()
    return path


def test_pts_file_round_trip_and_errors(tmp_path):
    p = write_pts([0.0, 0.0333, 0.0667], tmp_path / "a.pts")
    assert p.read_text().startswith("# timecode format v2\n")
    np.testing.assert_allclose(read_pts(p), [0.0, 0.0333, 0.0667])
    (tmp_path / "b.pts").write_text("# timecode format v2\n0.000\n33.4\n20.0\n")
    with pytest.raises(VisionError, match=r"b.pts:4: time 20.0 ms does not increase"):
        read_pts(tmp_path / "b.pts")
    (tmp_path / "c.pts").write_text("0\nabc\n")
    with pytest.raises(VisionError, match=r"c.pts:2: expected a time in milliseconds"):
        read_pts(tmp_path / "c.pts")


def test_video_frames_lossless_with_own_and_pts_times(tmp_path):
    v = _video(tmp_path / "v.mp4")
    out = tmp_path / "fl"
    assert main(["import-images", str(v), "--out", str(out)]) == 0
    fr = read_frames(out / "frames.csv")
    np.testing.assert_allclose(fr.t, 0.1 * np.arange(12), atol=1e-9)
    cap = cv2.VideoCapture(str(v))                                    # decoded again, independently
    for name in fr.file:
        ok, frame = cap.read()
        assert ok and np.array_equal(cv2.imread(str(out / "images" / name)), frame)
    pts = write_pts(0.0333 * np.arange(12) + 5.0, tmp_path / "v.pts")
    assert main(["import-images", str(v), "--out", str(out), "--times", "pts", str(pts), "--force"]) == 0
    np.testing.assert_allclose(read_frames(out / "frames.csv").t, 0.0333 * np.arange(12), atol=1e-9)
    short = write_pts(0.0333 * np.arange(5), tmp_path / "s.pts")
    with pytest.raises(VisionError, match="5 timestamps for 12 frames"):
        import_images(v, out, times="pts", pts=short, force=True)


def test_truncated_video_is_one_line(tmp_path, capsys):
    v = _video(tmp_path / "v.mp4")
    data = v.read_bytes()
    bad = tmp_path / "cut.mp4"
    bad.write_bytes(data[: len(data) // 2])
    assert main(["import-images", str(bad), "--out", str(tmp_path / "fl")]) == 1
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith("fgloc: error: ") and "cut.mp4" in err and "truncated" in err
    with pytest.raises(VisionError, match="file not found"):
        video_frames(tmp_path / "none.mp4", tmp_path / "x")
    raw = tmp_path / "cam.h264"
    raw.write_bytes(data)
    assert main(["import-images", str(raw), "--out", str(tmp_path / "fl2")]) == 1
    assert "no per-frame timestamps" in capsys.readouterr().err


def test_exif_times_with_a_log_give_the_time_offset(tmp_path):
    """Camera clock (EXIF, with its zone) against the log's GPS clock: t_log = t_cam + offset."""
    log = _log_with_triggers(tmp_path / "g.bin", [], n_cycles=200)       # GPS week 2300, 345600 s + t
    gps_epoch = calendar.timegm((1980, 1, 6, 0, 0, 0, 0, 0, 0))
    unix_at_log_zero = gps_epoch + 2300 * 7 * 86400 + 345600.0 - 18.0
    first = unix_at_log_zero + 5.0                                      # first photo at log time 5 s
    st = time.gmtime(first)
    src = tmp_path / "src"
    src.mkdir()
    for k in range(3):
        stamp = f"{st.tm_year:04d}:{st.tm_mon:02d}:{st.tm_mday:02d} {st.tm_hour:02d}:{st.tm_min:02d}:{st.tm_sec + k:02d}"
        _jpeg(src / f"p{k}.jpg", stamp, "0", "+00:00")
    res = import_images(src, tmp_path / "fl", log=log)
    assert res.meta.time_origin_unix == first
    assert res.meta.time_offset == pytest.approx(5.0, abs=0.01)
    assert read_flight_meta(tmp_path / "fl" / "flight.yaml").time_offset == pytest.approx(5.0, abs=0.01)
