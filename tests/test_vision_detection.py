"""Board detection, per-view PnP, outlier views and the symmetric-board flip fix.

Everything is measured on seeded renders of :mod:`axxb_cv.synthetic.images` (640 x 480, the
renderer's default blur 0.7 px and noise 2 grey levels), against the renderer's exact
projections of the feature points.
"""
from __future__ import annotations

import dataclasses
import subprocess
import sys
import textwrap

import numpy as np
import pytest

cv2 = pytest.importorskip("cv2")
if not hasattr(cv2, "aruco") or not hasattr(cv2.aruco, "CharucoDetector"):
    pytest.skip("needs OpenCV >= 4.7 with cv2.aruco", allow_module_level=True)

from axxb_cv import geometry as geo  # noqa: E402
from axxb_cv.errors import InvalidInputError  # noqa: E402
from axxb_cv.synthetic.images import image_scene, project, render_view  # noqa: E402
from axxb_cv.vision._boards import parse_board  # noqa: E402
from axxb_cv.vision._detection import Detection, detect_board, detect_views  # noqa: E402
from axxb_cv.vision._pnp import half_turn, solve_view_poses  # noqa: E402

SIZE = (640, 480)

#: (spec, tolerance on the per-view RMS corner error, on the largest single corner error),
#: pixels.  Measured on these renders (OpenCV 5.1): RMS 0.03-0.06 px for chessboards,
#: 0.03-0.07 ChArUco, 0.02-0.03 circles; largest corner errors below 0.2 px (0.25 px on the
#: marker board, next to a marker).  The RMS tolerances leave about 2x and stay well below
#: what a wrong sub-pixel convention (0.5 px) or an unrefined SB marker-board corner
#: (0.2 px RMS) gives.
BOARDS = [
    ("chessboard:9x6:0.025", 0.10, 0.3),
    ("chessboard:9x6:0.025:markers", 0.10, 0.4),
    ("charuco:7x5:0.04:0.03:DICT_5X5_100", 0.12, 0.4),
    ("circles:4x11:0.02", 0.08, 0.25),
]


@pytest.fixture(scope="module")
def scenes():
    """One small seeded scene per board (4 views each), rendered once."""
    return {spec: image_scene(spec, 4, image_size=SIZE, random_state=20 + k)
            for k, (spec, _, _) in enumerate(BOARDS)}


@pytest.fixture(scope="module")
def chess_scene():
    """Twelve views of a symmetric (plain 8x6) chessboard, eye-in-hand."""
    return image_scene("chessboard:8x6:0.025", 12, image_size=SIZE, random_state=7)


def _errors(det: Detection, truth: np.ndarray) -> np.ndarray:
    return np.linalg.norm(det.corners - truth[det.ids], axis=1)


@pytest.mark.parametrize("spec, rms_tol, max_tol", BOARDS)
def test_each_board_detects_with_accurate_corners(scenes, spec, rms_tol, max_tol):
    sc = scenes[spec]
    dets = detect_views(sc.images, sc.board, workers=0)
    for k, det in enumerate(dets):
        assert det.ok, f"view {k}: {det.reason}"
        assert det.image_size == SIZE
        # complete boards give every id once, in the board's numbering (OpenCV's order for
        # these non-symmetric boards, the marker board's rows put back in order)
        np.testing.assert_array_equal(det.ids, np.arange(sc.board.n_points))
        e = _errors(det, sc.corners[k])
        rms = float(np.sqrt(np.mean(e ** 2)))
        assert rms < rms_tol and e.max() < max_tol, (
            f"view {k}: corner error RMS {rms:.3f} px, max {e.max():.3f} px")


def test_charuco_partial_view_and_too_few_corners():
    board = parse_board("charuco:7x5:0.04:0.03:DICT_5X5_100")
    K = np.array([[560.0, 0, 319.5], [0, 560.0, 239.5], [0, 0, 1]])
    d = np.zeros(5)
    P = board.object_points()
    c = (P.min(axis=0) + P.max(axis=0)) / 2

    def view(shift_x):
        T = np.eye(4)
        T[:3, 3] = [shift_x - c[0], -c[1], 0.4]
        return T, render_view(board, K, d, T, SIZE, blur_px=0.7, noise_std=2.0, random_state=1)

    # the board's right part outside the image: a partial view, still accurate
    T, img = view(-0.12)
    det = detect_board(img, board)
    assert det.ok, det.reason
    assert board.min_points <= len(det.ids) < board.n_points
    assert np.max(_errors(det, project(P, K, d, T))) < 0.4
    # only a sliver of the board inside: too few corners, left out with the count
    T, img = view(-0.27)
    det = detect_board(img, board)
    assert not det.ok and len(det.ids) < board.min_points
    assert det.reason == f"only {len(det.ids)} of {board.n_points} ChArUco corners (needs {board.min_points})"


def test_unreadable_missing_and_other_size_views_are_reported(tmp_path, scenes):
    sc = scenes["chessboard:9x6:0.025"]
    good = tmp_path / "good.png"
    cv2.imwrite(str(good), sc.images[0])
    junk = tmp_path / "junk.png"
    junk.write_bytes(b"not an image at all")
    missing = tmp_path / "missing.png"
    small = cv2.resize(sc.images[1], (320, 240), interpolation=cv2.INTER_AREA)
    dets = detect_views([good, junk, missing, sc.images[1], small, np.full((480, 640), 128, np.uint8)],
                        sc.board, workers=0)
    assert [d.index for d in dets] == list(range(6))
    assert dets[0].ok and dets[0].source == str(good)
    assert dets[1].reason == f"unreadable image: {junk}"
    assert str(missing) in dets[2].reason and "missing" in dets[2].reason
    assert dets[3].ok and dets[3].source == "images[3]"
    assert "320x240" in dets[4].reason and "640x480" in dets[4].reason
    assert dets[5].reason == f"no {sc.board.spec} found"
    # a bad argument is an error, not a reason
    with pytest.raises(InvalidInputError, match=r"images\[0\]"):
        detect_views([np.zeros((5, 5, 7))], sc.board, workers=0)


def test_parallel_detection_equals_in_process(tmp_path, scenes):
    sc = scenes["charuco:7x5:0.04:0.03:DICT_5X5_100"]
    paths = []
    for k, img in enumerate(sc.images[:2]):
        paths.append(tmp_path / f"v{k}.png")
        cv2.imwrite(str(paths[-1]), img)
    images = paths + list(sc.images[2:]) + [tmp_path / "absent.png"]
    serial = detect_views(images, sc.board, workers=0)
    parallel = detect_views(images, sc.board, workers=2, progress=False)
    assert len(serial) == len(parallel) == 5
    for a, b in zip(serial, parallel):
        assert (a.index, a.source, a.image_size, a.reason) == (b.index, b.source, b.image_size, b.reason)
        np.testing.assert_array_equal(a.ids, b.ids)
        np.testing.assert_array_equal(a.corners, b.corners)
    assert not parallel[-1].ok and str(tmp_path / "absent.png") in parallel[-1].reason


def test_parallel_detection_from_a_script_without_a_main_guard(tmp_path, scenes):
    """``python -I script.py`` whose calls sit at module level, as users write them: the
    workers are threads, so nothing re-imports the script."""
    sc = scenes["chessboard:9x6:0.025"]
    for k, img in enumerate(sc.images[:2]):
        cv2.imwrite(str(tmp_path / f"v{k}.png"), img)
    script = tmp_path / "detect.py"
    script.write_text(textwrap.dedent("""
        import sys
        from axxb_cv.vision._detection import detect_views

        dets = detect_views(sys.argv[1:], "chessboard:9x6:0.025", workers=2, progress=False)
        print(",".join(str(len(d.ids)) if d.ok else "bad" for d in dets))
    """))
    out = subprocess.run([sys.executable, "-I", str(script), str(tmp_path / "v0.png"),
                          str(tmp_path / "v1.png")], capture_output=True, text=True, timeout=120,
                         cwd=str(tmp_path))
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "54,54"


# ---------------------------------------------------------------------------------- PnP
def test_pnp_poses_and_no_false_outliers_on_clean_renders(scenes):
    for spec, _, _ in BOARDS:
        sc = scenes[spec]
        dets = detect_views(sc.images, sc.board, workers=0)
        vp = solve_view_poses(dets, sc.board, sc.camera_matrix, sc.dist_coeffs)
        assert vp.left_out == [] and list(vp.views) == [0, 1, 2, 3], spec
        assert np.all(vp.rms_px < 0.15), (spec, vp.rms_px)
        for C, T in zip(vp.T_target2cam, sc.T_target2cam):
            # one view's PnP: measured 0.005-0.05 deg and below 0.2 mm at 0.55-0.65 m, but
            # 0.19 deg for one ChArUco view (its tilt is weakly determined by a board of
            # ~300 px with corners at 0.05-0.08 px RMS); 0.3 deg, 1 mm leave room for that
            assert geo.rotation_distance_deg(C[:3, :3], T[:3, :3]) < 0.3, spec
            assert np.linalg.norm(C[:3, 3] - T[:3, 3]) < 1e-3, spec


def test_pnp_leaves_out_a_corrupted_view_only(chess_scene):
    sc = chess_scene
    dets = detect_views(sc.images, sc.board, workers=0)
    rng = np.random.default_rng(3)
    bad = 5
    # a detection gone wrong: a third of the corners off by 2-4 px
    corners = dets[bad].corners.copy()
    hit = rng.choice(len(corners), len(corners) // 3, replace=False)
    corners[hit] += rng.uniform(2.0, 4.0, (len(hit), 2)) * rng.choice([-1, 1], (len(hit), 2))
    dets[bad] = dataclasses.replace(dets[bad], corners=corners)
    vp = solve_view_poses(dets, sc.board, sc.camera_matrix, sc.dist_coeffs,
                          T_gripper2base=sc.T_gripper2base)
    assert [k for k, _ in vp.left_out] == [bad]
    why = vp.left_out[0][1]
    assert "RMS" in why and "typical" in why, why
    assert list(vp.views) == [k for k in range(12) if k != bad]
    assert not vp.detections_fixed[bad].ok


# ------------------------------------------------------------------------ the flip fix
def _numbered_as_truth(dets, sc):
    """The detections renumbered to the renderer's (true) numbering, and whether OpenCV
    had numbered each view in reverse."""
    N = sc.board.n_points
    out, reversed_ = [], []
    for k, d in enumerate(dets):
        rev = np.max(_errors(d, sc.corners[k])) > 5.0
        if rev:
            d = dataclasses.replace(d, ids=(N - 1 - d.ids)[::-1], corners=d.corners[::-1])
        assert np.max(_errors(d, sc.corners[k])) < 0.4
        out.append(d)
        reversed_.append(rev)
    return out, np.array(reversed_)


def _reverse(dets, which, N):
    """OpenCV's other numbering of the same pixels: corner k reported as N - 1 - k."""
    return [dataclasses.replace(d, ids=(N - 1 - d.ids)[::-1], corners=d.corners[::-1]) if f else d
            for d, f in zip(dets, which)]


def test_half_turn_is_the_numbering_reversal(chess_scene):
    sc = chess_scene
    board = sc.board
    P = board.object_points()
    Th = half_turn(board)
    # T_half maps corner k to corner N - 1 - k, and is its own inverse
    np.testing.assert_allclose((P @ Th[:3, :3].T + Th[:3, 3]), P[::-1], atol=1e-15)
    np.testing.assert_allclose(Th @ Th, np.eye(4), atol=1e-15)
    # so C @ T_half projects the reversed numbering onto the same pixels as C does
    C = sc.T_target2cam[0]
    np.testing.assert_allclose(project(P[::-1], sc.camera_matrix, sc.dist_coeffs, C @ Th),
                               project(P, sc.camera_matrix, sc.dist_coeffs, C), atol=1e-9)


@pytest.mark.parametrize("setup", ["eye_in_hand", "eye_to_hand"])
def test_flip_fix_with_robot_poses(chess_scene, setup):
    if setup == "eye_in_hand":
        sc = chess_scene
    else:
        sc = image_scene("chessboard:8x6:0.025", 8, setup=setup, image_size=SIZE, random_state=8)
    N = sc.board.n_points
    dets, _ = _numbered_as_truth(detect_views(sc.images, sc.board, workers=0), sc)
    which = np.random.default_rng(1).random(len(dets)) < 0.4
    which[1] = True
    which[0] = False
    vp = solve_view_poses(_reverse(dets, which, N), sc.board, sc.camera_matrix, sc.dist_coeffs,
                          T_gripper2base=sc.T_gripper2base, setup=setup)
    assert vp.left_out == []
    # only relative flips are observable: the found ones are the planted ones or all the others
    assert np.array_equal(vp.flipped, which) or np.array_equal(vp.flipped, ~which), (which, vp.flipped)
    C = vp.T_target2cam
    G = sc.T_gripper2base
    # the fixed poses satisfy the hand-eye equations with the true X: A_0j X = X B_0j
    X = sc.X
    for j in range(1, len(C)):
        if setup == "eye_in_hand":
            A = geo.se3_inverse(G[j]) @ G[0]
        else:
            A = G[j] @ geo.se3_inverse(G[0])
        B = C[j] @ geo.se3_inverse(C[0])
        R = (A @ X)[:3, :3].T @ (X @ B)[:3, :3]
        assert np.degrees(geo.rotation_angle(R)) < 0.1, j
        assert np.linalg.norm((A @ X)[:3, 3] - (X @ B)[:3, 3]) < 2e-3, j
    # and the fixed detections are numbered consistently (all as the truth, or all reversed)
    fixed = [vp.detections_fixed[k] for k in vp.views]
    err = np.array([np.max(_errors(d, sc.corners[k])) for k, d in zip(vp.views, fixed)])
    assert np.all(err < 0.4) or np.all(err > 5.0), err


def test_flip_fix_without_robot_poses_uses_the_image_orientation():
    sc = image_scene("chessboard:8x6:0.025", 8, image_size=SIZE, random_state=9, max_roll_deg=40)
    N = sc.board.n_points
    dets, _ = _numbered_as_truth(detect_views(sc.images, sc.board, workers=0), sc)
    which = np.zeros(len(dets), dtype=bool)
    which[[1, 4, 5]] = True
    vp = solve_view_poses(_reverse(dets, which, N), sc.board, sc.camera_matrix, sc.dist_coeffs)
    assert vp.left_out == []
    assert np.array_equal(vp.flipped, which) or np.array_equal(vp.flipped, ~which)
    R0 = sc.T_target2cam[:, :3, :3]
    d = [geo.rotation_distance_deg(C[:3, :3], T) for C, T in zip(vp.T_target2cam, R0)]
    # consistent: all within noise of the truth, or all off by the same half-turn
    assert np.all(np.array(d) < 0.1) or np.all(np.abs(np.array(d) - 180) < 0.1), d


def test_robot_poses_are_checked(chess_scene):
    sc = chess_scene
    dets = detect_views(sc.images[:3], sc.board, workers=0)
    with pytest.raises(InvalidInputError, match="T_gripper2base"):
        solve_view_poses(dets, sc.board, sc.camera_matrix, sc.dist_coeffs, T_gripper2base=np.eye(4)[None])
    with pytest.raises(InvalidInputError, match="setup"):
        solve_view_poses(dets, sc.board, sc.camera_matrix, sc.dist_coeffs, setup="hand_in_eye")
