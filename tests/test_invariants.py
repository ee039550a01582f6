"""One set of screw invariants: the matrix and quaternion kernels agree everywhere.

``axxb_cv.invariants`` is the only implementation; ``axxb_cv.selection`` and
``axxb_cv.association`` re-export it.  The case that once differed between copies, a motion
that does not rotate, has one documented answer: its screw runs along ``t``, so
``pitch = |t|`` (invariant under conjugation, since ``|R_X t| = |t|``).
"""
from __future__ import annotations

import numpy as np
import pytest

from axxb_cv import association, geometry as geo, invariants, selection
from axxb_cv.synthetic import random_scene


def _quaternion_kernel(T1, T2):
    q1, q2 = geo.quat_from_matrix(T1[:, :3, :3]), geo.quat_from_matrix(T2[:, :3, :3])
    return invariants.relative_invariants(q1, T1[:, :3, 3], q2, T2[:, :3, 3])


def test_screw_invariants_are_exported_from_one_place():
    assert "screw_invariants" in invariants.__all__
    assert not hasattr(selection, "screw_invariants") and not hasattr(association, "screw_invariants")


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_matrix_and_quaternion_kernels_agree(seed):
    rng = np.random.default_rng(seed)
    T1 = geo.make_transform(geo.so3_exp(rng.normal(size=(50, 3))), rng.normal(size=(50, 3)))
    T2 = geo.make_transform(geo.so3_exp(rng.normal(size=(50, 3))), rng.normal(size=(50, 3)))
    angle, pitch = invariants.screw_invariants(geo.se3_inverse(T1) @ T2)
    q_angle, q_pitch, s = _quaternion_kernel(T1, T2)
    np.testing.assert_allclose(q_angle, angle, atol=1e-12)
    # Near pi the sign of the axis, hence of the pitch, is a convention (both kernels take
    # theta in [0, pi]); away from it they agree to rounding.
    away = np.pi - angle > 1e-6
    np.testing.assert_allclose(q_pitch[away], pitch[away], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(s, np.sin(angle / 2) * q_pitch, atol=1e-12)


def test_a_motion_that_does_not_rotate_has_pitch_equal_to_its_length():
    t = np.array([[0.3, -0.4, 1.2], [0.0, 0.0, 0.0]])
    T = geo.make_transform(np.tile(np.eye(3), (2, 1, 1)), t)
    angle, pitch = invariants.screw_invariants(T)
    np.testing.assert_array_equal(angle, [0.0, 0.0])
    np.testing.assert_allclose(pitch, np.linalg.norm(t, axis=1))
    q_angle, q_pitch, s = _quaternion_kernel(np.tile(np.eye(4), (2, 1, 1)), T)
    np.testing.assert_allclose(q_pitch, pitch)
    np.testing.assert_array_equal(s, [0.0, 0.0])       # sin(0) d: smooth through theta = 0


def test_invariants_survive_conjugation_and_gaps_are_radians():
    scene = random_scene(8, rotation_noise=0.0, translation_noise=0.0, random_state=4)
    G, C = scene.T_gripper2base, scene.T_target2cam
    A = geo.se3_inverse(G[1:]) @ G[:-1]
    B = C[1:] @ geo.se3_inverse(C[:-1])
    angle_gap, pitch_gap = invariants.invariant_gaps(A, B)
    assert angle_gap.max() < 1e-12 and pitch_gap.max() < 1e-12
    B_bad = B.copy()
    B_bad[0, :3, :3] = geo.so3_exp([0.0, 0.0, 0.1]) @ B_bad[0, :3, :3]   # 0.1 rad off about z
    angle_gap, _ = invariants.invariant_gaps(A, B_bad)
    # Radians, the library's angle unit: a 0.1 rad turn changes the angle by at most 0.1
    # (the triangle inequality of the rotation angle), and by more than rounding.
    assert 1e-3 < angle_gap[0] <= 0.1 + 1e-12
