"""The board renderer (``axxb_cv.synthetic.images``): OpenCV finds the features of its images
where the ground truth says they are.

Noise-free 640 x 480 renders (blur 0.7 px, which OpenCV's sub-pixel refiners like, and
``supersample=8``), seeds 1-3 per board.  The tolerances come from measuring the same
detectors on 20 other scenes (seeds 1000-1019, 3 views each; worst RMS / worst single point
over the 60 views, noise-free):

=================================================  ==================  ===================
board and detector                                 measured RMS / max  test: RMS / max
=================================================  ==================  ===================
chessboard 9x6, findChessboardCorners+cornerSubPix 0.063 / 0.129 px    0.10 / 0.25 px
marker chessboard 9x6, SB + CALIB_CB_MARKER        0.336 / 1.040 px    0.50 / 1.50 px
the same corners after cornerSubPix (3 x 3)        0.063 / 0.140 px    0.10 / 0.25 px
ChArUco 7x5 DICT_5X5_100, CharucoDetector          0.067 / 0.171 px    0.10 / 0.30 px
circles 4x11, findCirclesGrid (asymmetric)         0.025 / 0.055 px    0.04 / 0.10 px
bent chessboard, cornerSubPix vs bent truth        0.064 / 0.135 px    0.10 / 0.25 px
=================================================  ==================  ===================

(mean RMS over the 60 views: 0.029, 0.144, 0.033, 0.033, 0.019 and 0.029 px.)  Against the
flat board's projections the bent board's corners are 0.28-1.43 px RMS off.

``findChessboardCornersSB`` places the corners next to the marker circles up to ~1 px off
(its sector-based estimate sees the circles); a small ``cornerSubPix`` window does not.
"""
from __future__ import annotations

import numpy as np
import pytest

cv2 = pytest.importorskip("cv2")

from axxb_cv import geometry as geo  # noqa: E402
from axxb_cv.synthetic import images  # noqa: E402
from axxb_cv.synthetic.images import (  # noqa: E402
    feature_points_3d, image_scene, marker_corner_order, project, render_view)
from axxb_cv.vision._boards import parse_board  # noqa: E402

SIZE = (640, 480)
SUBPIX = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 100, 1e-5)

CHESS = "chessboard:9x6:20"
MARKERS = "chessboard:9x6:20:markers"
CHARUCO = "charuco:7x5:0.04:0.03:DICT_5X5_100"
CIRCLES = "circles:4x11:0.02"


def _errors(detected, truth):
    e = np.linalg.norm(np.asarray(detected, float).reshape(-1, 2) - truth, axis=1)
    return float(np.sqrt(np.mean(e ** 2))), float(e.max())


def _views(spec, seed, n=3, shape=None):
    """Noise-free renders of ``n`` views of a seeded scene, with the scene."""
    scene = image_scene(spec, n, image_size=SIZE, shape=shape, render=False, random_state=seed)
    imgs = [render_view(spec, scene.camera_matrix, scene.dist_coeffs, T, SIZE, shape=shape,
                        blur_px=0.7, supersample=8) for T in scene.T_target2cam]
    return scene, imgs


def _turn(board, T, angle):
    """``T`` composed with a turn of the board by ``angle`` (rad) about its normal through
    its centre (an in-plane rotation of the board in the image)."""
    P = parse_board(board).object_points()
    centre = (P.min(axis=0) + P.max(axis=0)) / 2
    H = geo.make_transform(geo.so3_exp(np.array([0.0, 0.0, angle])), np.zeros(3))
    H[:3, 3] = centre - H[:3, :3] @ centre
    return T @ H


def detect_chessboard(img, board):
    """Plain chessboard: findChessboardCorners, then cornerSubPix (11 x 11 window)."""
    ok, c = cv2.findChessboardCorners(img, parse_board(board).point_grid)
    assert ok
    return cv2.cornerSubPix(img, c, (5, 5), (-1, -1), SUBPIX).reshape(-1, 2)


def _unflip(detected, truth):
    """A plain chessboard's order is OpenCV's up to a half-turn; take the one that fits."""
    if np.linalg.norm(detected[0] - truth[0]) > np.linalg.norm(detected[-1] - truth[0]):
        return detected[::-1]
    return detected


def detect_markers(img, board):
    """Marker chessboard: findChessboardCornersSB with CALIB_CB_MARKER (raw and refined)."""
    ok, c = cv2.findChessboardCornersSB(img, parse_board(board).point_grid, flags=cv2.CALIB_CB_MARKER)
    assert ok
    refined = cv2.cornerSubPix(img, c.copy(), (3, 3), (-1, -1), SUBPIX)
    return c.reshape(-1, 2), refined.reshape(-1, 2)


def detect_charuco(img, board):
    """ChArUco: cv2.aruco.CharucoDetector; returns (ids, corners)."""
    b = parse_board(board)
    dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, b.dictionary))
    cv_board = cv2.aruco.CharucoBoard((b.cols, b.rows), b.square, b.marker, dictionary)
    corners, ids, _, _ = cv2.aruco.CharucoDetector(cv_board).detectBoard(img)
    assert ids is not None
    return ids.ravel(), corners.reshape(-1, 2)


def detect_circles(img, board):
    """Asymmetric circle grid: findCirclesGrid."""
    ok, c = cv2.findCirclesGrid(img, parse_board(board).point_grid, flags=cv2.CALIB_CB_ASYMMETRIC_GRID)
    assert ok
    return c.reshape(-1, 2)


@pytest.mark.parametrize("seed", [1, 2])
def test_chessboard_corners_where_the_truth_is(seed):
    scene, imgs = _views(CHESS, seed, n=2)
    for img, truth in zip(imgs, scene.corners):
        rms, worst = _errors(_unflip(detect_chessboard(img, CHESS), truth), truth)
        assert rms < 0.10 and worst < 0.25, (rms, worst)


@pytest.mark.slow
def test_marker_chessboard_order_is_the_same_in_every_view():
    """OpenCV's marker numbering (marker_corner_order) holds upright, tilted and turned by
    90, 180 and 270 deg in the plane; it is a mirror image of object_points()."""
    scene = image_scene(MARKERS, 3, image_size=SIZE, render=False, random_state=3)
    order = marker_corner_order(MARKERS)
    P = parse_board(MARKERS).object_points()
    K, d = scene.camera_matrix, scene.dist_coeffs
    for T0 in scene.T_target2cam:
        for T in (T0, _turn(MARKERS, T0, np.pi)):
            img = render_view(MARKERS, K, d, T, SIZE, blur_px=0.7, supersample=8)
            truth = project(P, K, d, T)[order]
            raw, refined = detect_markers(img, MARKERS)
            rms, worst = _errors(raw, truth)
            assert rms < 0.50 and worst < 1.50, (rms, worst)
            rms, worst = _errors(refined, truth)
            assert rms < 0.10 and worst < 0.25, (rms, worst)
    # in-plane quarter turns too (the L of the markers, not the image, sets the order)
    for angle in (0.5 * np.pi, 1.5 * np.pi):
        T = _turn(MARKERS, scene.T_target2cam[0], angle)
        img = render_view(MARKERS, K, d, T, SIZE, blur_px=0.7, supersample=8)
        raw, _ = detect_markers(img, MARKERS)
        assert _errors(raw, project(P, K, d, T)[order])[1] < 1.50
    # the mirror: detected row r is object row ROWS - 1 - r
    assert list(order[:9]) == list(range(45, 54)) and list(order[-9:]) == list(range(9))


def test_charuco_corners_where_the_truth_is():
    scene, imgs = _views(CHARUCO, 1)
    P = parse_board(CHARUCO).object_points()
    for img, T in zip(imgs, scene.T_target2cam):
        ids, corners = detect_charuco(img, CHARUCO)
        # CharucoDetector drops a corner or two next to the edge in oblique views
        assert len(ids) >= parse_board(CHARUCO).n_points - 4
        truth = project(P, scene.camera_matrix, scene.dist_coeffs, T)[ids]
        rms, worst = _errors(corners, truth)
        assert rms < 0.10 and worst < 0.30, (rms, worst)


def test_circle_grid_centres_where_the_truth_is():
    scene, imgs = _views(CIRCLES, 1)
    for img, truth in zip(imgs, scene.corners):
        rms, worst = _errors(detect_circles(img, CIRCLES), truth)
        assert rms < 0.04 and worst < 0.10, (rms, worst)


def test_bent_board_follows_the_bent_points():
    shape = np.array([3.0, -2.0, 1.5])          # mm of sag on a 20 mm-square board
    scene, imgs = _views(CHESS, 2, n=2, shape=shape)
    flat = feature_points_3d(CHESS)
    assert np.allclose(scene.shape, shape)
    for img, T, truth in zip(imgs, scene.T_target2cam, scene.corners):
        detected = _unflip(detect_chessboard(img, CHESS), truth)
        rms, worst = _errors(detected, truth)
        assert rms < 0.10 and worst < 0.25, (rms, worst)
        # and the bend is visible: the flat board's projections are far off
        assert _errors(detected, project(flat, scene.camera_matrix, scene.dist_coeffs, T))[0] > 0.15
    bent = feature_points_3d(CHESS, shape)
    b = parse_board(CHESS)
    assert np.allclose(bent[:, :2], b.object_points()[:, :2])
    assert np.allclose(bent[:, 2], b.shape_basis(bent) @ shape)


def test_undistortion_round_trip_below_1e6_px():
    K, d = images.default_camera((1920, 1080))
    for dist in (d, np.array([-0.3, 0.1, 1e-3, -5e-4, -0.02, 0.01, 1e-3, 5e-4])):
        Kc, k = images._camera(K, dist)
        u, v = np.meshgrid(np.linspace(-0.5, 1919.5, 97), np.linspace(-0.5, 1079.5, 61))
        x, y = images._pixels_to_rays(u.ravel(), v.ravel(), Kc, k)
        rays = np.stack([x, y, np.ones_like(x)], 1)
        uv = cv2.projectPoints(rays, np.zeros(3), np.zeros(3), K, dist)[0]
        assert np.abs(uv.reshape(-1, 2) - np.stack([u.ravel(), v.ravel()], 1)).max() < 1e-6


def test_seeded_noise_and_grey_levels():
    scene = image_scene(CHESS, 2, image_size=SIZE, render=False, random_state=5)
    args = (CHESS, scene.camera_matrix, scene.dist_coeffs, scene.T_target2cam[0], SIZE)
    clean = render_view(*args)
    a = render_view(*args, noise_std=3.0, random_state=9)
    assert np.array_equal(a, render_view(*args, noise_std=3.0, random_state=9))
    assert not np.array_equal(a, render_view(*args, noise_std=3.0, random_state=10))
    diff = a.astype(float) - clean
    assert 2.7 < diff.std() < 3.3 and abs(diff.mean()) < 0.1
    values = set(np.unique(clean))
    assert {round(images.DARK), round(images.WHITE), round(images.BACKGROUND)} <= values


def test_units_do_not_change_the_images():
    """The same seeded scene in millimetres and in metres renders the same pixels."""
    mm = image_scene(CHESS, 2, image_size=SIZE, random_state=8, noise_std=0.0, blur_px=0.0)
    m = image_scene("chessboard:9x6:0.02", 2, image_size=SIZE, random_state=8, noise_std=0.0,
                    blur_px=0.0)
    assert np.allclose(m.T_target2cam[:, :3, 3] * 1000, mm.T_target2cam[:, :3, 3])
    assert np.allclose(m.corners, mm.corners, atol=1e-9)
    for a, b in zip(mm.images, m.images):
        assert np.mean(a != b) < 1e-3 and np.abs(a.astype(int) - b).max() <= 1


@pytest.mark.parametrize("setup", ["eye_in_hand", "eye_to_hand"])
def test_image_scene_geometry(setup):
    scene = image_scene(MARKERS, 8, setup=setup, image_size=SIZE, render=False,
                        robot_noise=(0.05, 0.2), random_state=12)
    G, C, X, Y = scene.T_gripper2base_true, scene.T_target2cam, scene.X, scene.Y
    if setup == "eye_in_hand":
        assert np.allclose(C, geo.se3_inverse(X) @ geo.se3_inverse(G) @ Y, atol=1e-9)
    else:
        assert np.allclose(C, geo.se3_inverse(X) @ G @ Y, atol=1e-9)
    # the whole board is in view, and the views differ
    w, h = SIZE
    assert np.all(scene.corners[..., 0] > 0) and np.all(scene.corners[..., 0] < w - 1)
    assert np.all(scene.corners[..., 1] > 0) and np.all(scene.corners[..., 1] < h - 1)
    assert np.all(scene.tilt_deg <= 40.0 + 1e-9) and np.ptp(scene.roll_deg) > 20
    steps = [geo.rotation_distance_deg(G[i, :3, :3], G[i + 1, :3, :3]) for i in range(len(G) - 1)]
    assert min(steps) >= 5.0 and max(steps) <= 60.0
    # robot noise is a right perturbation of the size asked for
    xi = geo.se3_log(geo.se3_inverse(G) @ scene.T_gripper2base)
    assert 0.005 < np.degrees(np.abs(xi[:, :3])).mean() < 0.2
    assert 0.02 < np.abs(xi[:, 3:]).mean() < 0.5
    # same seed, same scene; the noise level does not move the geometry
    again = image_scene(MARKERS, 8, setup=setup, image_size=SIZE, render=False, random_state=12)
    assert np.array_equal(again.T_target2cam, C) and np.array_equal(again.T_gripper2base, G)
