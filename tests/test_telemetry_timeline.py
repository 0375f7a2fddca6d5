"""fgloc.telemetry.timeline: boots vs late packets, resampling - against hand-made cases."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from fgloc.telemetry import timeline as tl

L, D, S = tl.LATE, tl.DUPLICATE, tl.SPIKE


def test_monotonic_stream_is_one_boot():
    t = np.arange(10) * 0.25
    assert tl.split_boots(t, 2.0).tolist() == [0] * 10


def test_late_packets_are_dropped_not_a_reboot():
    # the vtol.tlog pattern: 611.941 then two packets from 610.5 s, then the clock goes on
    t = [611.501, 611.741, 611.843, 611.941, 610.541, 610.781, 612.042, 612.141]
    assert tl.split_boots(t, 2.0).tolist() == [0, 0, 0, 0, L, L, 0, 0]


def test_reboot_starts_a_new_segment():
    # 0..5 s, reboot, new clock from 1.0 s running for 10 s
    t = np.concatenate([np.arange(0, 5.01, 0.5), 1.0 + np.arange(0, 10.01, 0.5)])
    labels = tl.split_boots(t, 2.0)
    assert labels.tolist() == [0] * 11 + [1] * 21
    segs = tl.segments(t, labels)
    assert [(s.t0, s.t1, len(s.index)) for s in segs] == [(0.0, 5.0, 11), (1.0, 11.0, 21)]
    assert tl.longest(segs) == 1


def test_reboot_short_step_back_that_catches_up_is_still_a_reboot():
    # old clock 0..3 s, reboot to 0.5 s; the new boot passes 3 s after 2.5 s of samples
    t = np.concatenate([np.arange(0, 3.01, 0.5), 0.5 + np.arange(0, 6.01, 0.5)])
    labels = tl.split_boots(t, 2.0)
    assert labels.tolist() == [0] * 7 + [1] * 13


def test_duplicates_and_spikes():
    t = [1.0, 1.1, 1.1, 1.2, 9999.0, 1.3, 1.4]
    assert tl.split_boots(t, 2.0).tolist() == [0, 0, D, 0, S, 0, 0]


@settings(deadline=None, max_examples=40)
@given(st.lists(st.floats(0, 1000, allow_nan=False), min_size=0, max_size=60))
def test_every_segment_is_strictly_increasing(ts):
    t = np.array(ts)
    labels = tl.split_boots(t, 2.0)
    assert labels.shape == t.shape
    for s in tl.segments(t, labels):
        assert np.all(np.diff(t[s.index]) > 0)
        assert np.all(np.diff(s.index) > 0)


def test_best_overlap_matches_boots_by_log_position():
    t = np.array([10.0, 11.0, 12.0, 1.0, 2.0, 3.0, 4.0, 5.0])
    labels = tl.split_boots(t, 0.5)
    segs = tl.segments(t, labels)
    arrival = np.array([2, 5, 8, 11, 14, 17, 20, 23])
    assert tl.best_overlap(segs, arrival, 0, 9) == 0
    assert tl.best_overlap(segs, arrival, 10, 30) == 1
    assert tl.best_overlap(segs, arrival, 100, 200) is None


def test_bracket_gap_and_linear_resampling():
    t_src = np.array([0.0, 1.0, 4.0])
    assert tl.bracket_gap(t_src, [0.5, 1.0, 2.0, 4.0]).tolist() == [1.0, 0.0, 3.0, 0.0]
    v = np.array([[0.0, 1.0], [2.0, 1.0], [8.0, -2.0]])
    out = tl.resample_linear(t_src, v, [0.25, 2.5])
    np.testing.assert_allclose(out, [[0.5, 1.0], [5.0, -0.5]])


def test_angle_resampling_takes_the_short_way_round():
    # 350 deg -> 10 deg: the midpoint is 0 deg (not 180)
    out = tl.resample_angle([0.0, 1.0], np.deg2rad([350.0, 10.0]), [0.5, 0.75])
    np.testing.assert_allclose(np.rad2deg(out), [0.0, 5.0], atol=1e-9)


def test_hold_resample_tolerance():
    t_src = np.array([1.0, 2.0])
    vals = np.array([[1.0], [3.0]])
    np.testing.assert_allclose(tl.hold_resample(t_src, vals, [0.6, 1.5, 2.4], 0.5), [[1.0], [2.0], [3.0]])
    assert tl.hold_resample(t_src, vals, [0.4], 0.5) is None


@pytest.mark.parametrize("labels", [np.array([], int), np.array([L, L])])
def test_segments_of_nothing(labels):
    assert tl.segments(np.zeros(len(labels)), labels) == []
