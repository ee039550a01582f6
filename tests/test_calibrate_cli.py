"""``axxb-calibrate`` (:mod:`axxb_cv.association._calibrate_cli`) run as a subprocess, and
:func:`axxb_cv.association.match_images`.

The accuracy tests run on ``sample_data/images`` when it is there (16 views with
``truth.json``), else on a set rendered here; either way the bound on X's error is the
result's own standard error (its covariance, from the pixel and robot noise): the error
norm of a 3-vector stays below 3 times its RMS ``sqrt(trace(cov))`` except with a chance
of about 1e-5 (chi-square with 3 degrees of freedom beyond 27 for isotropic noise), plus a
fixed cap so that an over-estimated covariance cannot hide a wrong X.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile

import numpy as np
import pytest

cv2 = pytest.importorskip("cv2")

from axxb_cv import geometry as geo  # noqa: E402
from axxb_cv.association import PoseStream, match_images, write_poses  # noqa: E402
from axxb_cv.association._image_stamps import read_image_stamps, stamps_for_images  # noqa: E402

SAMPLE = os.path.join(os.path.dirname(__file__), os.pardir, "sample_data", "images")
BOARD = "chessboard:9x6:0.025"
# Fixed caps, degrees and board squares (the length unit is the board's: metres here, mm in
# the sample): far above the standard errors of these sets (about 0.01-0.04 deg and
# 0.004-0.012 squares), far below what a wrong pairing gives.
CAP_DEG, CAP_SQUARES = 0.2, 0.08


def run(*args, cwd=None):
    """The command's exit code, stdout and stderr, run as a user runs it: from outside the
    checkout (``python -m`` puts its working folder first on ``sys.path``, where the
    checkout's ``axxb_cv/`` lacks the subpackages the install maps in) and without
    ``PYTHONPATH``."""
    cmd = [sys.executable, "-m", "axxb_cv.association._calibrate_cli", *map(str, args)]
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    p = subprocess.run(cmd, capture_output=True, text=True, cwd=cwd or tempfile.gettempdir(),
                       env=env, timeout=120)
    return p.returncode, p.stdout, p.stderr


def write_scene(folder, n_views, image_size, seed, names=None):
    """Render a scene into ``folder``: images, robot.csv, intrinsics.yaml, truth.json."""
    from axxb_cv.synthetic.images import image_scene

    s = image_scene(BOARD, n_views, image_size=image_size, random_state=seed, robot_noise=(0.01, 0.0002))
    os.makedirs(folder / "views", exist_ok=True)
    names = names or [f"view_{k:02d}.png" for k in range(n_views)]
    for name, im in zip(names, s.images):
        cv2.imwrite(str(folder / "views" / name), im)
    write_poses(str(folder / "robot.csv"), PoseStream(np.arange(float(n_views)), s.T_gripper2base))
    fs = cv2.FileStorage(str(folder / "intrinsics.yaml"), cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", int(image_size[0]))
    fs.write("image_height", int(image_size[1]))
    fs.write("camera_matrix", s.camera_matrix)
    fs.write("distortion_coefficients", np.asarray(s.dist_coeffs, float).reshape(1, -1))
    fs.release()
    (folder / "truth.json").write_text(json.dumps({"X": s.X.tolist()}))
    return s


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """8 small views: for the error cases and the filename test."""
    folder = tmp_path_factory.mktemp("small")
    write_scene(folder, 8, (480, 360), 11)
    return folder


@pytest.fixture(scope="module")
def sample(tmp_path_factory):
    """``(images folder, robot file, intrinsics file, X truth, board)``: sample_data/images or a rendered set."""
    if os.path.isfile(os.path.join(SAMPLE, "truth.json")):
        truth = json.load(open(os.path.join(SAMPLE, "truth.json"), encoding="utf-8"))
        X = np.asarray(truth.get("X", truth.get("X_true", truth.get("cam2gripper"))), float)
        # The sample names its board in truth.json when it is not this file's default.
        board = truth.get("board", BOARD)
        return SAMPLE, os.path.join(SAMPLE, "robot.csv"), os.path.join(SAMPLE, "intrinsics.yaml"), X, board
    folder = tmp_path_factory.mktemp("sample")
    s = write_scene(folder, 12, (640, 480), 5)
    return str(folder / "views"), str(folder / "robot.csv"), str(folder / "intrinsics.yaml"), s.X, BOARD


def assert_near_truth(data, X_true):
    from axxb_cv.vision import parse_board

    X = np.asarray(data["X"])
    cov = np.asarray(data["covariance"])
    d_rot = geo.rotation_distance_deg(X[:3, :3], X_true[:3, :3])
    d_len = float(np.linalg.norm(X[:3, 3] - X_true[:3, 3]))
    s_rot = np.degrees(np.sqrt(np.trace(cov[:3, :3])))
    s_len = np.sqrt(np.trace(cov[3:, 3:]))
    assert d_rot < min(3 * s_rot, CAP_DEG), (d_rot, s_rot)
    assert d_len < min(3 * s_len, CAP_SQUARES * parse_board(data["board"]).square), (d_len, s_len)


def no_outputs(folder):
    """Nothing written: no output, no staging file."""
    return [n for n in os.listdir(folder) if n.startswith(("out", ".out"))] == []


# ----------------------------------------------------------------------------------
# success
# ----------------------------------------------------------------------------------
@pytest.mark.slow
def test_estimated_intrinsics_json_and_plot(sample, tmp_path):
    images, robot, _, X_true, board = sample
    out, fig = tmp_path / "out.json", tmp_path / "out.png"
    code, stdout, stderr = run("--images", images, "--robot", robot, "--board", board, "--workers", 0,
                               "--json", out, "--plot", fig)
    assert code == 0, stderr
    data = json.loads(out.read_text())
    for key in ("X", "method", "n_views", "views_used", "reprojection_rms_px", "setup", "board",
                "views_left_out", "per_view_rms_px", "camera_matrix", "dist_coeffs", "intrinsics_source",
                "pixel_noise_px", "robot_noise", "board_shape", "expected_error", "covariance",
                "diagnostics", "Y"):
        assert key in data, key
    n_used = len(data["views_used"])
    assert np.shape(data["X"]) == (4, 4) and np.shape(data["Y"]) == (4, 4)
    assert np.shape(data["covariance"]) == (6, 6) and np.shape(data["camera_matrix"]) == (3, 3)
    assert len(data["per_view_rms_px"]) == n_used and n_used + len(data["views_left_out"]) == data["n_views"]
    assert data["method"] == "reprojection" and data["setup"] == "eye_in_hand" and data["board"] == board
    assert data["intrinsics_source"].startswith("estimated") and data["intrinsics_rms_px"] > 0
    assert set(data["robot_noise"]) == {"rotation_deg", "translation"}
    assert_near_truth(data, X_true)
    assert fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "reprojection RMS" in stdout and "X = cam2gripper" in stdout
    # Each warning once: the library both warns and lists its diagnostics.
    warned = [line for line in stdout.splitlines() if line.startswith("WARNING:")]
    assert len(warned) == len(set(warned))


def test_given_intrinsics(sample, tmp_path):
    images, robot, intrinsics, X_true, board = sample
    out = tmp_path / "out.json"
    code, stdout, stderr = run("--images", images, "--robot", robot, "--board", board, "--workers", 0,
                               "--intrinsics", intrinsics, "--json", out)
    assert code == 0, stderr
    data = json.loads(out.read_text())
    assert data["intrinsics_source"] == intrinsics and data["intrinsics_rms_px"] is None
    assert f"intrinsics   {intrinsics} (given)" in stdout
    assert_near_truth(data, X_true)


def test_match_filename_reorders(tmp_path):
    # Natural order (by the letters) is the reverse of the numbers: only --match filename
    # pairs image k with pose k.
    n = 6
    names = [f"{chr(ord('z') - k)}_{k}.png" for k in range(n)]
    s = write_scene(tmp_path, n, (480, 360), 23, names=names)
    out = tmp_path / "out.json"
    code, _, stderr = run("--images", tmp_path / "views", "--robot", tmp_path / "robot.csv", "--board", BOARD,
                          "--workers", 0, "--intrinsics", tmp_path / "intrinsics.yaml", "--match", "filename",
                          "--json", out)
    assert code == 0, stderr
    data = json.loads(out.read_text())
    assert data["views_used_files"] == names
    assert data["views_used"] == list(range(n))[::-1]  # indices into the natural order
    assert_near_truth(data, s.X)


# ----------------------------------------------------------------------------------
# bad input: exit 2, nothing written
# ----------------------------------------------------------------------------------
def test_bad_board_spec(small, tmp_path):
    code, _, stderr = run("--images", small / "views", "--robot", small / "robot.csv", "--board", "chessbord:9x6",
                          "--json", tmp_path / "out.json")
    assert code == 2 and "chessboard:COLSxROWS" in stderr
    assert no_outputs(tmp_path)


def test_missing_robot_file(small, tmp_path):
    code, _, stderr = run("--images", small / "views", "--robot", tmp_path / "nope.csv", "--board", BOARD,
                          "--json", tmp_path / "out.json")
    assert code == 2 and "nope.csv" in stderr
    assert no_outputs(tmp_path)


def test_count_mismatch(small, tmp_path):
    lines = (small / "robot.csv").read_text().splitlines()
    short = tmp_path / "short.csv"
    short.write_text("\n".join(lines[:-2]) + "\n")  # header + 6 of the 8 poses
    code, _, stderr = run("--images", small / "views", "--robot", short, "--board", BOARD,
                          "--json", tmp_path / "out.json")
    assert code == 2 and "short.csv" in stderr and "6 robot poses but 8 images" in stderr
    assert no_outputs(tmp_path)


def test_no_target_in_any_view(small, tmp_path):
    blank = tmp_path / "blank"
    blank.mkdir()
    for k in range(3):
        cv2.imwrite(str(blank / f"b_{k}.png"), np.full((120, 160), 128, np.uint8))
    lines = (small / "robot.csv").read_text().splitlines()
    robot = tmp_path / "robot3.csv"
    robot.write_text("\n".join(lines[:4]) + "\n")
    code, _, stderr = run("--images", blank, "--robot", robot, "--board", BOARD, "--workers", 0,
                          "--json", tmp_path / "out.json")
    assert code == 2 and "no chessboard:9x6:0.025 target found" in stderr and "blank" in stderr
    assert no_outputs(tmp_path)


def test_unparsable_intrinsics(small, tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("camera_matrix: [1, 2\n")
    code, _, stderr = run("--images", small / "views", "--robot", small / "robot.csv", "--board", BOARD,
                          "--intrinsics", bad, "--json", tmp_path / "out.json")
    assert code == 2 and "bad.yaml" in stderr
    assert no_outputs(tmp_path)


def test_plot_extension_refused(small, tmp_path):
    code, _, stderr = run("--images", small / "views", "--robot", small / "robot.csv", "--board", BOARD,
                          "--plot", tmp_path / "out.foo", "--json", tmp_path / "out.json")
    assert code == 2 and ".foo" in stderr
    assert no_outputs(tmp_path)


# ----------------------------------------------------------------------------------
# time stamps (library level)
# ----------------------------------------------------------------------------------
def test_match_images_interpolates_and_leaves_out():
    t = np.arange(0.0, 10.0, 0.1)
    R = geo.so3_exp(np.stack([np.zeros_like(t), np.zeros_like(t), 0.2 * t], axis=1))  # about z at 0.2 rad/s
    p = np.stack([t, 2 * t, np.zeros_like(t)], axis=1)
    robot = PoseStream(t, geo.make_transform(R, p))
    images = [f"im_{k}.png" for k in range(5)]
    times = np.array([0.55, 3.0, 9.95, -1.0, 4.321])
    paths, T, left_out = match_images(images, times, robot, time_offset=-0.5)
    # 0.05 and 9.45 and 3.821 robot time are inside; -1.5 is not; 2.5 is.
    assert paths == ["im_0.png", "im_1.png", "im_2.png", "im_4.png"]
    robot_t = np.array([0.05, 2.5, 9.45, 3.821])
    np.testing.assert_allclose(T[:, :3, 3], np.stack([robot_t, 2 * robot_t, 0 * robot_t], axis=1), atol=1e-12)
    # Constant angular velocity: SLERP between samples is exact.
    np.testing.assert_allclose(T[:, :3, :3], geo.so3_exp(np.stack([0 * robot_t, 0 * robot_t, 0.2 * robot_t], 1)),
                               atol=1e-12)
    assert [v["index"] for v in left_out] == [3] and left_out[0]["source"] == "im_3.png"
    assert "outside the robot stream" in left_out[0]["reason"]


def test_stamps_file_layouts(tmp_path):
    images = [str(tmp_path / f"view_{k}.png") for k in range(3)]
    f = tmp_path / "stamps.csv"
    f.write_text("filename,t\nview_2.png,2.5\nview_0.png,0.5\n")
    names, times = read_image_stamps(f)
    paths, t, unstamped = stamps_for_images(images, names, times, str(f))
    assert paths == [images[0], images[2]] and t.tolist() == [0.5, 2.5]
    assert [v["index"] for v in unstamped] == [1]
    f.write_text("# ns\n500000000\n1500000000\n2500000000\n")
    names, times = read_image_stamps(f, time_scale=1e-9)
    assert names is None and np.allclose(times, [0.5, 1.5, 2.5])


# ----------------------------------------------------------------------------------
# --time-offset auto
# ----------------------------------------------------------------------------------
def write_video(folder, seed=4, duration=12.0, eye_rate=10.0):
    """A free-running camera rendered into ``folder``: frames, stamps.csv, robot.csv (100 Hz), intrinsics.

    The scene is :func:`test_image_stamps.free_running`'s (the robot and frame times, the
    offset ``DELTA``); the frames are rendered at their true poses instead of projected
    (about 0.08 s a frame at 640x480: 110 frames by default).
    """
    from axxb_cv.synthetic.images import render_view
    from test_image_stamps import DELTA, SIZE, free_running

    s, robot, dets, stamps = free_running(seed, duration=duration, eye_rate=eye_rate)
    C = s.target2cam(stamps + DELTA)  # the path at the frames' true (robot) times
    os.makedirs(folder / "views", exist_ok=True)
    lines = ["filename,t"]
    for k, (T, t) in enumerate(zip(C, stamps)):
        name = f"frame_{k:04d}.png"
        cv2.imwrite(str(folder / "views" / name),
                    render_view(BOARD, s.K, s.dist, T, SIZE, blur_px=0.7, noise_std=2.0, supersample=2,
                                random_state=seed * 1000 + k))
        lines.append(f"{name},{t:.6f}")
    (folder / "stamps.csv").write_text("\n".join(lines) + "\n")
    write_poses(str(folder / "robot.csv"), robot)
    fs = cv2.FileStorage(str(folder / "intrinsics.yaml"), cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", int(SIZE[0]))
    fs.write("image_height", int(SIZE[1]))
    fs.write("camera_matrix", s.K)
    fs.write("distortion_coefficients", np.asarray(s.dist, float).reshape(1, -1))
    fs.release()
    return s, DELTA


@pytest.mark.slow
def test_time_offset_auto_on_video(tmp_path):
    s, delta = write_video(tmp_path)
    out = tmp_path / "out.json"
    code, stdout, stderr = run("--images", tmp_path / "views", "--robot", tmp_path / "robot.csv", "--board", BOARD,
                               "--intrinsics", tmp_path / "intrinsics.yaml", "--stamps", tmp_path / "stamps.csv",
                               "--time-offset", "auto", "--json", out)
    assert code == 0, stderr
    data = json.loads(out.read_text())
    assert data["time_offset_source"] == "estimated" and data["inputs"]["time_offset_s"] == "auto"
    assert abs(data["time_offset_s"] - delta) < 3e-3, data["time_offset_s"]
    assert 0 < data["time_offset_std_s"] < 3e-3
    line = next(x for x in stdout.splitlines() if x.startswith("time offset  "))
    assert f"{data['time_offset_s']:+.6f} s +- " in line and "(estimated from the views' motions" in line
    assert_near_truth(data, s.X)


def test_time_offset_auto_refuses_stills(small, tmp_path):
    # 8 stills at robot stations (robot.csv stamps them 0..7 s): no timing in them.
    stamps = tmp_path / "stamps.csv"
    stamps.write_text("".join(f"{k}\n" for k in range(8)))
    code, _, stderr = run("--images", small / "views", "--robot", small / "robot.csv", "--board", BOARD,
                          "--intrinsics", small / "intrinsics.yaml", "--stamps", stamps, "--time-offset", "auto",
                          "--workers", 0, "--json", tmp_path / "out.json")
    assert code == 1, stderr
    assert "--time-offset auto:" in stderr and "cannot be estimated from such data" in stderr
    assert "--time-offset SECONDS" in stderr and "time_offset of match_images" not in stderr
    assert no_outputs(tmp_path)


def test_time_offset_auto_needs_stamps(small, tmp_path):
    code, _, stderr = run("--images", small / "views", "--robot", small / "robot.csv", "--board", BOARD,
                          "--time-offset", "auto", "--json", tmp_path / "out.json")
    assert code == 2 and "--time-offset auto is for --match stamps" in stderr
    assert no_outputs(tmp_path)
