"""Real robot data from other projects (tests/data; ViSP's from $AXXB_VISP_DATASET, skipped when absent).

Acceptance bands come from each folder's EXPECTED.txt: ViSP eye-in-hand within 0.35 deg and
2 mm of ViSP's published eMc (reference 2) for Tsai, Park, Horaud and Daniilidis; MoveIt
eye-to-hand within 0.5 deg and 3 mm of MoveIt's reference for all five methods.
"""
from __future__ import annotations

import cv2
import numpy as np
import pytest

import axxb_cv
from axxb_cv import geometry as geo

from axxb_datasets import load_camodocal, load_moveit, load_visp, require
from axxb_testing import assert_transform_close, transform_errors

FIVE = ["tsai", "park", "horaud", "andreff", "daniilidis"]


@pytest.mark.parametrize("method", ["tsai", "park", "horaud", "daniilidis"])
def test_visp_eye_in_hand_matches_published_eMc(method):
    require("visp")
    G, C, eMc = load_visp()
    R, t = axxb_cv.calibrateHandEye(G[:, :3, :3], G[:, :3, 3], C[:, :3, :3], C[:, :3, 3], method=method)
    assert_transform_close(geo.make_transform(R, t.ravel()), eMc, rot_deg=0.35, trans=2e-3)
    result = axxb_cv.calibrate_hand_eye(G, C, method=method)
    np.testing.assert_allclose(result.X, geo.make_transform(R, t.ravel()), atol=1e-12)


def test_visp_andreff_is_unit_invariant_where_cv2_is_not():
    # EXPECTED.txt: cv2's Andreff puts the translation 69 mm off on this data (metres).
    # Ours normalises lengths, so metres and millimetres give the same X.
    require("visp")
    G, C, eMc = load_visp()
    R_m, t_m = axxb_cv.calibrateHandEye(G[:, :3, :3], G[:, :3, 3], C[:, :3, :3], C[:, :3, 3], method="andreff")
    R_mm, t_mm = axxb_cv.calibrateHandEye(G[:, :3, :3], 1000 * G[:, :3, 3], C[:, :3, :3], 1000 * C[:, :3, 3],
                                          method="andreff")
    np.testing.assert_allclose(R_mm, R_m, atol=1e-9)
    np.testing.assert_allclose(t_mm, 1000 * t_m, rtol=1e-9, atol=1e-9)
    _, trans = transform_errors(geo.make_transform(R_m, t_m.ravel()), eMc)
    R_cv, t_cv = cv2.calibrateHandEye(list(G[:, :3, :3]), list(G[:, :3, 3]), list(C[:, :3, :3]),
                                      list(C[:, :3, 3]), method=cv2.CALIB_HAND_EYE_ANDREFF)
    _, trans_cv = transform_errors(geo.make_transform(R_cv, t_cv.ravel()), eMc)
    assert trans_cv > 0.05  # the published failure of cv2's Andreff
    assert trans < trans_cv


@pytest.mark.parametrize("method", FIVE)
def test_moveit_eye_to_hand_both_entry_points(method):
    require("moveit")
    G, C, cam2base = load_moveit()
    base2gripper = geo.se3_inverse(G)
    R, t = axxb_cv.calibrateHandEye(base2gripper[:, :3, :3], base2gripper[:, :3, 3], C[:, :3, :3],
                                    C[:, :3, 3], method=method)
    assert_transform_close(geo.make_transform(R, t.ravel()), cam2base, rot_deg=0.5, trans=3e-3)
    result = axxb_cv.calibrate_hand_eye(G, C, method=method, setup="eye_to_hand")
    np.testing.assert_allclose(result.X, geo.make_transform(R, t.ravel()), atol=1e-12)
    assert result.rms_rotation_deg < 0.5


@pytest.mark.parametrize("method", FIVE)
def test_moveit_wrong_setup_is_not_silent(method):
    # Calibrating an eye-to-hand rig as eye-in-hand is the most common user mistake; cv2 then
    # returns garbage without a word (Park even a reflection).  Ours raises, or says so.
    require("moveit")
    G, C, _ = load_moveit()
    try:
        result = axxb_cv.calibrate_hand_eye(G, C, method=method, setup="eye_in_hand")
    except axxb_cv.DegenerateMotionError:
        return
    assert result.rms_rotation_deg > 5
    assert any("does not fit" in d and "eye_to_hand" in d for d in result.diagnostics)


@pytest.mark.parametrize("method", FIVE)
def test_camodocal_noisy_eye_to_hand_gives_finite_answers(method):
    # Noisy data with a gross outlier (frame 36): expect a proper rotation, no NaN, within
    # EXPECTED.txt's loose band of camodocal's answer for the robust-enough methods.
    require("camodocal")
    T1, T2, X_ref = load_camodocal()
    result = axxb_cv.calibrate_hand_eye(T1, geo.se3_inverse(T2), method=method)
    assert np.all(np.isfinite(result.X))
    assert geo.orthonormality_error(result.R) < 1e-12 and np.linalg.det(result.R) > 0
    if method != "tsai":  # EXPECTED.txt: Tsai is 21.6 deg off, ruined by the outlier
        assert_transform_close(result.X, X_ref, rot_deg=10, trans=0.03)
    assert any("outlier" in d for d in result.diagnostics)
