"""The review's closed-form solvers beyond OpenCV's: Shiu-Ahmad, Chou-Kamel, separable Kronecker.

Each is checked through all three entry points on noise-free data, for accuracy under noise
against ground truth (side by side with Park & Martin), for unit invariance, near 180-degree
motions, and for raising on data that cannot determine X.
"""
from __future__ import annotations

import functools

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import axxb_cv
from axxb_cv import DegenerateMotionError, HandEyeError
from axxb_cv import geometry as geo
from axxb_cv.solvers._chou_kamel import solve_chou_kamel
from axxb_cv.solvers._kronecker import solve_kronecker
from axxb_cv.solvers._shiu_ahmad import solve_shiu_ahmad
from axxb_cv.synthetic import parallel_axis_scene, pure_translation_scene, random_scene

from axxb_testing import assert_transform_close, relative_motions, transform_errors

METHODS = ["shiu_ahmad", "chou_kamel", "kronecker"]
SOLVER = {"shiu_ahmad": solve_shiu_ahmad, "chou_kamel": solve_chou_kamel,
          "kronecker": solve_kronecker}
CONSTANT = {"shiu_ahmad": axxb_cv.CALIB_HAND_EYE_SHIU_AHMAD,
            "chou_kamel": axxb_cv.CALIB_HAND_EYE_CHOU_KAMEL,
            "kronecker": axxb_cv.CALIB_HAND_EYE_KRONECKER}
SETUPS = ["eye_in_hand", "eye_to_hand"]

# Noise-free recovery: the closed forms are exact, so only rounding separates them from the
# truth (measured ~1e-13 deg and ~1e-15 relative); the bounds leave 7 orders for
# ill-conditioned draws while still catching any modelling error, which is of order 1.
EXACT = dict(rot_deg=1e-6, rel_trans=1e-6)   # degrees; translation relative to |t_true|


def _random_X(seed):
    rng = np.random.default_rng(seed)
    return geo.make_transform(Rotation.random(random_state=rng).as_matrix(), rng.uniform(-1, 1, 3))


def _motions_with_angles(X, angles, seed):
    """Exact motions ``A_k`` turning by ``angles[k]`` about random axes, ``B_k = X^-1 A_k X``."""
    rng = np.random.default_rng(seed)
    axes = rng.normal(size=(len(angles), 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    A = geo.make_transform(geo.so3_exp(axes * np.asarray(angles)[:, None]),
                           rng.uniform(-1, 1, (len(angles), 3)))
    return A, geo.se3_inverse(X) @ A @ X


# ----------------------------------------------------------------- exact recovery
@pytest.mark.parametrize("setup", SETUPS)
@pytest.mark.parametrize("method", METHODS)
def test_solve_axxb_recovers_X_noise_free(method, setup):
    scene = random_scene(10, setup=setup, random_state=11)
    A, B = relative_motions(scene)
    assert_transform_close(axxb_cv.solve_axxb(A, B, method=method), scene.X_true, **EXACT)


@pytest.mark.parametrize("setup", SETUPS)
@pytest.mark.parametrize("method", METHODS)
def test_calibrate_hand_eye_recovers_X_noise_free(method, setup):
    scene = random_scene(8, setup=setup, max_angle_deg=40, random_state=12)
    result = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam,
                                        method=method, setup=setup)
    assert_transform_close(result.X, scene.X_true, **EXACT)
    assert result.method == method
    assert result.extras.get("n_motions_used", 28) == 28    # every pair rotates


@pytest.mark.parametrize("setup", SETUPS)
@pytest.mark.parametrize("method", METHODS)
def test_cv2_facade_recovers_X_noise_free(method, setup):
    scene = random_scene(9, setup=setup, random_state=13)
    R, t = axxb_cv.calibrateHandEye(*scene.cv2_args(), method=CONSTANT[method])
    assert R.shape == (3, 3) and t.shape == (3, 1)
    assert_transform_close(geo.make_transform(R, t.ravel()), scene.X_true, **EXACT)


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("angles", [
    [np.pi, 1.0],                                  # two motions, one an exact half turn
    [np.pi, np.pi, np.pi],                         # only half turns
    [np.pi, np.pi - 1e-9, np.pi - 1e-4, 1.0, 2.0],
    [np.pi - 3e-3, 0.5, 3.0, 1e-9],                # the last one too small to have an axis
])
def test_recovers_X_near_half_turns(method, angles):
    X = _random_X(21)
    A, B = _motions_with_angles(X, angles, seed=22)
    # Half turns are where the axis of a rotation is read from its symmetric part and the
    # skew part only decides its sign (measured errors < 1e-12 deg, 1e-14 relative).
    assert_transform_close(axxb_cv.solve_axxb(A, B, method=method), X, **EXACT)


@pytest.mark.parametrize("method", ["shiu_ahmad", "chou_kamel"])
def test_small_rotations_are_left_out_of_axis_methods(method):
    X = _random_X(23)
    A, B = _motions_with_angles(X, [0.7, 1.9, 1e-9, 2.4], seed=24)
    R, t, extras = SOLVER[method](A, B)
    assert extras["n_motions_used"] == 3
    assert_transform_close(geo.make_transform(R, t), X, **EXACT)


def _half_turn_errors_deg(method, seeds):
    """Rotation errors (deg) with and without the axis-sign fix, per seed, near half turns."""
    fixed, unfixed = [], []
    for seed in seeds:
        X = _random_X(seed)
        rng = np.random.default_rng(50 + seed)
        A, B = _motions_with_angles(X, np.pi - rng.uniform(0.0, 1e-4, 6), seed=60 + seed)
        B[:, :3, :3] = geo.so3_exp(rng.normal(scale=2e-3, size=(len(B), 3))) @ B[:, :3, :3]
        fixed.append(transform_errors(geo.make_transform(*SOLVER[method](A, B)[:2]), X)[0])
        unfixed.append(transform_errors(geo.make_transform(*SOLVER[method](A, B, pi_margin=0.0)[:2]),
                                        X)[0])
    return fixed, unfixed


@pytest.mark.parametrize("method", ["shiu_ahmad", "chou_kamel"])
def test_axis_sign_near_half_turn_is_resolved_under_noise(method):
    # Six motions within 1e-4 rad of a half turn, camera rotations perturbed by 2e-3 rad:
    # the logs of A and B then disagree on the axis sign of about half of them.  With the
    # sign fix (default pi_margin) the error stays at the noise level; without it
    # (pi_margin=0) X comes out turned by 180 deg, which shows the test can fail.  Set on
    # seeds 0-4 (measured 0.02-0.09 deg; two of the five turned by 180 deg without the fix);
    # run on the held-out seeds 1000-1004 (measured 0.02-0.05 deg; all five turned by 180 deg).
    fixed, unfixed = _half_turn_errors_deg(method, range(1000, 1005))
    assert max(fixed) < 0.5
    assert max(unfixed) > 10.0


# ----------------------------------------------------------------- noise
@functools.lru_cache(maxsize=None)
def _noisy_errors(method, first_seed=2000):
    """(rotation deg, relative translation) per seed over 30 seeded noisy scenes.

    Scene ``k`` has ``10 + k % 11`` poses and seed ``first_seed + k``.  The bounds were set on
    seeds 1000-1029 (``first_seed=1000``); the test runs on the held-out seeds 2000-2029.
    """
    out = []
    for k in range(30):
        scene = random_scene(10 + k % 11, rotation_noise=2e-3, translation_noise=2e-3,
                             random_state=first_seed + k)
        A, B = relative_motions(scene)
        out.append(transform_errors(axxb_cv.solve_axxb(A, B, method=method), scene.X_true,
                                    relative=True))
    return np.array(out)


@pytest.mark.slow
@pytest.mark.parametrize("method", METHODS)
def test_noisy_accuracy_is_comparable_to_park(method):
    # Median over 30 scenes of 10-20 poses (all pairs), 2e-3 rad / 2e-3 m camera noise.
    # Measured on the tuning seeds 1000-1029 (rotation deg, relative translation): park
    # 0.187 / 0.048, shiu_ahmad 0.196 / 0.046, chou_kamel 0.196 / 0.051, kronecker 0.187 /
    # 0.048.  The bound is 3x Park's on the same scenes, plus absolute bounds at ~2x the
    # measured medians.  On the held-out seeds 2000-2029 the test runs on: park 0.175 / 0.038,
    # shiu_ahmad 0.229 / 0.040, chou_kamel 0.229 / 0.044, kronecker 0.175 / 0.038.
    park = np.median(_noisy_errors("park"), axis=0)
    mine = np.median(_noisy_errors(method), axis=0)
    assert mine[0] < 3.0 * park[0] and mine[1] < 3.0 * park[1]
    assert mine[0] < 0.4 and mine[1] < 0.1


# ----------------------------------------------------------------- units
@pytest.mark.parametrize("method", METHODS)
def test_units_do_not_change_the_answer(method):
    metres = random_scene(12, rotation_noise=2e-3, translation_noise=2e-3, random_state=31)
    mm = random_scene(12, rotation_noise=2e-3, translation_noise=2.0, scale=1000.0,
                      random_state=31)
    X1 = axxb_cv.calibrate_hand_eye(metres.T_gripper2base, metres.T_target2cam, method=method).X
    X2 = axxb_cv.calibrate_hand_eye(mm.T_gripper2base, mm.T_target2cam, method=method).X
    # Same draws (scaled exactly), so the only difference is rounding in the scaling.
    np.testing.assert_allclose(X2[:3, :3], X1[:3, :3], atol=1e-9)
    np.testing.assert_allclose(X2[:3, 3], 1000.0 * X1[:3, 3], rtol=1e-9, atol=1e-9)


# ----------------------------------------------------------------- degenerate data
@pytest.mark.parametrize("setup", SETUPS)
@pytest.mark.parametrize("make", [parallel_axis_scene, pure_translation_scene])
@pytest.mark.parametrize("method", METHODS)
def test_degenerate_scenes_raise_in_the_drop_in(method, make, setup):
    # (calibrate_hand_eye solves what such motions determine: tests/test_restricted_api.py)
    scene = make(8, setup=setup, random_state=41)
    with pytest.raises(DegenerateMotionError):
        axxb_cv.calibrateHandEye(*scene.cv2_args(), method=CONSTANT[method])


@pytest.mark.parametrize("make", [parallel_axis_scene, pure_translation_scene])
@pytest.mark.parametrize("method", METHODS)
def test_solver_itself_rejects_degenerate_motions(method, make):
    # The registry's pre-check raises before the solver runs; the solvers must not rely on
    # it (they are also called by other layers), so they are called directly here.
    A, B = relative_motions(make(8, random_state=42))
    with pytest.raises(DegenerateMotionError):
        SOLVER[method](A, B)


@pytest.mark.parametrize("method", METHODS)
def test_one_motion_is_too_few(method):
    X = _random_X(43)
    A, B = _motions_with_angles(X, [1.2], seed=44)
    with pytest.raises(DegenerateMotionError):
        SOLVER[method](A, B)
    # Through solve_axxb the count check comes first (an InvalidInputError, also a
    # HandEyeError) and names the count.
    with pytest.raises(HandEyeError, match="2"):
        axxb_cv.solve_axxb(A, B, method=method)


@pytest.mark.parametrize("method", METHODS)
def test_two_motions_about_one_axis_raise(method):
    X = _random_X(45)
    axis = np.array([0.3, -0.4, 0.866])
    axis /= np.linalg.norm(axis)
    A = geo.make_transform(geo.so3_exp(np.outer([0.5, 1.7], axis)), [[0.1, 0.2, 0.3], [0.5, -0.2, 0.1]])
    B = geo.se3_inverse(X) @ A @ X
    with pytest.raises(DegenerateMotionError):
        SOLVER[method](A, B)
    with pytest.raises(DegenerateMotionError):
        axxb_cv.solve_axxb(A, B, method=method)
