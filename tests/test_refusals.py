"""When Daniilidis and Andreff refuse data, and when they must not.

- Daniilidis' quadratic for the null-space combination (review eq. 28, Daniilidis' eqs. 31-35)
  loses its real roots when noise tilts the null plane; a first, badly weighted solve of noisy
  data can do so although the equilibrated one that is returned does not.  Such data are
  answered; motions that no X fits (a clearly negative discriminant in the returned solve)
  and parallel rotation axes are still refused.  Of the quadratic's two roots, X's is taken
  whichever basis of a (nearly) degenerate null plane the eigensolver returns.
- Andreff's joint system (review eq. 29) cannot fix the scale of its rotation block when every
  motion rotates about one common point (pure wrist rotations), although the rotation rows
  (eq. 30) and then eq. 31 determine X there, as the separable methods show.
"""
from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import axxb_cv
from axxb_cv import DegenerateMotionError
from axxb_cv import geometry as geo
from axxb_cv.solvers import _daniilidis as daniilidis
from axxb_cv.synthetic import opencv_scene, parallel_axis_scene, random_scene

from axxb_testing import assert_transform_close

SETUPS = ["eye_in_hand", "eye_to_hand"]


def _record_shortfalls(monkeypatch):
    """Wrap Daniilidis' null-space step; the list fills with each solve's shortfall."""
    shortfalls = []
    solve = daniilidis._null_space_solution

    def recording(TT):
        dq, shortfall = solve(TT)
        shortfalls.append(shortfall)
        return dq, shortfall

    monkeypatch.setattr(daniilidis, "_null_space_solution", recording)
    return shortfalls


# ------------------------------------------------------------------ Daniilidis
# Seeds of this scene (small rotations, translation noise far above the rotation noise) whose
# first solve, in the normalised unit, has a discriminant just below zero; found by scanning
# seeds 0-799.  The equilibrated solve that is returned has real roots.
MARGINAL = dict(n_poses=10, rotation_noise=1e-3, translation_noise=0.05, max_angle_deg=15.0)
MARGINAL_SEEDS = [56, 325, 377, 787]


@pytest.mark.parametrize("seed", MARGINAL_SEEDS)
def test_daniilidis_answers_noisy_data_whose_first_solve_has_no_real_root(monkeypatch, seed):
    scene = random_scene(random_state=seed, **MARGINAL)
    shortfalls = _record_shortfalls(monkeypatch)
    ours = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam,
                                      method="daniilidis")
    # The case is what it claims to be: the first solve's quadratic has no real root, but
    # only just (a refusal of it would refuse the data); the returned solve has real roots.
    assert 0.0 < shortfalls[0] < 0.05
    assert shortfalls[-1] == 0.0
    park = axxb_cv.calibrate_hand_eye(scene.T_gripper2base, scene.T_target2cam, method="park")
    # Rotation errors of both are ~0.05-0.35 deg here; the 5 cm translation noise leaves
    # t_X undetermined to ~0.1-0.3 m for any method, so t is compared with Park's.
    assert geo.rotation_distance_deg(ours.R, scene.R_true) < 0.5
    assert geo.rotation_distance_deg(ours.R, park.R) < 0.25
    assert np.linalg.norm(ours.t - park.t) < 0.02
    assert np.linalg.norm(ours.t - scene.t_true) < 1.2 * np.linalg.norm(park.t - scene.t_true)


def _unit(v):
    return v / np.linalg.norm(v)


def _tilted_null_space(tilt):
    """``T^T T`` whose null plane is the exact one of X, tilted.

    Exact data give the plane of ``x = (q, q')`` and ``(0, q)``.  Here ``(0, q)`` is turned
    (by 45 deg) towards ``(q, -q' / |q'|^2)`` (which trades the real part against the dual part
    and leaves the rotation) and ``x`` by ``tilt`` towards ``(q' / |q'|, 0)`` (which turns the
    rotation): together they shift the constraint form on the plane until its roots merge.
    """
    rng = np.random.default_rng(0)
    q = _unit(rng.standard_normal(4))
    qd = 0.5 * geo.quat_multiply(np.r_[0.0, 6.0, -4.0, 5.0], q)
    e1 = _unit(np.r_[q, qd])
    e2 = np.r_[np.zeros(4), q]
    a = _unit(e1 + tilt * np.r_[_unit(qd), np.zeros(4)])
    b = e2 + _unit(np.r_[q, -qd / (qd @ qd)])
    b = _unit(b - (b @ a) * a)
    V, _ = np.linalg.qr(np.c_[b, a, rng.standard_normal((8, 6))])
    return V @ np.diag([1e-6, 2e-6, 0.1, 0.2, 0.4, 0.6, 0.8, 1.0]) @ V.T


def _answer(TT):
    dq, shortfall = daniilidis._null_space_solution(TT)
    dq = np.asarray(dq)
    n = np.linalg.norm(dq[:4])
    return geo.matrix_from_quat(dq[:4]), daniilidis._translation_of(dq[:4] / n, dq[4:] / n), shortfall


def test_daniilidis_double_root_continues_the_real_roots():
    # Find the tilt at which the roots merge (shortfall turns positive) by bisection.
    lo, hi = 0.01, 0.02
    assert _answer(_tilted_null_space(lo))[2] == 0.0 < _answer(_tilted_null_space(hi))[2]
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if _answer(_tilted_null_space(mid))[2] > 0 else (mid, hi)
    gaps = []
    for d in (1e-4, 1e-6):
        R_real, t_real, s_real = _answer(_tilted_null_space(lo * (1 - d)))
        R_double, t_double, s_double = _answer(_tilted_null_space(lo * (1 + d)))
        assert s_real == 0.0 < s_double <= daniilidis._CLAMP_SHORTFALL
        gaps.append((geo.rotation_distance_deg(R_real, R_double), np.linalg.norm(t_real - t_double)))
    # Across the merge the answer moves like the square root of the discriminant (which is
    # linear in the tilt there): 1/100 of the step from 1e-4 to 1e-6, 1/10 of the gap.
    (r4, t4), (r6, t6) = gaps
    assert r6 < 0.15 * r4 and t6 < 0.15 * t4
    assert r6 < 0.05 and t6 < 0.05


def _exact_null_space(angle):
    """``T^T T`` whose eigenvectors of the two smallest eigenvalues (small, and apart enough
    for the eigensolver to return these vectors to 1e-12) span the null plane of X,
    ``x = (q, q')`` and ``(0, q)``, turned by ``angle`` within the plane; the second smallest,
    OpenCV's v7, is ``(0, q)`` itself at ``angle = 0``.  Returns it with X's ``(q, q')``.
    """
    rng = np.random.default_rng(1)
    q = _unit(rng.standard_normal(4))
    qd = 0.5 * geo.quat_multiply(np.r_[0.0, 0.3, -0.2, 0.4], q)
    e = np.r_[np.zeros(4), q]                    # the spurious root, unit
    x = np.r_[q, qd]
    f = _unit(x - (x @ e) * e)                   # the rest of the plane
    c, s = np.cos(angle), np.sin(angle)
    v7, v8 = c * e + s * f, -s * e + c * f
    V, _ = np.linalg.qr(np.c_[v8, v7, rng.standard_normal((8, 6))])
    return V @ np.diag([1e-4, 2e-4, 0.1, 0.2, 0.4, 0.6, 0.8, 1.0]) @ V.T, q, qd


@pytest.mark.parametrize("angle", [0.0, 1e-13, 1e-9, 1e-4, 0.3, np.pi / 2, 2.0])
def test_daniilidis_root_choice_does_not_depend_on_the_null_basis(angle):
    # The eigenvectors of a (nearly) exact 2-dimensional null space are any orthonormal basis
    # of it, and one of them can be (nearly) the spurious root (0, q_X); the answer must be X
    # whichever basis the eigensolver returns.
    TT, q, qd = _exact_null_space(angle)
    R, t, shortfall = _answer(TT)
    assert shortfall == 0.0
    assert geo.rotation_distance_deg(R, geo.matrix_from_quat(q)) < 1e-9
    np.testing.assert_allclose(t, daniilidis._translation_of(q, qd), atol=1e-9)


@pytest.mark.parametrize("seed", [6, 13])
def test_daniilidis_refuses_motions_no_x_fits(monkeypatch, seed):
    # An eye-to-hand recording given to cv2's interface with gripper2base instead of
    # base2gripper: noise-free, but the motions fit no X.  Both solves' quadratics have
    # clearly no real root (cv2 returns NaN); the refusal names the likely mix-up.
    scene = opencv_scene(10, setup="eye_to_hand", noise=False, random_state=seed)
    G = scene.T_gripper2base
    shortfalls = _record_shortfalls(monkeypatch)
    with pytest.raises(DegenerateMotionError, match="no real root") as info:
        axxb_cv.calibrateHandEye(G[:, :3, :3], G[:, :3, 3], scene.R_target2cam,
                                 scene.t_target2cam, method=axxb_cv.CALIB_HAND_EYE_DANIILIDIS)
    assert shortfalls[-1] > 0.9
    assert "base2gripper" in str(info.value)


def test_daniilidis_refuses_parallel_rotation_axes():
    scene = parallel_axis_scene(10, rotation_noise=1e-3, translation_noise=1e-3, random_state=0)
    # The solver itself refuses (calibrate_hand_eye then solves what such motions determine).
    with pytest.raises(DegenerateMotionError):
        axxb_cv.calibrateHandEye(*scene.cv2_args(), method="daniilidis")


# ------------------------------------------------------------------ Andreff
def _wrist_scene(setup, seed, noise=0.0, n=8, scale=1.0):
    """Stations ``G_i = G_0 [R_i | (I - R_i) p]``: the gripper turns about the point ``p`` of
    its flange (pure wrist rotations), so every motion rotates about that one point.

    Returns ``G`` (gripper2base), ``C`` (target2cam) with camera and robot noise of ``noise``
    (rad and length unit per component), the true X (cam2gripper or cam2base) and ``p``.
    """
    rng = np.random.default_rng(seed)
    X = geo.make_transform(Rotation.random(random_state=rng).as_matrix(),
                           rng.uniform(-0.1, 0.1, 3) if setup == "eye_in_hand" else rng.uniform(-1.0, 1.0, 3))
    Y = geo.make_transform(Rotation.random(random_state=rng).as_matrix(),
                           rng.uniform(-0.6, 0.6, 3) if setup == "eye_in_hand" else rng.uniform(-0.1, 0.1, 3))
    G0 = geo.make_transform(Rotation.random(random_state=rng).as_matrix(), rng.uniform(-0.5, 0.5, 3))
    p = rng.uniform(-0.1, 0.1, 3)
    R = Rotation.from_rotvec(np.deg2rad(20.0) * rng.standard_normal((n, 3))).as_matrix()
    G = G0 @ geo.make_transform(R, (np.eye(3) - R) @ p)
    if setup == "eye_in_hand":
        C = geo.se3_inverse(X) @ geo.se3_inverse(G) @ Y   # G X C = Y
    else:
        C = geo.se3_inverse(X) @ G @ Y                    # G Y = X C
    z = rng.standard_normal((4, n, 3))
    G, C = G.copy(), C.copy()
    C[:, :3, :3] = Rotation.from_rotvec(noise * z[0]).as_matrix() @ C[:, :3, :3]
    C[:, :3, 3] += noise * z[1]
    G[:, :3, :3] = Rotation.from_rotvec(noise * z[2]).as_matrix() @ G[:, :3, :3]
    G[:, :3, 3] += noise * z[3]
    for T in (G, C, X):
        T[..., :3, 3] *= scale
    return G, C, X, p * scale


def _motions(H, C):
    """All-pairs motions ``A_ij = inv(H_j) H_i``, ``B_ij = C_j inv(C_i)`` (``i < j``)."""
    i, j = np.triu_indices(len(H), 1)
    return geo.se3_inverse(H[j]) @ H[i], C[j] @ geo.se3_inverse(C[i])


@pytest.mark.parametrize("setup", SETUPS)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_andreff_exact_on_wrist_rotations(setup, seed):
    G, C, X, _ = _wrist_scene(setup, seed)
    H = G if setup == "eye_in_hand" else geo.se3_inverse(G)   # what cv2's interface takes
    A, B = _motions(H, C)
    # The case is what it claims to be: one point c has t_A = (I - R_A) c for every motion
    # (eye-in-hand c = p; eye-to-hand the base-frame position of p, fixed too), so (0, c)
    # solves Andreff's joint system whatever the camera saw.
    I_RA = (np.eye(3) - A[:, :3, :3]).reshape(-1, 3)
    c, *_ = np.linalg.lstsq(I_RA, A[:, :3, 3].reshape(-1), rcond=None)
    assert np.abs(I_RA @ c - A[:, :3, 3].reshape(-1)).max() < 1e-12
    result = axxb_cv.calibrate_hand_eye(G, C, setup=setup, method="andreff")
    assert_transform_close(result.X, X, rot_deg=1e-9, rel_trans=1e-9)
    # The same through cv2's interface (where OpenCV's own Andreff raises "determinant(R) is
    # null") and from explicit motions.
    R, t = axxb_cv.calibrateHandEye(H[:, :3, :3], H[:, :3, 3], C[:, :3, :3], C[:, :3, 3],
                                    method=axxb_cv.CALIB_HAND_EYE_ANDREFF)
    assert_transform_close(geo.make_transform(R, t.ravel()), X, rot_deg=1e-9, rel_trans=1e-9)
    assert_transform_close(axxb_cv.solve_axxb(A, B, method="andreff"), X, rot_deg=1e-9,
                           rel_trans=1e-9)


@pytest.mark.parametrize("setup", SETUPS)
def test_andreff_on_noisy_wrist_rotations_matches_park(setup):
    # 1 mrad and 1 mm on every robot and camera pose: the joint system is no longer singular,
    # but its rotation block shrinks towards zero; the answer must be as good as Park's.
    worst = 0.0
    for seed in range(20):
        G, C, X, _ = _wrist_scene(setup, seed, noise=1e-3)
        ours = axxb_cv.calibrate_hand_eye(G, C, setup=setup, method="andreff")
        park = axxb_cv.calibrate_hand_eye(G, C, setup=setup, method="park")
        err_ours = geo.rotation_distance_deg(ours.R, X[:3, :3])
        err_park = geo.rotation_distance_deg(park.R, X[:3, :3])
        assert err_ours < 1.1 * err_park + 0.01
        assert np.linalg.norm(ours.t - X[:3, 3]) < 1.1 * np.linalg.norm(park.t - X[:3, 3]) + 1e-4
        worst = max(worst, err_ours)
    assert worst < 0.5


def test_andreff_on_wrist_rotations_is_unit_invariant():
    G_m, C_m, X_m, _ = _wrist_scene("eye_in_hand", 3, noise=1e-3)
    G_mm, C_mm, _, _ = _wrist_scene("eye_in_hand", 3, noise=1e-3, scale=1000.0)
    # The same noise draws, scaled: the rotation noise is unitless, the translation noise is
    # scaled with everything else.
    metres = axxb_cv.calibrate_hand_eye(G_m, C_m, method="andreff")
    millimetres = axxb_cv.calibrate_hand_eye(G_mm, C_mm, method="andreff")
    assert geo.rotation_distance_deg(metres.R, millimetres.R) < 1e-9
    np.testing.assert_allclose(millimetres.t, 1000.0 * metres.t, rtol=1e-9, atol=1e-9)


def test_andreff_still_refuses_parallel_rotation_axes():
    scene = parallel_axis_scene(10, rotation_noise=1e-3, translation_noise=1e-3, random_state=0)
    # The solver itself refuses (calibrate_hand_eye then solves what such motions determine).
    with pytest.raises(DegenerateMotionError):
        axxb_cv.calibrateHandEye(*scene.cv2_args(), method="andreff")
