"""Write the sample calibration images ``sample_data/images/`` (seeded, reproducible).

Sixteen eye-in-hand views of a marker chessboard (``chessboard:9x6:20:markers``: 9 x 6 inner
corners, 20 mm squares, OpenCV's three circle markers) rendered by
:func:`axxb_cv.synthetic.images.image_scene` at 960 x 540 pixels with lens distortion, a
0.7 px Gaussian blur and Gaussian pixel noise of 2 grey levels, and the robot poses of the
16 stations with a small measurement noise (0.01 deg and 0.05 mm per axis, in the gripper
frame).  Lengths are millimetres.

Usage, from the repository root::

    python sample_data/make_images.py

Writes, in ``sample_data/images/``:

- ``view_00.png`` ... ``view_15.png``: 8-bit grey-level images (PNG, compression level 9,
  Huffman-only strategy);
- ``robot.csv``: the measured gripper2base poses in the project's CSV pose format: ``#``
  comment lines, the header ``t,x,y,z,qx,qy,qz,qw``, one pose per view (``t`` = 0, 1, 2, ...
  seconds = the view's number; position in mm; unit quaternion, scalar last, ``qw >= 0``);
- ``intrinsics.yaml``: an OpenCV FileStorage file with ``image_width``, ``image_height``,
  ``camera_matrix`` (3 x 3) and ``distortion_coefficients`` (1 x 5);
- ``truth.json``: the ground truth: ``X`` (cam2gripper) and ``Y`` (target2base) as 4 x 4
  nested lists, the true robot poses and target2cam poses of every view, the board spec, the
  setup, the units, the noise levels and the seed.

The script checks that ``cv2.findChessboardCornersSB(..., CALIB_CB_MARKER)`` finds the
board in every view and prints how far the corners are from the truth.
"""
from __future__ import annotations

import json
import re
from pathlib import Path

import cv2
import numpy as np

from axxb_cv import geometry as geo
from axxb_cv.synthetic.images import image_scene, marker_corner_order

HERE = Path(__file__).resolve().parent
OUT = HERE / "images"

SEED = 20240620
BOARD = "chessboard:9x6:20:markers"
N_VIEWS = 16
IMAGE_SIZE = (960, 540)
BLUR_PX = 0.7
NOISE_STD = 2.0
ROBOT_NOISE = (0.01, 0.05)       # deg, mm per axis


def _json(data: dict) -> str:
    """JSON text with the innermost lists (matrix rows) on one line each."""
    text = json.dumps(data, indent=1)
    return re.sub(r"\[\s+([^\[\]{}]+?)\s+\]",
                  lambda m: "[" + ", ".join(v.strip() for v in m.group(1).split(",")) + "]",
                  text) + "\n"


def write_robot_csv(path: Path, T_gripper2base: np.ndarray) -> None:
    """The measured gripper2base poses as ``t,x,y,z,qx,qy,qz,qw`` (mm, scalar-last)."""
    q = geo.quat_from_matrix(T_gripper2base[:, :3, :3])        # (w, x, y, z)
    q = q * np.where(q[:, :1] < 0, -1.0, 1.0)                  # the hemisphere qw >= 0
    lines = [f"# gripper2base (mm), measured (noise {ROBOT_NOISE[0]} deg / {ROBOT_NOISE[1]} mm "
             f"per axis); written by sample_data/make_images.py (seed {SEED}); t = view number",
             "t,x,y,z,qx,qy,qz,qw"]
    for i, (T, (w, x, y, z)) in enumerate(zip(T_gripper2base, q)):
        p = T[:3, 3]
        lines.append(f"{i},{p[0]:.6f},{p[1]:.6f},{p[2]:.6f},{x:.12f},{y:.12f},{z:.12f},{w:.12f}")
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def write_intrinsics(path: Path, K: np.ndarray, dist: np.ndarray, size) -> None:
    """An OpenCV FileStorage YAML file of the camera."""
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", int(size[0]))
    fs.write("image_height", int(size[1]))
    fs.write("camera_matrix", K)
    fs.write("distortion_coefficients", dist.reshape(1, -1))
    fs.release()


def main() -> None:
    scene = image_scene(BOARD, N_VIEWS, setup="eye_in_hand", image_size=IMAGE_SIZE,
                        blur_px=BLUR_PX, noise_std=NOISE_STD, robot_noise=ROBOT_NOISE,
                        random_state=SEED)
    OUT.mkdir(exist_ok=True)
    for old in OUT.glob("view_*.png"):
        old.unlink()
    order = marker_corner_order(scene.board)
    worst = []
    for i, img in enumerate(scene.images):
        # Huffman-only deflate packs the noise best (about 245 kB a view instead of 270 kB):
        # the pixel noise, about 3 bits a pixel, is most of what there is to store.
        cv2.imwrite(str(OUT / f"view_{i:02d}.png"), img, [
            cv2.IMWRITE_PNG_COMPRESSION, 9,
            cv2.IMWRITE_PNG_STRATEGY, cv2.IMWRITE_PNG_STRATEGY_HUFFMAN_ONLY])
        ok, corners = cv2.findChessboardCornersSB(img, scene.board.point_grid,
                                                  flags=cv2.CALIB_CB_MARKER)
        if not ok:
            raise SystemExit(f"view {i}: findChessboardCornersSB with CALIB_CB_MARKER found no board")
        err = np.linalg.norm(corners.reshape(-1, 2) - scene.corners[i][order], axis=1)
        worst.append((np.sqrt(np.mean(err ** 2)), err.max()))
    write_robot_csv(OUT / "robot.csv", scene.T_gripper2base)
    write_intrinsics(OUT / "intrinsics.yaml", scene.camera_matrix, scene.dist_coeffs, IMAGE_SIZE)
    truth = {
        "description": (
            "Ground truth of the sample images, written by sample_data/make_images.py "
            f"(axxb_cv.synthetic.images.image_scene, seed {SEED}). X: cam2gripper; Y: "
            "target2base; T_gripper2base_true: the robot poses before the measurement noise of "
            "robot.csv; T_target2cam: the true board pose of each view. Lengths in mm."),
        "setup": scene.setup,
        "board": scene.board.spec,
        "units": "mm",
        "seed": SEED,
        "image_size": list(IMAGE_SIZE),
        "blur_px": BLUR_PX,
        "noise_std": NOISE_STD,
        "robot_noise": {"rotation_deg": ROBOT_NOISE[0], "translation_mm": ROBOT_NOISE[1],
                        "model": "T_measured = T_true @ se3_exp([omega, v]), per-axis Gaussian"},
        "corner_order": ("findChessboardCornersSB with CALIB_CB_MARKER returns the board's "
                         "rows in reverse order (axxb_cv.synthetic.images.marker_corner_order)"),
        "X": scene.X.tolist(),
        "Y": scene.Y.tolist(),
        "T_gripper2base_true": scene.T_gripper2base_true.tolist(),
        "T_target2cam": scene.T_target2cam.tolist(),
    }
    (OUT / "truth.json").write_text(_json(truth), encoding="utf-8")
    worst = np.array(worst)
    total = sum(p.stat().st_size for p in OUT.iterdir())
    print(f"wrote {N_VIEWS} views and robot.csv, intrinsics.yaml, truth.json in {OUT.name}/ "
          f"({total / 1e6:.2f} MB)")
    print(f"all {N_VIEWS} views detected (findChessboardCornersSB + CALIB_CB_MARKER); corner "
          f"error vs truth: RMS {worst[:, 0].mean():.3f} px on average, worst point "
          f"{worst[:, 1].max():.3f} px")
    print("X (cam2gripper, mm) =")
    print(np.array2string(scene.X, precision=6, suppress_small=True))


if __name__ == "__main__":
    main()
