"""axxb_cv.selection._ransac (DualQuaternionRANSAC, Schmidt, Vogt & Niemann 2003) and axxb_cv.invariants.

The acceptance numbers, on seeded scenes with 20 % of the camera poses corrupted (swapped
pairs and target flips of 20-180 deg): X within 1.5x the error of the same final method on the
clean data, motion-inlier precision and recall >= 0.95, cv2's five methods on the corrupted data
at least 5x worse; on the camodocal recording frame 36 (a ~22 deg outlier) is flagged.
"""
from __future__ import annotations

import cv2
import numpy as np
import pytest

import axxb_cv
from axxb_cv import geometry as geo
from axxb_cv.errors import DegenerateMotionError, InvalidInputError
from axxb_cv.synthetic import parallel_axis_scene, pure_translation_scene, random_scene
from axxb_cv.invariants import invariant_gaps, screw_invariants
from axxb_cv._outliers import outlier_poses
from axxb_cv.selection._ransac import DualQuaternionRANSAC, dual_quaternion_hypotheses, dynamic_max_trials
from axxb_cv.synthetic import corrupt_poses

from axxb_datasets import load_camodocal, require
from axxb_testing import assert_transform_close, transform_errors

CV2_FIVE = {"tsai": cv2.CALIB_HAND_EYE_TSAI, "park": cv2.CALIB_HAND_EYE_PARK,
            "horaud": cv2.CALIB_HAND_EYE_HORAUD, "andreff": cv2.CALIB_HAND_EYE_ANDREFF,
            "daniilidis": cv2.CALIB_HAND_EYE_DANIILIDIS}
NOISE = dict(rotation_noise=1e-3, translation_noise=1e-3)  # 1 mrad, 1 mm per component


def _motions(G, C, pairs=None):
    i, j = np.triu_indices(len(G), 1) if pairs is None else pairs.T
    return geo.se3_inverse(G)[j] @ G[i], C[j] @ geo.se3_inverse(C)[i]


def _random_rigid(rng, n, scale=1.0):
    return geo.make_transform(geo.so3_exp(rng.normal(size=(n, 3))), scale * rng.normal(size=(n, 3)))


# ----------------------------------------------------------------------------- invariants
def test_screw_invariants_textbook_screw():
    # A screw from its twist: unit axis w through the point p, pitch h per radian, angle theta
    # -> translation along the axis d = h theta (review eq. 22).
    w = np.array([0.0, 0.6, 0.8])
    p = np.array([0.3, -0.2, 0.5])
    h, theta = 0.05, 1.2
    T = geo.se3_exp(np.r_[theta * w, theta * (-np.cross(w, p) + h * w)])
    angle, pitch = screw_invariants(T)
    assert angle == pytest.approx(theta, abs=1e-14)
    assert pitch == pytest.approx(h * theta, abs=1e-14)
    # 90 deg about z, 0.25 along z: the docstring example.
    T = geo.make_transform(geo.so3_exp([0.0, 0.0, np.pi / 2]), [1.0, 0.0, 0.25])
    angle, pitch = screw_invariants(T[None])
    assert angle.shape == (1,) and np.degrees(angle[0]) == pytest.approx(90.0)
    assert pitch[0] == pytest.approx(0.25, abs=1e-15)


@pytest.mark.parametrize("seed", range(3))
def test_screw_invariants_are_conjugation_invariant_and_batched(seed):
    rng = np.random.default_rng(seed)
    B = _random_rigid(rng, 50)
    X = _random_rigid(rng, 1)[0]
    A = X @ B @ geo.se3_inverse(X)
    (angle_A, pitch_A), (angle_B, pitch_B) = screw_invariants(A), screw_invariants(B)
    np.testing.assert_allclose(angle_A, angle_B, atol=1e-12)
    np.testing.assert_allclose(pitch_A, pitch_B, atol=1e-12)
    assert np.all((angle_B >= 0) & (angle_B <= np.pi))
    # Batched over any leading axes, equal to one by one.
    grid = screw_invariants(B.reshape(5, 10, 4, 4))
    assert grid.angle.shape == (5, 10)
    one = [screw_invariants(T) for T in B[:5]]
    np.testing.assert_array_equal(grid.pitch.ravel()[:5], [o.pitch for o in one])
    gap_angle, gap_pitch = invariant_gaps(A, B)
    assert gap_angle.max() < 1e-12 and gap_pitch.max() < 1e-12


def test_screw_invariants_at_zero_and_pi():
    # theta = 0: a pure translation, whose screw runs along t: pitch = |t|.
    T = geo.make_transform(np.eye(3), [0.3, 0.0, 0.4])
    angle, pitch = screw_invariants(T)
    assert angle == 0.0 and pitch == pytest.approx(0.5, abs=1e-15)
    # theta = pi exactly: n and -n are the same rotation; |d| is still determined.
    T = geo.make_transform(geo.so3_exp([np.pi, 0.0, 0.0]), [0.2, 1.0, 0.0])
    angle, pitch = screw_invariants(T)
    assert angle == pytest.approx(np.pi, abs=1e-12) and abs(pitch) == pytest.approx(0.2, abs=1e-12)
    # Beyond pi: pi + 1e-3 about n is reported as pi - 1e-3 about -n, so d flips with the axis;
    # invariant_gaps compares up to sign there.
    n = np.array([0.0, 0.0, 1.0])
    A = geo.make_transform(geo.so3_exp((np.pi - 1e-3) * n), [0.1, 0.0, 0.3])
    B = geo.make_transform(geo.so3_exp((np.pi + 1e-3) * n), [0.1, 0.0, 0.3])
    (_, dA), (_, dB) = screw_invariants(A), screw_invariants(B)
    assert dA == pytest.approx(0.3) and dB == pytest.approx(-0.3)
    gap_angle, gap_pitch = invariant_gaps(A, B)
    assert gap_angle < 1e-12 and gap_pitch < 1e-12


def test_screw_invariants_reject_bad_shapes():
    with pytest.raises(InvalidInputError, match=r"shape \(\.\.\., 4, 4\), got \(3, 3\)"):
        screw_invariants(np.eye(3))


# ----------------------------------------------------------------------------- building blocks
# N = ceil(log(1 - p) / log(1 - w^s)), w = n_inliers / n, worked by hand; the p = 0.99 rows are
# entries of Hartley & Zisserman's table 4.3 (Multiple View Geometry, 2nd ed., sec. 4.7.1).
@pytest.mark.parametrize("n_inliers,n,s,p,expected", [
    (50, 100, 2, 0.99, 17),     # log 0.01 / log 0.75 = -4.6052 / -0.28768 = 16.008
    (70, 100, 2, 0.99, 7),      # 1 - 0.7^2 = 0.51: 4.6052 / 0.67334 = 6.839
    (95, 100, 2, 0.99, 2),      # 1 - 0.95^2 = 0.0975: 4.6052 / 2.3279 = 1.978
    (80, 100, 3, 0.99, 7),      # 1 - 0.8^3 = 0.488: 4.6052 / 0.71744 = 6.419
    (70, 100, 4, 0.99, 17),     # 1 - 0.7^4 = 0.7599: 4.6052 / 0.27457 = 16.772
    (50, 100, 4, 0.99, 72),     # 1 - 0.5^4 = 0.9375: 4.6052 / 0.064539 = 71.355
    (50, 100, 8, 0.99, 1177),   # 1 - 0.5^8 = 0.99609: 4.6052 / 0.0039139 = 1176.6
    (50, 100, 2, 0.95, 11),     # log 0.05 / log 0.75 = -2.9957 / -0.28768 = 10.413
    (90, 100, 3, 0.999, 6),     # 1 - 0.9^3 = 0.271: 6.9078 / 1.3056 = 5.291
    (100, 100, 2, 0.99, 1),     # all inliers: one trial (denominator at machine epsilon)
    (0, 100, 2, 0.99, np.inf),  # no inliers: no sample can succeed
    (30, 100, 2, 0.0, 0),       # p = 0: no trial needed
])
def test_dynamic_max_trials_textbook_values(n_inliers, n, s, p, expected):
    assert dynamic_max_trials(n_inliers, n, s, p) == expected


def test_dual_quaternion_hypotheses_exact_and_as_axxb_daniilidis():
    scene = random_scene(10, random_state=1)
    A, B = _motions(scene.T_gripper2base, scene.T_target2cam)
    samples = np.array([[0, 5], [3, 17], [10, 40], [1, 2], [4, 30]])
    X, ok = dual_quaternion_hypotheses(geo.dualquat_from_transform(A)[samples],
                                       geo.dualquat_from_transform(B)[samples])
    assert ok.all()
    # Noise-free: exact to rounding (the poses are within 1 m, so 1e-12 is ~1e4 eps).
    assert np.abs(X - scene.X_true).max() < 1e-12
    # The library's Daniilidis solver agrees on the same two motions.
    for k, s in enumerate(samples):
        np.testing.assert_allclose(axxb_cv.solve_axxb(A[s], B[s], method="daniilidis"), X[k], atol=1e-12)
    # Two motions about one axis do not determine X: flagged, identity returned.
    par = parallel_axis_scene(4, random_state=0)
    A2, B2 = _motions(par.T_gripper2base, par.T_target2cam)
    X2, ok2 = dual_quaternion_hypotheses(geo.dualquat_from_transform(A2)[None, :2],
                                         geo.dualquat_from_transform(B2)[None, :2])
    assert not ok2[0] and np.array_equal(X2[0], np.eye(4))


def test_outlier_poses_textbook_graphs():
    # All pairs of 6 poses, pose 2 corrupted: its 5 motions are the outliers.
    i, j = np.triu_indices(6, 1)
    pairs = np.stack([i, j], axis=1)
    inlier = (i != 2) & (j != 2)
    np.testing.assert_array_equal(np.flatnonzero(outlier_poses(pairs, inlier)), [2])
    # Plus one false rejection (0, 1): no pose has most of its motions bad after pose 2 goes.
    inlier2 = inlier & ~((i == 0) & (j == 1))
    np.testing.assert_array_equal(np.flatnonzero(outlier_poses(pairs, inlier2)), [2])
    # A chain 0-1-...-6 with poses 2 and 4 corrupted: motions (1,2) .. (4,5) are outliers.  Pose 3
    # has only outlier motions, but both to suspects: 2 and 4 are flagged, 3 is kept.
    chain = np.stack([np.arange(6), np.arange(1, 7)], axis=1)
    good = np.array([True, False, False, False, False, True])
    np.testing.assert_array_equal(np.flatnonzero(outlier_poses(chain, good, 7)), [2, 4])
    with pytest.raises(InvalidInputError, match="inlier_mask"):
        outlier_poses(chain, good[:-1])


def test_corrupt_poses_counts_and_kinds():
    scene = random_scene(20, random_state=0)
    C, bad = corrupt_poses(scene.T_target2cam, 0.2, random_state=5)
    assert bad.sum() == 4  # 2 swapped (one pair) + 2 flipped
    changed = np.abs(C - scene.T_target2cam).max(axis=(1, 2)) > 0
    np.testing.assert_array_equal(changed, bad)
    angles = geo.rotation_distance_deg(C[bad, :3, :3], scene.T_target2cam[bad, :3, :3])
    assert np.all(angles > 19.9)  # swaps move the pose by tens of degrees too, flips >= 20
    np.testing.assert_array_equal(corrupt_poses(scene.T_target2cam, 0.2, random_state=5)[0], C)


# ----------------------------------------------------------------------------- the required numbers
# The tests below were tuned on the scenes of seeds 0-7 (0-2 for the high fractions and the
# consecutive pairs); they run on the held-out seeds 1000-1007 (1000-1002).  The 8-scene RMS
# test is statistical (marked slow).
TUNING_SEEDS = range(8)
SEEDS = range(1000, 1008)


def _corrupted_case(seed, fraction=0.2, n=20, setup="eye_in_hand"):
    scene = random_scene(n, setup=setup, random_state=seed, **NOISE)
    C, bad = corrupt_poses(scene.T_target2cam, fraction, random_state=seed)
    return scene, C, bad


def _cv2_X(G, C, code, setup="eye_in_hand"):
    H = geo.se3_inverse(G) if setup == "eye_to_hand" else G
    R, t = cv2.calibrateHandEye(list(H[:, :3, :3]), list(H[:, :3, 3]), list(C[:, :3, :3]),
                                list(C[:, :3, 3]), method=code)
    X = geo.make_transform(R, t.ravel())
    return X if np.all(np.isfinite(X)) else np.full((4, 4), np.inf)


def _rms(errors):
    """RMS over scenes of (rotation deg, translation) rows."""
    return np.sqrt(np.mean(np.square(errors), axis=0))


@pytest.mark.slow
def test_twenty_percent_corrupted_poses_acceptance_numbers():
    ours, clean, precision, recall = [], [], [], []
    cv2_err = {name: [] for name in CV2_FIVE}
    for seed in SEEDS:
        scene, C, bad = _corrupted_case(seed)
        G = scene.T_gripper2base
        est = DualQuaternionRANSAC(random_state=seed).fit_poses(G, C)
        i, j = est.pairs_.T
        truth = ~(bad[i] | bad[j])  # a motion is a true inlier when neither pose is corrupted
        tp = np.sum(est.inlier_mask_ & truth)
        precision.append(tp / est.inlier_mask_.sum())
        recall.append(tp / truth.sum())
        ours.append(transform_errors(est.X_, scene.X_true))
        clean.append(transform_errors(
            axxb_cv.calibrate_hand_eye(G, scene.T_target2cam, method="park").X, scene.X_true))
        for name, code in CV2_FIVE.items():
            cv2_err[name].append(transform_errors(_cv2_X(G, C, code), scene.X_true))
        # Pose level: exactly the corrupted poses are flagged.
        np.testing.assert_array_equal(est.outlier_poses_, np.flatnonzero(bad))
    assert min(precision) >= 0.95 and min(recall) >= 0.95, (precision, recall)
    rms_ours, rms_clean = _rms(np.array(ours)), _rms(np.array(clean))
    # Measured on the held-out seeds: 0.107 deg / 2.04 mm against 0.095 deg / 1.90 mm clean
    # (ratios 1.13 and 1.07; on the tuning seeds 0.112 deg / 1.74 mm against 0.095 deg / 1.78 mm,
    # 1.17 and 0.98; the consensus keeps 16 of the 20 poses), precision and recall 1.0.  RMS over
    # 8 scenes, since one scene's clean error can be small by luck; the required bound is 1.5x.
    assert rms_ours[0] <= 1.5 * rms_clean[0] and rms_ours[1] <= 1.5 * rms_clean[1], (rms_ours, rms_clean)
    for name, errs in cv2_err.items():
        rms_cv2 = _rms(np.array(errs))
        # Measured: cv2's RMS errors are >= 177x ours in rotation and >= 109x in translation on
        # the held-out seeds (tuning seeds: 25-91 deg and 0.25-1.1 m, >= 140x ours); the requirement
        # asks "many times worse": >= 5x.
        assert rms_cv2[0] >= 5 * rms_ours[0] and rms_cv2[1] >= 5 * rms_ours[1], (name, rms_cv2, rms_ours)


@pytest.mark.parametrize("s,expected_trials", [(2, 7), (3, 11), (4, 16)])
def test_adaptive_trials_follow_the_formula_when_invariants_cannot_help(s, expected_trials):
    # Corrupting motions by conjugation, B' = Y B Y^-1, keeps their screw invariants: every motion
    # enters the sampling pool, and RANSAC must find the consensus by trials alone.
    rng = np.random.default_rng(1)
    scene = random_scene(12, random_state=3, **NOISE)
    A, B = _motions(scene.T_gripper2base, scene.T_target2cam)
    out = rng.random(len(A)) < 0.3
    Y = _random_rigid(rng, int(out.sum()), scale=0.1)
    B[out] = Y @ B[out] @ geo.se3_inverse(Y)
    for seed in range(5):
        est = DualQuaternionRANSAC(min_samples=s, random_state=seed).fit(A, B)
        assert est.candidate_mask_.all()
        np.testing.assert_array_equal(est.inlier_mask_, ~out)
        # 47 of 66 inliers: N = ceil(log(0.01) / log(1 - (47/66)^s)) = 7, 11, 16 (textbook).
        assert dynamic_max_trials(int((~out).sum()), len(A), s, 0.99) == expected_trials
        assert est.n_trials_ == expected_trials
        assert est.n_skips_degenerate_ + est.n_skips_inconsistent_ < est.n_trials_


def test_noise_free_data_exact_despite_corruption():
    scene = random_scene(15, random_state=2)
    C, bad = corrupt_poses(scene.T_target2cam, 0.3, random_state=2)
    est = DualQuaternionRANSAC(random_state=0).fit_poses(scene.T_gripper2base, C)
    assert np.abs(est.X_ - scene.X_true).max() < 1e-12
    np.testing.assert_array_equal(est.pose_inlier_mask_, ~bad)
    # The default threshold stops at its floor (5.4e-9 rad), not at zero.
    assert 1e-8 > np.deg2rad(est.threshold_[0]) > 1e-9


@pytest.mark.parametrize("fraction", [0.3, 0.4])
def test_high_outlier_fractions(fraction):
    # 40 % of the poses corrupted leaves 36 % of all pairs as inliers.  Held-out seeds 1000-1002
    # (tuned on 0-2): measured 0.05-0.13 deg, 0.9-2.7 mm (0.08-0.15 deg, 1.3-3.7 mm on 0-2).
    for seed in range(1000, 1003):
        scene, C, bad = _corrupted_case(seed, fraction)
        est = DualQuaternionRANSAC(random_state=seed).fit_poses(scene.T_gripper2base, C)
        np.testing.assert_array_equal(est.pose_inlier_mask_, ~bad)
        # The noise level: clean Park is at 0.05-0.15 deg, 1-3 mm.
        assert_transform_close(est.X_, scene.X_true, rot_deg=0.3, trans=5e-3, msg=f"seed {seed}")


def test_consecutive_pairs():
    # 60 poses, 59 consecutive motions.  The motions are judged exactly; a pose between two
    # corrupted ones has only outlier motions and cannot be judged (see outlier_poses), so the
    # pose flags are checked where a pose has a clean neighbour on each side.  Held-out seeds
    # 1000-1002 (tuned on 0-2).
    for seed in range(1000, 1003):
        scene, C, bad = _corrupted_case(seed, n=60)
        est = DualQuaternionRANSAC(random_state=seed).fit_poses(scene.T_gripper2base, C,
                                                                 pairs="consecutive")
        i, j = est.pairs_.T
        np.testing.assert_array_equal(est.inlier_mask_, ~(bad[i] | bad[j]))
        clean_neighbours = ~np.r_[False, bad[:-1]] & ~np.r_[bad[1:], False]
        np.testing.assert_array_equal(est.pose_inlier_mask_[clean_neighbours], ~bad[clean_neighbours])


@pytest.mark.parametrize("method", ["daniilidis", "nonlinear", "maximum_likelihood"])
def test_eye_to_hand_and_other_final_methods(method):
    scene, C, bad = _corrupted_case(4, setup="eye_to_hand")
    G = scene.T_gripper2base
    est = DualQuaternionRANSAC(final_method=method, random_state=0).fit_poses(G, C, setup="eye_to_hand")
    np.testing.assert_array_equal(est.outlier_poses_, np.flatnonzero(bad))
    clean = axxb_cv.calibrate_hand_eye(G, scene.T_target2cam, method=method, setup="eye_to_hand").X
    ours, ref = transform_errors(est.X_, scene.X_true), transform_errors(clean, scene.X_true)
    # One scene: 1.5x plus a floor of 0.05 deg / 1 mm (about the noise of one scene's error).
    assert ours[0] <= 1.5 * ref[0] + 0.05 and ours[1] <= 1.5 * ref[1] + 1e-3, (ours, ref)
    np.testing.assert_array_equal(est.inlier_mask_, est.residuals_ <= 1.0)


def test_units_do_not_change_the_consensus():
    scene, C, _ = _corrupted_case(2, 0.3, n=15)
    G_mm, C_mm = scene.T_gripper2base.copy(), C.copy()
    G_mm[:, :3, 3] *= 1000
    C_mm[:, :3, 3] *= 1000
    m = DualQuaternionRANSAC(random_state=0).fit_poses(scene.T_gripper2base, C)
    mm = DualQuaternionRANSAC(random_state=0).fit_poses(G_mm, C_mm)
    np.testing.assert_array_equal(m.inlier_mask_, mm.inlier_mask_)
    np.testing.assert_allclose(mm.threshold_, m.threshold_ * [1, 1000], rtol=1e-9)
    np.testing.assert_allclose(mm.X_[:3, :3], m.X_[:3, :3], atol=1e-12)
    np.testing.assert_allclose(mm.X_[:3, 3], 1000 * m.X_[:3, 3], atol=1e-9)


def test_fixed_threshold_and_attributes():
    scene, C, bad = _corrupted_case(1)
    est = DualQuaternionRANSAC(residual_threshold=(0.5, 0.01), random_state=0)
    assert est.fit_poses(scene.T_gripper2base, C) is est
    np.testing.assert_array_equal(est.threshold_, [0.5, 0.01])
    m = len(est.pairs_)
    assert est.inlier_mask_.shape == est.residuals_.shape == est.rotation_residuals_deg_.shape == (m,)
    np.testing.assert_array_equal(
        est.inlier_mask_, (est.rotation_residuals_deg_ <= 0.5) & (est.translation_residuals_ <= 0.01))
    np.testing.assert_allclose(est.residuals_, np.maximum(est.rotation_residuals_deg_ / 0.5,
                                                          est.translation_residuals_ / 0.01))
    # The residuals are HandEyeResult's for the same X.
    A, B = _motions(scene.T_gripper2base, C)
    ref = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, C, method="park")
    from axxb_cv._residuals import motion_residuals
    rot, trans = motion_residuals(ref._motions, est.X_)
    np.testing.assert_allclose(est.rotation_residuals_deg_, rot, atol=1e-9)
    np.testing.assert_allclose(est.translation_residuals_, trans, atol=1e-12)
    assert est.invariant_gaps_.shape == (m, 2)
    # fit on the motions gives the same as fit_poses, and drops the pose attributes.
    est2 = DualQuaternionRANSAC(residual_threshold=(0.5, 0.01), random_state=0).fit(A, B)
    np.testing.assert_array_equal(est2.inlier_mask_, est.inlier_mask_)
    assert not hasattr(est2, "pairs_")


def test_random_state_reproducible_and_generators_accepted():
    rng = np.random.default_rng(1)
    scene = random_scene(12, random_state=3, **NOISE)
    A, B = _motions(scene.T_gripper2base, scene.T_target2cam)
    out = rng.random(len(A)) < 0.3
    Y = _random_rigid(rng, int(out.sum()), scale=0.1)
    B[out] = Y @ B[out] @ geo.se3_inverse(Y)
    a = DualQuaternionRANSAC(random_state=7).fit(A, B)
    b = DualQuaternionRANSAC(random_state=7).fit(A, B)
    np.testing.assert_array_equal(a.X_, b.X_)
    assert a.n_trials_ == b.n_trials_ and a.n_skips_inconsistent_ == b.n_skips_inconsistent_
    c = DualQuaternionRANSAC(random_state=np.random.default_rng(7)).fit(A, B)
    np.testing.assert_array_equal(c.inlier_mask_, a.inlier_mask_)


# ----------------------------------------------------------------------------- estimator contract
def test_estimator_contract():
    from sklearn.base import clone

    est = DualQuaternionRANSAC(min_samples=1, residual_threshold="nonsense", random_state=3)
    # __init__ only stores: invalid values are reported by fit, not here.
    assert est.get_params()["min_samples"] == 1 and est.random_state == 3
    assert not hasattr(est, "X_")
    est.set_params(min_samples=3, residual_threshold=None)
    assert est.min_samples == 3
    twin = clone(est)
    assert twin.get_params() == est.get_params() and twin is not est
    assert "min_samples=3" in repr(est)
    with pytest.raises(ValueError, match="Invalid parameter 'samples'"):   # scikit-learn's
        est.set_params(samples=2)


@pytest.mark.parametrize("params,match", [
    ({"min_samples": 1}, "min_samples=1"),
    ({"max_trials": 0}, "max_trials=0"),
    ({"stop_probability": 1.5}, "stop_probability=1.5"),
    ({"residual_threshold": 0.5}, r"residual_threshold=0.5; expected None or \(rotation_deg"),
    ({"residual_threshold": (1.0, -1.0)}, "two positive numbers"),
    ({"final_method": "batch"}, "correspondence-free"),
    ({"final_method": "maximum_likelihood"}, "fit_poses"),
    ({"final_method": "nope"}, "not a known hand-eye method"),
    ({"min_axis_angle_deg": 95}, "min_axis_angle_deg=95"),
])
def test_invalid_parameters_raise_at_fit(params, match):
    scene = random_scene(6, random_state=0)
    A, B = _motions(scene.T_gripper2base, scene.T_target2cam)
    with pytest.raises(InvalidInputError, match=match):
        DualQuaternionRANSAC(**params).fit(A, B)


def test_invalid_inputs():
    scene = random_scene(6, random_state=0)
    A, B = _motions(scene.T_gripper2base, scene.T_target2cam)
    with pytest.raises(InvalidInputError, match="A: 15, B: 14"):
        DualQuaternionRANSAC().fit(A, B[:-1])
    bad = A.copy()
    bad[3, :3, :3] *= 1.2
    with pytest.raises(InvalidInputError, match=r"A\[3\]"):
        DualQuaternionRANSAC().fit(bad, B)
    with pytest.raises(InvalidInputError, match="setup="):
        DualQuaternionRANSAC().fit_poses(scene.T_gripper2base, scene.T_target2cam, setup="hand")


# ----------------------------------------------------------------------------- no consensus
def test_no_consensus_raises_with_the_counts():
    rng = np.random.default_rng(0)
    A, B = _random_rigid(rng, 100), _random_rigid(rng, 100)
    with pytest.raises(DegenerateMotionError,
                       match=r"no consensus: the best of 1000 hypotheses explains \d of 100 motions "
                             r".*at least 10 needed"):
        DualQuaternionRANSAC(random_state=0).fit(A, B)


def test_degenerate_scenes_raise():
    par = parallel_axis_scene(10, random_state=0, **NOISE)
    with pytest.raises(DegenerateMotionError, match="axes lie within .* of one axis"):
        DualQuaternionRANSAC(random_state=0).fit_poses(par.T_gripper2base, par.T_target2cam)
    pure = pure_translation_scene(10, random_state=0, **NOISE)
    with pytest.raises(DegenerateMotionError, match="only 0 of 45 motions rotate"):
        DualQuaternionRANSAC(random_state=0).fit_poses(pure.T_gripper2base, pure.T_target2cam)
    scene = random_scene(3, random_state=0)
    A, B = _motions(scene.T_gripper2base, scene.T_target2cam)
    with pytest.raises(DegenerateMotionError, match="3 motions are too few"):
        DualQuaternionRANSAC(min_samples=3).fit(A, B)


# ----------------------------------------------------------------------------- real data
def test_camodocal_flags_frame_36():
    # EXPECTED.txt: frame 36 is a gross (~22 deg) outlier; frame 21 deviates 5.5 deg.  The
    # marker-in-EE formulation (FORMAT.txt): gripper2base = T1, target2cam = inv(T2).
    require("camodocal")
    T1, T2, X_ref = load_camodocal()
    est = DualQuaternionRANSAC(random_state=0).fit_poses(T1, geo.se3_inverse(T2))
    assert 36 in est.outlier_poses_
    assert len(est.outlier_poses_) <= 2  # measured: [36] alone
    i, j = est.pairs_.T
    involving = (i == 36) | (j == 36)
    assert not est.inlier_mask_[involving].any()
    # Measured 8.2 deg / 21 mm from camodocal's own answer, which EXPECTED.txt calls untrustworthy
    # (cv2's Park is 7.9 deg / 20 mm from it); its loose band is 10 deg / 30 mm.
    assert_transform_close(est.X_, X_ref, rot_deg=10, trans=0.03)


def test_a_failed_fit_leaves_no_stale_attributes():
    scene, C, _ = _corrupted_case(0)
    est = DualQuaternionRANSAC(random_state=0).fit_poses(scene.T_gripper2base, C)
    assert hasattr(est, "X_") and hasattr(est, "outlier_poses_")
    rng = np.random.default_rng(0)
    with pytest.raises(DegenerateMotionError):
        est.fit(_random_rigid(rng, 100), _random_rigid(rng, 100))
    assert not hasattr(est, "X_") and not hasattr(est, "outlier_poses_")


# ----------------------------------------------------------------------------- drift
# Camera poses from visual odometry (axxb_cv.synthetic.drift): the error of a motion grows with
# the index gap of its poses.  The scenario (200 stations, 19,900 motions, a step drift of
# 8 mrad and 2 mm per component on top of 0.3 mrad / 0.3 mm white noise) was tuned on seeds
# 0-7, where one threshold for all motions flags good poses on two of them (31 and 10 of the
# 200) and, with 20 % of the poses corrupted, gets the outlier poses wrong on three; the tests
# run on the held-out seeds 1000-1007 (one threshold for all flags one good pose on 1005).
DRIFT = dict(rotation_drift=8e-3, translation_drift=2e-3)


def _drifting_case(seed, fraction=0.0):
    from axxb_cv.synthetic import drifting_poses
    scene = random_scene(200, max_angle_deg=45.0, rotation_noise=3e-4, translation_noise=3e-4,
                         random_state=seed)
    C = drifting_poses(scene.T_target2cam, random_state=seed, **DRIFT).T_target2cam
    if fraction == 0.0:
        return scene, C, C, np.zeros(len(C), dtype=bool)
    C_bad, bad = corrupt_poses(C, fraction, random_state=seed)
    return scene, C, C_bad, bad


@pytest.mark.slow
def test_drift_alone_keeps_every_pose_and_gives_the_plain_estimate():
    # No pose is an outlier: select="ransac" flags none and keeps all but the tail of the
    # residuals (measured: at most 16 of the 19,900 motions dropped), so X is Park's on all the
    # motions to within a small fraction of its error (Park: 0.37-1.22 deg, 3-20 mm from the
    # truth on the held-out seeds).
    for seed in SEEDS:
        scene, C, _, _ = _drifting_case(seed)
        G = scene.T_gripper2base
        plain = axxb_cv.calibrate_hand_eye(G, C, method="park")
        result = axxb_cv.calibrate_hand_eye(G, C, method="park", select="ransac", random_state=seed)
        assert result.extras["selection"]["outlier_poses"] == [], seed
        assert result.n_motions >= 0.99 * plain.n_motions, seed
        assert_transform_close(result.X, plain.X, rot_deg=0.02, trans=5e-4, msg=f"seed {seed}")
        est = result.extras["selection"]["estimator"]
        assert est.gaps_ is not None and est.gaps_.max() == 199   # the pairs were recognised


@pytest.mark.slow
def test_drift_with_corrupted_poses_flags_exactly_them():
    ours, plain = [], []
    for seed in SEEDS:
        scene, C, C_bad, bad = _drifting_case(seed, 0.2)
        G = scene.T_gripper2base
        result = axxb_cv.calibrate_hand_eye(G, C_bad, method="park", select="ransac", random_state=seed)
        assert result.extras["selection"]["outlier_poses"] == sorted(np.flatnonzero(bad).tolist()), seed
        ours.append(transform_errors(result.X, scene.X_true))
        plain.append(transform_errors(axxb_cv.calibrate_hand_eye(G, C, method="park").X, scene.X_true))
    # Against Park on the same drifting poses without the corruption (RMS over the 8 scenes, as
    # for the clean case above); measured 1.12x in rotation and 0.91x in translation (1.29x and
    # 1.18x on the tuning seeds).
    rms_ours, rms_plain = _rms(np.array(ours)), _rms(np.array(plain))
    assert rms_ours[0] <= 1.5 * rms_plain[0] and rms_ours[1] <= 1.5 * rms_plain[1], (rms_ours, rms_plain)


def test_one_threshold_for_all_flags_good_poses_under_drift():
    # What the gap thresholds fix, on tuning seed 1: with one threshold for all motions the
    # consensus loses the motions between distant poses and good poses are flagged.
    scene, C, _, _ = _drifting_case(1)
    G = scene.T_gripper2base
    single = DualQuaternionRANSAC(gap_thresholds=False, random_state=0).fit_poses(G, C)
    assert single.gaps_ is None and len(single.outlier_poses_) >= 10
    est = DualQuaternionRANSAC(random_state=0).fit_poses(G, C)
    assert len(est.outlier_poses_) == 0 and est.inlier_mask_.mean() > 0.99
    # The thresholds grow with the gap; beyond the caps the motions take their poses' verdict.
    order = np.argsort(est.gaps_, kind="stable")
    assert np.all(np.diff(est.motion_thresholds_[order], axis=0) >= -1e-12)
    assert est.judged_mask_[est.gaps_ == 1].all() and not est.judged_mask_[est.gaps_ == 199].any()


def test_pairs_are_recognised_or_given():
    from axxb_cv.selection._ransac import recording_pairs
    scene, C, _, _ = _drifting_case(2)
    G = scene.T_gripper2base[:40]
    C = C[:40]
    A, B = _motions(G, C)
    i, j = np.triu_indices(40, 1)
    np.testing.assert_array_equal(recording_pairs(A, B), np.column_stack([i, j]))
    # Any other order, or motions that are not compositions of poses, are not recognised.
    assert recording_pairs(A[::-1], B[::-1]) is None
    B_conj = B.copy()
    B_conj[100] = B[100] @ B[7]
    assert recording_pairs(A, B_conj) is None
    assert recording_pairs(A[:-1], B[:-1]) is None
    # fit(A, B) recognises them; fit(A, B, pairs) and fit_poses agree with it.
    a = DualQuaternionRANSAC(random_state=0).fit(A, B)
    b = DualQuaternionRANSAC(random_state=0).fit(A, B, np.column_stack([i, j]))
    c = DualQuaternionRANSAC(random_state=0).fit_poses(G, C)
    np.testing.assert_array_equal(a.gaps_, j - i)
    for other in (b, c):
        np.testing.assert_array_equal(other.inlier_mask_, a.inlier_mask_)
        np.testing.assert_array_equal(other.motion_thresholds_, a.motion_thresholds_)
    with pytest.raises(InvalidInputError, match=r"pairs has shape \(779, 2\)"):
        DualQuaternionRANSAC().fit(A, B, np.column_stack([i, j])[:-1])


def test_gap_thresholds_without_drift_stay_those_of_one_scale():
    # White noise only: the fitted profile is flat up to the noise of its bins, so the
    # thresholds of near and far motions differ by far less than drift makes them.
    scene = random_scene(60, rotation_noise=1e-3, translation_noise=1e-3, random_state=4)
    est = DualQuaternionRANSAC(random_state=0).fit_poses(scene.T_gripper2base, scene.T_target2cam)
    single = DualQuaternionRANSAC(gap_thresholds=False, random_state=0).fit_poses(
        scene.T_gripper2base, scene.T_target2cam)
    assert est.gaps_ is not None and est.judged_mask_.all() and est.inlier_mask_.all()
    ratio = est.motion_thresholds_ / single.threshold_
    assert np.all((ratio > 0.6) & (ratio < 1.6)), (ratio.min(axis=0), ratio.max(axis=0))
    assert_transform_close(est.X_, single.X_, rot_deg=0.02, trans=5e-4)
