"""The global solvers: Heller's polynomial (SDP) method and Zhao's two L-infinity SOCPs.

Review sections 3.6.2 (eq. 38) and 3.6.3 (eqs. 39-41).  Residuals and costs are recomputed
here from quaternion products and matrix products, independently of the solvers' own
stacked matrices, so that a wrong construction there cannot pass unnoticed.
"""
from __future__ import annotations

import warnings

import numpy as np
import pytest

import axxb_cv
from axxb_cv import geometry as geo
from axxb_cv._motions import PoseMotions
from axxb_cv.solvers._convex import solve_convex_dual_quaternion, solve_convex_kronecker
from axxb_cv.solvers._polynomial import solve_polynomial
from axxb_cv.synthetic import (opencv_scene, parallel_axis_scene, pure_translation_scene,
                               random_scene)

from axxb_testing import assert_transform_close

METHODS = ["polynomial", "convex_kronecker", "convex_dual_quaternion"]
FUNCTIONS = {"polynomial": solve_polynomial, "convex_kronecker": solve_convex_kronecker,
             "convex_dual_quaternion": solve_convex_dual_quaternion}
CONSTANTS = {"polynomial": axxb_cv.CALIB_HAND_EYE_POLYNOMIAL,
             "convex_kronecker": axxb_cv.CALIB_HAND_EYE_CONVEX_KRONECKER,
             "convex_dual_quaternion": axxb_cv.CALIB_HAND_EYE_CONVEX_DUAL_QUATERNION}

# Noise-free data: the SDP and SOCP solvers stop at ~1e-9 of their objective; the answers
# are exact to ~1e-13 deg (measured), so 1e-6 deg and 1e-6 relative leave a wide margin
# while still catching any modelling error (which shows up at the 1e-3 level or above).
EXACT_DEG = 1e-6
EXACT_REL = 1e-6


def _normalised_motions(scene):
    """The solver's own view of the data: all-pairs motions in the normalised unit."""
    motions = PoseMotions(scene.T_gripper2base, scene.T_target2cam)
    A, B = motions.materialise()
    return A, B, motions.length_scale


def _dualquat(T):
    return geo.dualquat_from_transform(T)


def _f3(X, A, B):
    """Eq. 38's cost sum_i |a_i x - x b_i|^2, each motion's sign of b_i chosen best."""
    x = _dualquat(X)
    a, b = _dualquat(A), _dualquat(B)
    r_plus = geo.dualquat_multiply(a, x) - geo.dualquat_multiply(x, b)
    r_minus = geo.dualquat_multiply(a, x) + geo.dualquat_multiply(x, b)
    return float(np.sum(np.minimum(np.sum(r_plus ** 2, axis=1), np.sum(r_minus ** 2, axis=1))))


def _kronecker_residuals(R, t, A, B):
    """|C_i x - d_i| of eq. 40 as ``|R - R_A R R_B^T|_F`` and ``|R t_B + t - R_A t - t_A|``."""
    RA, RB, tA, tB = A[:, :3, :3], B[:, :3, :3], A[:, :3, 3], B[:, :3, 3]
    rot = R - RA @ R @ np.swapaxes(RB, 1, 2)
    trans = (np.einsum("ij,mj->mi", R, tB) + t - np.einsum("mij,j->mi", RA, t) - tA)
    return np.sqrt(np.sum(rot ** 2, axis=(1, 2)) + np.sum(trans ** 2, axis=1))


def _dual_quaternion_residuals(x, A, B):
    """|S_i x| of eq. 41 from quaternion products.

    Daniilidis' ``S_i`` keeps the vector parts of ``a x - x b`` and drops the terms
    ``(a_w - b_w) q_v`` and ``(a'_w - b'_w) q_v + (a_w - b_w) q'_v``, which vanish when the
    scalar parts of a and b agree (they do for exact data).
    """
    a, b = _dualquat(A), _dualquat(B)
    sign = np.where(a[:, 0] * b[:, 0] + a[:, 4] * b[:, 4] < 0, -1.0, 1.0)
    b = b * sign[:, None]
    xs = np.broadcast_to(x, a.shape)
    r = geo.dualquat_multiply(a, xs) - geo.dualquat_multiply(xs, b)
    dw, dwd = a[:, 0] - b[:, 0], a[:, 4] - b[:, 4]
    top = r[:, 1:4] - dw[:, None] * x[1:4]
    bottom = r[:, 5:8] - dwd[:, None] * x[1:4] - dw[:, None] * x[5:8]
    return np.sqrt(np.sum(top ** 2, axis=1) + np.sum(bottom ** 2, axis=1))


# ----------------------------------------------------------------- exact recovery
@pytest.mark.parametrize("setup", ["eye_in_hand", "eye_to_hand"])
@pytest.mark.parametrize("method", METHODS)
def test_calibrate_hand_eye_recovers_X_noise_free(method, setup):
    scene = random_scene(10, setup=setup, max_angle_deg=40, random_state=11)
    result = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam,
                                        method=method, setup=setup)
    assert_transform_close(result.X, scene.X_true, rot_deg=EXACT_DEG, rel_trans=EXACT_REL)
    assert result.n_motions == 45
    assert result.extras["solver"] == "CLARABEL" and result.extras["status"] == "optimal"


@pytest.mark.parametrize("method", METHODS)
def test_solve_axxb_recovers_X_noise_free(method):
    scene = random_scene(12, random_state=4)
    A, B, _ = _normalised_motions(scene)
    X = axxb_cv.solve_axxb(A, B, method=method)
    # solve_axxb works on the motions themselves, so X comes in the motions' unit.
    motions = PoseMotions(scene.T_gripper2base, scene.T_target2cam)
    X_expected = geo.make_transform(scene.R_true, scene.t_true / motions.length_scale)
    assert_transform_close(X, X_expected, rot_deg=EXACT_DEG, rel_trans=EXACT_REL)


@pytest.mark.parametrize("eye_to_hand", [False, True])
@pytest.mark.parametrize("method", METHODS)
def test_cv2_facade_recovers_X_noise_free(method, eye_to_hand):
    scene = opencv_scene(10, eye_to_hand=eye_to_hand, random_state=2)
    R, t = axxb_cv.calibrateHandEye(*scene.cv2_args(), method=CONSTANTS[method])
    assert R.shape == (3, 3) and t.shape == (3, 1)
    assert_transform_close(geo.make_transform(R, t.ravel()), scene.X_true, rot_deg=EXACT_DEG,
                           rel_trans=EXACT_REL)


@pytest.mark.parametrize("method", METHODS)
def test_units_do_not_change_the_answer(method):
    # The solvers see the same normalised problem in metres and millimetres; only the
    # solver's stopping point (1e-9 of the objective) can differ, hence 1e-7 deg.
    m = random_scene(10, rotation_noise=1e-3, translation_noise=1e-3, random_state=8)
    mm = random_scene(10, rotation_noise=1e-3, translation_noise=1.0, scale=1000.0,
                      random_state=8)
    Xm = axxb_cv.calibrate_hand_eye(m.T_gripper2base, m.T_target2cam, method=method).X
    Xmm = axxb_cv.calibrate_hand_eye(mm.T_gripper2base, mm.T_target2cam, method=method).X
    assert geo.rotation_distance_deg(Xm[:3, :3], Xmm[:3, :3]) < 1e-7
    np.testing.assert_allclose(Xmm[:3, 3], 1000.0 * Xm[:3, 3], rtol=1e-7, atol=1e-7)


# ----------------------------------------------------------------- noisy accuracy
# 12 poses (66 motions), 1e-3 rad and 1 mm of camera noise, |t_X| 8-11 cm.  The bounds were
# set on seeds 0-2, measured (rotation deg / translation mm): polynomial 0.10-0.21 / 0.5-2.0,
# convex Kronecker 0.07-0.26 / 1.2-2.1, convex dual quaternion 0.21-0.39 / 2.2-3.9; Park &
# Martin 0.04-0.13 / 1.2-2.2 for comparison (least squares beats minimax under Gaussian
# noise, as the review says of Zhao's methods).  The bounds are about twice the worst seen.
# The test runs on the held-out seeds 1000-1002, measured: polynomial 0.09-0.29 / 1.3-2.2,
# convex Kronecker 0.11-0.17 / 2.8-4.7, convex dual quaternion 0.05-0.43 / 2.1-3.5 (Park
# 0.09-0.12 / 1.3-2.3).
@pytest.mark.parametrize("method, max_deg, max_mm", [
    ("polynomial", 0.5, 5.0),
    ("convex_kronecker", 0.6, 5.0),
    ("convex_dual_quaternion", 0.8, 8.0),
])
@pytest.mark.parametrize("seed", [1000, 1001, 1002])
def test_noisy_accuracy(method, max_deg, max_mm, seed):
    scene = random_scene(12, rotation_noise=1e-3, translation_noise=1e-3, random_state=seed)
    result = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam,
                                        method=method)
    assert_transform_close(result.X, scene.X_true, rot_deg=max_deg, trans=max_mm / 1000.0)


# ----------------------------------------------------------------- minimax optimality
# 12 poses, 2e-3 rad and 2 mm of noise.  Measured ratios of the SOCP optimum to Park's
# largest residual on the same objective, on the seeds 0-2 the 0.99 was set on: eq. 40 0.92,
# 0.84, 0.73; eq. 41 0.96, 0.88, 0.78.  (After the projection onto SO(3), eq. 40's largest
# residual at the returned X is 0.032, 0.031, 0.029: no longer below Park's 0.032, 0.030,
# 0.035 in every case.)  The tests run on the held-out seeds 1000-1002: eq. 40 0.92, 0.85,
# 0.82; eq. 41 0.88, 0.86, 0.77.
@pytest.mark.parametrize("seed", [1000, 1001, 1002])
def test_convex_kronecker_minimax_is_below_park(seed):
    scene = random_scene(12, rotation_noise=2e-3, translation_noise=2e-3, random_state=seed)
    A, B, scale = _normalised_motions(scene)
    result = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam,
                                        method="convex_kronecker")
    park = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam, method="park")
    extras = result.extras
    assert extras["length_scale"] == pytest.approx(scale, rel=1e-12)
    delta = extras["max_residual"]
    x = extras["x"]
    # The reported optimum is the largest residual of the reported minimiser (eq. 40):
    # equal up to the solver's feasibility tolerance (1e-9).
    raw = _kronecker_residuals(x[:9].reshape(3, 3, order="F"), x[9:] / scale, A, B)
    assert raw.max() == pytest.approx(delta, rel=1e-6, abs=1e-8)
    # Park's X (with its rotation exactly orthonormal) is one feasible x of eq. 40.
    park_max = _kronecker_residuals(park.R, park.t / scale, A, B).max()
    assert delta <= park_max + 1e-8
    assert delta < 0.99 * park_max
    final = _kronecker_residuals(result.R, result.t / scale, A, B).max()
    assert final == pytest.approx(extras["max_residual_final"], rel=1e-9)


@pytest.mark.parametrize("seed", [1000, 1001, 1002])
def test_convex_dual_quaternion_minimax_is_below_park(seed):
    scene = random_scene(12, rotation_noise=2e-3, translation_noise=2e-3, random_state=seed)
    A, B, scale = _normalised_motions(scene)
    result = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam,
                                        method="convex_dual_quaternion")
    park = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam, method="park")
    extras = result.extras
    delta, x, q_ref = extras["max_residual"], extras["x"], extras["reference_quaternion"]
    assert q_ref @ x[:4] == pytest.approx(1.0, abs=1e-7)  # the scale constraint is active
    x_normalised = np.concatenate([x[:4], x[4:] / scale])   # extras are in the input's unit
    assert _dual_quaternion_residuals(x_normalised, A, B).max() == pytest.approx(delta, rel=1e-6,
                                                                      abs=1e-8)
    # Park's dual quaternion, scaled onto q_ref^T q = 1, is one feasible x of eq. 41.
    Xp = geo.make_transform(park.R, park.t / scale)
    xp = _dualquat(Xp)
    xp = xp / (q_ref @ xp[:4])
    park_max = _dual_quaternion_residuals(xp, A, B).max()
    assert delta <= park_max + 1e-8
    assert delta < 0.99 * park_max


@pytest.mark.parametrize("method", ["convex_kronecker", "convex_dual_quaternion"])
def test_scs_fallback_agrees_with_clarabel(method):
    # SCS (first-order, asked for 1e-9) reaches the same minimax optimum as Clarabel.
    scene = random_scene(10, rotation_noise=1e-3, translation_noise=1e-3, random_state=3)
    a = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam, method=method)
    b = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam, method=method,
                                   solver="SCS")
    assert b.extras["solver"] == "SCS"
    assert b.extras["max_residual"] == pytest.approx(a.extras["max_residual"], rel=1e-5)
    assert geo.rotation_distance_deg(a.R, b.R) < 1e-3


# ----------------------------------------------------------------- polynomial certificate
# Measured on these scenes: gaps |upper - lower| / |M| of 1e-12 to 2e-10, purified second
# eigenvalue 1e-11 to 1e-9 of the first, dual certificate eigenvalue within 2e-16 of 0.
@pytest.mark.parametrize("noise", [1e-4, 1e-3, 1e-2, 3e-2])
@pytest.mark.parametrize("seed", [0, 1])
def test_polynomial_certificate_is_tight_on_noisy_scenes(noise, seed):
    scene = random_scene(12, rotation_noise=noise, translation_noise=noise, random_state=seed)
    A, B, scale = _normalised_motions(scene)
    result = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam,
                                        method="polynomial")
    cert = result.extras["certificate"]
    assert cert["tight"] is True and cert["rank"] == 1 and cert["order"] == 1
    ev = cert["purified_eigenvalues"]
    assert ev[1] < 1e-6 * ev[0]
    assert abs(cert["relative_gap"]) < 1e-7
    assert cert["dual_min_eigenvalue"] > -1e-12
    X = geo.make_transform(result.R, result.t / scale)
    cost = _f3(X, A, B)
    assert cost == pytest.approx(cert["upper_bound"], rel=1e-8, abs=1e-14)
    # Globally optimal: no other method's X does better on eq. 38's own objective.
    tol = 1e-7 * abs(cert["upper_bound"] - cert["gap"]) + 1e-12
    for other in ["daniilidis", "park", "tsai", "horaud", "andreff"]:
        Xo = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam,
                                        method=other).X
        other_cost = _f3(geo.make_transform(Xo[:3, :3], Xo[:3, 3] / scale), A, B)
        assert cost <= other_cost + tol
        assert cert["lower_bound"] <= other_cost + tol
    truth = _f3(geo.make_transform(scene.R_true, scene.t_true / scale), A, B)
    assert cost <= truth + tol


def test_polynomial_certificate_noise_free_removes_the_artefact():
    # On exact data the SDP's optimal face is {x x^T + w e e^T : w >= 0}, e = (0, q);
    # Clarabel returns an interior point of it (w ~ 0.4 here), i.e. a raw rank of 2.  The
    # certificate projects e out: rank 1, zero cost, zero gap.
    scene = random_scene(12, random_state=0)
    result = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam,
                                        method="polynomial")
    cert = result.extras["certificate"]
    assert cert["raw_rank"] == 2 and cert["artefact_weight"] > 1e-2
    assert cert["eigenvalues"][1] == pytest.approx(cert["artefact_weight"], rel=1e-6)
    assert cert["rank"] == 1 and cert["tight"] is True
    # The SDP bound is zero to the solver's tolerance (measured 2e-11 to 4e-11 of |M|).
    assert abs(cert["upper_bound"]) < 1e-12 and abs(cert["relative_gap"]) < 1e-9


def _near_parallel_motions(spread, noise, m=30, seed=0):
    """Motions whose rotation axes lie within ~`spread` rad of one axis; noise on B."""
    rng = np.random.default_rng(seed)
    X = geo.make_transform(geo.so3_exp(rng.normal(size=3)), 0.3 * rng.normal(size=3))
    axes = np.array([0.0, 0.0, 1.0]) + spread * rng.normal(size=(m, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    angles = rng.uniform(0.3, 1.0, m) * rng.choice([-1.0, 1.0], m)
    A = geo.make_transform(geo.so3_exp(angles[:, None] * axes), rng.normal(size=(m, 3)))
    B = geo.se3_inverse(X) @ A @ X
    dB = geo.make_transform(geo.so3_exp(noise * rng.normal(size=(m, 3))),
                            noise * rng.normal(size=(m, 3)))
    return A, B @ dB, X


@pytest.mark.parametrize("noise", [0.0, 1e-3])
def test_polynomial_certificate_near_parallel_axes(noise):
    # Axis spread 0.1 rad (5.7 deg): tight.  Spread 1e-3 rad (0.06 deg) passes the generic
    # parallel-axis pre-check (1e-5 rad) but a whole arc of rotations about the axis fits
    # to within the SDP's accuracy: second purified eigenvalue 5e-5 to 1e-4 of the first
    # (measured), so the relaxation is reported loose and the solver raises by default.
    A, B, X = _near_parallel_motions(0.1, noise)
    R, _, extras = solve_polynomial(A, B)
    assert extras["certificate"]["tight"] is True
    assert geo.rotation_distance_deg(R, X[:3, :3]) < (1e-9 if noise == 0 else 0.1)

    A, B, X = _near_parallel_motions(1e-3, noise)
    with pytest.raises(axxb_cv.DegenerateMotionError, match="not tight"):
        solve_polynomial(A, B)
    with pytest.raises(axxb_cv.DegenerateMotionError, match="not tight"):
        axxb_cv.solve_axxb(A, B, method="polynomial")
    with pytest.warns(UserWarning, match="not tight"):
        R, _, extras = solve_polynomial(A, B, on_loose="warn")
    cert = extras["certificate"]
    assert cert["tight"] is False and cert["rank"] == 2
    assert 1e-6 < cert["purified_eigenvalues"][1] / cert["purified_eigenvalues"][0] < 1e-2
    # Still the global minimum in value (the dual certificate holds); only its uniqueness
    # is in doubt, and the best extracted rotation stays close to the truth here.
    assert cert["dual_min_eigenvalue"] > -1e-12
    assert geo.rotation_distance_deg(R, X[:3, :3]) < 0.1


# ----------------------------------------------------------------- degenerate data
@pytest.mark.parametrize("scene_factory", [parallel_axis_scene, pure_translation_scene])
@pytest.mark.parametrize("method", METHODS)
def test_degenerate_scenes_raise_through_every_entry_point(method, scene_factory):
    scene = scene_factory(10, random_state=0)
    # From absolute poses, calibrate_hand_eye solves what such motions determine and names
    # the rest (tests/test_restricted_api.py); the motion-based entries refuse.
    with pytest.warns(axxb_cv.HandEyeWarning, match="not determined"):
        result = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam, method=method)
    assert result.undetermined
    with pytest.raises(axxb_cv.DegenerateMotionError):
        axxb_cv.calibrateHandEye(*scene.cv2_args(), method=CONSTANTS[method])
    A, B, _ = _normalised_motions(scene)
    with pytest.raises(axxb_cv.DegenerateMotionError):
        axxb_cv.solve_axxb(A, B, method=method)


@pytest.mark.parametrize("noise", [0.0, 1e-3])
@pytest.mark.parametrize("scene_factory", [parallel_axis_scene, pure_translation_scene])
@pytest.mark.parametrize("method", METHODS)
def test_solvers_detect_degeneracy_themselves(method, scene_factory, noise):
    # Called directly, without the registry's generic pre-check: each method's own test
    # (the certificate's rank, the Kronecker / Daniilidis normal matrices) must raise.
    scene = scene_factory(10, rotation_noise=noise, translation_noise=noise, random_state=0)
    A, B, _ = _normalised_motions(scene)
    with pytest.raises(axxb_cv.DegenerateMotionError):
        FUNCTIONS[method](A, B)


@pytest.mark.parametrize("method", METHODS)
def test_one_motion_raises(method):
    A, B, _ = _normalised_motions(random_scene(4, random_state=1))
    with pytest.raises(axxb_cv.DegenerateMotionError, match="at least 2 motions"):
        FUNCTIONS[method](A[:1], B[:1])


@pytest.mark.parametrize("method", METHODS)
def test_unknown_solver_is_rejected(method):
    A, B, _ = _normalised_motions(random_scene(4, random_state=1))
    with pytest.raises(axxb_cv.InvalidInputError, match="not an installed cvxpy solver"):
        axxb_cv.solve_axxb(A, B, method=method, solver="NO_SUCH_SOLVER")


def test_polynomial_rejects_unknown_on_loose():
    A, B, _ = _normalised_motions(random_scene(4, random_state=1))
    with pytest.raises(axxb_cv.InvalidInputError, match="on_loose"):
        solve_polynomial(A, B, on_loose="ignore")


def test_no_warning_on_well_posed_data():
    scene = random_scene(10, rotation_noise=1e-3, translation_noise=1e-3, random_state=5)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for method in METHODS:
            axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam, method=method)
