"""Camera intrinsics: the file readers, their errors, array validation and the estimate."""
from __future__ import annotations

import json

import numpy as np
import pytest

cv2 = pytest.importorskip("cv2")

from axxb_cv.errors import InvalidInputError  # noqa: E402
from axxb_cv.vision._intrinsics import (Intrinsics, as_intrinsics, estimate_intrinsics,  # noqa: E402
                                       read_intrinsics)

K = np.array([[512.5, 0.0, 321.25], [0.0, 508.75, 239.5], [0.0, 0.0, 1.0]])
D = np.array([-0.11, 0.052, 0.0013, -0.0021, -0.0125])


def _write_fs(path, matrix_key="camera_matrix", dist_key="distortion_coefficients", size=True):
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    fs.write(matrix_key, K)
    fs.write(dist_key, D.reshape(1, -1))  # calibrateCamera's (1, 5) shape
    if size:
        fs.write("image_width", 640)
        fs.write("image_height", 480)
    fs.release()
    return path


@pytest.mark.parametrize("name", ["cam.yaml", "cam.yml", "cam.json", "cam.xml"])
def test_reads_opencv_filestorage(tmp_path, name):
    path = _write_fs(tmp_path / name)
    if name.endswith("yaml"):
        # OpenCV 4 writes "%YAML:1.0", OpenCV 5 "%YAML 1.2"; both with !!opencv-matrix
        text = path.read_text()
        assert text.startswith("%YAML") and "!!opencv-matrix" in text
    intr = read_intrinsics(path)
    assert isinstance(intr, Intrinsics)
    np.testing.assert_array_equal(intr.camera_matrix, K)
    np.testing.assert_array_equal(intr.dist_coeffs, D)
    assert intr.image_size == (640, 480)
    assert intr.source == str(path) and intr.rms_px is None


@pytest.mark.parametrize("keys", [("K", "D"), ("cameraMatrix", "distCoeffs"), ("camera_matrix", "dist_coeffs")])
def test_reads_the_other_key_names(tmp_path, keys):
    intr = read_intrinsics(_write_fs(tmp_path / "c.yaml", *keys, size=False))
    np.testing.assert_array_equal(intr.camera_matrix, K)
    np.testing.assert_array_equal(intr.dist_coeffs, D)
    assert intr.image_size is None


ROS_FLOW = """\
image_width: 640
image_height: 480
camera_name: narrow_stereo
camera_matrix:
  rows: 3
  cols: 3
  data: [512.5, 0.0, 321.25,
         0.0, 508.75, 239.5,
         0.0, 0.0, 1.0]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.11, 0.052, 0.0013, -0.0021, -0.0125]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]
projection_matrix:
  rows: 3
  cols: 4
  data: [512.5, 0, 321.25, 0, 0, 508.75, 239.5, 0, 0, 0, 1, 0]
"""

# yaml.dump's block style (ROS 2 camera_info_manager writes this): OpenCV's parser fails on
# the "- value" lists, the module's own reader takes over
ROS_BLOCK = """\
# written by camera_calibration
image_width: 640
image_height: 480
camera_name: "narrow_stereo"
camera_matrix:
  rows: 3
  cols: 3
  data:
  - 512.5
  - 0.0
  - 321.25
  - 0.0
  - 508.75
  - 239.5
  - 0.0
  - 0.0
  - 1.0
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data:
    - -0.11
    - 0.052
    - 0.0013   # p1
    - -0.0021
    - -0.0125
"""

# the sensor_msgs/CameraInfo message layout (rostopic echo)
ROS_MESSAGE = """\
height: 480
width: 640
distortion_model: "plumb_bob"
D: [-0.11, 0.052, 0.0013, -0.0021, -0.0125]
K: [512.5, 0.0, 321.25, 0.0, 508.75, 239.5, 0.0, 0.0, 1.0]
R: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
"""


@pytest.mark.parametrize("text", [ROS_FLOW, ROS_BLOCK, ROS_MESSAGE], ids=["flow", "block", "message"])
def test_reads_ros_camera_info(tmp_path, text):
    path = tmp_path / "ost.yaml"
    path.write_text(text)
    intr = read_intrinsics(path)
    np.testing.assert_array_equal(intr.camera_matrix, K)
    np.testing.assert_array_equal(intr.dist_coeffs, D)
    assert intr.image_size == (640, 480)


def test_reads_plain_json(tmp_path):
    path = tmp_path / "c.json"
    path.write_text(json.dumps({"K": K.tolist(), "dist_coeffs": D.tolist(), "width": 640, "height": 480}))
    intr = read_intrinsics(path)
    np.testing.assert_array_equal(intr.camera_matrix, K)
    assert intr.image_size == (640, 480)


def test_reader_errors_name_the_file_and_keys(tmp_path):
    missing = tmp_path / "nope.yaml"
    with pytest.raises(InvalidInputError, match="nope.yaml.*no such file"):
        read_intrinsics(missing)
    no_key = tmp_path / "nokey.yaml"
    no_key.write_text("camera_name: cam\ndistortion_coefficients: [0, 0, 0, 0, 0]\n")
    with pytest.raises(InvalidInputError) as info:
        read_intrinsics(no_key)
    msg = str(info.value)
    assert "nokey.yaml" in msg and "camera_matrix" in msg
    assert "keys found: camera_name, distortion_coefficients" in msg
    garbled = tmp_path / "garbled.yaml"
    garbled.write_text("camera_matrix: [1, 2,\n")
    with pytest.raises(InvalidInputError, match="garbled.yaml.*does not parse"):
        read_intrinsics(garbled)
    bad_json = tmp_path / "bad.json"
    bad_json.write_text('{"K": [1, 2')
    with pytest.raises(InvalidInputError, match="bad.json"):
        read_intrinsics(bad_json)
    fisheye = tmp_path / "fisheye.yaml"
    fisheye.write_text(ROS_FLOW.replace("plumb_bob", "equidistant"))
    with pytest.raises(InvalidInputError, match="equidistant"):
        read_intrinsics(fisheye)
    wrong_count = tmp_path / "count.yaml"
    wrong_count.write_text(ROS_FLOW.replace("rows: 3\n  cols: 3\n  data: [512.5", "rows: 3\n  cols: 2\n  data: [512.5", 1))
    with pytest.raises(InvalidInputError, match="count.yaml.*camera_matrix.*3 x 2"):
        read_intrinsics(wrong_count)


def test_as_intrinsics_validates():
    intr = as_intrinsics(K, D)
    assert intr.source == "given" and intr.image_size is None
    np.testing.assert_array_equal(as_intrinsics(K, None).dist_coeffs, np.zeros(5))
    for n in (4, 5, 8, 12, 14):
        assert as_intrinsics(K, np.zeros(n)).dist_coeffs.shape == (n,)
    with pytest.raises(InvalidInputError, match=r"camera_matrix: expected shape \(3, 3\), got \(2, 3\)"):
        as_intrinsics(K[:2], D)
    bad = K.copy()
    bad[1, 1] = -5
    with pytest.raises(InvalidInputError, match="positive focal lengths.*fy = -5"):
        as_intrinsics(bad, D)
    bad = K.copy()
    bad[0, 2] = np.nan
    with pytest.raises(InvalidInputError, match=r"entry \[0, 2\] is nan"):
        as_intrinsics(bad, D)
    bad = K.copy()
    bad[2, 2] = 2.0
    with pytest.raises(InvalidInputError, match=r"\[0, 0, 1\]"):
        as_intrinsics(bad, D)
    with pytest.raises(InvalidInputError, match="dist_coeffs: expected 4, 5, 8, 12, 14 coefficients, got 6"):
        as_intrinsics(K, np.zeros(6))
    with pytest.raises(InvalidInputError, match=r"coefficient \[2\] is inf"):
        as_intrinsics(K, [0, 0, np.inf, 0, 0])


def test_estimate_intrinsics_recovers_the_camera():
    images = pytest.importorskip("axxb_cv.synthetic.images")
    from axxb_cv.vision._detection import detect_views

    sc = images.image_scene("chessboard:9x6:0.025", 10, image_size=(640, 480), random_state=11)
    dets = detect_views(sc.images, sc.board, workers=0)
    intr = estimate_intrinsics(dets, sc.board)
    assert intr.source == "estimated from 10 views" and intr.image_size == (640, 480)
    # measured: corners at 0.04 px RMS; f within 0.4 px of 576 px, c within 0.8 px
    assert intr.rms_px < 0.1
    f_true, f = np.diag(sc.camera_matrix)[:2], np.diag(intr.camera_matrix)[:2]
    np.testing.assert_allclose(f, f_true, rtol=3e-3)  # 1.7 px
    np.testing.assert_allclose(intr.camera_matrix[:2, 2], sc.camera_matrix[:2, 2], atol=2.5)
    # k1 is well determined (measured -0.097 for -0.100); k2 and k3 trade off against each
    # other for boards that cover the image's centre only, so they are not compared
    assert abs(intr.dist_coeffs[0] - sc.dist_coeffs[0]) < 0.02
    with pytest.raises(InvalidInputError, match="at least 3 usable views"):
        estimate_intrinsics(dets[:2], sc.board)
