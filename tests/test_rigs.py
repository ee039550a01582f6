"""Specification of the rig simulator axxb_cv.synthetic.rigs.

A simulated UR5 carries a camera (eye-in-hand) or a chessboard (eye-to-hand); its reported poses
err in the flange frame ("twist"), through its encoders ("joints") or through a wrong kinematic
model ("kinematic"); the camera's poses err isotropically, with a PnP-like covariance
("anisotropic") or as a real PnP solve from noisy, distorted, biased corners ("pnp").

Conventions checked here: eye-in-hand ``G X C = Y`` (G gripper2base, C target2cam, X cam2gripper,
Y target2base), eye-to-hand ``G Y = X C`` (X cam2base, Y target2gripper) with cv2's robot fields
holding base2gripper; a camera error ``(w, v)`` is ``R' = exp(hat(w)) R``, ``t' = t + v`` in the
camera frame, a robot error ``xi`` is ``G' = G se3_exp(xi)`` in the flange frame.
"""
from __future__ import annotations

import importlib.util

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from scipy.stats import kurtosis

import axxb_cv
from axxb_cv import geometry as geo
from axxb_cv.errors import InvalidInputError
from axxb_cv.synthetic import (
    UR5_DH,
    DHParameters,
    PnPCamera,
    Scene,
    body_jacobian,
    camera_covariance,
    forward_kinematics,
    kinematic_absorption,
    perturb_dh,
    random_rig_scene,
    rig_scene,
    simulate_pnp,
)

SETUPS = ["eye_in_hand", "eye_to_hand"]
D1, A2, A3, D4, D5, D6 = 0.089159, -0.425, -0.39225, 0.10915, 0.09465, 0.0823


# ----------------------------------------------------------------------------- helpers

def _camera_errors(scene):
    """(n, 6) errors (w, v) of the measured target2cam: R_meas = exp(hat(w)) R_true, t + v."""
    return _camera_errors_between(scene.T_target2cam, scene.T_target2cam_true)


def _camera_errors_between(T, T_ref):
    """(n, 6) errors (w, v) of target2cam poses T with respect to T_ref."""
    w = geo.so3_log(T[:, :3, :3] @ np.swapaxes(T_ref[:, :3, :3], 1, 2))
    return np.hstack([w, T[:, :3, 3] - T_ref[:, :3, 3]])


def _robot_errors(scene):
    """(n, 6) flange twists xi with T_gripper2base = T_gripper2base_true se3_exp(xi)."""
    return geo.se3_log(geo.se3_inverse(scene.T_gripper2base_true) @ scene.T_gripper2base)


def _mahalanobis_sq(errors, cov):
    return np.einsum("ni,nij,nj->n", errors, np.linalg.inv(cov), errors)


# ----------------------------------------------------------------------------- kinematics

def test_forward_kinematics_at_zero_is_the_published_ur5_home():
    """At q = 0 every joint frame is Rz(0) Tz(d) Tx(a) Rx(alpha), so, step by step:
    frame 1 sits at z = d1 with (x1, y1, z1) = (x0, z0, -y0); a2 and a3 move along x0;
    d4 moves along z3 = -y0, then Rx(pi/2) gives z4 = -z0; d5 moves along z4 (down),
    Rx(-pi/2) gives z5 = -y0 and y5 = z0; d6 moves along z5.  The flange is at
    (a2 + a3, -(d4 + d6), d1 - d5) with axes (x0, z0, -y0)."""
    T = forward_kinematics(np.zeros(6))
    np.testing.assert_allclose(T[:3, 3], [A2 + A3, -(D4 + D6), D1 - D5], atol=1e-15)
    np.testing.assert_allclose(T[:3, 3], [-0.81725, -0.19145, -0.005491], atol=1e-15)
    np.testing.assert_allclose(T[:3, :3], [[1, 0, 0], [0, 0, -1], [0, 1, 0]], atol=1e-15)


def test_forward_kinematics_upright_pose():
    """q = (0, -90, 0, -90, 0, 0) deg holds the arm straight up: the shoulder turns x2 to
    -z0, so a2 and a3 (negative) rise by |a2| + |a3|; the wrist then turns x4 to -x0 with
    z4 = z0, so d5 rises too, and d4, d6 point along -y0.  Axes (x6, y6, z6) = (-x0, -z0, -y0)."""
    q = np.deg2rad([0.0, -90.0, 0.0, -90.0, 0.0, 0.0])
    T = forward_kinematics(q)
    np.testing.assert_allclose(T[:3, 3], [0.0, -(D4 + D6), D1 - A2 - A3 + D5], atol=1e-15)
    np.testing.assert_allclose(T[:3, :3], [[-1, 0, 0], [0, 0, -1], [0, -1, 0]], atol=1e-15)


def test_forward_kinematics_is_a_batched_product_of_dh_transforms():
    rng = np.random.default_rng(0)
    q = rng.uniform(-np.pi, np.pi, (50, 6))

    def one_pose(qi):
        T = np.eye(4)
        for theta, d, a, alpha in zip(qi, UR5_DH.d, UR5_DH.a, UR5_DH.alpha):
            Rz = geo.make_transform(Rotation.from_euler("z", theta).as_matrix(), [0, 0, d])
            Rx = geo.make_transform(Rotation.from_euler("x", alpha).as_matrix(), [a, 0, 0])
            T = T @ Rz @ Rx
        return T

    T = forward_kinematics(q)
    assert T.shape == (50, 4, 4)
    np.testing.assert_allclose(T, np.stack([one_pose(qi) for qi in q]), atol=1e-14)
    np.testing.assert_allclose(forward_kinematics(q[3]), T[3], atol=0)


def test_body_jacobian_is_the_flange_frame_derivative():
    rng = np.random.default_rng(1)
    q = rng.uniform(-np.pi, np.pi, (20, 6))
    J = body_jacobian(q)
    h = 1e-6
    for i in range(6):
        dq = np.zeros(6)
        dq[i] = h
        fd = (geo.se3_log(geo.se3_inverse(forward_kinematics(q - dq)) @ forward_kinematics(q + dq))
              / (2 * h))
        np.testing.assert_allclose(J[:, :, i], fd, atol=1e-8)


def test_dh_parameters_are_validated():
    with pytest.raises(InvalidInputError):
        DHParameters(d=[0.1, 0.2], a=[0.0], alpha=[0.0, 0.0])
    with pytest.raises(InvalidInputError):
        forward_kinematics(np.zeros(5))
    assert UR5_DH.n_joints == 6 and np.all(UR5_DH.theta_offset == 0)


# ----------------------------------------------------------------------------- scenes

@pytest.mark.parametrize("setup", SETUPS)
def test_noise_free_scene_closes_the_loop_exactly(setup):
    s = rig_scene(15, setup=setup, camera_noise="none", robot_noise="none", random_state=4)
    assert isinstance(s, Scene) and s.n_poses == 15
    G, C, X, Y = s.T_gripper2base, s.T_target2cam, s.X_true, s.Y_true
    if setup == "eye_in_hand":
        np.testing.assert_allclose(G @ X @ C, np.broadcast_to(Y, G.shape), atol=1e-12)
    else:
        np.testing.assert_allclose(G @ Y, X @ C, atol=1e-12)
    np.testing.assert_array_equal(G, s.T_gripper2base_true)
    np.testing.assert_array_equal(C, s.T_target2cam_true)
    assert s.cov_target2cam is None and s.cov_gripper2base is None


@pytest.mark.parametrize("setup", SETUPS)
@pytest.mark.parametrize("robot_noise", ["twist", "joints", "kinematic"])
def test_true_poses_of_noisy_scenes_close_the_loop(setup, robot_noise):
    s = rig_scene(10, setup=setup, robot_noise=robot_noise, random_state=5)
    G, C = s.T_gripper2base_true, s.T_target2cam_true
    if setup == "eye_in_hand":
        np.testing.assert_allclose(G @ s.X_true @ C, np.broadcast_to(s.Y_true, G.shape), atol=1e-12)
    else:
        np.testing.assert_allclose(G @ s.Y_true, s.X_true @ C, atol=1e-12)
    assert not np.allclose(s.T_gripper2base, G, atol=1e-7)
    assert not np.allclose(s.T_target2cam, C, atol=1e-7)


def test_eye_to_hand_field_conventions():
    """cv2's robot fields hold base2gripper; T_gripper2base is gripper2base; X is cam2base."""
    s = rig_scene(12, setup="eye_to_hand", camera_noise="none", robot_noise="none", random_state=6)
    H = geo.make_transform(s.R_gripper2base, s.t_gripper2base)
    np.testing.assert_allclose(H, geo.se3_inverse(s.T_gripper2base), atol=1e-14)
    np.testing.assert_array_equal(s.R_target2cam, s.T_target2cam[:, :3, :3])
    np.testing.assert_array_equal(s.X_true[:3, :3], s.R_true)
    R, t = axxb_cv.calibrateHandEye(*s.cv2_args(), method=axxb_cv.CALIB_HAND_EYE_PARK)
    np.testing.assert_allclose(R, s.R_true, atol=1e-8)
    np.testing.assert_allclose(np.ravel(t), s.t_true, atol=1e-8)
    # Noisy: the cv2 fields stay the inverse of the (noisy) reported gripper2base.
    s = rig_scene(12, setup="eye_to_hand", robot_noise="joints", random_state=6)
    H = geo.make_transform(s.R_gripper2base, s.t_gripper2base)
    np.testing.assert_allclose(H, geo.se3_inverse(s.T_gripper2base), atol=1e-14)


@pytest.mark.parametrize("setup", SETUPS)
def test_stations_see_the_board_and_vary_enough(setup):
    camera = PnPCamera()
    s = rig_scene(300, setup=setup, camera_noise="none", robot_noise="none", random_state=7)
    C = s.T_target2cam
    P = camera.object_points()
    pc = np.einsum("nij,kj->nki", C[:, :3, :3], P) + C[:, None, :3, 3]
    u = camera.fx * pc[..., 0] / pc[..., 2] + camera.cx
    v = camera.fy * pc[..., 1] / pc[..., 2] + camera.cy
    assert np.all(pc[..., 2] > 0)
    assert np.all((u >= 0) & (u < camera.width) & (v >= 0) & (v < camera.height))
    centre = C[:, :3, :3] @ camera.board_centre() + C[:, :3, 3]
    dist = np.linalg.norm(centre, axis=1)
    lo, hi = (0.3, 0.8) if setup == "eye_in_hand" else (0.6, 1.4)
    assert np.all((dist >= lo) & (dist <= hi))
    view = np.degrees(np.arccos(np.einsum("ni,ni->n", C[:, :3, 2], centre) / dist))
    assert np.all(view <= camera.max_view_angle_deg)
    # Relative rotations of tens of degrees, about axes spread over the sphere.
    rel = geo.so3_log(C[1:, :3, :3] @ np.swapaxes(C[:-1, :3, :3], 1, 2))
    angle = np.degrees(np.linalg.norm(rel, axis=1))
    assert 25 < np.median(angle) < 120
    axes = rel / np.linalg.norm(rel, axis=1, keepdims=True)
    assert np.linalg.eigvalsh(axes.T @ axes / len(axes))[0] > 0.08


def test_seeded_determinism_and_independent_noise_streams():
    kw = dict(camera_noise="anisotropic", robot_noise="twist", tails=5)
    a = rig_scene(8, random_state=11, **kw)
    b = rig_scene(8, random_state=11, **kw)
    c = rig_scene(8, random_state=12, **kw)
    for name in ("T_gripper2base", "T_target2cam", "X_true", "Y_true", "R_gripper2base"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert not np.allclose(a.T_target2cam, c.T_target2cam)
    # Another robot model: same geometry, same camera noise draws.
    d = rig_scene(8, random_state=11, camera_noise="anisotropic", robot_noise="joints", tails=5)
    np.testing.assert_array_equal(d.X_true, a.X_true)
    np.testing.assert_array_equal(d.T_gripper2base_true, a.T_gripper2base_true)
    np.testing.assert_array_equal(d.T_target2cam, a.T_target2cam)
    assert not np.allclose(d.T_gripper2base, a.T_gripper2base)
    # Another camera level: same geometry and robot noise.
    e = rig_scene(8, random_state=11, camera_noise="isotropic", robot_noise="twist", tails=5)
    np.testing.assert_array_equal(e.T_gripper2base, a.T_gripper2base)


def test_scale_multiplies_every_length():
    m = rig_scene(6, robot_noise="twist", camera_noise="isotropic",
                  robot_sigma=(1e-4, 1e-4), camera_sigma=(3e-4, 2e-4), random_state=2)
    mm = rig_scene(6, robot_noise="twist", camera_noise="isotropic", scale=1000.0,
                   robot_sigma=(1e-4, 0.1), camera_sigma=(3e-4, 0.2), random_state=2)
    for name in ("T_gripper2base", "T_target2cam", "X_true", "T_target2cam_true"):
        A, B = getattr(m, name), getattr(mm, name)
        np.testing.assert_allclose(B[..., :3, :3], A[..., :3, :3], atol=1e-12)
        np.testing.assert_allclose(B[..., :3, 3], 1000.0 * A[..., :3, 3], atol=1e-9)
    D = np.array([1, 1, 1, 1000, 1000, 1000.0])
    np.testing.assert_allclose(mm.cov_target2cam, m.cov_target2cam * np.outer(D, D), rtol=1e-10)


# ----------------------------------------------------------------------------- camera models

def test_anisotropic_camera_noise_has_the_requested_covariance():
    cov = camera_covariance(np.deg2rad(0.1), 1e-4, depth_ratio=5.0, correlation=0.6)
    std = np.sqrt(np.diag(cov))
    assert std[5] == pytest.approx(5 * std[3]) and cov[0, 4] > 0 > cov[1, 3]
    s = rig_scene(4000, camera_noise="anisotropic", robot_noise="none", camera_sigma=cov,
                  random_state=8)
    np.testing.assert_allclose(s.cov_target2cam, np.broadcast_to(cov, (4000, 6, 6)))
    e = _camera_errors(s)
    emp = np.cov(e, rowvar=False)
    np.testing.assert_allclose(np.sqrt(np.diag(emp)) / std, 1.0, atol=0.05)
    np.testing.assert_allclose(emp / np.outer(std, std), cov / np.outer(std, std), atol=0.05)


def test_isotropic_camera_noise_is_today_s_convention():
    s = rig_scene(3000, camera_noise="isotropic", robot_noise="none",
                  camera_sigma=(np.deg2rad(0.05), 2e-4), random_state=9)
    e = _camera_errors(s)
    np.testing.assert_allclose(e[:, :3].std(axis=0), np.deg2rad(0.05), rtol=0.06)
    np.testing.assert_allclose(e[:, 3:].std(axis=0), 2e-4, rtol=0.06)
    assert np.max(np.abs(np.corrcoef(e, rowvar=False) - np.eye(6))) < 0.08


def test_pnp_errors_are_largest_along_the_optical_axis_and_predicted_by_the_jacobian():
    pytest.importorskip("cv2")
    white = PnPCamera(k1=0.0, corner_bias_px=0.0)
    s = rig_scene(500, camera_noise="pnp", robot_noise="none", camera=white, random_state=10)
    cov = s.cov_target2cam
    assert cov.shape == (500, 6, 6)
    np.testing.assert_allclose(cov, np.swapaxes(cov, 1, 2), atol=0)
    assert np.all(np.linalg.eigvalsh(cov) > 0)
    e = _camera_errors(s)
    std = e.std(axis=0)
    assert std[5] > 2.5 * max(std[3], std[4])
    # Per-component: empirical over predicted standard deviation, and Mahalanobis distances.
    ratio = std / np.sqrt(np.mean(np.diagonal(cov, axis1=1, axis2=2), axis=0))
    assert np.all((ratio > 0.5) & (ratio < 2.0))
    z = e / np.sqrt(np.diagonal(cov, axis1=1, axis2=2))
    assert np.all((z.std(axis=0) > 0.7) & (z.std(axis=0) < 1.4))
    assert 4.8 < np.mean(_mahalanobis_sq(e, cov)) < 7.2
    # The white part is unbiased along the optical axis.
    assert abs(e[:, 5].mean()) < 4 * std[5] / np.sqrt(len(e))


def test_pnp_systematic_part_is_repeatable_and_does_not_average_out():
    """The systematic error (measured minus white-noise-only, same pixel noise) is a function
    of the pose: the same for two noise draws, with a mean over the stations that is not zero."""
    pytest.importorskip("cv2")
    C = rig_scene(200, camera_noise="none", robot_noise="none", random_state=12).T_target2cam
    white = PnPCamera(k1=0.0, corner_bias_px=0.0)

    def systematic(camera, seed):
        T_sys, _ = simulate_pnp(C, camera=camera, random_state=seed)
        T_white, _ = simulate_pnp(C, camera=white, random_state=seed)
        return _camera_errors_between(T_sys, T_white)

    for camera, sign in ((PnPCamera(k1=0.0, corner_bias_px=0.1), 1.0),    # image shrinks: farther
                         (PnPCamera(k1=0.02, corner_bias_px=0.0), -1.0)):  # image grows: nearer
        d1, d2 = systematic(camera, 1), systematic(camera, 2)
        for k in range(6):
            assert np.corrcoef(d1[:, k], d2[:, k])[0, 1] > 0.99
        assert sign * d1[:, 5].mean() > 0.5 * np.sqrt(np.mean(d1[:, 5] ** 2))
        assert np.sqrt(np.mean(d1[:, 5] ** 2)) > 1e-4                  # a tenth of a mm or more


def test_simulate_pnp_round_trip_and_scale():
    pytest.importorskip("cv2")
    s = rig_scene(5, camera_noise="none", robot_noise="none", random_state=13)
    exact = PnPCamera(k1=0.0, corner_bias_px=0.0)
    T, cov = simulate_pnp(s.T_target2cam, camera=exact, pixel_sigma=0.0)
    np.testing.assert_allclose(T, s.T_target2cam, atol=1e-9)
    T_mm, cov_mm = simulate_pnp(s.T_target2cam * [1, 1, 1, 1000.0], camera=exact, pixel_sigma=0.3,
                                scale=1000.0, random_state=0)
    T_m, cov_m = simulate_pnp(s.T_target2cam, camera=exact, pixel_sigma=0.3, random_state=0)
    np.testing.assert_allclose(T_mm[:, :3, 3], 1000.0 * T_m[:, :3, 3], rtol=1e-7)
    np.testing.assert_allclose(cov_mm[:, 3:, 3:], 1e6 * cov_m[:, 3:, 3:], rtol=1e-7)


def test_pnp_without_opencv_raises_the_install_hint(monkeypatch):
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "cv2" else real(name, *a))
    with pytest.raises(InvalidInputError, match=r'pip install "axxb-cv\[opencv\]"'):
        rig_scene(4, camera_noise="pnp", random_state=0)
    with pytest.raises(InvalidInputError, match="opencv"):
        simulate_pnp(np.tile(np.eye(4), (2, 1, 1)))


# ----------------------------------------------------------------------------- robot models

def test_twist_noise_is_right_multiplied_in_the_flange_frame():
    s = rig_scene(3000, camera_noise="none", robot_noise="twist",
                  robot_sigma=(np.deg2rad(0.02), 3e-4), random_state=14)
    xi = _robot_errors(s)
    np.testing.assert_allclose(xi[:, :3].std(axis=0), np.deg2rad(0.02), rtol=0.06)
    np.testing.assert_allclose(xi[:, 3:].std(axis=0), 3e-4, rtol=0.06)
    assert 5.6 < np.mean(_mahalanobis_sq(xi, s.cov_gripper2base)) < 6.4


@pytest.mark.parametrize("setup", SETUPS)
def test_joint_noise_covariance_is_pushed_through_the_jacobian(setup):
    s = rig_scene(2000, setup=setup, camera_noise="none", robot_noise="joints", random_state=15)
    xi = _robot_errors(s)
    assert 5.6 < np.mean(_mahalanobis_sq(xi, s.cov_gripper2base)) < 6.4
    q = s.noise_model["joint_angles"]
    np.testing.assert_allclose(s.T_gripper2base_true, forward_kinematics(q), atol=1e-15)


def test_kinematic_model_errors_are_smooth_and_pose_dependent():
    real = perturb_dh(random_state=16)
    assert np.max(np.abs(real.d - UR5_DH.d)) < 5 * 5e-4 and np.any(real.theta_offset != 0)
    rng = np.random.default_rng(16)
    q = rng.uniform(-np.pi, np.pi, (200, 6))

    def error(qq):
        return geo.se3_log(geo.se3_inverse(forward_kinematics(qq, real)) @ forward_kinematics(qq))

    e = error(q)
    near = error(q + 1e-3 * rng.standard_normal(q.shape))     # ~0.06 deg away
    far = error(rng.uniform(-np.pi, np.pi, q.shape))
    step = np.linalg.norm(near - e, axis=1)
    spread = np.linalg.norm(far - e, axis=1)
    assert np.median(np.linalg.norm(e[:, 3:], axis=1)) > 5e-4    # mm-level absolute errors
    assert np.max(step) < 0.02 * np.median(spread)               # nearby -> nearby
    assert np.median(spread) > 0.5 * np.median(np.linalg.norm(e, axis=1))   # not a constant


def test_kinematic_scene_reports_the_nominal_model_of_a_perturbed_arm():
    s = rig_scene(10, camera_noise="none", robot_noise="kinematic",
                  robot_sigma=(0.0, 5e-4, np.deg2rad(0.05)), random_state=17)
    q, real = s.noise_model["joint_angles"], s.noise_model["dh_true"]
    np.testing.assert_allclose(s.T_gripper2base, forward_kinematics(q, UR5_DH), atol=1e-15)
    np.testing.assert_allclose(s.T_gripper2base_true, forward_kinematics(q, real), atol=1e-15)
    err = np.linalg.norm(s.T_gripper2base[:, :3, 3] - s.T_gripper2base_true[:, :3, 3], axis=1)
    assert np.all(err > 1e-4) and np.all(err < 1e-2)


def test_kinematic_absorption_splits_the_model_error_at_both_ends():
    real = perturb_dh(random_state=18)
    E, K, hybrid = kinematic_absorption(real)
    q = np.random.default_rng(18).uniform(-np.pi, np.pi, (50, 6))
    np.testing.assert_allclose(forward_kinematics(q, real), E @ forward_kinematics(q, hybrid) @ K,
                               atol=1e-14)
    # the hybrid arm keeps the real middle of the chain and the nominal ends
    assert hybrid.d[0] == UR5_DH.d[0] and hybrid.d[-1] == UR5_DH.d[-1] and hybrid.d[2] == real.d[2]
    assert hybrid.alpha[0] == real.alpha[0] and hybrid.alpha[-1] == UR5_DH.alpha[-1]


def _end_errors_only(seed):
    """A real arm whose model errors are all in the six parameters the ends absorb."""
    rng = np.random.default_rng(seed)
    ends, last = np.zeros(6), np.zeros(6)
    ends[[0, -1]], last[-1] = 1.0, 1.0
    return DHParameters(d=UR5_DH.d + 1e-3 * rng.standard_normal(6) * ends,
                        a=UR5_DH.a + 1e-3 * rng.standard_normal(6) * last,
                        alpha=UR5_DH.alpha + 0.01 * rng.standard_normal(6) * last,
                        theta_offset=UR5_DH.theta_offset + 0.01 * rng.standard_normal(6) * ends)


@pytest.mark.parametrize("setup", SETUPS)
def test_noise_free_poses_of_a_wrong_model_determine_the_identifiable_transforms(setup):
    # With only end errors the nominal model's poses fit X', Y' exactly: a calibration must
    # return X' = X_identifiable, not X_true, which no data of this robot can reveal.
    real = _end_errors_only(19)
    E, K, hybrid = kinematic_absorption(real)
    np.testing.assert_allclose(forward_kinematics(np.zeros(6), hybrid), forward_kinematics(np.zeros(6)),
                               atol=1e-15)
    s = rig_scene(12, setup=setup, camera_noise="none", robot_noise="none", random_state=19)
    q = s.noise_model["joint_angles"]
    G_real, G_nominal = forward_kinematics(q, real), forward_kinematics(q)
    if setup == "eye_in_hand":       # G X C = Y
        C = geo.se3_inverse(s.X_true) @ geo.se3_inverse(G_real) @ s.Y_true
        X_id = K @ s.X_true
    else:                            # G Y = X C
        C = geo.se3_inverse(s.X_true) @ G_real @ s.Y_true
        X_id = geo.se3_inverse(E) @ s.X_true
    X = axxb_cv.calibrate_hand_eye(G_nominal, C, setup=setup, method="park").X
    np.testing.assert_allclose(X, X_id, atol=1e-9)
    assert np.linalg.norm(X[:3, 3] - s.X_true[:3, 3]) > 1e-4   # the end errors did move it


def test_rig_scenes_record_the_identifiable_transforms():
    plain = rig_scene(8, robot_noise="twist", random_state=20)
    np.testing.assert_array_equal(plain.X_identifiable, plain.X_true)
    for setup in SETUPS:
        s = rig_scene(8, setup=setup, robot_noise="kinematic", camera_noise="none", random_state=20)
        E, K, _ = kinematic_absorption(s.noise_model["dh_true"])
        if setup == "eye_in_hand":
            expected = K @ s.X_true, geo.se3_inverse(E) @ s.Y_true
        else:
            expected = geo.se3_inverse(E) @ s.X_true, K @ s.Y_true
        np.testing.assert_allclose(s.X_identifiable, expected[0], atol=1e-15)
        np.testing.assert_allclose(s.Y_identifiable, expected[1], atol=1e-15)


# ----------------------------------------------------------------------------- heavy tails

@pytest.mark.slow
@pytest.mark.parametrize("which", ["robot", "camera"])
def test_student_t_tails_keep_the_covariance_and_raise_the_kurtosis(which):
    kw = (dict(camera_noise="none", robot_noise="twist") if which == "robot"
          else dict(camera_noise="anisotropic", robot_noise="none"))
    errors = _robot_errors if which == "robot" else _camera_errors
    gauss = errors(rig_scene(6000, random_state=18, **kw))
    heavy_scene = rig_scene(6000, tails=6, random_state=18, **kw)
    heavy = errors(heavy_scene)
    cov = (heavy_scene.cov_gripper2base if which == "robot" else heavy_scene.cov_target2cam)[0]
    np.testing.assert_allclose(heavy.std(axis=0) / np.sqrt(np.diag(cov)), 1.0, atol=0.12)
    np.testing.assert_allclose(gauss.std(axis=0) / np.sqrt(np.diag(cov)), 1.0, atol=0.05)
    # Excess kurtosis: 0 for a Gaussian, 6 / (dof - 4) = 3 for Student-t with 6 dof.
    assert np.all(np.abs(kurtosis(gauss, axis=0)) < 0.3)
    assert np.all(kurtosis(heavy, axis=0) > 1.2)


# ----------------------------------------------------------------------------- mixture and inputs

def test_random_rig_scene_draws_a_mixture():
    models = ("isotropic", "anisotropic")
    drawn = [random_rig_scene(6, camera_models=models, random_state=k) for k in range(12)]
    again = random_rig_scene(6, camera_models=models, random_state=3)
    np.testing.assert_array_equal(again.T_target2cam, drawn[3].T_target2cam)
    info = [s.noise_model for s in drawn]
    assert {i["robot_noise"] for i in info} == {"twist", "joints", "kinematic"}
    assert {i["camera_noise"] for i in info} == set(models)
    assert {s.setup for s in drawn} == set(SETUPS)
    assert any(i["camera_tails"] is None for i in info) and any(i["robot_tails"] for i in info)
    for s in drawn:
        assert s.cov_target2cam.shape == (6, 6, 6) and s.cov_gripper2base.shape == (6, 6, 6)


def test_invalid_arguments_raise_invalid_input_error():
    bad = [
        dict(setup="hand_in_eye"), dict(camera_noise="gaussian"), dict(robot_noise="dh"),
        dict(robot_noise="twist", robot_sigma=0.1), dict(camera_sigma=np.eye(5)),
        dict(camera_sigma=-np.eye(6)), dict(tails=0), dict(tails=(3, 4, 5)), dict(scale=0),
        dict(spread=0), dict(robot_noise="kinematic", robot_sigma=(1e-4, 1e-4)),
    ]
    for kw in bad:
        with pytest.raises(InvalidInputError):
            rig_scene(4, random_state=0, **kw)
    with pytest.raises(InvalidInputError):
        rig_scene(1)
    with pytest.raises(InvalidInputError):
        camera_covariance(correlation=1.0)
