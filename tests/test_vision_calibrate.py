"""calibrate_hand_eye_from_images end to end, on rendered views with exact ground truth.

Scenes of :func:`axxb_cv.synthetic.images.image_scene` (seeded): area-sampled renders with
0.7 px blur and 2 grey levels of noise, so the detected corners carry about 0.02-0.05 px of
error; robot noise 0.01 deg / 0.05 mm.  Tolerances are a few times the result's own standard
error (measured on these seeds: 0.002-0.01 deg, 0.01-0.06 mm).
"""
from __future__ import annotations

import dataclasses
import re
import warnings

import numpy as np
import pytest

pytest.importorskip("cv2")

import axxb_cv  # noqa: E402
from axxb_cv import geometry as geo  # noqa: E402
from axxb_cv.errors import DegenerateMotionError, HandEyeWarning, InvalidInputError  # noqa: E402
from axxb_cv.synthetic.images import image_scene  # noqa: E402

SPEC = "chessboard:9x6:20:markers"


@pytest.fixture(scope="module", params=["eye_in_hand", "eye_to_hand"])
def scene(request):
    return image_scene(SPEC, 10, setup=request.param, image_size=(960, 540), robot_noise=(0.01, 0.05),
                       random_state=101 if request.param == "eye_in_hand" else 102)


def _error(X_true, X):
    e = geo.se3_log(geo.se3_inverse(X_true) @ X)
    return np.degrees(np.linalg.norm(e[:3])), np.linalg.norm(e[3:])


def _calibrate(sc, images=None, **options):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        r = axxb_cv.calibrate_hand_eye_from_images(
            sc.images if images is None else images, sc.T_gripper2base, SPEC,
            camera_matrix=sc.camera_matrix, dist_coeffs=sc.dist_coeffs, setup=sc.setup, workers=0, **options)
    return r, [str(w.message) for w in caught if issubclass(w.category, HandEyeWarning)]


def test_images_give_X_within_its_standard_error(scene):
    r, notes = _calibrate(scene)
    rot, trans = _error(scene.X, r.X)
    sd_rot = np.degrees(np.sqrt(np.trace(r.covariance[:3, :3])))
    sd_trans = np.sqrt(np.trace(r.covariance[3:, 3:]))
    assert rot < max(4 * sd_rot, 0.01) and trans < max(4 * sd_trans, 0.05), (rot, trans, sd_rot, sd_trans)
    assert list(r.views_used) == list(range(10)) and r.views_left_out == []
    assert r.reprojection_rms_px < 0.2 and r.per_view_rms_px.shape == (10,)
    assert r.method == "reprojection" and r.setup == scene.setup
    assert r.Y is not None and r.expected_error["distance"] > 0
    assert notes == [] and r.diagnostics == []           # a right call stays quiet
    # The robot noise is estimated: 0.01 deg / 0.05 mm per axis in truth.
    assert 0.003 < r.robot_noise[0] < 0.03


@pytest.mark.slow
def test_a_robot_file_in_another_unit_is_named(scene):
    # The board is in millimetres, the robot poses in metres: the camera's lengths are the
    # board's, so the note asks for the robot's translations in the board's unit.
    G = np.array(scene.T_gripper2base, float)
    G[:, :3, 3] /= 1000.0
    _, notes = _calibrate(dataclasses.replace(scene, T_gripper2base=G))
    unit = [n for n in notes if n.startswith("unit mismatch")]
    assert len(unit) == 1 and "board's unit" in unit[0], notes
    assert re.search(r"are (99\d|1e\+03|10\d\d) times the robot's", unit[0]), unit[0]
    assert "estimate_scale" not in unit[0]      # nothing to estimate: the board's scale is known


@pytest.mark.slow
def test_views_without_the_target_are_left_out_with_their_reasons(scene, tmp_path):
    images = list(scene.images)
    images[2] = np.full_like(images[2], 200)               # the target out of view
    missing = str(tmp_path / "no_such_view.png")
    images[5] = missing
    r, notes = _calibrate(scene, images=images)
    assert sorted(v["index"] for v in r.views_left_out) == [2, 5]
    reasons = {v["index"]: v["reason"] for v in r.views_left_out}
    assert "no_such_view.png" in reasons[5] or "not found" in reasons[5] or "unreadable" in reasons[5]
    assert any("2 of 10 views left out" in n for n in notes)
    rot, trans = _error(scene.X, r.X)
    assert rot < 0.05 and trans < 0.3


@pytest.mark.slow
def test_robot_world_from_images_is_the_same_model_in_opencvs_frames():
    sc = image_scene(SPEC, 10, image_size=(960, 540), random_state=103)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", HandEyeWarning)
        rw = axxb_cv.calibrate_robot_world_hand_eye_from_images(
            sc.images, geo.se3_inverse(sc.T_gripper2base), SPEC, camera_matrix=sc.camera_matrix,
            dist_coeffs=sc.dist_coeffs, workers=0, robot_noise="exact")
    assert _error(geo.se3_inverse(sc.Y), rw.X)[0] < 0.02          # base2world
    assert _error(geo.se3_inverse(sc.X), rw.Z)[0] < 0.02          # gripper2cam
    assert rw.covariance.shape == (12, 12) and np.all(np.linalg.eigvalsh(rw.covariance) > 0)
    assert rw.rms_rotation_deg < 0.1


@pytest.mark.slow
def test_a_bent_board_is_reported_and_modelled():
    sc = image_scene(SPEC, 10, image_size=(960, 540), shape=[2.5, -1.5, 0.0], random_state=104)
    flat, notes = _calibrate(sc, board_shape=False, robot_noise="exact")
    assert any("not flat" in n and "board_shape=True" in n for n in notes), notes
    auto, _ = _calibrate(sc, robot_noise="exact")
    assert auto.board_shape is not None and any("not flat" in n for n in auto.diagnostics)
    assert auto.reprojection_rms_px < 0.5 * flat.reprojection_rms_px
    assert _error(sc.X, auto.X)[1] < 0.5 * _error(sc.X, flat.X)[1]


@pytest.mark.slow
def test_bad_input_is_refused_by_name(scene, tmp_path):
    with pytest.raises(InvalidInputError, match="10 images but 9 robot poses"):
        axxb_cv.calibrate_hand_eye_from_images(scene.images, scene.T_gripper2base[:9], SPEC,
                                               camera_matrix=scene.camera_matrix, workers=0)
    with pytest.raises(InvalidInputError, match="chessboard:COLSxROWS"):
        axxb_cv.calibrate_hand_eye_from_images(scene.images, scene.T_gripper2base, "chessboard:9by6:20",
                                               camera_matrix=scene.camera_matrix, workers=0)
    blank = [np.full((540, 960), 128, np.uint8)] * 4
    with pytest.raises(InvalidInputError, match="no chessboard:9x6:20:markers target found in any of the 4"):
        axxb_cv.calibrate_hand_eye_from_images(blank, scene.T_gripper2base[:4], SPEC,
                                               camera_matrix=scene.camera_matrix, workers=0)
    images = list(scene.images[:2]) + [np.full_like(scene.images[0], 128)] * 8
    with pytest.raises(DegenerateMotionError, match="only 2 of 10 views are usable"):
        axxb_cv.calibrate_hand_eye_from_images(images, scene.T_gripper2base, SPEC,
                                               camera_matrix=scene.camera_matrix, workers=0)


@pytest.mark.slow
def test_match_by_file_number(scene, tmp_path):
    cv2 = pytest.importorskip("cv2")
    # Unpadded numbers: view_10 sorts before view_2 as text; the numbers give the robot order.
    paths = []
    for k, image in enumerate(scene.images):
        path = tmp_path / f"view_{k}.png"
        cv2.imwrite(str(path), image)
        paths.append(str(path))
    shuffled = [paths[k] for k in (3, 0, 9, 1, 7, 2, 8, 4, 6, 5)]
    r, _ = _calibrate(scene, images=shuffled, match="filename")
    assert _error(scene.X, r.X)[0] < 0.05
    folder, _ = _calibrate(scene, images=str(tmp_path))          # a folder, natural order
    assert np.allclose(folder.X, r.X, atol=1e-9)


@pytest.mark.slow
def test_a_marker_board_whose_markers_cannot_be_read_is_numbered_from_the_motions(monkeypatch):
    """Markers in a layout OpenCV's marker detector does not read: the corners are found
    without them, each view numbered from either end, and the robot's motions make the
    numbering consistent (views turned up to 180 deg in the image)."""
    import axxb_cv.synthetic.images as images

    monkeypatch.setattr(images, "marker_squares", lambda board: np.array([[1, 1], [2, 2], [1, 3]]))
    sc = images.image_scene(SPEC, 10, image_size=(960, 540), random_state=7, max_roll_deg=180)
    assert np.ptp(sc.roll_deg) > 90
    r, notes = _calibrate(sc)
    assert all(not d.numbered for d in r.detections)
    assert len(r.views_used) == 10 and notes == []
    rot, trans = _error(sc.X, r.X)
    assert rot < 0.02 and trans < 0.1
