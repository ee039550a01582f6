"""The real-dataset loaders of tests/axxb_datasets.py, checked with cv2 alone.

Each dataset is loaded in OpenCV's conventions; cv2.calibrateHandEye (PARK) on it must
reproduce the numbers of the folder's EXPECTED.txt, which validates both the parsing and
the frame conventions (and, for the eye-to-hand sets, the base2gripper calling rule).
The four permissively licensed datasets are vendored in tests/data; ViSP's (GPL) is read from
$AXXB_VISP_DATASET or ../shared/datasets, and its tests skip with a reason naming the variable
when it is absent.
"""
from __future__ import annotations

import re
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

# tests/ is on sys.path (pytest's default prepend import mode; tests/ is not a package).
from axxb_datasets import (
    DATASET_FOLDERS, DATASETS_DIR, VISP_ENV_VAR, VISP_FALLBACK_DIR, dataset_path, load_camodocal, load_eth_streams,
    load_moveit, load_visp, require, visp_dir,
)


# ----------------------------------------------------------------------------- helpers

def _inv(T):
    Rt = np.swapaxes(T[..., :3, :3], -1, -2)
    out = np.zeros_like(T)
    out[..., :3, :3] = Rt
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", Rt, T[..., :3, 3])
    out[..., 3, 3] = 1.0
    return out


def _park(T_robot, T_cam):
    """cv2.calibrateHandEye (PARK) on stacked 4x4 poses, as a 4x4 result."""
    R, t = cv2.calibrateHandEye(T_robot[:, :3, :3], T_robot[:, :3, 3], T_cam[:, :3, :3], T_cam[:, :3, 3],
                                method=cv2.CALIB_HAND_EYE_PARK)
    X = np.eye(4)
    X[:3, :3] = R
    X[:3, 3] = t.ravel()
    return X


def _angle_deg(R):
    """Rotation angle of (..., 3, 3) matrices, from the trace (works for any 3x3)."""
    c = (np.trace(R, axis1=-2, axis2=-1) - 1.0) / 2.0
    return np.rad2deg(np.arccos(np.clip(c, -1.0, 1.0)))


def _rot_diff_deg(Ra, Rb):
    return _angle_deg(np.swapaxes(Ra, -1, -2) @ Rb)


def _nearest_rotation(R):
    U, _, Vt = np.linalg.svd(R)
    D = np.ones(R.shape[:-1])
    D[..., -1] = np.sign(np.linalg.det(U @ Vt))
    return (U * D[..., None, :]) @ Vt


def _spread(T):
    """RMS spread of a set of poses that should all be equal: (degrees, length unit, per-pose deg)."""
    R_mean = Rotation.from_matrix(_nearest_rotation(T[:, :3, :3])).mean().as_matrix()
    per_pose = _rot_diff_deg(T[:, :3, :3], R_mean)
    d = np.linalg.norm(T[:, :3, 3] - T[:, :3, 3].mean(axis=0), axis=1)
    return float(np.sqrt(np.mean(per_pose ** 2))), float(np.sqrt(np.mean(d ** 2))), per_pose


def _assert_rigid(T, tol):
    T = np.asarray(T)
    assert T.dtype == np.float64 and np.all(np.isfinite(T))
    R = T[..., :3, :3]
    eye = np.broadcast_to(np.eye(3), R.shape)
    assert np.max(np.abs(np.swapaxes(R, -1, -2) @ R - eye)) < tol
    assert np.max(np.abs(np.linalg.det(R) - 1.0)) < tol
    np.testing.assert_array_equal(T[..., 3, :], np.broadcast_to([0.0, 0.0, 0.0, 1.0], T.shape[:-2] + (4,)))


def _screw_invariant_mismatch(A, B, min_angle_deg=5.0):
    """Median |angle_A - angle_B| (deg) and |pitch_A - pitch_B| over motions turning > min_angle.

    Conjugation (A = X B X^-1) keeps both; a mismatch means badly paired poses or
    mixed length units.  (Inverting a pose stream keeps them too, so this does not
    check the direction of a transform: the cv2 consistency tests do.)
    """
    wA = Rotation.from_matrix(A[:, :3, :3]).as_rotvec()
    wB = Rotation.from_matrix(B[:, :3, :3]).as_rotvec()
    aA, aB = np.linalg.norm(wA, axis=1), np.linalg.norm(wB, axis=1)
    keep = (aA > np.deg2rad(min_angle_deg)) & (aB > np.deg2rad(min_angle_deg))
    pA = np.einsum("ij,ij->i", wA[keep] / aA[keep, None], A[keep, :3, 3])
    pB = np.einsum("ij,ij->i", wB[keep] / aB[keep, None], B[keep, :3, 3])
    return (float(np.rad2deg(np.median(np.abs(aA[keep] - aB[keep])))),
            float(np.median(np.abs(pA - pB))), float(np.median(np.abs(pA))))


def _all_pairs(H, C):
    i, j = np.triu_indices(len(H), k=1)
    return _inv(H[j]) @ H[i], C[j] @ _inv(C[i])


def _rvec(R):
    return cv2.Rodrigues(R)[0].ravel()


# ----------------------------------------------------------------------------- skipping

VENDORED = [name for name in DATASET_FOLDERS if name != "visp"]


def test_datasets_dir_is_relative_to_the_repo():
    here = Path(__file__).resolve()
    assert DATASETS_DIR == here.parent / "data"
    assert VISP_ENV_VAR == "AXXB_VISP_DATASET"
    assert VISP_FALLBACK_DIR == here.parents[1].parent / "shared" / "datasets" / "visp_2018_eye_in_hand"


@pytest.mark.parametrize("name", VENDORED)
def test_the_permissive_datasets_are_vendored_with_their_licence_notes(name):
    folder = DATASETS_DIR / DATASET_FOLDERS[name]
    # Not require(): the repository carries these, so their absence is a failure, not a skip.
    assert dataset_path(name) == folder
    for note in ("SOURCE.txt", "LICENSE-NOTE.txt", "FORMAT.txt", "EXPECTED.txt"):
        assert (folder / note).is_file(), f"{folder.name} has no {note}"
    source = (folder / "SOURCE.txt").read_text(encoding="utf-8")
    licence = (folder / "LICENSE-NOTE.txt").read_text(encoding="utf-8")
    spdx = re.search(r"Licen[cs]e: (\S+)", licence).group(1)
    assert spdx in {"BSD-2-Clause", "BSD-3-Clause", "Apache-2.0"}
    assert spdx in source  # the note agrees with the licence SOURCE.txt gives
    holder = re.search(r"Copyright \(c\) [^)]*", source)
    if holder:  # the note quotes SOURCE.txt's copyright line
        assert holder.group(0) in " ".join(licence.split())
    assert "unchanged" in licence
    assert DATASET_FOLDERS[name] in (DATASETS_DIR / "README.md").read_text(encoding="utf-8")


def test_the_gpl_dataset_is_not_vendored():
    assert not (DATASETS_DIR / DATASET_FOLDERS["visp"]).exists()
    assert not list(DATASETS_DIR.rglob("pose_fPe_*.yaml")), "ViSP's files (GPL-2.0-or-later) in tests/data"
    assert VISP_ENV_VAR in (DATASETS_DIR / "README.md").read_text(encoding="utf-8")


def test_visp_folder_comes_from_the_environment_variable_first(monkeypatch, tmp_path):
    monkeypatch.delenv(VISP_ENV_VAR, raising=False)
    assert visp_dir() == (VISP_FALLBACK_DIR, False)
    monkeypatch.setenv(VISP_ENV_VAR, "")  # empty counts as unset
    assert visp_dir() == (VISP_FALLBACK_DIR, False)
    monkeypatch.setenv(VISP_ENV_VAR, str(tmp_path / "visp"))
    assert visp_dir() == (tmp_path / "visp", True)


def test_visp_absent_skips_naming_the_environment_variable(monkeypatch, tmp_path):
    missing = tmp_path / "nonexistent"
    monkeypatch.setenv(VISP_ENV_VAR, str(missing))
    # A set variable wins over the fallback folder, whether or not that one exists.
    with pytest.raises(pytest.skip.Exception) as info:
        require("visp")
    reason = str(info.value)
    assert "GPL-2.0-or-later" in reason and "not part of the repository" in reason
    assert f"set {VISP_ENV_VAR} to its folder" in reason
    assert f"{VISP_ENV_VAR}={missing}" in reason
    with pytest.raises(FileNotFoundError, match=VISP_ENV_VAR):
        load_visp()


def test_visp_incomplete_folder_names_the_missing_file_and_the_variable(monkeypatch, tmp_path):
    monkeypatch.setenv(VISP_ENV_VAR, str(tmp_path))
    (tmp_path / "pose_fPe_1.yaml").write_text("")
    with pytest.raises(FileNotFoundError) as info:
        dataset_path("visp")
    assert VISP_ENV_VAR in str(info.value) and "pose_cPo_1.yaml" in str(info.value)
    assert "pose_fPe_1.yaml" not in str(info.value)


def test_visp_read_from_the_environment_variable(monkeypatch, tmp_path):
    source = require("visp")
    G0, C0, _ = load_visp()
    copy = tmp_path / "elsewhere"
    copy.mkdir()
    for f in source.glob("pose_*.yaml"):
        (copy / f.name).write_bytes(f.read_bytes())
    monkeypatch.setenv(VISP_ENV_VAR, str(copy))
    assert dataset_path("visp") == copy
    G, C, _ = load_visp()
    np.testing.assert_array_equal(G, G0)
    np.testing.assert_array_equal(C, C0)
    (copy / "pose_cPo_8.yaml").unlink()  # the copy is what is read, not the original
    with pytest.raises(FileNotFoundError, match="pose_cPo_8.yaml"):
        load_visp()


def test_missing_dataset_raises_file_not_found_naming_the_folder(monkeypatch, tmp_path):
    ds_module = sys.modules[load_visp.__module__]   # the module the loaders live in
    monkeypatch.setattr(ds_module, "DATASETS_DIR", tmp_path)
    monkeypatch.setenv(VISP_ENV_VAR, str(tmp_path / DATASET_FOLDERS["visp"]))
    for name, folder in ds_module.DATASET_FOLDERS.items():
        with pytest.raises(FileNotFoundError, match=folder):
            ds_module.dataset_path(name)
    with pytest.raises(FileNotFoundError, match="visp_2018_eye_in_hand"):
        ds_module.load_visp()
    with pytest.raises(pytest.skip.Exception, match="moveit_calibration_eye_to_hand"):
        ds_module.require("moveit")


def test_unknown_dataset_name_raises():
    with pytest.raises(ValueError, match="unknown dataset"):
        dataset_path("kitti")


# ----------------------------------------------------------------------------- ViSP (eye-in-hand)

def test_visp_shapes_and_rotations():
    require("visp")
    G, C, eMc = load_visp()
    assert G.shape == (8, 4, 4) and C.shape == (8, 4, 4) and eMc.shape == (4, 4)
    _assert_rigid(G, 1e-12)
    _assert_rigid(C, 1e-12)
    _assert_rigid(eMc, 1e-12)
    # Spot values of pose_fPe_1.yaml / EXPECTED.txt reference 2.
    np.testing.assert_allclose(G[0, :3, 3], [0.400422, -0.0262847, 0.365594])
    np.testing.assert_allclose(_rvec(G[0, :3, :3]), [3.12734, -0.0857978, -0.0168582], atol=1e-6)
    np.testing.assert_allclose(eMc[:3, 3], [0.05345567035, -0.009516983454, -0.04510223842])
    assert np.all(C[:, 2, 3] > 0.1)        # the chessboard is in front of the camera


def test_visp_cv2_park_matches_the_reference():
    require("visp")
    G, C, eMc = load_visp()
    X = _park(G, C)
    # EXPECTED.txt: within 0.35 deg and 2 mm of reference 2 (cv2 gives 0.03 deg, 0.11 mm).
    assert _rot_diff_deg(X[:3, :3], eMc[:3, :3]) < 0.35
    assert np.linalg.norm(X[:3, 3] - eMc[:3, 3]) < 2e-3
    # cv2's own numbers as recorded in EXPECTED.txt.
    np.testing.assert_allclose(X[:3, 3], [0.0534207, -0.00962075, -0.0451068], atol=2e-6)
    np.testing.assert_allclose(_rvec(X[:3, :3]), [-0.0236297, -0.0790512, 1.5741], atol=2e-5)
    # Consistency: base->target is constant, 0.42 deg / 2.5-2.9 mm rms (EXPECTED.txt).
    deg, dist, _ = _spread(G @ X @ C)
    assert deg < 0.6 and dist < 3.5e-3


def test_visp_screw_invariants_agree():
    require("visp")
    G, C, _ = load_visp()
    d_angle, d_pitch, pitch = _screw_invariant_mismatch(*_all_pairs(G, C))
    assert d_angle < 1.0 and d_pitch < 5e-3 < pitch


# ----------------------------------------------------------------------------- MoveIt (eye-to-hand)

def test_moveit_shapes_and_rotations():
    require("moveit")
    G, C, cam2base = load_moveit()
    assert G.shape == (50, 4, 4) and C.shape == (50, 4, 4) and cam2base.shape == (4, 4)
    _assert_rigid(G, 1e-6)
    _assert_rigid(C, 1e-6)
    _assert_rigid(cam2base, 1e-12)
    # EXPECTED.txt: the Euler triple is equivalent to rvec [-2.07992 -1.52164 0.494332].
    np.testing.assert_allclose(_rvec(cam2base[:3, :3]), [-2.07992, -1.52164, 0.494332], atol=1e-5)
    np.testing.assert_allclose(cam2base[:3, 3], [0.659, -0.249, 0.830])


def test_moveit_cv2_park_with_base2gripper_matches_the_reference():
    require("moveit")
    G, C, cam2base = load_moveit()
    X = _park(_inv(G), C)                 # OpenCV's eye-to-hand rule: give base2gripper
    assert _rot_diff_deg(X[:3, :3], cam2base[:3, :3]) < 0.5
    assert np.linalg.norm(X[:3, 3] - cam2base[:3, 3]) < 3e-3
    np.testing.assert_allclose(X[:3, 3], [0.659491, -0.250075, 0.830279], atol=2e-6)
    np.testing.assert_allclose(_rvec(X[:3, :3]), [-2.07925, -1.51931, 0.487748], atol=2e-5)
    # The original isApprox(t, 0.01) check of handeye_solver_test.cpp.
    assert np.linalg.norm(X[:3, 3] - cam2base[:3, 3]) <= 0.01 * min(np.linalg.norm(X[:3, 3]),
                                                                    np.linalg.norm(cam2base[:3, 3]))
    # gripper->target is constant: 0.09 deg / 4.6 mm rms (EXPECTED.txt).
    deg, dist, _ = _spread(_inv(G) @ X @ C)      # target2gripper = base2gripper cam2base target2cam
    assert deg < 0.2 and dist < 6e-3


def test_moveit_gripper2base_given_to_cv2_is_the_classic_mistake():
    """Passing gripper2base (not base2gripper) in eye-to-hand gives nonsense, not cam2base."""
    require("moveit")
    G, C, cam2base = load_moveit()
    X_wrong = _park(G, C)
    assert np.linalg.norm(X_wrong[:3, 3] - cam2base[:3, 3]) > 0.1
    # cv2 does not even return a proper rotation here (det = -1): our API must refuse such data.
    wrong_det = np.linalg.det(X_wrong[:3, :3])
    assert wrong_det < 0 or _rot_diff_deg(_nearest_rotation(X_wrong[:3, :3]), cam2base[:3, :3]) > 5


def test_moveit_screw_invariants_agree():
    require("moveit")
    G, C, _ = load_moveit()
    d_angle, d_pitch, pitch = _screw_invariant_mismatch(*_all_pairs(_inv(G), C))
    assert d_angle < 0.5 and d_pitch < 5e-3 < pitch


# ----------------------------------------------------------------------------- camodocal (eye-to-hand)

def test_camodocal_shapes_and_rotations():
    require("camodocal")
    T1, T2, X = load_camodocal()
    assert T1.shape == (42, 4, 4) and T2.shape == (42, 4, 4) and X.shape == (4, 4)
    _assert_rigid(T1, 1e-9)
    _assert_rigid(T2, 1e-9)
    _assert_rigid(X, 1e-9)
    np.testing.assert_allclose(T1[0, 0, :], [0.63848318753984534, 0.76753379672568189,
                                             0.056842678621069898, 0.61211838349307879])
    np.testing.assert_allclose(_rvec(X[:3, :3]), [-0.265358, -2.05523, -2.23794], atol=1e-5)
    np.testing.assert_allclose(X[:3, 3], [0.0078462, 0.0835316, -0.0087185], atol=1e-7)


def test_camodocal_cv2_park_is_near_camodocal_and_flags_frame_36():
    require("camodocal")
    T1, T2, X_ref = load_camodocal()
    X = _park(T1, _inv(T2))              # marker in ee_link (target2gripper), FORMAT.txt
    np.testing.assert_allclose(X[:3, 3], [0.0117051, 0.102628, -0.00249344], atol=2e-6)
    np.testing.assert_allclose(_rvec(X[:3, :3]), [-0.115823, -2.18505, -2.20672], atol=2e-5)
    # Noisy data and a doubtful reference: EXPECTED.txt suggests ~10 deg / 30 mm.
    assert _rot_diff_deg(X[:3, :3], X_ref[:3, :3]) < 10.0
    assert np.linalg.norm(X[:3, 3] - X_ref[:3, 3]) < 30e-3
    # The other calling form gives cam2base; both agree on the closed loop
    # gripper2base target2gripper = cam2base target2cam.
    Z = _park(_inv(T1), T2)
    deg, dist, per_frame = _spread(T1 @ X @ _inv(T2))      # cam2base per frame, from X
    assert 2.0 < deg < 6.0                                  # rms ~4 deg (EXPECTED.txt)
    assert int(np.argmax(per_frame)) == 36 and per_frame[36] > 15.0
    Z_from_X = Rotation.from_matrix(T1[:, :3, :3] @ X[:3, :3] @ np.swapaxes(T2[:, :3, :3], 1, 2)).mean()
    assert _rot_diff_deg(Z[:3, :3], Z_from_X.as_matrix()) < 2.0
    _, _, per_frame_z = _spread(_inv(T1) @ Z @ T2)          # target2gripper per frame, from Z
    assert int(np.argmax(per_frame_z)) == 36


# ----------------------------------------------------------------------------- ETH streams (eye-in-hand)

def _eth_pairs(t_hand, T_hand, t_eye, T_eye, dt=0.0, every=15):
    """Hand poses slerp/linearly interpolated at camera time + dt; every 15th camera sample."""
    t0 = t_hand[0]                               # keep the interpolation well conditioned
    th, te = t_hand - t0, t_eye - t0 + dt
    inside = np.flatnonzero((te >= th[0]) & (te <= th[-1]))[::every]
    slerp = Slerp(th, Rotation.from_matrix(T_hand[:, :3, :3]))
    G = np.zeros((inside.size, 4, 4))
    G[:, :3, :3] = slerp(te[inside]).as_matrix()
    for k in range(3):
        G[:, k, 3] = np.interp(te[inside], th, T_hand[:, k, 3])
    G[:, 3, 3] = 1.0
    return G, T_eye[inside]


def test_eth_shapes_and_rotations():
    require("eth")
    t_hand, T_hand, t_eye, T_eye = load_eth_streams()
    assert t_hand.shape == (2817,) and T_hand.shape == (2817, 4, 4)
    assert t_eye.shape == (1703,) and T_eye.shape == (1703, 4, 4)
    _assert_rigid(T_hand, 1e-12)
    _assert_rigid(T_eye, 1e-12)
    assert np.all(np.diff(t_hand) > 0) and np.all(np.diff(t_eye) > 0)
    assert 45 < 1 / np.median(np.diff(t_hand)) < 55        # ~50 Hz
    assert 25 < 1 / np.median(np.diff(t_eye)) < 35          # ~30 Hz
    np.testing.assert_allclose(T_hand[0, :3, 3], [0.617706133479, 0.0325781567496, 0.89193495921])
    # First hand row: q = (x, y, z, w), scalar last; compare up to the double cover.
    q_file = np.array([0.534764115264, -0.514214591398, -0.496530801764, -0.450630511528])
    q = Rotation.from_matrix(T_hand[0, :3, :3]).as_quat()
    assert min(np.linalg.norm(q - q_file), np.linalg.norm(q + q_file)) < 1e-9


def test_eth_cv2_park_on_interpolated_pairs_matches_expected():
    require("eth")
    t_hand, T_hand, t_eye, T_eye = load_eth_streams()
    G, cam2target = _eth_pairs(t_hand, T_hand, t_eye, T_eye, dt=0.0)
    assert len(G) == 113
    C = _inv(cam2target)                         # T_W_E inverted = target2cam (FORMAT.txt)
    X = _park(G, C)
    # EXPECTED.txt, dt = 0: t=[0.000296 -0.016162 0.004267] rvec=[-1.40789 0.861749 -0.852774].
    R_exp = cv2.Rodrigues(np.array([-1.40789, 0.861749, -0.852774]))[0]
    assert _rot_diff_deg(X[:3, :3], R_exp) < 0.5
    assert np.linalg.norm(X[:3, 3] - [0.000296, -0.016162, 0.004267]) < 5e-3
    deg, dist, _ = _spread(G @ X @ C)           # consistency 0.63 deg / 4.6 mm
    assert deg < 1.0 and dist < 6e-3
    # Un-inverted camera poses give 20-46 deg residuals (FORMAT.txt).
    X_bad = _park(G, cam2target)
    deg_bad, _, _ = _spread(G @ X_bad @ cam2target)
    assert deg_bad > 10.0


def test_eth_time_offset_improves_consistency():
    """EXPECTED.txt: the residual is smallest near dt = -0.02 s and grows quickly with |dt|."""
    require("eth")
    t_hand, T_hand, t_eye, T_eye = load_eth_streams()

    def residual(dt):
        G, cam2target = _eth_pairs(t_hand, T_hand, t_eye, T_eye, dt=dt)
        C = _inv(cam2target)
        X = _park(G, C)
        return _spread(G @ X @ C)[:2]

    r0, r_best, r_far = residual(0.0), residual(-0.02), residual(-0.3)
    assert r_best[1] < r0[1]                 # 3.8 mm < 4.6 mm
    assert r_far[0] > 2 * r0[0] and r_far[1] > 4 * r0[1]


def test_eth_screw_invariants_agree_on_consecutive_pairs():
    require("eth")
    t_hand, T_hand, t_eye, T_eye = load_eth_streams()
    G, cam2target = _eth_pairs(t_hand, T_hand, t_eye, T_eye)
    d_angle, d_pitch, pitch = _screw_invariant_mismatch(*_all_pairs(G, _inv(cam2target)))
    assert d_angle < 1.0 and d_pitch < 10e-3 < pitch
