"""Loaders for the real hand-eye datasets.

The four permissively licensed recordings (MoveIt's, ETH's, camodocal's and OpenCV's) are
vendored in ``tests/data/<folder>/`` (:data:`DATASETS_DIR`; ``tests/data/README.md`` gives
their licences).  ViSP's recording is GPL-2.0-or-later and not part of the repository: it is
read from the folder the environment variable ``AXXB_VISP_DATASET`` names when it is set,
else from ``<repo root>/../shared/datasets/visp_2018_eye_in_hand`` (:func:`visp_dir`).

Every loader returns float64 numpy arrays in OpenCV's conventions (``T_a2b`` maps points
from frame ``a`` to frame ``b``; batches are ``(n, 4, 4)``) and raises
``FileNotFoundError`` naming the missing folder when the data is absent (for ViSP, the
message names ``AXXB_VISP_DATASET``).  Tests call :func:`require` first, which turns that
into a clean ``pytest.skip`` with the reason.

Each folder's ``FORMAT.txt`` fixes the conventions used here and ``EXPECTED.txt`` the
reference answers returned with the data.
"""
from __future__ import annotations

import json
import os
import re
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

__all__ = [
    "DATASETS_DIR", "DATASET_FOLDERS", "VISP_ENV_VAR", "VISP_FALLBACK_DIR", "visp_dir", "dataset_path", "require",
    "load_visp", "load_moveit", "load_camodocal", "load_eth_streams", "load_opencv_robot_world",
]

#: ``tests/data``, computed from this file's location: the vendored datasets (all but ViSP's).
DATASETS_DIR = Path(__file__).resolve().parent / "data"

#: The environment variable naming the ViSP folder (``visp_2018_eye_in_hand`` itself).
VISP_ENV_VAR = "AXXB_VISP_DATASET"

#: Where ViSP's folder is looked for when :data:`VISP_ENV_VAR` is not set:
#: ``<repo root>/../shared/datasets/visp_2018_eye_in_hand``.
VISP_FALLBACK_DIR = Path(__file__).resolve().parents[1].parent / "shared" / "datasets" / "visp_2018_eye_in_hand"

#: short name -> folder name.
DATASET_FOLDERS = {
    "visp": "visp_2018_eye_in_hand",
    "moveit": "moveit_calibration_eye_to_hand",
    "camodocal": "camodocal_example_eye_to_hand",
    "eth": "ethz_robot_arm_real_streams",
    "opencv": "opencv_robot_world_hand_eye",
}

#: Why ViSP's data may be missing, the start of every error (and skip reason) about its folder.
_VISP_NOT_VENDORED = ("ViSP's recording (GPL-2.0-or-later) is not part of the repository: "
                      f"set {VISP_ENV_VAR} to its folder, {DATASET_FOLDERS['visp']}")

_REQUIRED_FILES = {
    "visp_2018_eye_in_hand": [f"pose_{kind}_{i}.yaml" for i in range(1, 9) for kind in ("fPe", "cPo")],
    "moveit_calibration_eye_to_hand": ["pose_samples.json"],
    "camodocal_example_eye_to_hand": ["TransformPairsInput.yml", "CalibratedTransform.yml"],
    "ethz_robot_arm_real_streams": [
        "robot_arm_complete_bag_color_and_ir_base_link_sr300_hinge.csv",
        "robot_arm_complete_bag_color_and_ir_target_ir.csv",
    ],
    "opencv_robot_world_hand_eye": ["robot_cali.txt", "cali.txt", "rwhe_AA_RPI_transformations.txt"],
}


def _folder_name(name: str) -> str:
    folder = DATASET_FOLDERS.get(name, name)
    if folder not in _REQUIRED_FILES:
        raise ValueError(f"unknown dataset {name!r}; expected one of "
                         f"{sorted(DATASET_FOLDERS)} or {sorted(_REQUIRED_FILES)}")
    return folder


def visp_dir() -> tuple[Path, bool]:
    """Where ViSP's folder is looked for, read from the environment at each call.

    Returns
    -------
    path : Path
        The path :data:`VISP_ENV_VAR` gives when it is set and not empty (a set variable
        wins even when its path does not exist), else :data:`VISP_FALLBACK_DIR`.
    from_env : bool
        Whether ``path`` comes from the environment variable.
    """
    value = os.environ.get(VISP_ENV_VAR, "")
    if value:
        return Path(value).expanduser(), True
    return VISP_FALLBACK_DIR, False


def dataset_path(name: str) -> Path:
    """Folder of a dataset, checking that its files are there.

    The vendored datasets are looked for in :data:`DATASETS_DIR`, ViSP's where
    :func:`visp_dir` says.

    Parameters
    ----------
    name : str
        Short name (``"visp"``, ``"moveit"``, ``"camodocal"``, ``"eth"``, ``"opencv"``) or
        folder name.

    Returns
    -------
    Path
        The dataset's folder.

    Raises
    ------
    FileNotFoundError
        Naming the missing folder or file; for ViSP, also :data:`VISP_ENV_VAR` (and the path
        it gives, when it is set).
    """
    folder = _folder_name(name)
    if folder == DATASET_FOLDERS["visp"]:
        path, from_env = visp_dir()
        place = f"{VISP_ENV_VAR}={path}" if from_env else f"the default {path} ({VISP_ENV_VAR} is not set)"
        if not path.is_dir():
            raise FileNotFoundError(f"{_VISP_NOT_VENDORED}; {place} is not a folder")
    else:
        place = None
        path = DATASETS_DIR / folder
        if not path.is_dir():
            raise FileNotFoundError(f"dataset folder {folder!r} not found under {DATASETS_DIR} "
                                    "(the repository carries it in tests/data)")
    missing = [f for f in _REQUIRED_FILES[folder] if not (path / f).is_file()]
    if missing:
        problem = f"is incomplete: missing {', '.join(missing)}"
        if place is None:
            raise FileNotFoundError(f"dataset folder {folder!r} at {path} {problem}")
        raise FileNotFoundError(f"{_VISP_NOT_VENDORED}; {place} {problem}")
    return path


def require(name: str) -> Path:
    """Return the dataset folder, or ``pytest.skip`` with a reason naming the missing folder.

    Parameters
    ----------
    name : str
        As for :func:`dataset_path`.

    Returns
    -------
    Path
        The dataset's folder (the test is skipped instead when it is missing or incomplete).
    """
    import pytest

    try:
        return dataset_path(name)
    except FileNotFoundError as exc:
        pytest.skip(str(exc))


def _T(R, t):
    R = np.asarray(R, dtype=float)
    t = np.asarray(t, dtype=float)
    T = np.zeros(R.shape[:-2] + (4, 4))
    T[..., :3, :3] = R
    T[..., :3, 3] = t
    T[..., 3, 3] = 1.0
    return T


# ----------------------------------------------------------------------------- ViSP

#: eMc = cam2gripper, reference 2 of visp_2018_eye_in_hand/EXPECTED.txt (ViSP docs at 0c5e71cd).
VISP_REFERENCE_T = np.array([0.05345567035, -0.009516983454, -0.04510223842])
VISP_REFERENCE_THETAU = np.array([-0.0234728216, -0.07938837693, 1.574587196])


def _read_visp_pose(path: Path) -> np.ndarray:
    """A ViSP vpPoseVector YAML: [tx, ty, tz, tux, tuy, tuz], metres and theta-u radians."""
    values = [float(v) for v in re.findall(r"\[([^\]]+)\]", path.read_text())]
    if len(values) != 6:
        raise ValueError(f"{path}: expected 6 values in a vpPoseVector, got {len(values)}")
    t, thetau = np.array(values[:3]), np.array(values[3:])
    return _T(Rotation.from_rotvec(thetau).as_matrix(), t)


def load_visp():
    """ViSP 2018 eye-in-hand data (Franka Panda + RealSense, 8 stations, metres).

    Returns
    -------
    T_gripper2base : ndarray, shape (8, 4, 4)
        ``pose_fPe_i``: end-effector in the robot base frame.
    T_target2cam : ndarray, shape (8, 4, 4)
        ``pose_cPo_i``: chessboard in the camera frame.
    eMc : ndarray, shape (4, 4)
        ViSP's reference cam2gripper (reference 2 of EXPECTED.txt).
    """
    path = dataset_path("visp")
    G = np.stack([_read_visp_pose(path / f"pose_fPe_{i}.yaml") for i in range(1, 9)])
    C = np.stack([_read_visp_pose(path / f"pose_cPo_{i}.yaml") for i in range(1, 9)])
    eMc = _T(Rotation.from_rotvec(VISP_REFERENCE_THETAU).as_matrix(), VISP_REFERENCE_T)
    return G, C, eMc


# ----------------------------------------------------------------------------- MoveIt

#: cam2base reference of moveit_calibration_eye_to_hand/EXPECTED.txt (handeye_solver_test.cpp):
#: R = Rx(a) Ry(b) Rz(c) (Eigen eulerAngles(0, 1, 2), intrinsic X-Y-Z), t in metres.
MOVEIT_REFERENCE_EULER_XYZ = np.array([0.230, -2.540, 1.950])
MOVEIT_REFERENCE_T = np.array([0.659, -0.249, 0.830])


def load_moveit():
    """MoveIt Calibration solver test data (real, eye-to-hand, 50 samples, metres).

    Returns
    -------
    T_gripper2base : ndarray, shape (50, 4, 4)
        ``eef_wrt_world``: end-effector in the robot base frame.  For cv2's
        eye-to-hand rule, invert it (base2gripper) before calling cv2.
    T_target2cam : ndarray, shape (50, 4, 4)
        ``obj_wrt_sensor``: calibration object in the camera frame.
    cam2base : ndarray, shape (4, 4)
        The test's reference camera pose in the base frame (3 significant figures).
    """
    path = dataset_path("moveit")
    samples = json.loads((path / "pose_samples.json").read_text())
    data = np.asarray(samples, dtype=float)
    if data.ndim != 4 or data.shape[1:] != (2, 4, 4):
        raise ValueError(f"{path / 'pose_samples.json'}: expected (n, 2, 4, 4) samples, got {data.shape}")
    # Upper-case "XYZ" is scipy's intrinsic order: R = Rx(a) Ry(b) Rz(c).
    R_ref = Rotation.from_euler("XYZ", MOVEIT_REFERENCE_EULER_XYZ).as_matrix()
    return data[:, 0].copy(), data[:, 1].copy(), _T(R_ref, MOVEIT_REFERENCE_T)


# ----------------------------------------------------------------------------- camodocal

def _read_opencv_matrices(path: Path, names):
    import cv2

    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    if not fs.isOpened():
        raise FileNotFoundError(f"cannot open {path} with cv2.FileStorage")
    try:
        out = {}
        for name in names:
            node = fs.getNode(name)
            if node.empty():
                raise ValueError(f"{path}: no node {name!r}")
            out[name] = node.mat() if node.isMap() or node.isSeq() else node.real()
        return out
    finally:
        fs.release()


def load_camodocal():
    """camodocal example session (real arm, fixed camera, AR tag on the tip; 42 pairs, metres).

    Returns
    -------
    T_gripper2base : ndarray, shape (42, 4, 4)
        ``T1_i``: ee_link in base_link (gripper2base).
    T_target2cam : ndarray, shape (42, 4, 4)
        ``T2_i``: AR marker in camera_link (target2cam).
    X : ndarray, shape (4, 4)
        camodocal's ``ArmTipToMarkerTagTransform``: the marker pose in the ee_link
        frame (target2gripper).  Not a trustworthy ground truth (see EXPECTED.txt).

    Notes
    -----
    OpenCV equivalents (FORMAT.txt): ``calibrateHandEye(gripper2base=T1, target2cam=inv(T2))``
    gives the marker-in-EE X; ``calibrateHandEye(base2gripper=inv(T1), target2cam=T2)``
    gives cam2base.  Frame 36 is a gross outlier.
    """
    path = dataset_path("camodocal")
    pairs_file = path / "TransformPairsInput.yml"
    count = int(_read_opencv_matrices(pairs_file, ["frameCount"])["frameCount"])
    names = [f"T{k}_{i}" for i in range(count) for k in (1, 2)]
    mats = _read_opencv_matrices(pairs_file, names)
    T1 = np.stack([np.asarray(mats[f"T1_{i}"], dtype=float) for i in range(count)])
    T2 = np.stack([np.asarray(mats[f"T2_{i}"], dtype=float) for i in range(count)])
    X = np.asarray(_read_opencv_matrices(path / "CalibratedTransform.yml",
                                         ["ArmTipToMarkerTagTransform"])["ArmTipToMarkerTagTransform"],
                   dtype=float)
    return T1, T2, X


# ----------------------------------------------------------------------------- ETH streams

def _read_pose_csv(path: Path):
    """``t, x, y, z, qx, qy, qz, qw`` rows (comma + space, no header): -> t (n,), T (n, 4, 4)."""
    data = np.loadtxt(path, delimiter=",", dtype=float, ndmin=2)
    if data.shape[1] != 8:
        raise ValueError(f"{path}: expected 8 columns (t, x, y, z, qx, qy, qz, qw), got {data.shape[1]}")
    # Hamilton quaternions, scalar last: scipy's default order.
    R = Rotation.from_quat(data[:, 4:8]).as_matrix()
    return data[:, 0].copy(), _T(R, data[:, 1:4])


def load_eth_streams():
    """ETH ASL robot-arm streams (eye-in-hand, unsynchronised, metres, seconds).

    Returns
    -------
    t_hand : ndarray, shape (n,)
        Hand timestamps in seconds (~50 Hz, n = 2817).
    T_hand : ndarray, shape (n, 4, 4)
        ``T_B_H``: sr300_hinge (hand) pose in the robot base -> OpenCV gripper2base.
    t_eye : ndarray, shape (m,)
        Camera timestamps in seconds (~30 Hz, m = 1703).
    T_eye : ndarray, shape (m, 4, 4)
        ``T_W_E`` as stored: the IR camera pose in the target frame = cam2target.
        Its inverse is OpenCV's target2cam.
    """
    path = dataset_path("eth")
    files = _REQUIRED_FILES["ethz_robot_arm_real_streams"]
    t_hand, T_hand = _read_pose_csv(path / files[0])
    t_eye, T_eye = _read_pose_csv(path / files[1])
    return t_hand, T_hand, t_eye, T_eye


# ----------------------------------------------------------------------------- OpenCV's recording

def _read_matrix_after(tokens, marker, skip, path):
    """The 16 numbers of a 4x4 matrix that follow the token `marker` (and `skip` more tokens)."""
    try:
        k = tokens.index(marker) + 1 + skip
    except ValueError:
        raise ValueError(f"{path}: no line {marker!r}") from None
    values = tokens[k:k + 16]
    if len(values) != 16:
        raise ValueError(f"{path}: expected 16 numbers after {marker!r}, got {len(values)}")
    return np.array(values, dtype=float).reshape(4, 4)


def load_opencv_robot_world():
    """OpenCV's real hand-eye recording (Tabb & Ahmad Yousef, 88 stations, eye-in-hand, mm).

    The data of OpenCV's ``Calib3d_CalibrateHandEye.regression_17986`` and
    ``Calib3d_CalibrateRobotWorldHandEye.regression``, printed with about 6 significant
    digits (rotations orthonormal to ~1e-6 only), read as FORMAT.txt describes.

    Returns
    -------
    T_base2gripper : ndarray, shape (88, 4, 4)
        ``robot_cali.txt`` as stored: base coordinates to gripper coordinates.  Its
        inverse (``np.linalg.inv``, as EXPECTED.txt's cv2 figures use) is gripper2base.
    T_target2cam : ndarray, shape (88, 4, 4)
        The chessboard pose in the camera frame, ``cali.txt`` fields 10..18 (R, row-major)
        and 19..21 (t), per image in the same order.
    T_base2world : ndarray, shape (4, 4)
        ``X`` of ``rwhe_AA_RPI_transformations.txt`` (Tabb's iterative method): the robot
        base in the target (world) frame.
    T_gripper2cam : ndarray, shape (4, 4)
        Its ``Z``: the gripper in the camera frame.  The hand-eye reference cam2gripper
        is its inverse.
    """
    path = dataset_path("opencv")
    robot_file = path / "robot_cali.txt"
    tokens = robot_file.read_text().split()
    n = int(tokens[0])
    if len(tokens) != 1 + 16 * n:
        raise ValueError(f"{robot_file}: expected {n} 4x4 matrices after the count, got "
                         f"{(len(tokens) - 1) / 16:g}")
    T_base2gripper = np.array(tokens[1:], dtype=float).reshape(n, 4, 4)

    camera_file = path / "cali.txt"
    lines = [line.split() for line in camera_file.read_text().splitlines() if line.strip()]
    m = int(lines[0][0])
    rows = lines[1:]
    if len(rows) != m or any(len(r) < 22 for r in rows):
        raise ValueError(f"{camera_file}: expected {m} lines of at least 22 fields after the count")
    R = np.array([r[10:19] for r in rows], dtype=float).reshape(m, 3, 3)
    t = np.array([r[19:22] for r in rows], dtype=float)
    if m != n:
        raise ValueError(f"{camera_file} has {m} images, {robot_file} {n} robot poses")

    reference_file = path / "rwhe_AA_RPI_transformations.txt"
    ref_tokens = reference_file.read_text().split()
    # "X" then 16 numbers; "Z" then the camera number (0) then 16 numbers.
    base2world = _read_matrix_after(ref_tokens, "X", 0, reference_file)
    gripper2cam = _read_matrix_after(ref_tokens, "Z", 1, reference_file)
    return T_base2gripper, _T(R, t), base2world, gripper2cam
