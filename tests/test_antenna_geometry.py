"""The antenna geometry (spec section 6): hand-computed cases and every analytic Jacobian
against central finite differences."""
from __future__ import annotations

import numpy as np

from fgloc.antenna import geometry as G
from fgloc.antenna.source import bridge_positions, interpolate_rotation
from fgloc.frames import R_BODY_CAMERA_THESIS, rot_z, so3_exp, so3_log

RNG = np.random.default_rng(7)


def num_jac(f, x, eps=1e-6):
    """Central differences of f (vector -> vector) at x."""
    x = np.asarray(x, float)
    cols = []
    for i in range(len(x)):
        dx = np.zeros_like(x)
        dx[i] = eps
        cols.append((np.asarray(f(x + dx)) - np.asarray(f(x - dx))) / (2 * eps))
    return np.stack(cols, axis=-1)


def test_spherical_and_psi_hand_cases():
    d = np.array([[0.0, 0.0, 2.0], [1.0, 0.0, 0.0], [0.0, 1.0, 1.0], [-1.0, -1.0, -np.sqrt(2)]])
    r, th, ph, _ = G.spherical(d)
    assert np.allclose(r, [2, 1, np.sqrt(2), 2])
    assert np.allclose(th, [0, np.pi / 2, np.pi / 4, 3 * np.pi / 4])
    assert np.allclose(ph, [0, 0, np.pi / 2, -3 * np.pi / 4])
    # straight above: theta-hat, phi-hat are the AUT's x, y: a dipole along y has psi = pi/2
    a = np.array([[0.0, 1.0, 0.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    psi, _, _ = G.polarisation(d, a)
    # [1, 0, 0] with a = y: phi-hat = y -> pi/2; [0, 1, 1] with a = x: phi-hat = -x -> -pi/2 folds to pi/2
    # [-1, -1, -sqrt2] with a = z: theta-hat_z = -sin(theta) < 0, a . phi-hat = 0 -> pi folds to 0
    assert np.allclose(psi, [np.pi / 2, np.pi / 2, np.pi / 2, 0.0])
    assert np.allclose(G.fold_psi(np.array([-np.pi / 2, np.pi / 2, 0.7 + np.pi, -2.0])),
                       [np.pi / 2, np.pi / 2, 0.7, np.pi - 2.0])
    # the sign of the dipole is irrelevant
    dd = RNG.normal(size=(20, 3))
    aa = RNG.normal(size=(20, 3))
    assert np.allclose(G.polarisation(dd, aa)[0], G.polarisation(dd, -aa)[0])


def test_spherical_jacobian_matches_finite_differences():
    for d in RNG.normal(size=(10, 3)) * 2:
        _, _, _, J = G.spherical(d[None])
        num = num_jac(lambda x: np.array(G.spherical(x[None])[:3])[:, 0], d)
        assert np.allclose(J[0], num, atol=1e-6)


def test_polarisation_jacobians_match_finite_differences():
    for d, a in zip(RNG.normal(size=(10, 3)) * 2, RNG.normal(size=(10, 3))):
        a /= np.linalg.norm(a)
        psi, Jd, Ja = G.polarisation(d[None], a[None])
        nd = num_jac(lambda x: G.polarisation(x[None], a[None])[0], d)
        na = num_jac(lambda x: G.polarisation(d[None], x[None])[0], a)
        assert np.allclose(Jd[0], nd[0], atol=1e-6) and np.allclose(Ja[0], na[0], atol=1e-6)


def test_source_in_L_jacobians_match_finite_differences():
    R_bc = R_BODY_CAMERA_THESIS
    t_bc = np.array([0.02, -0.01, 0.05])
    lever, axis = np.array([0.1, -0.05, -0.3]), np.array([0.0, 0.6, 0.8])
    p = np.array([1.0, 2.0, 3.0])
    R = so3_exp(np.array([0.1, -0.2, 1.2]))
    M = so3_exp(np.array([0.01, 0.02, -0.03]))
    s, a, J = G.source_in_L(p[None], R[None], M, R_bc, t_bc, lever, axis)

    def f_rot(w):
        s_, a_, _ = G.source_in_L(p[None], (R @ so3_exp(w))[None], M, R_bc, t_bc, lever, axis)
        return np.concatenate([s_[0], a_[0]])

    def f_m(w):
        s_, a_, _ = G.source_in_L(p[None], R[None], M @ so3_exp(w), R_bc, t_bc, lever, axis)
        return np.concatenate([s_[0], a_[0]])

    def f_lever(x):
        return G.source_in_L(p[None], R[None], M, R_bc, t_bc, x, axis)[0][0]

    n = num_jac(f_rot, np.zeros(3))
    assert np.allclose(J["s_rot"][0], n[:3], atol=1e-7) and np.allclose(J["a_rot"][0], n[3:], atol=1e-7)
    n = num_jac(f_m, np.zeros(3))
    assert np.allclose(J["s_m"][0], n[:3], atol=1e-7) and np.allclose(J["a_m"][0], n[3:], atol=1e-7)
    assert np.allclose(J["s_lever"][0], num_jac(f_lever, lever), atol=1e-7)
    # the camera centre is where the landmark factors put it; the source hangs below it
    Q = R @ R_bc @ M @ R_bc.T
    assert np.allclose(s[0], p + R @ t_bc + Q @ (lever - t_bc)) and np.allclose(a[0], Q @ axis)


def test_source_follows_the_camera_not_the_autopilot():
    """An autopilot attitude bias the misalignment absorbs leaves the camera where it is: the
    source follows the camera (R_L_B M-compensated), so it does not move."""
    R_bc = R_BODY_CAMERA_THESIS
    R_true = rot_z(0.4)
    bias = so3_exp(np.array([0.0, 0.0, 0.05]))              # autopilot yaw bias about body z
    R_reported = R_true @ bias
    M = R_bc.T @ bias.T @ R_bc                               # R_reported R_bc M = R_true R_bc
    lever, axis = np.array([0.0, 0.0, -0.3]), np.array([0.0, 1.0, 0.0])
    s, a, _ = G.source_in_L(np.zeros((1, 3)), R_reported[None], M, R_bc, np.zeros(3), lever, axis)
    assert np.allclose(a[0], R_true @ axis) and np.allclose(s[0], R_true @ lever)


def test_aut_frame_and_antenna_coordinates_jacobian():
    s = np.array([[2.0, 3.0, 2.5]])
    a = np.array([[0.0, 1.0, 0.0]])
    d, aA, RT = G.to_aut(s, a, np.array([1.0, 2.0, 0.5]), np.pi / 2)
    assert np.allclose(d, [[1.0, -1.0, 2.0]]) and np.allclose(aA, [[1.0, 0.0, 0.0]])
    for d0, a0 in zip(RNG.normal(size=(5, 3)), RNG.normal(size=(5, 3))):
        y, J = G.antenna_coordinates(d0[None], a0[None])
        x0 = np.concatenate([d0, a0])
        num = num_jac(lambda x: G.antenna_coordinates(x[None, :3], x[None, 3:])[0][0], x0)
        assert np.allclose(J[0], num, atol=1e-6)


def test_interpolated_rotation_and_its_jacobians():
    Ca, Cb = so3_exp(np.array([0.1, 0.2, -0.3])), so3_exp(np.array([0.15, 0.1, -0.2]))
    for w in (0.0, 0.3, 1.0):
        C, Ja, Jb = interpolate_rotation(Ca[None], Cb[None], np.array([w]))
        assert np.allclose(C[0], Ca if w == 0 else Cb if w == 1 else C[0])
        ref = C[0]
        na = num_jac(lambda e: so3_log(ref.T @ interpolate_rotation((Ca @ so3_exp(e))[None], Cb[None],
                                                                     np.array([w]))[0][0]), np.zeros(3))
        nb = num_jac(lambda e: so3_log(ref.T @ interpolate_rotation(Ca[None], (Cb @ so3_exp(e))[None],
                                                                     np.array([w]))[0][0]), np.zeros(3))
        assert np.allclose(Ja[0], na, atol=1e-7) and np.allclose(Jb[0], nb, atol=1e-7)
    C, _, _ = interpolate_rotation(Ca[None], Cb[None], np.array([0.5]))
    assert np.allclose(so3_log(Ca.T @ C[0]), 0.5 * so3_log(Ca.T @ Cb))


def test_bridge_meets_both_frames_and_keeps_the_telemetry_shape():
    pa, pb = np.array([[0.0, 0.0, 1.0]]), np.array([[1.0, 0.1, 1.0]])
    D_ab = np.array([[0.9, 0.0, 0.0]])                        # the telemetry ran 0.1 m short in x
    assert np.allclose(bridge_positions(pa, pb, np.zeros((1, 3)), D_ab, np.array([0.0])), pa)
    assert np.allclose(bridge_positions(pa, pb, D_ab, D_ab, np.array([1.0])), pb)
    mid = bridge_positions(pa, pb, np.array([[0.3, 0.0, 0.0]]), D_ab, np.array([0.5]))
    assert np.allclose(mid, pa + [0.3, 0.0, 0.0] + 0.5 * (pb - pa - D_ab))


def test_averaged_velocity_integral_against_quadrature():
    from fgloc.align import TelemetryTrack
    from fgloc.antenna.source import averaged_antiderivative
    from fgloc.flightdata import Telemetry
    t = np.cumsum(RNG.uniform(0.05, 0.15, 60))
    tel = Telemetry(t=t, v_ned=RNG.normal(size=(60, 3)), rpy=np.zeros((60, 3)))
    track = TelemetryTrack(tel)
    tq = np.linspace(t[10], t[-10], 50)
    W = 0.5
    x = np.linspace(-W, W, 4001)
    w = np.full(len(x), 1.0)
    w[0] = w[-1] = 0.5
    w /= w.sum()
    ref = np.einsum("j,njk->nk", w, track.antiderivative((tq[:, None] + x).ravel()).reshape(len(tq), len(x), 3))
    assert np.allclose(averaged_antiderivative(track, tq, W), ref, atol=1e-6)
    assert np.allclose(averaged_antiderivative(track, tq, 0.0), track.antiderivative(tq))
