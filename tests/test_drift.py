"""Tests of axxb_cv.synthetic.drift: camera poses with random-walk drift (visual odometry).

Conventions (the README's): ``C_i`` = target2cam, camera motions ``B_ij = C_j inv(C_i)``.  The
drift model (``drifting_poses``' Notes): step ``k`` measures ``B'_(k-1,k) = E_k B_(k-1,k)`` with
``E_k = [exp(hat(w_k)), v_k]``, and the poses chain the measured steps from ``C'_0 = C_0``.
"""
from __future__ import annotations

import numpy as np
import pytest

from axxb_cv import geometry as geo
from axxb_cv.errors import InvalidInputError
from axxb_cv.synthetic import random_scene
from axxb_cv.synthetic.drift import DriftingPoses, drifting_poses


def _motion(C, i, j):
    """``B_ij = C_j inv(C_i)`` for arrays of indices."""
    return C[j] @ geo.se3_inverse(C[i])


def _scene(n, seed=0):
    return random_scene(n, random_state=seed).T_target2cam


def test_zero_levels_return_the_poses():
    C = _scene(30)
    out = drifting_poses(C, rotation_drift=0.0, translation_drift=0.0, random_state=0)
    assert isinstance(out, DriftingPoses)
    np.testing.assert_array_equal(out.T_target2cam, C)
    np.testing.assert_allclose(out.drift, np.broadcast_to(np.eye(4), C.shape), atol=1e-15)


def test_steps_carry_exactly_the_drawn_errors_and_chain_them():
    # The measured step is E_k B_(k-1,k) (eq. 1), so E_k = B'_(k-1,k) inv(B_(k-1,k)); chaining
    # the measured steps from C_0 gives every pose back (eq. 2), and the first one is exact.
    C = _scene(40, seed=1)
    out = drifting_poses(C, rotation_drift=0.01, translation_drift=0.02, random_state=3)
    Cd = out.T_target2cam
    np.testing.assert_allclose(Cd[0], C[0], atol=1e-15)
    k = np.arange(1, len(C))
    E = _motion(Cd, k - 1, k) @ geo.se3_inverse(_motion(C, k - 1, k))
    # The same draws as the simulator's (its first two rows of standard normals, row 0 unused).
    z = np.random.default_rng(3).standard_normal((4, len(C), 3))
    np.testing.assert_allclose(geo.so3_log(E[:, :3, :3]), 0.01 * z[0, 1:], atol=1e-12)
    np.testing.assert_allclose(E[:, :3, 3], 0.02 * z[1, 1:], atol=1e-12)
    # eq. 3 for one pair, by an explicit product of the step errors carried to camera j.
    i, j = 5, 17
    prod = np.eye(4)
    for s in range(j, i, -1):       # a test-only loop over the steps, the latest one leftmost
        Bsj = _motion(C, s, j)
        prod = prod @ (Bsj @ E[s - 1] @ geo.se3_inverse(Bsj))
    np.testing.assert_allclose(_motion(Cd, i, j), prod @ _motion(C, i, j), atol=1e-12)
    # The drift attribute: C'_i = D_i C_i.
    np.testing.assert_allclose(out.drift @ C, Cd, atol=1e-12)


def test_the_error_of_a_motion_grows_like_a_random_walk_in_the_gap():
    # 4,001 poses, rotation errors of the motions over disjoint windows of g steps: the
    # standard deviation per component is sqrt(g) * rotation_drift.  375+ samples per gap:
    # the sample standard deviation is within ~4 % (one sigma); the bound is 12 %.
    C = _scene(4001, seed=2)
    sigma = 2e-3
    Cd = drifting_poses(C, rotation_drift=sigma, translation_drift=1e-3, random_state=4).T_target2cam
    for g in (1, 4, 16, 32):
        i = np.arange(0, len(C) - g, g)
        E = _motion(Cd, i, i + g) @ geo.se3_inverse(_motion(C, i, i + g))
        w = geo.so3_log(E[:, :3, :3])
        assert np.std(w) == pytest.approx(np.sqrt(g) * sigma, rel=0.12), g
    # It depends on the gap, not on where the motion is: early and late windows alike.
    i = np.arange(0, len(C) - 16, 16)
    w = geo.so3_log((_motion(Cd, i, i + 16) @ geo.se3_inverse(_motion(C, i, i + 16)))[:, :3, :3])
    half = len(w) // 2
    assert np.std(w[:half]) == pytest.approx(np.std(w[half:]), rel=0.25)


def test_white_noise_on_top_has_the_requested_size_and_keeps_the_drift():
    C = _scene(3000, seed=5)
    drift_only = drifting_poses(C, rotation_drift=1e-3, translation_drift=1e-3, random_state=6)
    both = drifting_poses(C, rotation_drift=1e-3, translation_drift=1e-3, rotation_noise=0.002,
                          translation_noise=0.003, random_state=6)
    # The drift draws do not depend on the white noise levels.
    np.testing.assert_array_equal(both.drift, drift_only.drift)
    D = drift_only.T_target2cam
    w = geo.so3_log(both.T_target2cam[:, :3, :3] @ np.swapaxes(D[:, :3, :3], 1, 2))
    dt = both.T_target2cam[:, :3, 3] - D[:, :3, 3]
    # 9,000 Gaussian samples each: the sample standard deviation is within 3 % (4 sigma).
    assert np.std(w) == pytest.approx(0.002, rel=0.03)
    assert np.std(dt) == pytest.approx(0.003, rel=0.03)


def test_reproducible_and_in_the_poses_unit():
    C = _scene(50, seed=7)
    a = drifting_poses(C, rotation_drift=1e-3, translation_drift=1e-3, random_state=8)
    b = drifting_poses(C, rotation_drift=1e-3, translation_drift=1e-3, random_state=np.random.default_rng(8))
    np.testing.assert_array_equal(a.T_target2cam, b.T_target2cam)
    # Millimetres: the poses and the translation drift scaled by 1000 give the scaled result.
    C_mm = C.copy()
    C_mm[:, :3, 3] *= 1000.0
    mm = drifting_poses(C_mm, rotation_drift=1e-3, translation_drift=1.0, random_state=8)
    np.testing.assert_allclose(mm.T_target2cam[:, :3, :3], a.T_target2cam[:, :3, :3], atol=1e-12)
    np.testing.assert_allclose(mm.T_target2cam[:, :3, 3], 1000.0 * a.T_target2cam[:, :3, 3], atol=1e-9)


@pytest.mark.parametrize("kwargs, word", [
    ({"rotation_drift": -1e-3}, "rotation_drift"),
    ({"translation_drift": float("nan")}, "translation_drift"),
    ({"rotation_noise": float("inf")}, "rotation_noise"),
    ({"translation_noise": "a lot"}, "translation_noise"),
])
def test_bad_levels_raise(kwargs, word):
    with pytest.raises(InvalidInputError, match=word):
        drifting_poses(_scene(5), **kwargs)


def test_bad_poses_raise():
    C = _scene(5)
    C[2, :3, :3] *= 1.1
    with pytest.raises(InvalidInputError, match="T_target2cam"):
        drifting_poses(C)
