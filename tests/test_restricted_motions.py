"""Robots whose motions cannot determine all of X: SCARA arms and Cartesian gantries.

The recordings are simulated here, independently of :mod:`axxb_cv.synthetic`: a base frame,
gripper poses ``G_i = [Rz(theta_i) | (x_i, y_i, z_i)]`` (SCARA: thetas within +-90 deg,
translations in a 0.6 x 0.6 x 0.2 m box) or ``G_i = [R0 | t_i]`` (gantry), a random X and
target pose Y, camera poses ``C_i = inv(X) inv(G_i) Y`` (eye-in-hand; eye-to-hand
``C_i = inv(X) G_i Y`` with X = cam2base and Y = target2gripper), and motions
``A_ij = inv(H_j) H_i``, ``B_ij = C_j inv(C_i)`` with ``H = G`` eye-in-hand and
``H = inv(G)`` (base2gripper) eye-to-hand.  Camera noise: ``R_C -> exp(w) R_C``,
``t_C -> t_C + n`` with ``w``, ``n`` isotropic Gaussian per pose.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from axxb_cv import geometry as geo
from axxb_cv.errors import DegenerateMotionError, InvalidInputError
from axxb_cv.restricted_motions import (MotionClass, RestrictedEstimate, RestrictedSolution,
                                        motion_class, restricted_maximum_likelihood,
                                        solve_restricted)

SETUPS = ["eye_in_hand", "eye_to_hand"]
Z = np.array([0.0, 0.0, 1.0])


# ------------------------------------------------------------------ simulated recordings
def _rz(theta):
    c, s = np.cos(theta), np.sin(theta)
    R = np.zeros(np.shape(theta) + (3, 3))
    R[..., 0, 0], R[..., 0, 1], R[..., 1, 0], R[..., 1, 1], R[..., 2, 2] = c, -s, s, c, 1.0
    return R


def _box(rng, n):
    return rng.uniform([-0.3, -0.3, -0.1], [0.3, 0.3, 0.1], size=(n, 3))


def scara_poses(rng, n, wobble_deg=0.0):
    """gripper2base ``[Rz(theta_i) | t_i]``; ``wobble_deg`` tilts each pose's axis by that angle."""
    R = _rz(rng.uniform(-np.pi / 2, np.pi / 2, n))
    if wobble_deg:
        tilt = rng.normal(size=(n, 3))
        tilt[:, 2] = 0.0
        tilt *= math.radians(wobble_deg) / np.linalg.norm(tilt, axis=1)[:, None]
        R = R @ geo.so3_exp(tilt)
    return geo.make_transform(R, _box(rng, n))


def gantry_poses(rng, n, line=None):
    """gripper2base ``[R0 | t_i]``; with ``line`` all ``t_i`` lie on that line."""
    R0 = Rotation.random(random_state=rng).as_matrix()
    t = _box(rng, n) if line is None else np.outer(rng.uniform(-0.3, 0.3, n), line)
    return geo.make_transform(np.broadcast_to(R0, (n, 3, 3)), t)


def general_poses(rng, n):
    return geo.make_transform(Rotation.random(n, random_state=rng).as_matrix(), _box(rng, n))


def recording(rng, G, setup="eye_in_hand", rotation_noise=0.0, translation_noise=0.0):
    """``(X, H, C)``: the true X, the robot poses as the motions use them, camera poses."""
    X = geo.make_transform(Rotation.random(random_state=rng).as_matrix(), rng.uniform(-0.1, 0.1, 3))
    Y = geo.make_transform(Rotation.random(random_state=rng).as_matrix(), rng.uniform(-0.5, 0.5, 3))
    if setup == "eye_in_hand":
        C, H = geo.se3_inverse(X) @ geo.se3_inverse(G) @ Y, G
    else:
        C, H = geo.se3_inverse(X) @ G @ Y, geo.se3_inverse(G)
    n = len(G)
    C = C.copy()
    C[:, :3, :3] = geo.so3_exp(rotation_noise * rng.normal(size=(n, 3))) @ C[:, :3, :3]
    C[:, :3, 3] += translation_noise * rng.normal(size=(n, 3))
    return X, H, C


def motions(H, C, pairs="all"):
    n = len(H)
    if pairs == "all":
        i, j = np.triu_indices(n, 1)
    elif pairs == "consecutive":
        i = np.arange(n - 1)
        j = i + 1
    else:  # "disjoint": (0, 1), (2, 3), ...: no pose shared, independent motions
        i = np.arange(0, n - 1, 2)
        j = i + 1
    return geo.se3_inverse(H[j]) @ H[i], C[j] @ geo.se3_inverse(C[i])


def scene(seed, robot="scara", setup="eye_in_hand", n=10, pairs="all", noise=(0.0, 0.0), **kw):
    rng = np.random.default_rng(seed)
    G = {"scara": scara_poses, "gantry": gantry_poses, "general": general_poses}[robot](rng, n, **kw)
    X, H, C = recording(rng, G, setup, *noise)
    A, B = motions(H, C, pairs)
    return X, A, B


def rotation_error_rad(R1, R2):
    return float(geo.rotation_angle(R1.T @ R2))


def motion_residuals(A, B, X):
    AX, XB = A @ X, X @ B
    return np.abs(AX - XB).max()


# ------------------------------------------------------------------ classification
@pytest.mark.parametrize("setup", SETUPS)
@pytest.mark.parametrize("robot, kind", [("scara", "single_axis"), ("gantry", "translation_only"),
                                         ("general", "general")])
@pytest.mark.parametrize("noise", [(0.0, 0.0), (1e-3, 1e-3)], ids=["exact", "1mrad-1mm"])
def test_classification(setup, robot, kind, noise):
    X, A, B = scene(3, robot, setup, n=12, noise=noise)
    mc = motion_class(A, B)
    assert isinstance(mc, MotionClass)
    assert mc.kind == kind, mc
    assert mc.n_motions == len(A)
    if kind == "single_axis":
        # Rz motions: the robot-side axis is the gripper's (eye-in-hand) or the base's
        # (eye-to-hand) z axis, exactly; b = R_X^T a up to the camera noise (1 mrad per pose
        # tilts the dominant axis of 66 motions by well under 0.3 deg).
        np.testing.assert_allclose(mc.a, Z, atol=1e-12)
        tol = 1e-9 if noise[0] == 0 else math.radians(0.3)
        assert np.linalg.norm(mc.b - X[:3, :3].T @ mc.a) < tol
        assert mc.axis_spread_deg < mc.axis_threshold_deg
    if kind == "translation_only":
        assert mc.a is None and mc.b is None
        # The camera motions still rotate by the noise (about 2.4 mrad for 1 mrad per pose),
        # below the noise-raised threshold.
        assert mc.max_rotation_deg < mc.rotation_threshold_deg
        if noise[0] > 0:
            assert mc.max_rotation_deg > 0.05
    if kind == "general":
        assert mc.axis_spread_deg > 10.0


def test_a_wobbling_axis_is_one_axis():
    # An axis tilted by 0.1 deg per pose: spread of the motions' axes about 0.1 deg.
    _, A, B = scene(5, "scara", n=12, wobble_deg=0.1)
    mc = motion_class(A, B)
    assert mc.kind == "single_axis"
    assert 0.03 < mc.axis_spread_deg < 0.3


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_small_real_rotations_are_not_taken_for_noise(seed):
    # A gantry whose poses also turn by ~2 deg about random axes: exact data, above the
    # 0.05 deg tolerance and with no noise to raise it, so the motions are general.
    rng = np.random.default_rng(seed)
    G = gantry_poses(rng, 10)
    G[:, :3, :3] = G[:, :3, :3] @ geo.so3_exp(math.radians(2.0) * geo.so3_log(
        Rotation.random(10, random_state=rng).as_matrix()) / np.pi)
    _, H, C = recording(rng, G)
    mc = motion_class(*motions(H, C))
    assert mc.kind == "general", mc


def test_noise_raises_the_rotation_threshold():
    # 3 mrad per camera pose on a gantry: camera rotations up to about 1 deg, still pure
    # translations (the threshold follows the angle differences, capped at 2 deg).
    _, A, B = scene(8, "gantry", n=12, noise=(3e-3, 1e-3))
    mc = motion_class(A, B)
    assert mc.kind == "translation_only", mc
    assert mc.rotation_threshold_deg > 0.5


# ------------------------------------------------------------------ single axis: exactness
@pytest.mark.parametrize("setup", SETUPS)
@pytest.mark.parametrize("pairs", ["all", "consecutive"])
@pytest.mark.parametrize("with_prior", [False, True])
@pytest.mark.parametrize("seed", [11, 12, 13])
def test_single_axis_noise_free_is_exact(setup, pairs, with_prior, seed):
    X, A, B = scene(seed, "scara", setup, n=8, pairs=pairs)
    mc = motion_class(A, B)
    rng = np.random.default_rng(seed + 100)
    prior = geo.make_transform(Rotation.random(random_state=rng).as_matrix(), rng.uniform(-1, 1, 3))
    sol = solve_restricted(A, B, mc, X_prior=prior if with_prior else None, setup=setup)
    assert isinstance(sol, RestrictedSolution) and sol.kind == "single_axis"
    a = mc.a
    d = sol.X[:3, 3] - X[:3, 3]
    # Determined: the whole rotation and the translation across the axis, to rounding
    # (translations are 0.1-1 m, so 1e-9 m is ~1e-9 relative).
    assert rotation_error_rad(sol.X[:3, :3], X[:3, :3]) < 1e-9
    assert np.linalg.norm(d - a * (a @ d)) < 1e-9
    # Undetermined: along the axis, the prior's component or 0 (the stated convention).
    expected = a @ prior[:3, 3] if with_prior else 0.0
    assert abs(a @ sol.X[:3, 3] - expected) < 1e-12
    assert ("X_prior" in sol.convention) == with_prior
    # The completed X satisfies every motion equation: along the axis nothing is measured.
    assert motion_residuals(A, B, sol.X) < 1e-9


@pytest.mark.parametrize("setup", SETUPS)
def test_null_direction_leaves_the_motion_equations_unchanged(setup):
    X, A, B = scene(21, "scara", setup, n=8)
    sol = solve_restricted(A, B, motion_class(A, B), setup=setup)
    assert sol.null_directions.shape == (1, 6)
    n = sol.null_directions[0]
    np.testing.assert_allclose(np.linalg.norm(n), 1.0, atol=1e-12)
    for lam in (-0.5, 0.2, 3.0):   # metres along the axis
        moved = sol.X @ geo.se3_exp(lam * n)
        assert motion_residuals(A, B, moved) < 1e-9
    # A determined direction is visible: 1 mm across the axis changes the equations.
    across = np.concatenate([np.zeros(3), np.cross(n[3:], [1.0, 0.0, 0.0])])
    across /= np.linalg.norm(across)
    assert motion_residuals(A, B, sol.X @ geo.se3_exp(1e-3 * across)) > 1e-5


@pytest.mark.parametrize("setup, frame", [("eye_in_hand", "gripper"), ("eye_to_hand", "base")])
def test_undetermined_is_named_in_the_robot_side_frame(setup, frame):
    _, A, B = scene(22, "scara", setup, n=8)
    sol = solve_restricted(A, B, motion_class(A, B), setup=setup)
    assert sol.undetermined == [f"translation along the {frame}'s z axis (the robot's rotation axis), "
                                f"(0.00, 0.00, 1.00) in the {frame} frame"]
    assert f"{frame}'s origin" in sol.convention


def test_pure_translations_help_determine_the_rotation_about_the_axis():
    # One rotating motion leaves the angle phi of X about the axis undetermined (2 equations
    # across the axis, 3 unknowns); motions between poses with the same angle (R_A = I) add
    # the missing equations through the same linear system.
    rng = np.random.default_rng(23)
    theta = np.array([0.3, 0.3, 0.3, -0.9])
    G = geo.make_transform(_rz(theta), _box(rng, 4))
    X, H, C = recording(rng, G)
    A, B = motions(H, C, "all")
    rotating = np.array([not np.allclose(Ak[:3, :3], np.eye(3)) for Ak in A])
    one = np.flatnonzero(rotating)[:1]
    with pytest.raises(DegenerateMotionError, match="rotation of X about the axis"):
        solve_restricted(A[one], B[one], motion_class(A[one], B[one]))
    keep = np.concatenate([one, np.flatnonzero(~rotating)])
    sol = solve_restricted(A[keep], B[keep], motion_class(A[keep], B[keep]), X_prior=X)
    assert np.abs(sol.X - X).max() < 1e-9


def test_rotation_about_a_fixed_line_is_refused():
    # The gripper turns about the base's z axis and moves only along it: the camera's
    # translations follow from the rotations, so phi cannot be told from the translation
    # of X across the axis.
    rng = np.random.default_rng(24)
    t = np.zeros((8, 3))
    t[:, 2] = rng.uniform(-0.1, 0.1, 8)
    G = geo.make_transform(_rz(rng.uniform(-1.5, 1.5, 8)), t)
    _, H, C = recording(rng, G)
    A, B = motions(H, C)
    mc = motion_class(A, B)
    assert mc.kind == "single_axis"
    with pytest.raises(DegenerateMotionError, match="one fixed line"):
        solve_restricted(A, B, mc)


# ------------------------------------------------------------------ translation only
@pytest.mark.parametrize("setup", SETUPS)
@pytest.mark.parametrize("with_prior", [False, True])
@pytest.mark.parametrize("seed", [31, 32])
def test_translation_only_noise_free_is_exact(setup, with_prior, seed):
    X, A, B = scene(seed, "gantry", setup, n=6)
    mc = motion_class(A, B)
    assert mc.kind == "translation_only"
    prior = geo.make_transform(np.eye(3), [0.1, -0.2, 0.3])
    sol = solve_restricted(A, B, mc, X_prior=prior if with_prior else None, setup=setup)
    assert rotation_error_rad(sol.X[:3, :3], X[:3, :3]) < 1e-9
    np.testing.assert_array_equal(sol.X[:3, 3], prior[:3, 3] if with_prior else np.zeros(3))
    assert sol.undetermined == ["translation of X (the robot only translates)"]
    np.testing.assert_array_equal(sol.null_directions, np.hstack([np.zeros((3, 3)), np.eye(3)]))
    # Pure translations: any translation of X satisfies the equations.
    assert motion_residuals(A, B, sol.X) < 1e-9


@pytest.mark.parametrize("setup", SETUPS)
@pytest.mark.parametrize("noise", [(0.0, 0.0), (1e-3, 1e-3)], ids=["exact", "1mrad-1mm"])
def test_gantry_along_one_line_is_refused(setup, noise):
    rng = np.random.default_rng(33)
    G = gantry_poses(rng, 10, line=np.array([1.0, 2.0, 0.5]) / math.sqrt(5.25))
    _, H, C = recording(rng, G, setup, *noise)
    A, B = motions(H, C)
    mc = motion_class(A, B)
    assert mc.kind == "translation_only"
    with pytest.raises(DegenerateMotionError, match="along one direction only") as info:
        solve_restricted(A, B, mc, setup=setup)
    assert "rotation of X about that direction" in str(info.value)
    assert "at least two directions" in str(info.value)


def test_general_motions_are_left_to_the_general_solvers():
    _, A, B = scene(34, "general")
    mc = motion_class(A, B)
    with pytest.raises(ValueError, match="general solvers"):
        solve_restricted(A, B, mc)


@pytest.mark.parametrize("bad, message", [
    (lambda A, B: (A[:, :3], B), "shape"),
    (lambda A, B: (A[:-1], B), "same number"),
    (lambda A, B: (np.where(np.arange(4)[None, :, None] == 0, np.nan, A), B), "not finite"),
    (lambda A, B: (A * np.where(np.arange(4) < 3, 2.0, 1.0)[:, None], B), "rotation block"),
])
def test_malformed_motions_are_named(bad, message):
    _, A, B = scene(35, "scara", n=5)
    with pytest.raises(InvalidInputError, match=message):
        motion_class(*bad(A, B))


# ------------------------------------------------------------------ refinement, covariance
@pytest.mark.parametrize("robot", ["scara", "gantry"])
@pytest.mark.parametrize("setup", SETUPS)
def test_refinement_keeps_exact_solutions_and_vanishing_covariance(robot, setup):
    X, A, B = scene(41, robot, setup, n=8)
    sol = solve_restricted(A, B, motion_class(A, B), setup=setup)
    est = restricted_maximum_likelihood(A, B, sol)
    assert isinstance(est, RestrictedEstimate)
    assert np.abs(est.X - sol.X).max() < 1e-9
    # Rounding-level residuals give rounding-level variances on the determined subspace.
    assert np.abs(est.subspace_covariance).max() < 1e-20


@pytest.mark.parametrize("robot, dim", [("scara", 5), ("gantry", 3)])
@pytest.mark.parametrize("setup", SETUPS)
def test_covariance_claims_no_finite_variance_along_a_null_direction(robot, dim, setup):
    _, A, B = scene(42, robot, setup, n=12, noise=(1e-3, 1e-3))
    sol = solve_restricted(A, B, motion_class(A, B), setup=setup)
    est = restricted_maximum_likelihood(A, B, sol)
    null = est.null_directions
    assert null.shape == (6 - dim, 6) and est.basis.shape == (6, dim)
    np.testing.assert_allclose(null @ est.basis, 0.0, atol=1e-12)
    for n in null:
        assert est.variance(n) == math.inf
        assert est.variance(n + 0.1 * est.basis[:, 0]) == math.inf
        # The information matrix sees nothing along it.
        assert np.abs(est.information @ n).max() < 1e-9 * np.abs(est.information).max()
    # Every coordinate of xi with a component along a null direction: infinite variance.
    touched = np.abs(null).max(axis=0) > 1e-9
    assert np.all(np.isposinf(np.diag(est.covariance)[touched]))
    assert np.all(np.isfinite(np.diag(est.covariance)[~touched]))
    assert np.all(np.isfinite(est.covariance[:3, :3]))         # rotation: determined
    # The determined subspace: finite, positive definite, as the diagonal-free variance says.
    assert np.all(np.isfinite(est.subspace_covariance))
    assert np.linalg.eigvalsh(est.subspace_covariance).min() > 0
    for k in range(dim):
        assert est.variance(est.basis[:, k]) == pytest.approx(est.subspace_covariance[k, k])


def test_refinement_keeps_the_undetermined_components():
    X, A, B = scene(43, "scara", n=12, noise=(1e-3, 1e-3))
    mc = motion_class(A, B)
    sol = solve_restricted(A, B, mc, X_prior=X)
    est = restricted_maximum_likelihood(A, B, sol)
    assert abs(mc.a @ est.X[:3, 3] - mc.a @ X[:3, 3]) < 1e-12
    X, A, B = scene(43, "gantry", n=12, noise=(1e-3, 1e-3))
    sol = solve_restricted(A, B, motion_class(A, B))
    est = restricted_maximum_likelihood(A, B, sol)
    np.testing.assert_array_equal(est.X[:3, 3], np.zeros(3))


def test_given_noise_levels_are_used_and_scale_the_covariance():
    _, A, B = scene(44, "scara", n=12, pairs="disjoint", noise=(1e-3, 1e-3))
    sol = solve_restricted(A, B, motion_class(A, B))
    one = restricted_maximum_likelihood(A, B, sol, rotation_noise=1e-3, translation_noise=1e-3)
    two = restricted_maximum_likelihood(A, B, sol, rotation_noise=2e-3, translation_noise=2e-3)
    assert one.noise == (1e-3, 1e-3)
    # Both levels doubled: the same weights up to a factor, four times the covariance.
    np.testing.assert_allclose(two.subspace_covariance, 4 * one.subspace_covariance, rtol=1e-6)


def test_covariance_follows_the_length_unit():
    # The same recording in metres and millimetres: translation rows x1000.
    _, A, B = scene(45, "scara", n=12, noise=(1e-3, 1e-3))
    A_mm, B_mm = A.copy(), B.copy()
    A_mm[:, :3, 3] *= 1000.0
    B_mm[:, :3, 3] *= 1000.0
    est_m = restricted_maximum_likelihood(A, B, solve_restricted(A, B, motion_class(A, B)))
    sol_mm = solve_restricted(A_mm, B_mm, motion_class(A_mm, B_mm))
    est_mm = restricted_maximum_likelihood(A_mm, B_mm, sol_mm)
    unit = np.array([1.0] * 3 + [1000.0] * 2)
    np.testing.assert_allclose(est_mm.subspace_covariance,
                               est_m.subspace_covariance * np.outer(unit, unit), rtol=1e-6)
    np.testing.assert_allclose(est_mm.X[:3, 3], 1000.0 * est_m.X[:3, 3], rtol=1e-9, atol=1e-9)


def _determined_error(est, X):
    """``p = basis^T xi`` of the error twist, ``est.X = X exp(xi)``."""
    return est.basis.T @ geo.se3_log(geo.se3_inverse(X) @ est.X)


def test_a_wobbling_axis_gives_no_wild_answer_along_it():
    # 0.1 deg wobble, 1 mrad / 1 mm camera noise, all pairs of 12 poses: a general solver's
    # along-axis translation swings by metres on such data (weak information); here it is
    # the prior's, and the determined components stay at the noise level (1 mrad per pose
    # over 66 motions: rotation errors of a few hundredths of a degree, translation across
    # the axis of about a millimetre).
    for seed in range(50, 60):
        X, A, B = scene(seed, "scara", n=12, noise=(1e-3, 1e-3), wobble_deg=0.1)
        mc = motion_class(A, B)
        assert mc.kind == "single_axis"
        sol = solve_restricted(A, B, mc, X_prior=X)
        est = restricted_maximum_likelihood(A, B, sol)
        d = est.X[:3, 3] - X[:3, 3]
        assert abs(mc.a @ d) < 1e-12
        assert math.degrees(rotation_error_rad(est.X[:3, :3], X[:3, :3])) < 0.3
        assert np.linalg.norm(d - mc.a * (mc.a @ d)) < 5e-3


# Seeds 10000-10199 were not used while writing the module (which was tried on seeds 0-199).
# With the noise levels estimated, the errors p of the d determined components over 200
# trials give mean p^T S^-1 p = d (1 + ~5 %: the levels come from ~40 residuals per block)
# when the model holds; the standard error of the mean is sqrt(2 d / 200), 4.5 % of d for
# d = 5 and 5.8 % for d = 3.  The camera-pose noise of these recordings also couples each
# motion's translation noise to its rotation noise through the target's distance, which the
# two isotropic levels average: measured +7 to +12 % on the development seeds.  The band
# [0.85, 1.25] d leaves 3 standard errors below and 2 above that; a covariance off by the
# factor 2 of a motion level taken for a pose level, or by a unit, fails it.
@pytest.mark.slow
@pytest.mark.parametrize("setup", SETUPS)
@pytest.mark.parametrize("robot, dim", [("scara", 5), ("gantry", 3)])
def test_errors_are_consistent_with_the_covariance(robot, dim, setup):
    d2 = []
    for seed in range(10000, 10200):
        # Disjoint pairs: independent motions, as the model assumes (motions sharing poses
        # have correlated errors and a too small covariance, see the function's notes).
        X, A, B = scene(seed, robot, setup, n=30, pairs="disjoint", noise=(1e-3, 1e-3))
        mc = motion_class(A, B)
        assert mc.kind == ("single_axis" if robot == "scara" else "translation_only")
        # The prior carries the true undetermined translation, so that the error twist lies in
        # the determined subspace (its undetermined part is the convention, not an error).
        sol = solve_restricted(A, B, mc, X_prior=X, setup=setup)
        est = restricted_maximum_likelihood(A, B, sol)
        assert est.basis.shape == (6, dim)
        p = _determined_error(est, X)
        d2.append(p @ np.linalg.solve(est.subspace_covariance, p))
    ratio = np.mean(d2) / dim
    assert 0.85 < ratio < 1.25, ratio


# ------------------------------------------------------------------ from the absolute poses
from axxb_cv.restricted_motions import (RestrictedCalibration, calibrate_restricted,  # noqa: E402
                                        restricted_cramer_rao_bound)

ROBOTS = {"scara": scara_poses, "gantry": gantry_poses}


def pose_scene(seed, robot="scara", setup="eye_in_hand", n=15, noise=(0.0, 0.0), **kw):
    """``(X, Y, G, C)``: true X and Y, gripper2base poses and (noisy) target2cam poses."""
    rng = np.random.default_rng(seed)
    G = ROBOTS[robot](rng, n, **kw)
    X, H, C = recording(rng, G, setup, *noise)
    rng = np.random.default_rng(seed)
    G0 = ROBOTS[robot](rng, n, **kw)
    _, H0, C0 = recording(rng, G0, setup)
    Y = H0[0] @ X @ C0[0]
    return X, Y, G, C


def twist_error(X_true, X_est):
    return geo.se3_log(geo.se3_inverse(X_true) @ X_est)


@pytest.mark.parametrize("setup", SETUPS)
@pytest.mark.parametrize("robot", ["scara", "gantry"])
@pytest.mark.parametrize("with_prior", [False, True])
@pytest.mark.parametrize("seed", [61, 62])
def test_calibration_from_poses_is_exact_on_noise_free_data(setup, robot, with_prior, seed):
    X, Y, G, C = pose_scene(seed, robot, setup)
    rng = np.random.default_rng(seed + 100)
    prior = geo.make_transform(Rotation.random(random_state=rng).as_matrix(), rng.uniform(-1, 1, 3))
    res = calibrate_restricted(G, C, setup=setup, X_prior=prior if with_prior else None)
    assert isinstance(res, RestrictedCalibration)
    assert res.kind == ("single_axis" if robot == "scara" else "translation_only")
    assert res.n_poses == len(G) and res.setup == setup
    assert rotation_error_rad(res.X[:3, :3], X[:3, :3]) < 1e-9
    d = res.X[:3, 3] - X[:3, 3]
    if robot == "scara":
        a = res.motion_class.a
        np.testing.assert_allclose(a, Z, atol=1e-12)
        assert np.linalg.norm(d - a * (a @ d)) < 1e-9                 # across the axis: exact
        assert abs(a @ res.X[:3, 3] - (a @ prior[:3, 3] if with_prior else 0.0)) < 1e-12
    else:
        np.testing.assert_allclose(res.X[:3, 3], prior[:3, 3] if with_prior else 0.0, atol=1e-12)
    # Y closes every loop H_i X C_i = Y with the completed X; one axis: moving X and Y along
    # their paired null directions keeps every loop closed.
    H = G if setup == "eye_in_hand" else geo.se3_inverse(G)
    assert np.abs(H @ res.X @ C - res.Y).max() < 1e-9
    if robot == "scara":
        for s in (-0.4, 0.3):
            Xm = res.X @ geo.se3_exp(s * res.null_directions[0])
            Ym = res.Y @ geo.se3_exp(s * res.null_directions_Y[0])
            assert np.abs(H @ Xm @ C - Ym).max() < 1e-9
    assert rotation_error_rad(res.Y[:3, :3], Y[:3, :3]) < 1e-9
    assert res.weak == [] and res.weak_std.shape == (0,)
    assert ("X_prior" in res.convention) == with_prior
    assert max(res.residual_rms) < 1e-9


@pytest.mark.parametrize("setup, frame, other", [("eye_in_hand", "gripper", "target2base"),
                                                 ("eye_to_hand", "base", "target2gripper")])
def test_calibration_names_what_is_undetermined_and_the_convention(setup, frame, other):
    _, _, G, C = pose_scene(63, "scara", setup, noise=(1e-3, 1e-3))
    res = calibrate_restricted(G, C, setup=setup)
    assert res.undetermined == [f"translation along the {frame}'s z axis (the robot's rotation "
                                f"axis), (0.00, 0.00, 1.00) in the {frame} frame"]
    assert "zero translation along the rotation axis" in res.convention
    assert f"Y ({other}) follows" in res.convention
    _, _, G, C = pose_scene(63, "gantry", setup, noise=(1e-3, 1e-3))
    res = calibrate_restricted(G, C, setup=setup)
    assert res.undetermined == ["translation of X (the robot only translates)"]
    assert "t_X = 0" in res.convention


@pytest.mark.parametrize("robot, dim", [("scara", 5), ("gantry", 3)])
@pytest.mark.parametrize("setup", SETUPS)
def test_calibration_covariance_is_infinite_exactly_along_the_null_directions(robot, dim, setup):
    _, _, G, C = pose_scene(64, robot, setup, n=20, noise=(1e-3, 1e-3))
    res = calibrate_restricted(G, C, setup=setup)
    k = 6 - dim
    assert res.null_directions.shape == (k, 6) and res.null_directions_Y.shape == (k, 6)
    assert res.basis.shape == (6, dim) and res.subspace_covariance.shape == (dim, dim)
    np.testing.assert_allclose(res.null_directions @ res.basis, 0.0, atol=1e-12)
    for n in res.null_directions:
        assert res.variance(n) == math.inf and res.std(n) == math.inf
        assert np.abs(res.information @ n).max() < 1e-9 * np.abs(res.information).max()
    for cov, null in ((res.covariance, res.null_directions), (res.covariance_Y, res.null_directions_Y)):
        touched = np.abs(null).max(axis=0) > 1e-9
        assert np.all(np.isposinf(np.diag(cov)[touched]))
        assert np.all(np.isfinite(np.diag(cov)[~touched]))
        assert np.all(np.isfinite(cov[:3, :3]))
    assert np.linalg.eigvalsh(res.subspace_covariance).min() > 0
    for j in range(dim):
        assert res.variance(res.basis[:, j]) == pytest.approx(res.subspace_covariance[j, j])
    # Rotation standard deviations at the noise level: 1 mrad per pose over 20 poses.
    assert 1e-4 < math.sqrt(res.subspace_covariance[0, 0]) < 2e-3


def test_calibration_uses_the_poses_not_the_pairs():
    # The pairs only classify and start; the fit is on the poses, so any pairs give its minimum.
    _, _, G, C = pose_scene(65, "scara", n=15, noise=(1e-3, 1e-3))
    full = calibrate_restricted(G, C)
    chain = calibrate_restricted(G, C, pairs="consecutive")
    assert np.abs(full.X - chain.X).max() < 1e-8
    np.testing.assert_allclose(chain.subspace_covariance, full.subspace_covariance, rtol=1e-6)
    assert len(chain.pairs) == 14 and len(full.pairs) == 105


def test_calibration_covariance_follows_units_and_given_noise():
    _, _, G, C = pose_scene(66, "scara", n=15, noise=(1e-3, 1e-3))
    m = calibrate_restricted(G, C, rotation_noise=1e-3, translation_noise=1e-3)
    assert m.noise == (1e-3, 1e-3)
    G_mm, C_mm = G.copy(), C.copy()
    G_mm[:, :3, 3] *= 1000.0
    C_mm[:, :3, 3] *= 1000.0
    mm = calibrate_restricted(G_mm, C_mm, rotation_noise=1e-3, translation_noise=1.0)
    unit = np.array([1.0] * 3 + [1000.0] * 2)
    np.testing.assert_allclose(mm.subspace_covariance, m.subspace_covariance * np.outer(unit, unit),
                               rtol=1e-6)
    np.testing.assert_allclose(mm.X[:3, 3], 1000.0 * m.X[:3, 3], rtol=1e-8, atol=1e-8)
    est = calibrate_restricted(G, C)                    # levels estimated: near the truth
    assert 0.6e-3 < est.noise[0] < 1.5e-3 and 0.6e-3 < est.noise[1] < 1.5e-3


@pytest.mark.parametrize("robot", ["scara", "gantry"])
@pytest.mark.parametrize("setup", SETUPS)
def test_cramer_rao_bound_is_the_information_of_the_fit(robot, setup):
    # On exact data with the true levels given, the fit ends at the truth, where its
    # covariance is the bound.
    X, Y, G, C = pose_scene(67, robot, setup, n=12)
    res = calibrate_restricted(G, C, setup=setup, X_prior=X, rotation_noise=1e-3,
                               translation_noise=1e-3)
    basis, bound = restricted_cramer_rao_bound(G, X, Y, setup=setup,
                                               axis=Z if robot == "scara" else None,
                                               rotation_noise=1e-3, translation_noise=1e-3)
    np.testing.assert_allclose(basis, res.basis, atol=1e-9)
    np.testing.assert_allclose(bound, res.subspace_covariance, rtol=1e-6, atol=1e-18)


def test_calibration_refuses_general_motions_and_bad_input():
    rng = np.random.default_rng(68)
    G = general_poses(rng, 10)
    _, _, C = recording(rng, G)
    with pytest.raises(InvalidInputError, match="calibrate_hand_eye"):
        calibrate_restricted(G, C)
    with pytest.raises(InvalidInputError, match="same number"):
        calibrate_restricted(G, C[:-1])
    with pytest.raises(DegenerateMotionError, match="at least 3"):
        calibrate_restricted(G[:2], C[:2])
    with pytest.raises(InvalidInputError, match="setup"):
        calibrate_restricted(G, C, setup="eye_on_hand")
    with pytest.raises(InvalidInputError, match="rotation_noise"):
        calibrate_restricted(G, C, rotation_noise=-1.0)


@pytest.mark.parametrize("setup", SETUPS)
def test_a_wobbling_axis_is_reported_weak_with_its_standard_deviation(setup):
    # A SCARA axis that wobbles by 0.1 deg: classed single-axis, so the translation along the
    # axis is held at the prior (no wild answer), and the result says how weakly the poses
    # determine it: at 1 mm camera noise over 20 poses, a standard deviation of a decimetre
    # or so (a general fit's answer along the axis is off by that much).
    for seed in range(70, 75):
        X, _, G, C = pose_scene(seed, "scara", setup, n=20, noise=(1e-3, 1e-3), wobble_deg=0.1)
        res = calibrate_restricted(G, C, setup=setup, X_prior=X)
        assert res.kind == "single_axis"
        a = res.motion_class.a
        d = res.X[:3, 3] - X[:3, 3]
        assert abs(a @ d) < 1e-12
        assert np.linalg.norm(d) < 5e-3
        assert rotation_error_rad(res.X[:3, :3], X[:3, :3]) < 5e-3
        assert len(res.weak) == 1 and res.weak_std.shape == (1,)
        assert 0.02 < res.weak_std[0] < 2.0
        assert "only weakly determined" in res.weak[0] and "standard deviation" in res.weak[0]
        assert "rotation axis" in res.weak[0] and "X_prior" in res.weak[0]
        np.testing.assert_allclose(np.abs(res.weak_directions[0]), np.abs(res.null_directions[0]),
                                   atol=1e-9)
        # The exact robot (no wobble) has none.
    X, _, G, C = pose_scene(70, "scara", setup, n=20, noise=(1e-3, 1e-3))
    assert calibrate_restricted(G, C, setup=setup).weak == []


# Seeds 20000-20199 were not used while writing calibrate_restricted (developed on seeds 0-199
# and 200-259).  For an efficient estimator the errors p of the d determined components have
# E[p^T CRB^-1 p] = d, whatever the geometry of each recording; the standard error of the mean
# over 200 recordings is sqrt(2 d / 200): 4.5 % of d for d = 5, 5.8 % for d = 3.  Measured on
# the development seeds (20 poses, levels estimated): 0.97-1.10.  The band [0.85, 1.2] leaves
# about 3 standard errors on either side of 1; the motion-based refinement on all pairs of
# the same poses reaches 1.2-1.3 for a gantry, and its own covariance claims several times too
# little.  The fit's own covariance is tested the same way.
@pytest.mark.slow
@pytest.mark.parametrize("setup", SETUPS)
@pytest.mark.parametrize("robot, dim", [("scara", 5), ("gantry", 3)])
def test_calibration_from_poses_reaches_the_cramer_rao_bound(robot, dim, setup):
    to_bound, to_own = [], []
    for seed in range(20000, 20200):
        X, Y, G, C = pose_scene(seed, robot, setup, n=20, noise=(1e-3, 1e-3))
        res = calibrate_restricted(G, C, setup=setup, X_prior=X)
        basis, bound = restricted_cramer_rao_bound(G, X, Y, setup=setup,
                                                   axis=Z if robot == "scara" else None,
                                                   rotation_noise=1e-3, translation_noise=1e-3)
        p = basis.T @ twist_error(X, res.X)
        to_bound.append(p @ np.linalg.solve(bound, p))
        q = res.basis.T @ twist_error(X, res.X)
        to_own.append(q @ np.linalg.solve(res.subspace_covariance, q))
    assert 0.85 < np.mean(to_bound) / dim < 1.2, np.mean(to_bound) / dim
    assert 0.85 < np.mean(to_own) / dim < 1.25, np.mean(to_own) / dim


# ------------------------------------------------------------------ robot-world A_i X = Z B_i
from axxb_cv.restricted_motions import (RestrictedRobotWorld,  # noqa: E402
                                        calibrate_restricted_robot_world)


def robot_world_scene(seed, robot, noise=(0.0, 0.0), n=15):
    """``(X, Z, A, B)``: base2world, gripper2cam, world2cam and base2gripper poses.

    ``A_i X = Z B_i`` is the eye-in-hand loop ``G_i inv(Z) A_i = inv(X)`` with
    ``G_i = inv(B_i)``: the hand-eye scene read the robot-world way.
    """
    X_he, Y_he, G, C = pose_scene(seed, robot, "eye_in_hand", n=n, noise=noise)
    return geo.se3_inverse(Y_he), geo.se3_inverse(X_he), C, geo.se3_inverse(G)


@pytest.mark.parametrize("robot", ["scara", "gantry"])
@pytest.mark.parametrize("with_prior", [False, True])
def test_robot_world_noise_free_is_exact(robot, with_prior):
    X, Z, A, B = robot_world_scene(81, robot)
    rw = calibrate_restricted_robot_world(A, B, Z_prior=Z if with_prior else None)
    assert isinstance(rw, RestrictedRobotWorld)
    assert rw.kind == ("single_axis" if robot == "scara" else "translation_only")
    # Every pose equation holds with the completed X and Z.
    assert np.abs(A @ rw.X - rw.Z @ B).max() < 1e-9
    assert rotation_error_rad(rw.Z[:3, :3], Z[:3, :3]) < 1e-9
    assert rotation_error_rad(rw.X[:3, :3], X[:3, :3]) < 1e-9
    if with_prior:
        assert np.abs(rw.Z - Z).max() < 1e-9 and np.abs(rw.X - X).max() < 1e-9
    assert ("taken from Z_prior" in rw.convention) == with_prior
    # One axis: moving Z and X together along their null directions keeps every equation.
    if robot == "scara":
        for s in (-0.4, 0.3):
            Zm = rw.Z @ geo.se3_exp(s * rw.null_directions_Z[0])
            Xm = rw.X @ geo.se3_exp(s * rw.null_directions_X[0])
            assert np.abs(A @ Xm - Zm @ B).max() < 1e-9
            assert np.abs(A @ Xm - rw.Z @ B).max() > 0.1 * abs(s)


@pytest.mark.parametrize("robot, dim", [("scara", 5), ("gantry", 3)])
def test_robot_world_covariance_is_the_hand_eye_one_mapped(robot, dim):
    X, Z, A, B = robot_world_scene(82, robot, noise=(1e-3, 1e-3), n=20)
    rw = calibrate_restricted_robot_world(A, B)
    he = rw.hand_eye
    assert np.abs(rw.Z - geo.se3_inverse(he.X)).max() < 1e-12
    for cov, null in ((rw.covariance_Z, rw.null_directions_Z), (rw.covariance_X, rw.null_directions_X)):
        assert null.shape == (6 - dim, 6)
        touched = np.abs(null).max(axis=0) > 1e-9
        assert np.all(np.isposinf(np.diag(cov)[touched]))
        assert np.all(np.isfinite(np.diag(cov)[~touched]))
    # The rotation of Z = inv(X_he): omega_Z = -R_Xhe omega_Xhe.
    R = he.X[:3, :3]
    S_he = he.basis @ he.subspace_covariance @ he.basis.T
    np.testing.assert_allclose(rw.covariance_Z[:3, :3], R @ S_he[:3, :3] @ R.T, rtol=1e-9, atol=1e-20)
    if robot == "scara":
        assert "the camera's offset from the gripper" in rw.undetermined[0]
        assert "gripper's z axis" in rw.undetermined[0]
        assert "base's offset from the world" in rw.undetermined[1]


def test_robot_world_refuses_general_motions():
    rng = np.random.default_rng(83)
    G = general_poses(rng, 10)
    _, _, C = recording(rng, G)
    with pytest.raises(InvalidInputError, match="calibrate_hand_eye"):
        calibrate_restricted_robot_world(C, geo.se3_inverse(G))


def test_long_recordings_classify_on_a_bounded_number_of_pairs():
    # 80 poses have 3,160 pairs i < j: the classifying motions are the 79 consecutive pairs and
    # 2,048 sampled ones; the fit still uses every pose once and stays exact.
    X, _, G, C = pose_scene(84, "scara", n=80)
    res = calibrate_restricted(G, C, X_prior=X)
    assert len(res.pairs) == 79 + 2048
    assert np.abs(res.X - X).max() < 1e-9
