"""fgloc.align: telemetry at frame times (linear velocity, slerp attitude) and gap flags,
against hand-computed values (interpolation side)."""
import numpy as np
import pytest

from fgloc.align import flag_gaps, integrate_velocity, telemetry_at
from fgloc.errors import FglocError
from fgloc.flight import Telemetry
from fgloc.frames import euler_zyx_to_matrix


def _tel(t, v, rpy):
    return Telemetry(t=np.asarray(t, float), v_ned=np.asarray(v, float), rpy=np.asarray(rpy, float))


def test_velocity_is_linear_between_rows():
    tel = _tel([0.0, 1.0, 3.0], [[0, 0, 0], [1, 2, -1], [3, 2, 1]], np.zeros((3, 3)))
    s = telemetry_at(tel, [0.25, 1.0, 2.0])
    np.testing.assert_allclose(s.v_ned, [[0.25, 0.5, -0.25], [1, 2, -1], [2, 2, 0]], atol=1e-12)
    np.testing.assert_allclose(s.gap, [1.0, 2.0, 2.0])


def test_attitude_slerp_across_the_yaw_wrap():
    # yaw 170 deg -> -170 deg: the short way passes 180 deg; a quarter of the way is 175 deg
    tel = _tel([0.0, 1.0], np.zeros((2, 3)), [[0, 0, np.deg2rad(170)], [0, 0, np.deg2rad(-170)]])
    s = telemetry_at(tel, [0.25, 0.5, 0.75])
    yaw = np.rad2deg(s.rpy[:, 2])
    np.testing.assert_allclose(np.mod(yaw, 360.0), [175.0, 180.0, 185.0], atol=1e-9)
    np.testing.assert_allclose(s.rpy[:, :2], 0.0, atol=1e-12)


def test_attitude_slerp_about_a_tilted_axis():
    # roll 0 -> 40 deg at yaw 90 deg: slerp is a constant-rate rotation about body x,
    # so half way is roll 20 deg exactly (hand value), with yaw unchanged
    tel = _tel([0.0, 2.0], np.zeros((2, 3)), [[0, 0, np.pi / 2], [np.deg2rad(40), 0, np.pi / 2]])
    s = telemetry_at(tel, [1.0])
    np.testing.assert_allclose(np.rad2deg(s.rpy[0]), [20.0, 0.0, 90.0], atol=1e-9)
    R = euler_zyx_to_matrix(*s.rpy[0])
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)


def test_time_offset_shifts_the_query():
    tel = _tel([10.0, 11.0], [[0, 0, 0], [1, 0, 0]], np.zeros((2, 3)))
    s = telemetry_at(tel, [10.44], time_offset=0.06)        # telemetry time 10.50
    np.testing.assert_allclose(s.v_ned[0], [0.5, 0, 0], atol=1e-12)
    np.testing.assert_allclose(s.t, [10.44])
    with pytest.raises(FglocError, match="outside the telemetry span"):
        telemetry_at(tel, [10.99], time_offset=0.06)


def test_integrate_velocity_trapezoid_by_hand():
    tel = _tel([0.0, 1.0, 3.0], [[0, 0, 0], [2, 0, 0], [2, 4, 0]], np.zeros((3, 3)))
    # x: 0..1 area 1, 1..3 area 4 -> 5; y: 1..3 area 4
    np.testing.assert_allclose(integrate_velocity(tel, 0.0, 3.0), [5.0, 4.0, 0.0])
    # x: 0.5..1 from 1 to 2 m/s (0.75 m) then 2 m/s for 0.5 s (1 m); y: 1..1.5 from 0 to 1 m/s
    np.testing.assert_allclose(integrate_velocity(tel, 0.5, 1.5), [1.75, 0.25, 0.0])


def test_flag_gaps_by_hand():
    tel = _tel([0.0, 0.2, 0.4, 2.4, 2.6], np.zeros((5, 3)), np.zeros((5, 3)))
    t = [0.1, 0.4, 1.0, 2.4, 2.5, 3.0, -0.1]
    assert flag_gaps(tel, t, max_gap=1.0).tolist() == [False, False, True, False, False, True, True]
    # with an offset the frame at camera time 0.9 is at telemetry time 0.4: on a row
    assert flag_gaps(tel, [0.9], 1.0, time_offset=-0.5).tolist() == [False]
    # a looser limit bridges the 2 s gap
    assert not flag_gaps(tel, [1.0], max_gap=2.5).any()


def test_flag_gaps_agrees_with_telemetry_at_gap():
    rng = np.random.default_rng(3)
    t_tel = np.cumsum(rng.uniform(0.05, 1.5, 40))
    tel = _tel(t_tel, np.zeros((40, 3)), np.zeros((40, 3)))
    tq = rng.uniform(t_tel[0], t_tel[-1], 200)
    s = telemetry_at(tel, tq)
    np.testing.assert_array_equal(flag_gaps(tel, tq, 0.8), s.gap > 0.8)


def test_windowed_paths_equal_converting_and_integrating_every_row():
    """telemetry_at converts only the bracketing rows and integrate_velocity reads only the
    rows around [t0, t1]: both give exactly what the whole-table formulas give."""
    from fgloc.frames import matrix_to_euler_zyx, matrix_to_quat, quat_to_matrix, slerp
    rng = np.random.default_rng(7)
    t_tel = np.cumsum(rng.uniform(0.05, 0.4, 50))
    tel = _tel(t_tel, rng.normal(size=(50, 3)), rng.uniform(-1, 1, (50, 3)) * [0.5, 0.5, 3.0])
    q_all = matrix_to_quat(euler_zyx_to_matrix(tel.rpy[:, 0], tel.rpy[:, 1], tel.rpy[:, 2]))
    for tq in (rng.uniform(t_tel[0], t_tel[-1], 300), rng.uniform(t_tel[0], t_tel[-1], 3), t_tel[[0, 7, -1]]):
        j = np.clip(np.searchsorted(t_tel, tq, side="right") - 1, 0, len(t_tel) - 2)
        s = (tq - t_tel[j]) / (t_tel[j + 1] - t_tel[j])
        ref = np.stack(matrix_to_euler_zyx(quat_to_matrix(slerp(q_all[j], q_all[j + 1], s))), -1)
        np.testing.assert_array_equal(telemetry_at(tel, tq).rpy, ref)
    mid = 0.5 * (t_tel[4] + t_tel[5])
    for a, b in [(t_tel[0], t_tel[-1]), (t_tel[3], t_tel[3]), (t_tel[3] + 0.01, t_tel[9]), (mid, mid), (mid, t_tel[-1])]:
        knots = np.concatenate([[a], t_tel[(t_tel > a) & (t_tel < b)], [b]])
        vk = np.stack([np.interp(knots, t_tel, tel.v_ned[:, i]) for i in range(3)], -1)
        ref = np.sum(0.5 * (vk[1:] + vk[:-1]) * np.diff(knots)[:, None], axis=0)
        np.testing.assert_array_equal(integrate_velocity(tel, a, b), ref)
