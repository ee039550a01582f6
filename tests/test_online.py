"""Online estimators (OnlineHandEye) and the batch gradient solver (review sec. 3.5, 3.7)."""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import axxb_cv
from axxb_cv import geometry as geo
from axxb_cv.errors import DegenerateMotionError, InvalidInputError
from axxb_cv._online import OnlineHandEye
from axxb_cv.solvers._descent import (
    TETRAHEDRAL_STARTS,
    MotionMoments,
    _cost_gradient,
    descend,
)
from axxb_cv.solvers._gradient import solve_gradient
from axxb_cv.synthetic import parallel_axis_scene, pure_translation_scene, random_scene

from axxb_testing import assert_transform_close, relative_motions, transform_errors

# The required accuracy for the iterative gradient method on noise-free data (degrees, and
# translation relative to |t_true|).
GRADIENT_EXACT = dict(rot_deg=1e-4, rel_trans=1e-4)
# Rounding-level agreement (degrees, relative translation).
TIGHT = dict(rot_deg=1e-6, rel_trans=1e-6)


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
    A, B = relative_motions(scene)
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
    A, B = relative_motions(scene)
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
    A, B = relative_motions(scene)
    X0 = _rough_start(scene.X_true, angle_deg, 0.05, seed=seed + 10)  # 5 cm off
    est = OnlineHandEye("gradient", X0=X0)
    np.testing.assert_array_equal(est.X, X0)        # the start, before any data
    est.update(A[:4], B[:4])                        # a batch ...
    first_deg = transform_errors(est.X, scene.X_true)[0]
    for a, b in zip(A[4:12], B[4:12]):              # ... then single motions
        est.update(a, b)
    assert est.n_updates == 9 and est.n_motions == 12
    assert first_deg < angle_deg                    # the first update already descends
    assert_transform_close(est.X, scene.X_true, **GRADIENT_EXACT)
    assert est.gradient_norm <= 1e-10
    assert 0 < est.n_iterations <= 9 * 50


def test_online_gradient_without_X0_needs_informative_motions():
    scene = random_scene(8, random_state=4)
    A, B = relative_motions(scene)
    est = OnlineHandEye("gradient")
    with pytest.raises(DegenerateMotionError, match="no motions"):
        est.X
    est.update(A[0], B[0])                          # one motion: one rotation axis
    with pytest.raises(DegenerateMotionError, match="parallel"):
        est.X
    est.update(A[1:], B[1:])
    assert_transform_close(est.X, scene.X_true, **GRADIENT_EXACT)


def test_online_gradient_is_cheap_per_update():
    # Sufficient statistics: a converged estimator's update is O(1) in the data seen.
    scene = random_scene(40, rotation_noise=1e-3, translation_noise=1e-3, random_state=5)
    A, B = relative_motions(scene)                          # 780 motions
    est = OnlineHandEye("gradient").update(A, B)
    X_batch = est.X
    for a, b in zip(A[:20], B[:20]):                # repeated data: the minimum stays put
        est.update(a, b)
    assert geo.rotation_distance_deg(est.X[:3, :3], X_batch[:3, :3]) < 0.01


# ------------------------------------------------------------------ Kalman
@pytest.mark.parametrize("batch", [1, 4, 45])
def test_kalman_noise_free_converges(batch):
    scene = random_scene(10, random_state=6)
    A, B = relative_motions(scene)
    est = OnlineHandEye("kalman")
    for s in range(0, len(A), batch):
        est.update(A[s:s + batch], B[s:s + batch])
    # The vague prior (variance 1e4) biases the state by ~1 / (1e4 * information): ~1e-8.
    assert_transform_close(est.X, scene.X_true, **TIGHT)


def test_kalman_single_batch_is_the_kronecker_least_squares():
    scene = random_scene(10, rotation_noise=3e-3, translation_noise=3e-3, random_state=7)
    A, B = relative_motions(scene)
    X_ls = _kronecker_least_squares(A, B)
    X_kf = OnlineHandEye("kalman").update(A, B).X
    assert_transform_close(X_kf, X_ls, **TIGHT)


def test_kalman_batches_equal_sequential_updates():
    # Information form of a batch == the same motions one by one (no process noise, fixed L).
    scene = random_scene(8, rotation_noise=3e-3, translation_noise=3e-3, random_state=8)
    A, B = relative_motions(scene)
    one = OnlineHandEye("kalman", length_scale=0.25).update(A, B)
    seq = OnlineHandEye("kalman", length_scale=0.25)
    for a, b in zip(A, B):
        seq.update(a, b)
    np.testing.assert_allclose(seq.X, one.X, atol=1e-9)
    np.testing.assert_allclose(seq.kf.P, one.kf.P, rtol=1e-6, atol=1e-12)


def _kalman_kronecker_andreff_rms(seeds):
    """RMS (rotation deg, relative translation) of the streamed filter, eq. 29 and Andreff."""
    rows = []
    for seed in seeds:
        scene = random_scene(10, rotation_noise=2e-3, translation_noise=2e-3, random_state=seed)
        A, B = relative_motions(scene)
        est = OnlineHandEye("kalman")
        for s in range(0, len(A), 5):               # streamed, running length scale
            est.update(A[s:s + 5], B[s:s + 5])
        rows.append(transform_errors(est.X, scene.X_true, relative=True)
                    + transform_errors(_kronecker_least_squares(A, B), scene.X_true, relative=True)
                    + transform_errors(axxb_cv.solve_axxb(A, B, method="andreff"), scene.X_true,
                                       relative=True))
    return np.sqrt(np.mean(np.square(rows), axis=0))


@pytest.mark.slow
def test_kalman_noisy_accuracy_approaches_batch_kronecker():
    # Tuned on the scenes of seeds 0-11; runs on the held-out seeds 1000-1011.
    rms = _kalman_kronecker_andreff_rms(range(1000, 1012))
    # Streaming only changes the length unit of the early motions' translation rows, so the
    # filter stays within 10% of the batch least squares of eq. 29 (measured: 1-3%), and
    # within a factor 2 of the library's Andreff, which also re-weights the two row blocks.
    # Measured on the held-out seeds: filter / eq. 29 0.99 and 1.01, filter / Andreff 1.65 and
    # 1.45, 0.34 deg (tuning seeds: 1.00 and 1.02, 1.48 and 1.58, 0.36 deg).
    assert rms[0] < 1.1 * rms[2] and rms[1] < 1.1 * rms[3]
    assert rms[0] < 2.0 * rms[4] and rms[1] < 2.0 * rms[5]
    assert rms[0] < 1.0                             # degrees, at 2 mrad / 2 mm noise


def test_kalman_prior_and_process_noise():
    scene = random_scene(8, random_state=9)
    A, B = relative_motions(scene)
    X0 = _rough_start(scene.X_true, 20.0, 0.02, seed=3)
    est = OnlineHandEye("kalman", X0=X0, process_noise=1e-3)
    np.testing.assert_array_equal(est.X, X0)
    est.update(A[0], B[0])                          # one motion + the prior: defined
    assert_transform_close(est.X, scene.X_true, rot_deg=20.0)
    est.update(A[1:], B[1:])
    assert_transform_close(est.X, scene.X_true, **TIGHT)


# ------------------------------------------------------------------ the three entry points
@pytest.mark.parametrize("setup", ["eye_in_hand", "eye_to_hand"])
def test_gradient_through_every_entry_point(setup):
    scene = random_scene(8, setup=setup, random_state=12)
    R, t = axxb_cv.calibrateHandEye(*scene.cv2_args(), method=axxb_cv.CALIB_HAND_EYE_GRADIENT)
    X_cv = geo.make_transform(R, t.ravel())
    res = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam,
                                     method="gradient", setup=setup)
    for X in (X_cv, res.X):
        assert_transform_close(X, scene.X_true, **GRADIENT_EXACT)
    assert res.extras["converged"] is True and res.extras["iterations"] > 0
    assert res.extras["cost"] < 1e-12
    if setup == "eye_in_hand":
        A, B = relative_motions(scene)
        assert_transform_close(axxb_cv.solve_axxb(A, B, method="gradient"), scene.X_true,
                               **GRADIENT_EXACT)


@pytest.mark.parametrize("seed", [0, 3, 6, 13])
def test_default_start_finds_X_turned_far_from_identity(seed):
    # These seeds give X rotated by 140-180 deg from the identity.
    scene = random_scene(6, rotation_noise=3e-3, translation_noise=3e-3, random_state=seed)
    assert np.degrees(geo.rotation_angle(scene.R_true)) > 140
    A, B = relative_motions(scene)
    X = axxb_cv.solve_axxb(A, B, method="gradient")
    # Its distance from the eq. 29 least squares is the noise level, not a half turn.
    assert geo.rotation_distance_deg(X[:3, :3], _kronecker_least_squares(A, B)[:3, :3]) < 1.0


def test_cost_has_a_local_minimum_that_the_default_starts_avoid():
    # A start half a turn from X ends in a local minimum (found by search over seeds and
    # starts); the twelve default starts reach the global one.
    scene = random_scene(8, rotation_noise=5e-3, translation_noise=5e-3, random_state=1)
    A, B = relative_motions(scene)
    X0 = _rough_start(scene.X_true, 180.0, 0.0, seed=0)
    stuck = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam,
                                       method="gradient", pairs="all", X0=X0)
    best = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam,
                                      method="gradient")
    assert transform_errors(stuck.X, scene.X_true)[0] > 170.0
    assert_transform_close(best.X, scene.X_true, rot_deg=1.0)
    assert stuck.extras["cost"] > 100 * best.extras["cost"]  # measured: 42 vs 0.033


def test_solve_gradient_reports_its_cost_and_accepts_X0():
    scene = random_scene(8, rotation_noise=2e-3, translation_noise=2e-3, random_state=14)
    A, B = relative_motions(scene)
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
    (A, B), (Amm, Bmm) = relative_motions(m), relative_motions(mm)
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
    X = axxb_cv.solve_axxb(*relative_motions(m), method="gradient")
    Xmm = axxb_cv.solve_axxb(*relative_motions(mm), method="gradient")
    assert geo.rotation_distance_deg(X[:3, :3], Xmm[:3, :3]) < 1e-8
    np.testing.assert_allclose(Xmm[:3, 3], 1000 * X[:3, 3], rtol=1e-8)


# ------------------------------------------------------------------ degenerate and invalid
@pytest.mark.parametrize("make", [parallel_axis_scene, pure_translation_scene])
def test_degenerate_motions_raise(make):
    scene = make(8, random_state=17)
    A, B = relative_motions(scene)
    with pytest.raises(DegenerateMotionError):
        axxb_cv.solve_axxb(A, B, method="gradient")
    for method in ("gradient", "kalman"):
        est = OnlineHandEye(method).update(A, B)
        with pytest.raises(DegenerateMotionError, match="parallel|pure translations"):
            est.X


def test_solve_gradient_raises_when_not_converged():
    scene = random_scene(8, random_state=18)
    A, B = relative_motions(scene)
    with pytest.raises(DegenerateMotionError, match="did not converge"):
        axxb_cv.solve_axxb(A, B, method="gradient", max_iterations=3)


def test_descent_decreases_the_cost_monotonically():
    scene = random_scene(6, rotation_noise=1e-2, translation_noise=1e-2, random_state=19)
    Q, q, c = MotionMoments.from_motions(*relative_motions(scene)).quadratic(0.25)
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
    A, B = relative_motions(scene)
    est = OnlineHandEye("gradient")
    bad = A.copy()
    bad[2, 0, 0] = np.nan
    with pytest.raises(InvalidInputError, match=r"A\[2\]"):
        est.update(bad, B)
    with pytest.raises(InvalidInputError, match="same number"):
        est.update(A[:3], B[:2])
    assert est.n_updates == 0 and est.n_motions == 0     # nothing was added
    # scikit-learn's contract: the constructor only stores, the first update checks.
    for kwargs, match in [(dict(method="newton"), "method"),
                          (dict(method="kalman", step=0.5), "do not apply"),
                          (dict(method="kalman", rotation_noise=-1.0), "rotation_noise"),
                          (dict(method="gradient", X0=np.eye(3)), "X0")]:
        est = OnlineHandEye(**kwargs)
        with pytest.raises(InvalidInputError, match=match):
            est.update(A, B)


def test_the_estimator_contract():
    from sklearn.base import clone   # scikit-learn is a dependency of the package

    scene = random_scene(8, rotation_noise=1e-3, translation_noise=1e-3, random_state=21)
    A, B = relative_motions(scene)
    est = OnlineHandEye("kalman", rotation_noise=2e-2, random_state=3)
    assert est.get_params()["rotation_noise"] == 2e-2 and est.get_params()["method"] == "kalman"
    twin = clone(est)
    assert twin is not est and twin.get_params() == est.get_params()
    est.update(A, B)
    assert est.n_updates_ == 1 and est.n_motions_ == len(A) and est.kalman_filter_ is est.kf
    assert not hasattr(twin, "n_updates_")              # clone copies parameters, not state
    np.testing.assert_allclose(twin.update(A, B).X_, est.X_, atol=1e-12)
    est.set_params(method="gradient")
    assert est.method == "gradient"
    with pytest.raises(ValueError, match="Invalid parameter 'stepsize'"):   # scikit-learn's
        est.set_params(stepsize=1.0)


def test_import_axxb_cv_leaves_scikit_learn_unloaded_until_online_hand_eye_is_used():
    # OnlineHandEye is a scikit-learn estimator (sklearn.base.BaseEstimator), and importing
    # sklearn.base takes several times as long as the rest of the package: axxb_cv loads it
    # on the first use of the name.
    code = ("import sys, axxb_cv\n"
            "before = any(m.split('.')[0] == 'sklearn' for m in sys.modules)\n"
            "est = axxb_cv.OnlineHandEye()\n"
            "print(before, type(est).__module__, 'OnlineHandEye' in axxb_cv.__all__)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "axxb_cv._online", "True"]
