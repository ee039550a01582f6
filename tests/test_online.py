"""Online estimators (OnlineHandEye) and the batch gradient solver (review sec. 3.5, 3.7)."""
from __future__ import annotations

import numpy as np
import pytest

import axxb_cv
from axxb_cv import geometry as geo
from axxb_cv.errors import DegenerateMotionError, InvalidInputError
from axxb_cv.online import OnlineHandEye
from axxb_cv.solvers.descent import (
    TETRAHEDRAL_STARTS,
    MotionMoments,
    _cost_gradient,
    descend,
)
from axxb_cv.solvers.gradient import solve_gradient
from axxb_cv.synthetic import parallel_axis_scene, pure_translation_scene, random_scene

# The accuracy for the iterative gradient method on noise-free data.
GRAD_DEG, GRAD_REL_T = 1e-4, 1e-4


def _motions(scene, pairs="all"):
    """Explicit motions A_ij = inv(G_j) G_i, B_ij = C_j inv(C_i) (eye-in-hand scenes)."""
    n = scene.n_poses
    if pairs == "all":
        i, j = np.triu_indices(n, k=1)
    else:
        i = np.arange(n - 1)
        j = i + 1
    G, C = scene.T_gripper2base, scene.T_target2cam
    return geo.se3_inverse(G[j]) @ G[i], C[j] @ geo.se3_inverse(C[i])


def _errors(X, X_true):
    """Rotation error (deg) and translation error relative to |t_true|."""
    rot = float(geo.rotation_distance_deg(X[:3, :3], X_true[:3, :3]))
    rel = float(np.linalg.norm(X[:3, 3] - X_true[:3, 3]) / np.linalg.norm(X_true[:3, 3]))
    return rot, rel


def _rough_start(X_true, angle_deg, offset, seed):
    """X_true turned by `angle_deg` about a random axis and shifted by `offset` (metres)."""
    rng = np.random.default_rng(seed)
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    shift = rng.normal(size=3)
    shift *= offset / np.linalg.norm(shift)
    return geo.make_transform(X_true[:3, :3] @ geo.so3_exp(np.radians(angle_deg) * axis),
                              X_true[:3, 3] + shift)


def _kronecker_least_squares(A, B):
    """Review eq. 29 stacked for all motions and solved by lstsq, written independently.

    Column-stacking vec; lengths divided by the RMS motion translation as the library does.
    """
    tA, tB = A[:, :3, 3], B[:, :3, 3]
    L = np.sqrt((np.sum(tA ** 2) + np.sum(tB ** 2)) / (2 * len(A)))
    rows, rhs = [], []
    for a, b in zip(A, B):
        C = np.zeros((12, 12))
        C[:9, :9] = np.eye(9) - np.kron(b[:3, :3], a[:3, :3])
        C[9:, :9] = np.kron(b[:3, 3][None, :] / L, np.eye(3))
        C[9:, 9:] = np.eye(3) - a[:3, :3]
        rows.append(C)
        rhs.append(np.concatenate([np.zeros(9), a[:3, 3] / L]))
    x = np.linalg.lstsq(np.vstack(rows), np.concatenate(rhs), rcond=None)[0]
    R = geo.project_to_so3(x[:9].reshape(3, 3).T)
    return geo.make_transform(R, x[9:] * L)


# ------------------------------------------------------------------ the analytic gradient
def test_right_invariant_gradient_matches_finite_differences():
    # eq. 43 component k is d/ds C(X exp(s E_k)) at s = 0; central differences with s = 1e-6
    # are exact to ~1e-10 for this quadratic-in-entries cost.
    scene = random_scene(6, rotation_noise=3e-3, translation_noise=3e-3, random_state=11)
    A, B = _motions(scene)
    Q, q, c = MotionMoments.from_motions(A, B).quadratic(0.2)
    X = _rough_start(scene.X_true, 40.0, 0.05, seed=0)
    X[:3, 3] /= 0.2

    def cost(Y):
        x = _cost_gradient(Q, q, Y)[0]
        return x @ Q @ x - 2 * q @ x + c

    g = _cost_gradient(Q, q, X)[2]
    h = 1e-6
    fd = np.array([(cost(X @ geo.se3_exp(h * e)) - cost(X @ geo.se3_exp(-h * e))) / (2 * h)
                   for e in np.eye(6)])
    np.testing.assert_allclose(g, fd, rtol=1e-6, atol=1e-8)


def test_moments_give_the_frobenius_cost():
    # x^T Q x - 2 q^T x + c is the mean of ||A X - X B||_F^2 in units of L (review eq. 46).
    scene = random_scene(7, rotation_noise=5e-3, translation_noise=5e-3, random_state=2)
    A, B = _motions(scene)
    L = 0.3
    X = _rough_start(scene.X_true, 25.0, 0.02, seed=1)
    An, Bn, Xn = A.copy(), B.copy(), X.copy()
    An[:, :3, 3] /= L
    Bn[:, :3, 3] /= L
    Xn[:3, 3] /= L
    direct = np.mean(np.sum((An @ Xn - Xn @ Bn) ** 2, axis=(1, 2)))
    Q, q, c = MotionMoments.from_motions(A, B).quadratic(L)
    x = _cost_gradient(Q, q, Xn)[0]
    assert x @ Q @ x - 2 * q @ x + c == pytest.approx(direct, rel=1e-12)


def test_tetrahedral_starts_cover_SO3_within_90_degrees():
    # The reason for twelve starts: every rotation is within 90 deg of one of them.
    R = geo.so3_exp(np.random.default_rng(0).normal(size=(20000, 3)) * 2.0)
    d = geo.rotation_distance_deg(R[:, None], TETRAHEDRAL_STARTS[None, :, :3, :3]).min(axis=1)
    assert d.max() <= 90.0 + 1e-9
    assert d.max() > 80.0  # the bound is nearly attained: fewer starts would not do


# ------------------------------------------------------------------ online gradient
@pytest.mark.parametrize("angle_deg", [30.0, 45.0, 60.0])
@pytest.mark.parametrize("seed", [0, 1])
def test_online_gradient_converges_from_rough_start(angle_deg, seed):
    scene = random_scene(8, random_state=seed)
    A, B = _motions(scene)
    X0 = _rough_start(scene.X_true, angle_deg, 0.05, seed=seed + 10)  # 5 cm off
    est = OnlineHandEye("gradient", X0=X0)
    np.testing.assert_array_equal(est.X, X0)        # the start, before any data
    est.update(A[:4], B[:4])                        # a batch ...
    first = _errors(est.X, scene.X_true)
    for a, b in zip(A[4:12], B[4:12]):              # ... then single motions
        est.update(a, b)
    rot, rel = _errors(est.X, scene.X_true)
    assert est.n_updates == 9 and est.n_motions == 12
    assert first[0] < angle_deg                     # the first update already descends
    assert rot < GRAD_DEG and rel < GRAD_REL_T
    assert est.gradient_norm <= 1e-10
    assert 0 < est.n_iterations <= 9 * 50


def test_online_gradient_without_X0_needs_informative_motions():
    scene = random_scene(8, random_state=4)
    A, B = _motions(scene)
    est = OnlineHandEye("gradient")
    with pytest.raises(DegenerateMotionError, match="no motions"):
        est.X
    est.update(A[0], B[0])                          # one motion: one rotation axis
    with pytest.raises(DegenerateMotionError, match="parallel"):
        est.X
    est.update(A[1:], B[1:])
    rot, rel = _errors(est.X, scene.X_true)
    assert rot < GRAD_DEG and rel < GRAD_REL_T


def test_online_gradient_is_cheap_per_update():
    # Sufficient statistics: a converged estimator's update is O(1) in the data seen.
    scene = random_scene(40, rotation_noise=1e-3, translation_noise=1e-3, random_state=5)
    A, B = _motions(scene)                          # 780 motions
    est = OnlineHandEye("gradient").update(A, B)
    X_batch = est.X
    for a, b in zip(A[:20], B[:20]):                # repeated data: the minimum stays put
        est.update(a, b)
    assert geo.rotation_distance_deg(est.X[:3, :3], X_batch[:3, :3]) < 0.01


# ------------------------------------------------------------------ Kalman
@pytest.mark.parametrize("batch", [1, 4, 45])
def test_kalman_noise_free_converges(batch):
    scene = random_scene(10, random_state=6)
    A, B = _motions(scene)
    est = OnlineHandEye("kalman")
    for s in range(0, len(A), batch):
        est.update(A[s:s + batch], B[s:s + batch])
    rot, rel = _errors(est.X, scene.X_true)
    # The vague prior (variance 1e4) biases the state by ~1 / (1e4 * information): ~1e-8.
    assert rot < 1e-6 and rel < 1e-6


def test_kalman_single_batch_is_the_kronecker_least_squares():
    scene = random_scene(10, rotation_noise=3e-3, translation_noise=3e-3, random_state=7)
    A, B = _motions(scene)
    X_ls = _kronecker_least_squares(A, B)
    X_kf = OnlineHandEye("kalman").update(A, B).X
    rot, rel = _errors(X_kf, X_ls)
    assert rot < 1e-6 and rel < 1e-6


def test_kalman_batches_equal_sequential_updates():
    # Information form of a batch == the same motions one by one (no process noise, fixed L).
    scene = random_scene(8, rotation_noise=3e-3, translation_noise=3e-3, random_state=8)
    A, B = _motions(scene)
    one = OnlineHandEye("kalman", length_scale=0.25).update(A, B)
    seq = OnlineHandEye("kalman", length_scale=0.25)
    for a, b in zip(A, B):
        seq.update(a, b)
    np.testing.assert_allclose(seq.X, one.X, atol=1e-9)
    np.testing.assert_allclose(seq.kf.P, one.kf.P, rtol=1e-6, atol=1e-12)


def test_kalman_noisy_accuracy_approaches_batch_kronecker():
    rows = []
    for seed in range(12):
        scene = random_scene(10, rotation_noise=2e-3, translation_noise=2e-3, random_state=seed)
        A, B = _motions(scene)
        est = OnlineHandEye("kalman")
        for s in range(0, len(A), 5):               # streamed, running length scale
            est.update(A[s:s + 5], B[s:s + 5])
        rows.append(_errors(est.X, scene.X_true)
                    + _errors(_kronecker_least_squares(A, B), scene.X_true)
                    + _errors(axxb_cv.solve_axxb(A, B, method="andreff"), scene.X_true))
    rms = np.sqrt(np.mean(np.square(rows), axis=0))
    # Streaming only changes the length unit of the early motions' translation rows, so the
    # filter stays within 10% of the batch least squares of eq. 29 (measured: 1-3%), and
    # within a factor 2 of the library's Andreff, which also re-weights the two row blocks.
    assert rms[0] < 1.1 * rms[2] and rms[1] < 1.1 * rms[3]
    assert rms[0] < 2.0 * rms[4] and rms[1] < 2.0 * rms[5]
    assert rms[0] < 1.0                             # degrees, at 2 mrad / 2 mm noise


def test_kalman_prior_and_process_noise():
    scene = random_scene(8, random_state=9)
    A, B = _motions(scene)
    X0 = _rough_start(scene.X_true, 20.0, 0.02, seed=3)
    est = OnlineHandEye("kalman", X0=X0, process_noise=1e-3)
    np.testing.assert_array_equal(est.X, X0)
    est.update(A[0], B[0])                          # one motion + the prior: defined
    assert _errors(est.X, scene.X_true)[0] < 20.0
    est.update(A[1:], B[1:])
    rot, rel = _errors(est.X, scene.X_true)
    assert rot < 1e-6 and rel < 1e-6


# ------------------------------------------------------------------ the three entry points
@pytest.mark.parametrize("setup", ["eye_in_hand", "eye_to_hand"])
def test_gradient_through_every_entry_point(setup):
    scene = random_scene(8, setup=setup, random_state=12)
    R, t = axxb_cv.calibrateHandEye(*scene.cv2_args(), method=axxb_cv.CALIB_HAND_EYE_GRADIENT)
    X_cv = geo.make_transform(R, t.ravel())
    res = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam,
                                     method="gradient", setup=setup)
    for X in (X_cv, res.X):
        rot, rel = _errors(X, scene.X_true)
        assert rot < GRAD_DEG and rel < GRAD_REL_T
    assert res.extras["converged"] is True and res.extras["iterations"] > 0
    assert res.extras["cost"] < 1e-12
    if setup == "eye_in_hand":
        A, B = _motions(scene)
        rot, rel = _errors(axxb_cv.solve_axxb(A, B, method="gradient"), scene.X_true)
        assert rot < GRAD_DEG and rel < GRAD_REL_T


@pytest.mark.parametrize("seed", [0, 3, 6, 13])
def test_default_start_finds_X_turned_far_from_identity(seed):
    # These seeds give X rotated by 140-180 deg from the identity.
    scene = random_scene(6, rotation_noise=3e-3, translation_noise=3e-3, random_state=seed)
    assert np.degrees(geo.rotation_angle(scene.R_true)) > 140
    A, B = _motions(scene)
    X = axxb_cv.solve_axxb(A, B, method="gradient")
    # Its distance from the eq. 29 least squares is the noise level, not a half turn.
    assert geo.rotation_distance_deg(X[:3, :3], _kronecker_least_squares(A, B)[:3, :3]) < 1.0


def test_cost_has_a_local_minimum_that_the_default_starts_avoid():
    # A start half a turn from X ends in a local minimum (found by search over seeds and
    # starts); the twelve default starts reach the global one.
    scene = random_scene(8, rotation_noise=5e-3, translation_noise=5e-3, random_state=1)
    A, B = _motions(scene)
    X0 = _rough_start(scene.X_true, 180.0, 0.0, seed=0)
    stuck = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam,
                                       method="gradient", pairs="all", X0=X0)
    best = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam,
                                      method="gradient")
    assert _errors(stuck.X, scene.X_true)[0] > 170.0
    assert _errors(best.X, scene.X_true)[0] < 1.0
    assert stuck.extras["cost"] > 100 * best.extras["cost"]  # measured: 42 vs 0.033


def test_solve_gradient_reports_its_cost_and_accepts_X0():
    scene = random_scene(8, rotation_noise=2e-3, translation_noise=2e-3, random_state=14)
    A, B = _motions(scene)
    L = np.sqrt((np.sum(A[:, :3, 3] ** 2) + np.sum(B[:, :3, 3] ** 2)) / (2 * len(A)))
    An, Bn = A.copy(), B.copy()
    An[:, :3, 3] /= L
    Bn[:, :3, 3] /= L
    R, t, extras = solve_gradient(An, Bn)
    X = geo.make_transform(R, t)
    assert extras["cost"] == pytest.approx(np.sum((An @ X - X @ Bn) ** 2), rel=1e-9)
    X0 = _rough_start(scene.X_true, 50.0, 0.05, seed=4)
    R1, t1, extras1 = solve_gradient(An, Bn, X0=X0, length_scale=L)
    assert geo.rotation_distance_deg(R1, R) < 1e-6 and np.abs(t1 - t).max() < 1e-7


# ------------------------------------------------------------------ units
@pytest.mark.parametrize("method", ["gradient", "kalman"])
def test_online_answer_does_not_depend_on_the_unit(method):
    m = random_scene(8, rotation_noise=2e-3, translation_noise=2e-3, random_state=15)
    mm = random_scene(8, rotation_noise=2e-3, translation_noise=2e-3 * 1000, scale=1000.0,
                      random_state=15)
    (A, B), (Amm, Bmm) = _motions(m), _motions(mm)
    X0 = _rough_start(m.X_true, 30.0, 0.03, seed=5)
    X0mm = X0.copy()
    X0mm[:3, 3] *= 1000
    est_m, est_mm = OnlineHandEye(method, X0=X0), OnlineHandEye(method, X0=X0mm)
    for s in (slice(0, 3), slice(3, 4), slice(4, 28)):   # running scale changes each time
        est_m.update(A[s], B[s])
        est_mm.update(Amm[s], Bmm[s])
    assert geo.rotation_distance_deg(est_m.X[:3, :3], est_mm.X[:3, :3]) < 1e-8
    # The gradient form stops at a step tolerance, so the two runs agree to about 1e-8
    # relative, not to rounding.
    np.testing.assert_allclose(est_mm.X[:3, 3], 1000 * est_m.X[:3, 3], rtol=1e-7, atol=1e-9)


def test_solve_axxb_gradient_does_not_depend_on_the_unit():
    m = random_scene(8, rotation_noise=2e-3, translation_noise=2e-3, random_state=16)
    mm = random_scene(8, rotation_noise=2e-3, translation_noise=2.0, scale=1000.0,
                      random_state=16)
    X = axxb_cv.solve_axxb(*_motions(m), method="gradient")
    Xmm = axxb_cv.solve_axxb(*_motions(mm), method="gradient")
    assert geo.rotation_distance_deg(X[:3, :3], Xmm[:3, :3]) < 1e-8
    np.testing.assert_allclose(Xmm[:3, 3], 1000 * X[:3, 3], rtol=1e-8)


# ------------------------------------------------------------------ degenerate and invalid
@pytest.mark.parametrize("make", [parallel_axis_scene, pure_translation_scene])
def test_degenerate_motions_raise(make):
    scene = make(8, random_state=17)
    A, B = _motions(scene)
    with pytest.raises(DegenerateMotionError):
        axxb_cv.solve_axxb(A, B, method="gradient")
    with pytest.raises(DegenerateMotionError):
        axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam, method="gradient")
    for method in ("gradient", "kalman"):
        est = OnlineHandEye(method).update(A, B)
        with pytest.raises(DegenerateMotionError, match="parallel|pure translations"):
            est.X


def test_solve_gradient_raises_when_not_converged():
    scene = random_scene(8, random_state=18)
    A, B = _motions(scene)
    with pytest.raises(DegenerateMotionError, match="did not converge"):
        axxb_cv.solve_axxb(A, B, method="gradient", max_iterations=3)


def test_descent_decreases_the_cost_monotonically():
    scene = random_scene(6, rotation_noise=1e-2, translation_noise=1e-2, random_state=19)
    Q, q, c = MotionMoments.from_motions(*_motions(scene)).quadratic(0.25)
    X = _rough_start(scene.X_true, 60.0, 0.05, seed=6)
    X[:3, 3] /= 0.25
    f_min = descend(Q, q, X, c=c).cost
    costs = []
    for _ in range(15):
        r = descend(Q, q, X, c=c, max_iterations=1)
        costs.append(r.cost)
        X = r.X
    # Armijo: every step decreases the cost; the excess over the minimum shrinks tenfold.
    assert np.all(np.diff(costs) < 0)
    assert costs[-1] - f_min < 0.1 * (costs[0] - f_min)


def test_invalid_inputs_raise():
    scene = random_scene(5, random_state=20)
    A, B = _motions(scene)
    est = OnlineHandEye("gradient")
    bad = A.copy()
    bad[2, 0, 0] = np.nan
    with pytest.raises(InvalidInputError, match=r"A\[2\]"):
        est.update(bad, B)
    with pytest.raises(InvalidInputError, match="same number"):
        est.update(A[:3], B[:2])
    assert est.n_updates == 0 and est.n_motions == 0     # nothing was added
    with pytest.raises(InvalidInputError, match="method"):
        OnlineHandEye("newton")
    with pytest.raises(InvalidInputError, match="do not apply"):
        OnlineHandEye("kalman", step=0.5)
    with pytest.raises(InvalidInputError, match="rotation_noise"):
        OnlineHandEye("kalman", rotation_noise=-1.0)
    with pytest.raises(InvalidInputError, match="X0"):
        OnlineHandEye("gradient", X0=np.eye(3))
