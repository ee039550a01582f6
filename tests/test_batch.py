"""The batch method (Ackerman & Chirikjian; review section 3.8): X without correspondence.

Data follow the paper's experiment (its section 3): a true X, small motions ``B_i`` about a
mean with an anisotropic spread (so that the rotation covariance has distinct eigenvalues,
which the method needs), and ``A_i = X B_i X^-1``.  For such conjugate sets both batch
equations (review eqs. 54-55) hold exactly, so the method is exact on noise-free data
whatever the order of the sets.
"""
from __future__ import annotations

import numpy as np
import pytest

import axxb_cv
from axxb_cv import DegenerateMotionError, geometry as geo
from axxb_cv.solvers._batch import _mean_and_covariance, solve_batch
from axxb_cv.synthetic import pure_translation_scene

from axxb_testing import assert_transform_close, transform_errors

# Rotation spread (rad) about three random orthogonal axes: distinct, so the eigenvalues
# of the rotation covariance are about 1 : 4 : 16 apart.
ROTATION_STD = np.array([0.05, 0.1, 0.2])
TRANSLATION_STD = np.array([0.01, 0.02, 0.03])  # metres

# Exactness on noise-free data: every step is closed form except the mean iteration, which
# stops at a 1e-12 step; rounding in the logs of ~100 motions stays near 1e-13.
EXACT_DEG = 1e-6
EXACT_REL_T = 1e-6


def _random_rotation(rng):
    q = rng.normal(size=4)
    return geo.matrix_from_quat(q / np.linalg.norm(q))


def _motion_sets(n, rng):
    """The paper's data: ``B_i = M exp(xi_i)``, ``A_i = X B_i X^-1``; returns A, B, X."""
    X = geo.make_transform(_random_rotation(rng), rng.normal(0.0, 0.1, 3))
    M = geo.se3_exp(np.concatenate([rng.normal(0.0, 0.4, 3), rng.normal(0.0, 0.05, 3)]))
    U = _random_rotation(rng)
    omega = rng.normal(size=(n, 3)) * ROTATION_STD @ U.T
    # Translations partly correlated with the rotations: a non-zero block 2 of the covariance.
    v = rng.normal(size=(n, 3)) * TRANSLATION_STD + omega @ rng.normal(0.0, 0.05, (3, 3))
    B = M @ geo.se3_exp(np.concatenate([omega, v], axis=1))
    A = X @ B @ geo.se3_inverse(X)
    return A, B, X


def _derangement(n, rng):
    """A permutation moving every index: 100% of the correspondences scrambled."""
    order = rng.permutation(n)
    p = np.empty(n, dtype=int)
    p[order] = np.roll(order, 1)
    return p


def _poses(A, X, rng):
    """Eye-in-hand poses whose consecutive motions are ``A_i`` and ``B_i = X^-1 A_i X``.

    ``A_i = inv(G_{i+1}) G_i`` gives ``G_{i+1} = G_i inv(A_i)``; ``C_i = inv(X) inv(G_i) Y``
    makes ``G_i X C_i = Y`` (target2base) for every pose.
    """
    G = np.empty((len(A) + 1, 4, 4))
    G[0] = geo.make_transform(_random_rotation(rng), rng.normal(0.0, 0.3, 3))
    for i, a in enumerate(geo.se3_inverse(A)):  # a chain: each pose from the previous one
        G[i + 1] = G[i] @ a
    Y = geo.make_transform(_random_rotation(rng), rng.normal(0.0, 0.5, 3))
    C = geo.se3_inverse(X) @ geo.se3_inverse(G) @ Y
    return G, C


def _symmetric_set(spreads, rng):
    """Six motions ``M exp(+-xi_k)``, ``xi_k = [s_k e_k, v_k]``: mean exactly M (eq. 9).

    The rotation covariance is ``diag(s_k^2) / 3``; equal ``s_k`` repeat its eigenvalues.
    """
    M = geo.se3_exp(np.concatenate([rng.normal(0.0, 0.4, 3), rng.normal(0.0, 0.05, 3)]))
    xi = np.concatenate([np.diag(spreads), rng.normal(0.0, 0.02, (3, 3))], axis=1)
    return M, M @ geo.se3_exp(np.concatenate([xi, -xi]))


# ----------------------------------------------------------------- the steps
def test_mean_satisfies_its_definition_and_covariance_is_conjugated():
    rng = np.random.default_rng(1)
    A, B, X = _motion_sets(50, rng)
    M_A, S_A, _ = _mean_and_covariance(A, 100, 1e-12, "A")
    M_B, S_B, _ = _mean_and_covariance(B, 100, 1e-12, "B")
    # eq. (9): sum_i log(M^-1 A_i) = 0 at the mean (to the 1e-12 stopping step).
    assert np.linalg.norm(geo.se3_log(geo.se3_inverse(M_A) @ A).mean(axis=0)) < 1e-12
    # eqs. (54)-(55) hold exactly for conjugate sets, not only to first order.
    np.testing.assert_allclose(M_A, X @ M_B @ geo.se3_inverse(X), atol=1e-12)
    Ad = geo.se3_adjoint(X)
    np.testing.assert_allclose(S_A, Ad @ S_B @ Ad.T, atol=1e-13)


def test_mean_of_a_symmetric_set_is_its_centre():
    M, B = _symmetric_set([0.1, 0.15, 0.2], np.random.default_rng(2))
    M_B, S_B, iterations = _mean_and_covariance(B, 100, 1e-12, "B")
    np.testing.assert_allclose(M_B, M, atol=1e-12)
    np.testing.assert_allclose(np.diag(S_B[:3, :3]), np.array([0.1, 0.15, 0.2]) ** 2 / 3, rtol=1e-10)
    assert 1 <= iterations <= 10


# ----------------------------------------------------------------- exact recovery
@pytest.mark.parametrize("seed", [0, 1, 2, 3])
@pytest.mark.parametrize("n", [10, 200])
def test_noise_free_sets_give_exact_X(n, seed):
    A, B, X = _motion_sets(n, np.random.default_rng(seed))
    assert_transform_close(axxb_cv.solve_axxb(A, B, method="batch"), X, rot_deg=EXACT_DEG,
                           rel_trans=EXACT_REL_T)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_fully_scrambled_correspondences_exact_where_andreff_fails(seed):
    rng = np.random.default_rng(seed)
    A, B, X = _motion_sets(100, rng)
    B_scrambled = B[_derangement(len(B), rng)]
    assert_transform_close(axxb_cv.solve_axxb(A, B_scrambled, method="batch"), X,
                           rot_deg=EXACT_DEG, rel_trans=EXACT_REL_T)
    # The same pairs with their correspondence: Andreff's Kronecker form is exact ...
    assert_transform_close(axxb_cv.solve_axxb(A, B, method="andreff"), X, rot_deg=EXACT_DEG)
    # ... and far off once every pair is wrong (or it gives up: a reflection, say).
    try:
        andreff_rot = transform_errors(axxb_cv.solve_axxb(A, B_scrambled, method="andreff"), X)[0]
    except DegenerateMotionError:
        andreff_rot = np.inf
    assert andreff_rot > 10.0


def test_extras_report_eigenvalues_candidates_and_iterations():
    rng = np.random.default_rng(4)
    A, B, X = _motion_sets(80, rng)
    R, t, extras = solve_batch(A, B)
    # Conjugate sets: the rotation blocks are similar matrices (review eq. 63).
    np.testing.assert_allclose(extras["eigenvalues_A"], extras["eigenvalues_B"], rtol=1e-10)
    assert np.all(np.diff(extras["eigenvalues_A"]) > 0)
    errors = np.sort(extras["candidates"])
    assert errors.shape == (4,)
    # One candidate satisfies both batch equations; the three sign flips are rotations by
    # pi about an eigenvector axis, which break them by O(1).
    assert errors[0] < 1e-12 and errors[1] > 0.1
    assert extras["candidates"][extras["candidate"]] == errors[0]
    assert all(2 <= k <= 20 for k in extras["iterations"])


# ----------------------------------------------------------------- no correspondence
@pytest.mark.parametrize("case", ["permute A", "permute B", "permute both", "B shorter",
                                  "A shorter"])
def test_answer_does_not_depend_on_order(case):
    rng = np.random.default_rng(5)
    A, B, _ = _motion_sets(60, rng)
    if case == "B shorter":
        B = B[:45]
    elif case == "A shorter":
        A = A[10:]
    X0 = axxb_cv.solve_axxb(A, B, method="batch")
    pA = rng.permutation(len(A)) if case != "permute B" else np.arange(len(A))
    pB = rng.permutation(len(B)) if case != "permute A" else np.arange(len(B))
    X1 = axxb_cv.solve_axxb(A[pA], B[pB], method="batch")
    # Only the summation order changes: rounding-level differences.
    np.testing.assert_allclose(X1, X0, atol=1e-9)


def test_sets_of_different_lengths_with_the_same_distribution_are_exact():
    # B holds every motion twice and A three times (k = 2m vs 3m, scrambled): the empirical
    # distributions, and so the means and covariances, are those of the single sets.
    rng = np.random.default_rng(6)
    A, B, X = _motion_sets(40, rng)
    A3 = np.concatenate([A, A, A])[rng.permutation(120)]
    B2 = np.concatenate([B, B])[rng.permutation(80)]
    assert_transform_close(axxb_cv.solve_axxb(A3, B2, method="batch"), X, rot_deg=EXACT_DEG,
                           rel_trans=EXACT_REL_T)


@pytest.mark.parametrize("seed", [1000, 1001, 1002])
def test_dropping_motions_of_one_set_costs_only_sampling_error(seed):
    # With 20 of 200 B motions missing the sets are no longer conjugate: the error is the
    # sampling error of the covariance (about 1 deg here), far from the tens of degrees of a
    # wrong eigenvector sign.  Bounds set on seeds 0-2 (measured 0.7-2.0 deg, relative
    # translation 0.02-0.10); run on the held-out seeds 1000-1002 (measured 0.5-0.8 deg,
    # 0.01-0.06).
    rng = np.random.default_rng(seed)
    A, B, X = _motion_sets(200, rng)
    B_kept = B[rng.permutation(200)[:180]]
    assert_transform_close(axxb_cv.solve_axxb(A, B_kept, method="batch"), X, rot_deg=5.0,
                           rel_trans=0.5)


def test_units_scale_the_translation_only():
    rng = np.random.default_rng(7)
    A, B, _ = _motion_sets(50, rng)
    X_m = axxb_cv.solve_axxb(A, B, method="batch")
    A_mm, B_mm = A.copy(), B.copy()
    A_mm[:, :3, 3] *= 1000.0
    B_mm[:, :3, 3] *= 1000.0
    X_mm = axxb_cv.solve_axxb(A_mm, B_mm, method="batch")
    np.testing.assert_allclose(X_mm[:3, :3], X_m[:3, :3], atol=1e-12)
    np.testing.assert_allclose(X_mm[:3, 3], 1000.0 * X_m[:3, 3], rtol=1e-10)


# ----------------------------------------------------------------- entry points
@pytest.mark.parametrize("seed", [0, 1])
def test_three_entry_points_on_poses(seed):
    rng = np.random.default_rng(seed)
    A, _, X = _motion_sets(60, rng)
    G, C = _poses(A, X, rng)
    result = axxb_cv.calibrate_hand_eye(G, C, method="batch", pairs="consecutive")
    assert_transform_close(result.X, X, rot_deg=EXACT_DEG, rel_trans=EXACT_REL_T)
    assert result.rms_rotation_deg < 1e-9
    assert set(result.extras) >= {"eigenvalues_A", "eigenvalues_B", "candidates", "iterations"}
    R, t = axxb_cv.calibrateHandEye(G[:, :3, :3], G[:, :3, 3], C[:, :3, :3], C[:, :3, 3],
                                    method=axxb_cv.CALIB_HAND_EYE_BATCH)
    np.testing.assert_allclose(geo.make_transform(R, t.ravel()), result.X, atol=1e-9)
    assert t.shape == (3, 1)
    R2, _ = axxb_cv.calibrateHandEye(G[:, :3, :3], G[:, :3, 3], C[:, :3, :3], C[:, :3, 3],
                                     method="batch")
    np.testing.assert_allclose(R2, R, atol=0)
    # The camera stream alone, as the façade would form it, in another order: same X.
    B = C[1:] @ geo.se3_inverse(C[:-1])
    X_sets = axxb_cv.solve_axxb(A[::-1], B[rng.permutation(len(B))], method="batch")
    np.testing.assert_allclose(X_sets, result.X, atol=1e-9)


def test_all_pairs_are_conjugate_sets_too():
    # All pairs i < j spread far beyond the "clustered" regime (slow mean iteration), but the
    # sets are still exactly conjugate, so both batch equations still hold.
    rng = np.random.default_rng(0)
    A, _, X = _motion_sets(30, rng)
    G, C = _poses(A, X, rng)
    result = axxb_cv.calibrate_hand_eye(G, C, method="batch", pairs="all")
    assert_transform_close(result.X, X, rot_deg=EXACT_DEG, rel_trans=EXACT_REL_T)
    assert result.extras["iterations"][0] > 10


# ----------------------------------------------------------------- degenerate data
@pytest.mark.parametrize("spreads, repeated", [
    ([0.1, 0.1, 0.2], True),           # exactly repeated pair
    ([0.15, 0.15, 0.15], True),        # isotropic: any rotation fits eq. (64)
    ([0.1, 0.1 * (1 + 1e-6), 0.2], True),  # relative gap 5e-7, below the default 1e-3
    ([0.1, 0.13, 0.2], False),         # relative gap 0.17: determined, and exact
])
def test_repeated_rotation_eigenvalues_raise(spreads, repeated):
    rng = np.random.default_rng(8)
    _, B = _symmetric_set(spreads, rng)
    X = geo.make_transform(_random_rotation(rng), rng.normal(0.0, 0.1, 3))
    A = X @ B @ geo.se3_inverse(X)
    if repeated:
        with pytest.raises(DegenerateMotionError, match=r"repeated eigenvalues \[.*\] rad\^2"):
            axxb_cv.solve_axxb(A, B, method="batch")
    else:
        assert_transform_close(axxb_cv.solve_axxb(A, B, method="batch"), X, rot_deg=EXACT_DEG,
                               rel_trans=EXACT_REL_T)


def test_gap_tolerance_is_an_option():
    rng = np.random.default_rng(9)
    _, B = _symmetric_set([0.1, 0.13, 0.2], rng)  # relative gap (0.13^2 - 0.1^2) / 0.2^2 = 0.17
    with pytest.raises(DegenerateMotionError, match="eigenvalue_gap=0.2"):
        axxb_cv.solve_axxb(B, B, method="batch", eigenvalue_gap=0.2)


def test_pure_translations_raise():
    rng = np.random.default_rng(10)
    B = geo.make_transform(np.eye(3), rng.normal(0.0, 0.05, (30, 3)))
    with pytest.raises(DegenerateMotionError, match="do not vary about their mean"):
        axxb_cv.solve_axxb(B, B, method="batch")
    scene = pure_translation_scene(10, random_state=10)
    with pytest.raises(DegenerateMotionError):
        axxb_cv.calibrateHandEye(*scene.cv2_args(), method=axxb_cv.CALIB_HAND_EYE_BATCH)


def test_rotations_about_one_axis_raise():
    # Parallel rotation axes: the rotation covariance has rank one, a repeated zero eigenvalue.
    rng = np.random.default_rng(11)
    axis = np.array([0.0, 0.6, 0.8])
    R = geo.so3_exp(rng.normal(0.3, 0.2, (30, 1)) * axis)
    B = geo.make_transform(R, rng.normal(0.0, 0.05, (30, 3)))
    with pytest.raises(DegenerateMotionError, match="repeated eigenvalues"):
        axxb_cv.solve_axxb(B, B, method="batch")


def test_unconverged_mean_raises():
    A, B, _ = _motion_sets(30, np.random.default_rng(12))
    with pytest.raises(DegenerateMotionError, match="did not converge in 1 iterations"):
        axxb_cv.solve_axxb(A, B, method="batch", max_iterations=1)
