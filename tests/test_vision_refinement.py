"""The reprojection-error refinement: exact on exact corners, its Jacobians, its covariance
against the Cramer-Rao bound, the board's shape and scale, and the intrinsics.

Corners here are the true projections of :func:`axxb_cv.synthetic.images.image_scene`
(``render=False``) plus seeded white noise: the estimator is tested on its own model; the
rendered images are in ``test_vision_calibrate.py``.
"""
from __future__ import annotations

import numpy as np
import pytest

from axxb_cv import geometry as geo
from axxb_cv.synthetic.images import image_scene
from axxb_cv.vision._boards import parse_board
from axxb_cv.vision._camera import distortion8, project
from axxb_cv.vision import refinement as rf

SETUPS = ("eye_in_hand", "eye_to_hand")


def _scene(setup, n=12, seed=0, spec="chessboard:9x6:0.02", shape=None, robot_noise=(0.0, 0.0)):
    return image_scene(spec, n, setup=setup, image_size=(1280, 720), render=False, shape=shape,
                       robot_noise=robot_noise, random_state=seed)


def _start(sc, seed, size=0.01):
    """X and Y perturbed by about ``size`` rad and ``size`` of the working distance."""
    rng = np.random.default_rng(seed)
    L = sc.distance
    xi = lambda: np.r_[rng.normal(size=3) * size, rng.normal(size=3) * size * L]  # noqa: E731
    return sc.X @ geo.se3_exp(xi()), sc.Y @ geo.se3_exp(xi())


def _error(X_true, X):
    e = geo.se3_log(geo.se3_inverse(X_true) @ X)
    return np.degrees(np.linalg.norm(e[:3])), np.linalg.norm(e[3:])


@pytest.mark.parametrize("setup", SETUPS)
@pytest.mark.parametrize("robot_noise", ["exact", "auto"])
def test_exact_corners_give_X_to_rounding(setup, robot_noise):
    sc = _scene(setup, seed=3)
    n, N = sc.corners.shape[:2]
    X0, Y0 = _start(sc, 1)
    r = rf.refine_reprojection(sc.T_gripper2base, sc.corners, np.ones((n, N), bool), sc.board,
                               sc.camera_matrix, distortion8(sc.dist_coeffs), X0, Y0, setup=setup,
                               robot_noise=robot_noise)
    rot, trans = _error(sc.X, r.X)
    # From 0.6 deg / 1 % of the distance off, to rounding (the corners are exact).
    assert rot < 1e-8 and trans < 1e-8 * sc.distance
    assert r.rms_px < 1e-7


def test_the_chain_rule_jacobians_match_finite_differences():
    """Every column block (X, Y, intrinsics, scale, shape, robot poses) against central
    differences of the whole model."""
    sc = _scene("eye_in_hand", n=4, seed=5)
    for setup in SETUPS:
        board = sc.board
        G = sc.T_gripper2base if setup == "eye_in_hand" else geo.se3_inverse(sc.T_gripper2base)
        n, N = len(G), board.n_points
        problem = rf._Problem(G_meas=G.copy(), pixels=np.zeros((n, N, 2)), mask=np.ones((n, N), bool),
                              P0=board.object_points(), basis=board.shape_basis(board.object_points()),
                              setup=setup, n_dist=5, refine_intrinsics=True, board_scale=True,
                              board_shape=True, robot_free=True)
        K = sc.camera_matrix
        state = rf._State(X=sc.X, Y=sc.Y, G=G @ geo.se3_exp(np.full((n, 6), 1e-3)),
                          intr=np.array([K[0, 0], K[1, 1], K[0, 2], K[1, 2]]),
                          dist=distortion8(sc.dist_coeffs), scale=1.0, shape=np.array([1e-3, -2e-3, 5e-4]))
        pred, Pc, T, P = rf._predict(problem, state)
        J_g, J_d = rf._jacobians(problem, state, Pc, T, P)
        for k in range(problem.n_global):
            h = np.zeros(problem.n_global)
            h[k] = 1e-6 * (1.0 if k < 12 or k >= 21 else max(1.0, abs(np.r_[state.intr, state.dist[:5]][k - 12])))
            up = rf._predict(problem, rf._apply(problem, state, h, None))[0]
            down = rf._predict(problem, rf._apply(problem, state, -h, None))[0]
            numeric = (up - down) / (2 * h[k])
            assert np.allclose(J_g[..., k], numeric, rtol=1e-5, atol=1e-4 * np.abs(numeric).max()), k
        for c in range(6):
            e = np.zeros((n, 6))
            e[:, c] = 1e-6
            up = rf._predict(problem, rf._apply(problem, state, np.zeros(problem.n_global), e))[0]
            down = rf._predict(problem, rf._apply(problem, state, np.zeros(problem.n_global), -e))[0]
            numeric = (up - down) / 2e-6
            assert np.allclose(J_d[..., c], numeric, rtol=1e-5, atol=1e-4 * np.abs(numeric).max()), c


@pytest.mark.parametrize("setup", SETUPS)
def test_reported_covariance_is_the_fisher_bound_at_the_truth(setup):
    """With the noise levels given and exact corners, the solution is the truth and its
    covariance is the Cramer-Rao bound that fisher_covariance computes independently."""
    sc = _scene(setup, seed=8)
    n, N = sc.corners.shape[:2]
    noise = (0.01, 0.05 * sc.board.square / 20)
    r = rf.refine_reprojection(sc.T_gripper2base, sc.corners, np.ones((n, N), bool), sc.board,
                               sc.camera_matrix, distortion8(sc.dist_coeffs), sc.X, sc.Y, setup=setup,
                               robot_noise=noise, pixel_noise=0.3)
    crb = rf.fisher_covariance(sc.T_gripper2base, sc.X, sc.Y, sc.board, sc.camera_matrix,
                               distortion8(sc.dist_coeffs), setup=setup, pixel_noise=0.3, robot_noise=noise)
    assert np.allclose(r.covariance, crb, rtol=1e-6, atol=1e-12 * np.abs(crb).max())


@pytest.mark.parametrize("setup", SETUPS)
def test_a_bent_board_is_recovered_with_the_shape_model(setup):
    sag = np.array([0.4, -0.25, 0.1]) * 1e-3          # metres: a few tenths of a millimetre
    sc = _scene(setup, n=15, seed=12, shape=sag)
    n, N = sc.corners.shape[:2]
    args = (sc.T_gripper2base, sc.corners, np.ones((n, N), bool), sc.board, sc.camera_matrix,
            distortion8(sc.dist_coeffs), *_start(sc, 2))
    bent = rf.refine_reprojection(*args, setup=setup, board_shape=True, robot_noise="exact")
    flat = rf.refine_reprojection(*args, setup=setup, board_shape=False, robot_noise="exact")
    assert np.allclose(bent.board_shape, sag, atol=1e-9)
    assert _error(sc.X, bent.X)[1] < 1e-8
    # The flat model cannot fit the bend: its residuals show it.
    assert flat.rms_px > 100 * bent.rms_px


def test_intrinsics_and_board_scale_are_refined_jointly():
    sc = _scene("eye_in_hand", n=15, seed=21)
    n, N = sc.corners.shape[:2]
    K0 = sc.camera_matrix.copy()
    K0[0, 0] *= 1.01
    K0[1, 1] *= 0.99
    K0[:2, 2] += (4.0, -3.0)
    d0 = distortion8(sc.dist_coeffs)
    d0[0] += 0.02
    # A printed board 0.5 % larger than its spec: the corners come from the scaled board.
    scaled = sc.corners  # the scene is rendered at the nominal size ...
    board = parse_board(f"chessboard:9x6:{sc.board.square / 1.005!r}")  # ... the spec is 0.5 % small
    r = rf.refine_reprojection(sc.T_gripper2base, scaled, np.ones((n, N), bool), board, K0, d0,
                               *_start(sc, 3, size=0.003), refine_intrinsics=True, n_dist=5,
                               board_scale=True, robot_noise="exact")
    assert np.allclose(r.camera_matrix, sc.camera_matrix, rtol=1e-8, atol=1e-6)
    assert r.board_scale == pytest.approx(1.005, rel=1e-9)
    assert _error(sc.X, r.X)[0] < 1e-7


def test_noise_levels_are_estimated_from_the_residuals():
    sc = _scene("eye_in_hand", n=30, seed=31, robot_noise=(0.02, 0.1e-3))
    rng = np.random.default_rng(32)
    n, N = sc.corners.shape[:2]
    pixels = sc.corners + rng.normal(size=sc.corners.shape) * 0.25
    r = rf.refine_reprojection(sc.T_gripper2base, pixels, np.ones((n, N), bool), sc.board,
                               sc.camera_matrix, distortion8(sc.dist_coeffs), sc.X, sc.Y)
    assert r.pixel_noise == pytest.approx(0.25, rel=0.05)   # 3,240 corners: 1.2 % standard error
    # 30 views give each robot component 90 samples: +-25 % covers the rotation's spread.  The
    # translation noise is near what PnP resolves at 0.5 m, so its estimate spreads more
    # (0.09-0.15 mm for 0.1 mm over seeds 31-37).
    assert r.robot_noise[0] == pytest.approx(0.02, rel=0.25)
    assert r.robot_noise[1] == pytest.approx(0.1e-3, rel=0.6)


def test_outlying_corners_are_bounded_by_the_robust_loss():
    sc = _scene("eye_in_hand", n=12, seed=41)
    rng = np.random.default_rng(42)
    n, N = sc.corners.shape[:2]
    pixels = sc.corners + rng.normal(size=sc.corners.shape) * 0.2
    clean = rf.refine_reprojection(sc.T_gripper2base, pixels, np.ones((n, N), bool), sc.board,
                                   sc.camera_matrix, distortion8(sc.dist_coeffs), sc.X, sc.Y)
    bad = pixels.copy()
    bad[3, 10] += (25.0, -18.0)          # two mis-detected corners
    bad[7, 40] += (-30.0, 12.0)
    r = rf.refine_reprojection(sc.T_gripper2base, bad, np.ones((n, N), bool), sc.board,
                               sc.camera_matrix, distortion8(sc.dist_coeffs), sc.X, sc.Y)
    rot_clean, trans_clean = _error(sc.X, clean.X)
    rot, trans = _error(sc.X, r.X)
    assert rot < 2 * rot_clean + 1e-3 and trans < 2 * trans_clean + 2e-5


@pytest.mark.slow
@pytest.mark.parametrize("setup", SETUPS)
def test_error_reaches_the_cramer_rao_bound(setup):
    """Over 40 trials (seeds 500-539; the code was tuned on seeds 2, 3 and 7 of another scene
    generator) the RMS error of X with white corner noise of 0.3 px and robot noise of
    0.01 deg / 0.05 mm, all noise levels estimated, is within 10 % of the bound, plus the
    Monte-Carlo error of an RMS from 40 samples of 6 components (about 5 %)."""
    sc = _scene(setup, n=12, seed=77, spec="chessboard:14x9:0.02")
    n, N = sc.corners.shape[:2]
    noise = (0.01, 0.05e-3)
    crb = rf.fisher_covariance(sc.T_gripper2base_true, sc.X, sc.Y, sc.board, sc.camera_matrix,
                               distortion8(sc.dist_coeffs), setup=setup, pixel_noise=0.3, robot_noise=noise)
    errors = []
    for seed in range(500, 540):
        rng = np.random.default_rng(seed)
        pixels = sc.corners + rng.normal(size=sc.corners.shape) * 0.3
        G = sc.T_gripper2base_true @ geo.se3_exp(np.c_[rng.normal(size=(n, 3)) * np.radians(noise[0]),
                                                       rng.normal(size=(n, 3)) * noise[1]])
        X0, Y0 = _start(sc, seed, size=0.005)
        r = rf.refine_reprojection(G, pixels, np.ones((n, N), bool), sc.board, sc.camera_matrix,
                                   distortion8(sc.dist_coeffs), X0, Y0, setup=setup)
        errors.append(geo.se3_log(geo.se3_inverse(sc.X) @ r.X))
    e = np.array(errors)
    rot_rms, crb_rot = np.sqrt(np.mean(np.sum(e[:, :3] ** 2, 1))), np.sqrt(np.trace(crb[:3, :3]))
    trans_rms, crb_trans = np.sqrt(np.mean(np.sum(e[:, 3:] ** 2, 1))), np.sqrt(np.trace(crb[3:, 3:]))
    assert rot_rms < 1.15 * crb_rot
    assert trans_rms < 1.15 * crb_trans


def test_camera_model_is_opencvs():
    cv2 = pytest.importorskip("cv2")
    rng = np.random.default_rng(0)
    P = np.c_[rng.uniform(-0.3, 0.3, (50, 2)), rng.uniform(0.5, 1.5, 50)]
    K = np.array([[900.0, 0, 640], [0, 910, 360], [0, 0, 1]])
    for d in ([-0.2, 0.08, 1e-3, -5e-4, -0.01], [-0.2, 0.08, 1e-3, -5e-4, -0.01, 0.01, 0.002, 0.001]):
        ours = project(P, 900.0, 910.0, 640.0, 360.0, distortion8(d))
        theirs = cv2.projectPoints(P, np.zeros(3), np.zeros(3), K, np.array(d))[0][:, 0]
        assert np.abs(ours - theirs).max() < 1e-9
