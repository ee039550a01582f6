"""The small-recording kernels give what the motions formed one by one give.

A small recording's motions are never formed pair by pair: their quaternions, translations and
dual quaternions come from products over the poses, and Daniilidis' two-sided translation from
pair sums.  Each must agree, to rounding, with the same quantity computed from the explicit
motions ``A = inv(G_j) G_i``, ``B = C_j inv(C_i)``.
"""
from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from axxb_cv import geometry as geo
from axxb_cv._motions import HAMILTON, PoseMotions
from axxb_cv._pairs import pair_sums
from axxb_cv.synthetic import opencv_scene

# Rounding of products of a few unit-size numbers: 1e-13 leaves three orders of headroom and
# still catches any wrong index or sign (errors of order 1).
ROUNDING = 1e-13


def _motions(seed, n=10, pairs=None):
    scene = opencv_scene(n, noise=True, random_state=seed)
    return PoseMotions(scene.T_gripper2base, scene.T_target2cam, pairs)


def _pair_list(n):
    """A pair list that is not cv2's order: consecutive pairs, then some far apart, reversed."""
    return np.array([(i, i + 1) for i in range(n - 1)] + [(n - 1, 0), (7, 2), (3, 9)])


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("listed", [False, True], ids=["all pairs", "pair list"])
def test_explicit_translations_are_the_motions_translations(seed, listed):
    motions = _motions(seed, pairs=_pair_list(10) if listed else None)
    A, B = motions.materialise()
    tA, tB = motions.explicit_translations()
    np.testing.assert_allclose(tA, A[:, :3, 3], atol=ROUNDING)
    np.testing.assert_allclose(tB, B[:, :3, 3], atol=ROUNDING)
    # once the full motions are at hand, the same values come from them
    motions.explicit_motions()
    np.testing.assert_allclose(motions.explicit_translations()[0], tA, atol=ROUNDING)


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("listed", [False, True], ids=["all pairs", "pair list"])
def test_dual_quaternions_over_a_small_pair_set_are_the_motions_dual_quaternions(seed, listed):
    motions = _motions(seed, pairs=_pair_list(10) if listed else None)
    A, B = motions.materialise()
    for got, T in ((motions.dualquat_A().pair_values, A), (motions.dualquat_B().pair_values, B)):
        expected = geo.dualquat_from_transform(T)
        sign = np.where(np.einsum("ij,ij->i", got[:, :4], expected[:, :4]) < 0, -1.0, 1.0)
        np.testing.assert_allclose(got * sign[:, None], expected, atol=ROUNDING)


def test_pose_quaternions_are_geometry_quaternions_including_half_turns():
    R = np.concatenate([Rotation.random(50, random_state=4).as_matrix(),
                        np.diag([1.0, -1.0, -1.0])[None], np.diag([-1.0, 1.0, -1.0])[None],
                        np.diag([-1.0, -1.0, 1.0])[None], np.eye(3)[None]])
    G = geo.make_transform(R, np.zeros(3))
    motions = PoseMotions(G, G[::-1])
    np.testing.assert_array_equal(motions.qG, geo.quat_from_matrix(R))
    q = np.concatenate([motions.qG, motions.qC])
    assert np.all(q[:, 0] >= 0)
    # Shepperd's method against scipy's, sign for sign (w >= 0; scipy's half turns about a
    # coordinate axis have w = 0 and a positive axis component, as Shepperd's row gives).
    scipy_q = Rotation.from_matrix(R).as_quat(canonical=True)
    np.testing.assert_allclose(motions.qG[:, [1, 2, 3, 0]], scipy_q, atol=ROUNDING)
    np.testing.assert_allclose(geo.matrix_from_quat(motions.qG), R, atol=ROUNDING)


def test_hamilton_tensor_is_the_quaternion_product():
    rng = np.random.default_rng(7)
    p, q = rng.normal(size=(2, 20, 4))
    np.testing.assert_allclose(np.einsum("kab,na,nb->nk", HAMILTON, p, q), geo.quat_multiply(p, q),
                               atol=ROUNDING)
    assert not HAMILTON.flags.writeable


def test_motions_from_rotations_and_translations_equal_those_from_the_poses():
    scene = opencv_scene(10, noise=True, random_state=3)
    G, C = scene.T_gripper2base, scene.T_target2cam
    from_poses = PoseMotions(G, C)
    from_parts = PoseMotions.from_parts(G[:, :3, :3], G[:, :3, 3], C[:, :3, :3], C[:, :3, 3])
    assert from_parts.length_scale == from_poses.length_scale
    for name in ("RG", "RC", "tG", "u", "tC", "qG", "qC"):
        np.testing.assert_array_equal(getattr(from_parts, name), getattr(from_poses, name))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_daniilidis_two_sided_blocks_are_the_stacked_rows_normal_blocks(seed):
    from axxb_cv.solvers import _daniilidis as daniilidis

    motions = _motions(seed)
    R = Rotation.random(random_state=seed + 10).as_matrix()
    RA, tA, RB, tB = motions.explicit_motions()
    m = len(RA)
    # the rows [I - R_A, R_A - R R_B R^T] and d = t_A - R t_B stacked over the motions
    CE = np.concatenate([np.eye(3) - RA, RA - R @ RB @ R.T], axis=2).reshape(3 * m, 6)
    d = (tA - tB @ R.T).reshape(3 * m)
    N, b = CE.T @ CE, d @ CE
    expected = [N[:3, :3], N[:3, 3:], N[3:, 3:], b[:3], b[3:]]
    sums = pair_sums(motions.pairs, None, daniilidis._two_sided_sums(motions))
    got = daniilidis._two_sided_blocks(sums, R)
    for got_part, want in zip(got, expected):
        np.testing.assert_allclose(got_part, want, atol=ROUNDING * m * np.abs(want).max())
