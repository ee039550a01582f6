"""Every registered method, through every entry point: exact on noise-free data, raises on
degenerate data.  (Each method's own accuracy and options are tested in its own file.)"""
from __future__ import annotations

import numpy as np
import pytest

import axxb_cv
from axxb_cv import geometry as geo
from axxb_cv.registry import METHOD_NAMES, available_methods, methods
from axxb_cv.synthetic import parallel_axis_scene, pure_translation_scene, random_scene

from axxb_testing import assert_transform_close

ALL = [m.name for m in methods()]
CODE = {name: code for code, name in METHOD_NAMES.items()}
# The required bounds: 1e-6 deg and 1e-6 relative translation; gradient descent 1e-4.
ROT_TOL_DEG = {name: 1e-6 for name in ALL} | {"gradient": 1e-4}
TRANS_TOL = {name: 1e-6 for name in ALL} | {"gradient": 1e-4}   # relative to |t_true|


def test_every_registered_method_is_available():
    assert sorted(available_methods()) == sorted(ALL)
    assert set(ALL) == set(METHOD_NAMES.values())


@pytest.mark.parametrize("setup", ["eye_in_hand", "eye_to_hand"])
@pytest.mark.parametrize("method", ALL)
def test_noise_free_recovery_from_poses(method, setup):
    scene = random_scene(12, setup=setup, max_angle_deg=40, random_state=21)
    pairs = "consecutive" if method == "batch" else "all"
    result = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam, method=method,
                                        setup=setup, pairs=pairs)
    assert_transform_close(result.X, scene.X_true, rot_deg=ROT_TOL_DEG[method],
                           rel_trans=TRANS_TOL[method], msg="calibrate_hand_eye")
    R, t = axxb_cv.calibrateHandEye(*scene.cv2_args(), method=CODE[method])
    assert_transform_close(geo.make_transform(R, t.ravel()), scene.X_true,
                           rot_deg=ROT_TOL_DEG[method], rel_trans=TRANS_TOL[method],
                           msg="calibrateHandEye")


@pytest.mark.parametrize("method", ALL)
def test_noise_free_recovery_from_motions(method):
    scene = random_scene(10, max_angle_deg=40, random_state=4)
    G, C = scene.T_gripper2base, scene.T_target2cam
    i, j = np.triu_indices(10, 1)
    A = geo.se3_inverse(G[j]) @ G[i]
    B = C[j] @ geo.se3_inverse(C[i])
    if method == "maximum_likelihood":
        with pytest.raises(axxb_cv.InvalidInputError, match="absolute poses"):
            axxb_cv.solve_axxb(A, B, method=method)
        return
    if method == "batch":  # correspondence-free: consecutive motions, B shuffled
        A = geo.se3_inverse(G[1:]) @ G[:-1]
        B = (C[1:] @ geo.se3_inverse(C[:-1]))[np.random.default_rng(0).permutation(9)]
    assert_transform_close(axxb_cv.solve_axxb(A, B, method=method), scene.X_true,
                           rot_deg=ROT_TOL_DEG[method], rel_trans=TRANS_TOL[method])


@pytest.mark.parametrize("method", ALL)
@pytest.mark.parametrize("make", [parallel_axis_scene, pure_translation_scene],
                         ids=["parallel_axes", "pure_translations"])
def test_degenerate_recordings_raise_from_motions_and_are_solved_in_part_from_poses(method, make):
    scene = make(8, random_state=3)
    G, C = scene.T_gripper2base, scene.T_target2cam
    if method != "maximum_likelihood":
        # From motions alone the solvers refuse: X is not determined.
        i, j = (np.arange(7), np.arange(1, 8)) if method == "batch" else np.triu_indices(8, 1)
        with pytest.raises(axxb_cv.DegenerateMotionError):
            axxb_cv.solve_axxb(geo.se3_inverse(G[j]) @ G[i], C[j] @ geo.se3_inverse(C[i]),
                               method=method)
    # From the poses, what the motions determine is solved, the rest named and stated.
    pairs = "consecutive" if method == "batch" else "all"
    with pytest.warns(axxb_cv.HandEyeWarning, match="not determined"):
        result = axxb_cv.calibrate_hand_eye(G, C, method=method, pairs=pairs)
    assert result.undetermined
    np.testing.assert_allclose(result.R, scene.X_true[:3, :3], atol=1e-9)


@pytest.mark.parametrize("method", [m for m in ALL if m != "maximum_likelihood"])
def test_one_motion_is_too_few(method):
    rng = np.random.default_rng(5)
    X = geo.make_transform(geo.so3_exp(rng.normal(size=3)), rng.normal(size=3))
    B = geo.make_transform(geo.so3_exp(rng.normal(size=(1, 3))), rng.normal(size=(1, 3)))
    A = X @ B @ geo.se3_inverse(X)
    with pytest.raises(axxb_cv.DegenerateMotionError):
        axxb_cv.solve_axxb(A, B, method=method)
