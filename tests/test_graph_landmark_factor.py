"""The calibrated landmark factor (misalignment, landmark variable, rolling shutter with the
neighbour poses' velocity, readout time): every Jacobian against central differences on the
variables' own retractions, in both measurement kinds; a global shutter and no misalignment
reduce it to the plain RAE factor."""
from __future__ import annotations

import numpy as np
import pytest

from fgloc.camera import Lens, intrinsics_vector, project_with_jacobians, with_intrinsics
from fgloc.frames import R_BODY_CAMERA_THESIS, rot_x, rot_z, so3_exp
from fgloc.graph import factors as F
from fgloc.models import cartesian_to_rae

K = np.array([[2571.4, 0.0, 1296.0], [0.0, 2571.4, 972.0], [0.0, 0.0, 1.0]])
DIST = np.array([-0.03, 0.02, 0.001, -0.0005, 0.003])
LENS = Lens(K, DIST)


def scene(rng, c):
    R_k = rot_z(0.4) @ rot_x(0.05)
    p_k = np.array([0.3, 0.8, 3.0])
    R_a, R_b, R_c = rot_z(0.39), rot_z(0.41), rot_z(0.425) @ rot_x(0.052)
    p_a, p_b, p_c = p_k - [0.1, 0.02, 0.0], p_k + [0.1, 0.03, 0.01], p_k + [0.19, 0.07, 0.015]
    lm = np.array([0.2, 1.1, 0.0])
    offs = np.zeros((c, 3)) if c == 1 else np.column_stack([rng.uniform(0, 0.14, c), rng.uniform(0, 0.21, c),
                                                            np.zeros(c)])
    return dict(R_k=R_k, p_k=p_k, p_a=p_a, R_a=R_a, p_b=p_b, R_b=R_b, p_c=p_c, R_c=R_c, lm=lm, offs=offs,
                rho=rng.uniform(0.2, 0.8, c), omega=np.array([0.05, -0.1, 0.2]),
                M=so3_exp(np.array([0.01, -0.008, 0.006])), t_bc=np.array([0.01, 0.0, -0.02]))


#: the neighbour frames k-1, k+1, k+2, seconds from frame k (the cubic)
H = np.array([[-0.2, 0.25, 0.45]])


def neighbours(s):
    return (np.stack([s["p_a"], s["p_b"], s["p_c"]])[None], np.stack([s["R_a"], s["R_b"], s["R_c"]])[None])


def evaluate(kind, s, readout, z, jac=True, camera=LENS):
    p_n, R_n = neighbours(s)
    return F.landmark_error(kind, s["R_k"][None], s["p_k"][None], p_n, R_n, H, s["rho"][None], readout,
                            None if s["omega"] is None else s["omega"][None],
                            s["lm"][None], s["offs"][None], s["M"], R_BODY_CAMERA_THESIS, s["t_bc"],
                            z, camera=camera, jacobians=jac, lens_jacobian=True)


def perturbed(s, name, d):
    s = dict(s)
    if name in ("pose", "pose_a", "pose_b", "pose_c"):
        Rk, pk = {"pose": ("R_k", "p_k"), "pose_a": ("R_a", "p_a"), "pose_b": ("R_b", "p_b"),
                  "pose_c": ("R_c", "p_c")}[name]
        s[pk] = s[pk] + s[Rk] @ d[3:]
        s[Rk] = s[Rk] @ so3_exp(d[:3])
    elif name == "misalignment":
        s["M"] = s["M"] @ so3_exp(d)
    elif name == "landmark":
        s["lm"] = s["lm"] + d
    elif name == "landmark_yaw":                 # the offsets turn about Z_L
        c, sn = np.cos(d[0]), np.sin(d[0])
        s["offs"] = s["offs"] @ np.array([[c, -sn, 0.0], [sn, c, 0.0], [0.0, 0.0, 1.0]]).T
    return s


@pytest.mark.parametrize("rates", ["telemetry", "poses"])
@pytest.mark.parametrize("kind,c", [("rae", 1), ("corners", 12)])
def test_landmark_factor_jacobians_match_central_differences(kind, c, rates):
    rng = np.random.default_rng(3)
    s = scene(rng, c)
    if rates == "poses":                      # the body rate from the neighbour poses' rotations
        s["omega"] = None
    readout = 0.05
    z = np.zeros((1, 3)) if kind == "rae" else np.zeros((1, c, 2))
    e0, J = evaluate(kind, s, readout, z)
    for name, dim in (("pose", 6), ("pose_a", 6), ("pose_b", 6), ("pose_c", 6), ("misalignment", 3), ("landmark", 3),
                      ("landmark_yaw", 1)):
        num = np.empty((e0.shape[1], dim))
        for j in range(dim):
            d = np.zeros(dim)
            d[j] = 1e-6
            ep = evaluate(kind, perturbed(s, name, d), readout, z, False)[0]
            em = evaluate(kind, perturbed(s, name, -d), readout, z, False)[0]
            num[:, j] = (ep - em)[0] / 2e-6
        ana = getattr(J, name)[0]
        scale = max(1.0, np.abs(num).max())
        np.testing.assert_allclose(ana, num, atol=2e-5 * scale, err_msg=name)
    if kind == "corners":                     # the lens, [fx, fy, cx, cy, k1, k2, p1, p2]
        k0 = intrinsics_vector(LENS)
        num = np.empty((e0.shape[1], 8))
        for j in range(8):
            h = 1e-4 if j < 4 else 1e-7
            cams = [with_intrinsics(LENS, k0 + sgn * h * np.eye(8)[j]) for sgn in (1, -1)]
            ep, em = (evaluate(kind, s, readout, z, False, camera=cam)[0] for cam in cams)
            num[:, j] = (ep - em)[0] / (2 * h)
        np.testing.assert_allclose(J.intrinsics[0], num, rtol=1e-6, atol=1e-6 * np.abs(num).max())
    num = (evaluate(kind, s, readout + 1e-7, z, False)[0] - evaluate(kind, s, readout - 1e-7, z, False)[0]) / 2e-7
    np.testing.assert_allclose(J.readout[0, :, 0], num[0], atol=2e-5 * max(1.0, np.abs(num).max()))
    assert np.abs(J.pose_a).max() > 0 and np.abs(J.readout).max() > 0      # the premise: the shutter acts


def test_global_shutter_without_misalignment_is_the_plain_rae_factor():
    rng = np.random.default_rng(4)
    s = scene(rng, 1)
    s["M"], s["t_bc"] = np.eye(3), np.zeros(3)
    z = cartesian_to_rae(np.array([[0.1, -0.2, -2.9]]))
    e, J = evaluate("rae", s, 0.0, z)
    e1, Hp, Hl = F.rae_error(s["R_k"] @ R_BODY_CAMERA_THESIS @ R_BODY_CAMERA_THESIS.T, s["p_k"], s["lm"], z[0])
    np.testing.assert_allclose(e[0], e1, atol=1e-12)
    np.testing.assert_allclose(J.pose[0], Hp, atol=1e-12)
    np.testing.assert_allclose(J.landmark[0], Hl, atol=1e-12)
    assert not any(np.any(getattr(J, n)) for n in F.NEIGHBOUR_SLOTS)   # no shutter: the neighbours do not enter


def test_projection_jacobian_matches_opencv():
    import cv2
    rng = np.random.default_rng(5)
    X = np.column_stack([rng.uniform(-1, 1, 20), rng.uniform(-0.8, 0.8, 20), rng.uniform(2, 4, 20)])
    uv, J, _ = project_with_jacobians(X, LENS)
    ref, _ = cv2.projectPoints(X, np.zeros(3), np.zeros(3), K, DIST)
    np.testing.assert_allclose(uv, ref.reshape(-1, 2), atol=1e-9)
    for a in range(3):
        d = np.zeros(3)
        d[a] = 1e-6
        num = (project_with_jacobians(X + d, LENS)[0] - project_with_jacobians(X - d, LENS)[0]) / 2e-6
        np.testing.assert_allclose(J[:, :, a], num, atol=1e-4)


@pytest.mark.parametrize("h,degree", [([-0.2, 0.25, 0.45], 3), ([-0.2, 0.25, 0.0], 2), ([0.0, 0.25, 0.45], 2),
                                      ([-0.2, 0.0, 0.0], 1), ([0.0, 0.0, 0.0], 0)])
def test_shutter_weights_reproduce_polynomials_through_the_frames_present(h, degree):
    """x(tau) - x_k = sum_j c_j (x_j - x_k) is exact for a polynomial of the degree the nodes
    present carry (the Lagrange interpolant through frame k and them); d/dtau numerically."""
    h = np.array([h])
    tau = np.array([[0.0, 0.01, 0.03, 0.05]])
    c, d = F.shutter_weights(h, tau)
    coef = np.array([0.7, -1.3, 2.1, -0.4])[:degree + 1]
    x = lambda t: np.polyval(coef[::-1], t)                  # noqa: E731
    interp = (c * (x(h)[:, None, :] - x(0.0))).sum(-1)
    np.testing.assert_allclose(interp, x(tau) - x(0.0), atol=1e-12)
    cp, _ = F.shutter_weights(h, tau + 1e-7)
    cm, _ = F.shutter_weights(h, tau - 1e-7)
    np.testing.assert_allclose(d, (cp - cm) / 2e-7, atol=1e-6)
    assert np.all(c[..., np.asarray(h[0]) == 0] == 0)        # an absent neighbour has no weight
