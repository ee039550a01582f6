"""HandEyeResult.covariance: validated against the spread of X over repeated noisy recordings.

One noise-free scene (fixed robot and camera geometry); each trial adds fresh camera noise
(rotation ``exp(hat(w)) R``, additive translation, 2 mrad and 2 mm per component, the noise
model of ``random_scene``) with its own generator, so only the noise changes between trials.

Seeds: the covariance was tuned on the scenes of seeds 11 (eye-in-hand) and 4 (eye-to-hand)
with the trials' noise drawn from seed 5; the two statistical tests (marked ``slow``) run on
the held-out scenes 1011 and 1004 with noise from seed 1005.
"""
from __future__ import annotations

import numpy as np
import pytest

import axxb_cv
from axxb_cv import geometry as geo
from axxb_cv import uncertainty
from axxb_cv.synthetic import random_scene

N_TRIALS = 200
SIGMA_ROT = 2e-3
SIGMA_TRANS = 2e-3
# 200 trials estimate a standard deviation to ~5 % (1 sd); the contract is 30 %.
TOLERANCE = 0.3


def _noisy(C, rng):
    n = len(C)
    out = C.copy()
    out[:, :3, :3] = geo.so3_exp(SIGMA_ROT * rng.standard_normal((n, 3))) @ C[:, :3, :3]
    out[:, :3, 3] += SIGMA_TRANS * rng.standard_normal((n, 3))
    return out


def _predicted_and_empirical(scene, method, pairs, setup="eye_in_hand", noise_seed=1005):
    rng = np.random.default_rng(noise_seed)
    errors, variances = [], []
    for _ in range(N_TRIALS):
        result = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, _noisy(scene.T_target2cam, rng),
                                            method=method, pairs=pairs, setup=setup)
        # X_hat = X_true exp(xi): the covariance's own convention (right perturbation).
        errors.append(geo.se3_log(geo.se3_inverse(scene.X_true) @ result.X))
        variances.append(np.diag(result.covariance))
    predicted = np.sqrt(np.mean(variances, axis=0))
    empirical = np.std(errors, axis=0)
    return predicted, empirical


# Measured ratios predicted / empirical, components [omega_x, omega_y, omega_z, v_x, v_y, v_z],
# on the tuning scenes (11, and 4 eye-to-hand; noise seed 5):
#   park, all pairs          0.93 0.98 0.94 1.01 1.02 0.95
#   park, consecutive        0.91 0.96 0.93 1.05 1.03 1.04
#   maximum likelihood       0.94 0.98 0.94 1.03 0.99 0.97  (0.93 0.90 0.80 0.97 0.99 0.92
#                                                           with centred PoseMotions.poses())
#   park, all, eye-to-hand   0.96 0.99 0.91 0.93 1.05 0.91  (15 poses)
# and on the held-out scenes the tests run on (1011, and 1004 eye-to-hand; noise seed 1005):
#   park, all pairs          1.01 0.97 1.04 1.06 0.90 1.12
#   park, consecutive        1.04 1.05 1.02 1.11 0.92 1.20
#   maximum likelihood       0.99 0.93 1.04 1.00 0.87 1.15
#   park, all, eye-to-hand   0.95 0.96 0.99 1.02 0.96 1.03
# For comparison, sigma^2 (J^T J)^-1 with the motions taken as independent gives 0.33-0.40 for
# all pairs (0.81-0.97 after the "n - 1 effective motions" correction) and 0.75-1.07 for
# consecutive pairs.
@pytest.mark.slow
@pytest.mark.parametrize("method, pairs", [("park", "all"), ("park", "consecutive"),
                                           ("maximum_likelihood", "all")])
def test_predicted_spread_matches_the_empirical_one(method, pairs):
    scene = random_scene(12, random_state=1011)
    predicted, empirical = _predicted_and_empirical(scene, method, pairs)
    ratio = predicted / empirical
    assert np.all(np.abs(ratio - 1) < TOLERANCE), np.round(ratio, 3)


@pytest.mark.slow
def test_predicted_spread_eye_to_hand():
    scene = random_scene(15, setup="eye_to_hand", random_state=1004)
    predicted, empirical = _predicted_and_empirical(scene, "park", "all", setup="eye_to_hand")
    ratio = predicted / empirical
    assert np.all(np.abs(ratio - 1) < TOLERANCE), np.round(ratio, 3)


@pytest.mark.parametrize("method", ["park", "andreff", "maximum_likelihood"])
def test_covariance_units_and_shape(method):
    m = random_scene(10, rotation_noise=1e-3, translation_noise=1e-3, random_state=2)
    mm = random_scene(10, rotation_noise=1e-3, translation_noise=1.0, scale=1000.0, random_state=2)
    a = axxb_cv.calibrate_hand_eye(m.T_gripper2base, m.T_target2cam, method=method).covariance
    b = axxb_cv.calibrate_hand_eye(mm.T_gripper2base, mm.T_target2cam, method=method).covariance
    assert a.shape == (6, 6)
    np.testing.assert_allclose(a, a.T, atol=0)
    assert np.linalg.eigvalsh(a).min() > 0
    # Rotation block unitless, translation rows x1000: the same normalised problem.
    scale = np.array([1.0] * 3 + [1000.0] * 3)
    np.testing.assert_allclose(b, a * np.outer(scale, scale), rtol=1e-6, atol=1e-30)


def test_noise_free_covariance_vanishes():
    scene = random_scene(10, random_state=2)
    result = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam, method="park")
    # Rounding-level residuals (1e-16) give rounding-level variances.
    assert np.abs(result.covariance).max() < 1e-20


def test_known_noise_levels_scale_quadratically():
    scene = random_scene(10, rotation_noise=1e-3, translation_noise=1e-3, random_state=6)
    result = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam, method="park")
    one = uncertainty.covariance(result._motions, result.X, "park", noise=(1e-3, 1e-3))
    two = uncertainty.covariance(result._motions, result.X, "park", noise=(2e-3, 2e-3))
    np.testing.assert_allclose(two, 4.0 * one, rtol=1e-10, atol=1e-30)
    # And the estimated levels are those of the scene: within 30 % on the diagonal.
    ratio = np.sqrt(np.diag(result.covariance) / np.diag(one))
    assert np.all(np.abs(ratio - 1) < 0.3), ratio


def test_subsampled_pairs_give_nearly_the_same_covariance():
    # 40 poses, 780 pairs; 300 of them still use every pose ~15 times.
    scene = random_scene(40, rotation_noise=1e-3, translation_noise=1e-3, random_state=9)
    result = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam, method="park")
    full = np.sqrt(np.diag(result.covariance))
    sub = np.sqrt(np.diag(uncertainty.covariance(result._motions, result.X, "park",
                                                 max_motions=300)))
    assert np.all(np.abs(sub / full - 1) < 0.25), sub / full
